"""The paper's equations as printed, typed once, used only to check the derived ones.

Nothing here is used to compute a result: simulation, analysis and generated C all come
from the derived Functions. Each function takes and returns CasADi (SX or DM) matrices
and cites its equation. Where the printed equation is wrong, the corrected form is here
and the literal one beside it with a ``_as_printed`` suffix.

Every argument is named after the paper's symbol (vectors as column matrices):
``e`` tracking error, ``p`` adjoint, ``w = Theta' Phi``, ``w_star = Theta*' Phi``,
``w_dot = d(Theta' Phi)/dt``, ``Theta`` / ``Theta_t`` / ``Theta_star`` the weights, their
error and their ideal value, ``Phi`` basis, ``eps`` approximation error, ``Delta`` the
terminal error of (13), ``Am``, ``B``, ``P``, ``Q``, ``S``, ``Gamma`` the matrices of
(10)-(12) and (24), ``Pdot``, ``Sdot`` their rates, ``nu`` the modification weight,
``Kp``, ``Ki`` the reference-model gains of (82).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from oc_mod.symbolic._util import quad
from oc_mod.symbolic.bounds import structural_constants

#: Any matrix the functions accept: CasADi SX or DM, numpy, or a float. Typed as Any: the
#: operators (@, .T) are CasADi's or numpy's, which a union of the four cannot express.
Mat = Any

__all__ = [
    "Q_of",
    "adjoint_15",
    "adjoint_25",
    "am_inv_89",
    "bound_38",
    "bound_39",
    "btpainvb_90",
    "e_dot_67",
    "eq19",
    "eq20",
    "eq21",
    "eq68",
    "eq69",
    "fast_limit_41",
    "fast_limit_42",
    "law_11",
    "law_table1_ocm",
    "m_34",
    "n_35",
    "optimality_16",
    "p_88",
    "steady_S_24",
    "terminal_error_21",
    "theta_star_phi_38_as_printed",
    "vdot_31",
    "vdot_31_as_printed",
    "vdot_32",
    "vdot_36",
    "vdot_37",
    "w_rate_22",
    "w_rate_22_as_printed",
    "w_tilde_rate_66",
]


def Q_of(P: Mat, Am: Mat) -> Mat:
    """``Q`` implied by eq. (12): ``P A_m + A_m' P = -Q``."""
    return -(P @ Am + Am.T @ P)


def _inv_T(Am: Mat, X: Mat) -> Mat:
    """``A_m^-T X``."""
    return ca.solve(Am.T, X)


def adjoint_15(e: Mat, p: Mat, Am: Mat, Q: Mat, Delta: Mat) -> Mat:
    """Eq. (15): ``p_dot = -Q (e - Delta) - A_m' p``."""
    return -Q @ (e - Delta) - Am.T @ p


def optimality_16(Phi: Mat, p: Mat, B: Mat) -> tuple[Mat, Mat]:
    """Eq. (16): ``dH/dTheta~' = Phi p' B`` (m x p) and ``dH/d(Theta~' Phi) = B' p``."""
    return Phi @ (p.T @ B), B.T @ p


def eq19(P: Mat, Pdot: Mat, Am: Mat, Q: Mat) -> Mat:
    """Eq. (19): ``P_dot + P A_m + A_m' P + Q``."""
    return Pdot + P @ Am + Am.T @ P + Q


def eq20(P: Mat, S: Mat, Sdot: Mat, Am: Mat, B: Mat) -> Mat:
    """Eq. (20): ``S_dot + P B + A_m' S``."""
    return Sdot + P @ B + Am.T @ S


def eq21(w_star: Mat, eps: Mat, w_dot: Mat, P: Mat, S: Mat, B: Mat, Q: Mat, Delta: Mat) -> Mat:
    """Eq. (21): ``Q Delta - S d(Theta' Phi)/dt + P B (Theta*' Phi + eps)``."""
    return Q @ Delta - S @ w_dot + P @ B @ (w_star + eps)


def steady_S_24(Am: Mat, B: Mat, P: Mat) -> Mat:
    """Eq. (24): ``S = -A_m^-T P B``."""
    return -_inv_T(Am, P @ B)


def adjoint_25(e: Mat, w: Mat, P: Mat, Am: Mat, B: Mat, nu: Mat) -> Mat:
    """Eq. (25): ``p = P e - nu A_m^-T P B Theta' Phi``."""
    return P @ e - nu * _inv_T(Am, P @ B @ w)


def law_11(e: Mat, Phi: Mat, Theta: Mat, Gamma: Mat, P: Mat, B: Mat, Am: Mat, nu: Mat) -> Mat:
    """Eq. (11): ``Theta_dot = -Gamma Phi (e' P - nu Phi' Theta B' P A_m^-1) B``."""
    PAinv = ca.solve(Am.T, P.T).T  # P A_m^-1
    return -Gamma @ Phi @ (e.T @ P - nu * Phi.T @ Theta @ B.T @ PAinv) @ B


def law_table1_ocm(
    e: Mat, Phi: Mat, Theta: Mat, Gamma: Mat, P: Mat, B: Mat, Am: Mat, nu: Mat
) -> Mat:
    """Table 1, optimal row: ``-Gamma (Phi e' P B - nu Phi Phi' Theta B' P A_m^-1 B)``."""
    PAinv = ca.solve(Am.T, P.T).T
    return -Gamma @ (Phi @ e.T @ P @ B - nu * Phi @ Phi.T @ Theta @ B.T @ PAinv @ B)


def vdot_31_as_printed(
    e: Mat, Theta_t: Mat, Theta_star: Mat, Phi: Mat, eps: Mat, Am: Mat, B: Mat, P: Mat, nu: Mat
) -> Mat:
    """Eq. (31) exactly as printed, with ``e' (A_m P + P A_m) e`` (a slip, see vdot_31)."""
    Theta = Theta_t + Theta_star
    PAinv = ca.solve(Am.T, P.T).T
    w_t = Theta_t.T @ Phi
    bracket = e.T @ P @ B - nu * Phi.T @ Theta @ B.T @ PAinv @ B
    return quad(e, Am @ P + P @ Am) + 2 * e.T @ P @ B @ (w_t - eps) - 2 * ca.trace(w_t @ bracket)


def vdot_31(
    e: Mat, Theta_t: Mat, Theta_star: Mat, Phi: Mat, eps: Mat, Am: Mat, B: Mat, P: Mat, nu: Mat
) -> Mat:
    """Eq. (31) corrected: first term ``e' (A_m' P + P A_m) e``."""
    Theta = Theta_t + Theta_star
    PAinv = ca.solve(Am.T, P.T).T
    w_t = Theta_t.T @ Phi
    bracket = e.T @ P @ B - nu * Phi.T @ Theta @ B.T @ PAinv @ B
    return quad(e, Am.T @ P + P @ Am) + 2 * e.T @ P @ B @ (w_t - eps) - 2 * ca.trace(w_t @ bracket)


def vdot_32(
    e: Mat, Theta_t: Mat, Theta_star: Mat, Phi: Mat, eps: Mat, Am: Mat, B: Mat, P: Mat, nu: Mat
) -> Mat:
    """Eq. (32): after the trace identity and eq. (12)."""
    Theta = Theta_t + Theta_star
    PAinv = ca.solve(Am.T, P.T).T
    w_t = Theta_t.T @ Phi
    return (
        -quad(e, Q_of(P, Am))
        + 2 * e.T @ P @ B @ (w_t - eps)
        - 2 * e.T @ P @ B @ w_t
        + 2 * nu * Phi.T @ Theta @ B.T @ PAinv @ B @ w_t
    )


def m_34(P: Mat, Am: Mat) -> Mat:
    """Eq. (34): ``M = -1/2 A_m^-T Q A_m^-1``, with ``Q`` from eq. (12)."""
    Ainv = ca.inv(Am)
    return -0.5 * Ainv.T @ Q_of(P, Am) @ Ainv


def n_35(P: Mat, Am: Mat) -> Mat:
    """Eq. (35): ``N = 1/2 (P A_m^-1 - A_m^-T P)``."""
    PAinv = ca.solve(Am.T, P.T).T
    return 0.5 * (PAinv - PAinv.T)


def vdot_36(
    e: Mat, Theta_t: Mat, Theta_star: Mat, Phi: Mat, eps: Mat, Am: Mat, B: Mat, P: Mat, nu: Mat
) -> Mat:
    """Eq. (36): the ``P A_m^-1`` term split by (33)-(35)."""
    PAinv = ca.solve(Am.T, P.T).T
    Ainv = ca.inv(Am)
    w_t = Theta_t.T @ Phi
    Qm = Ainv.T @ Q_of(P, Am) @ Ainv
    return (
        -quad(e, Q_of(P, Am))
        - 2 * e.T @ P @ B @ eps
        - nu * quad(B @ w_t, Qm)
        + 2 * nu * quad(B @ w_t, n_35(P, Am))
        + 2 * nu * Phi.T @ Theta_star @ B.T @ PAinv @ B @ w_t
    )


def vdot_37(
    e: Mat, Theta_t: Mat, Theta_star: Mat, Phi: Mat, eps: Mat, Am: Mat, B: Mat, P: Mat, nu: Mat
) -> Mat:
    """Eq. (37): eq. (36) with ``y' N y = 0``."""
    PAinv = ca.solve(Am.T, P.T).T
    Ainv = ca.inv(Am)
    w_t = Theta_t.T @ Phi
    Qm = Ainv.T @ Q_of(P, Am) @ Ainv
    return (
        -quad(e, Q_of(P, Am))
        - 2 * e.T @ P @ B @ eps
        - nu * quad(B @ w_t, Qm)
        + 2 * nu * Phi.T @ Theta_star @ B.T @ PAinv @ B @ w_t
    )


def _bound_constants(Am: Mat, B: Mat, P: Mat) -> tuple[float, float, float, float, float]:
    """Constants of eqs. (38)-(39), from :func:`oc_mod.symbolic.bounds.structural_constants`."""
    c = structural_constants(Am, B, P, -(P @ Am + Am.T @ P), 1.0)
    return c["lambda_min_Q"], c["lambda_max_P"], c["norm_B"], c["c2"], c["sigma_BPAinvB"]


def bound_38(
    e: Mat, Theta_t: Mat, Theta_star: Mat, Phi: Mat, eps: Mat, Am: Mat, B: Mat, P: Mat, nu: Mat
) -> float:
    """Eq. (38) at one instant, with ``delta_eps = ||eps||`` and ``varphi = ||Theta*' Phi||``.

    Numeric (numpy) inputs; returns a float.
    """
    lam_q, lam_p, nb, lam_bqb, sig = _bound_constants(Am, B, P)
    ne = np.linalg.norm(e)
    nw = np.linalg.norm(Theta_t.T @ Phi)
    phi = np.linalg.norm(Theta_star.T @ Phi)
    return float(
        -lam_q * ne**2
        + 2 * ne * lam_p * nb * np.linalg.norm(eps)
        - nu * lam_bqb * nw**2
        + 2 * nu * sig * phi * nw
    )


def bound_39(
    e: Mat, Theta_t: Mat, Theta_star: Mat, Phi: Mat, eps: Mat, Am: Mat, B: Mat, P: Mat, nu: Mat
) -> float:
    """Eq. (39), the completed squares of (38), with (28)-(29) at one instant."""
    lam_q, lam_p, nb, lam_bqb, sig = _bound_constants(Am, B, P)
    d1 = lam_p * nb * np.linalg.norm(eps) / lam_q  # eq. (28)
    d2 = sig * np.linalg.norm(Theta_star.T @ Phi) / lam_bqb  # eq. (29)
    ne = np.linalg.norm(e)
    nw = np.linalg.norm(Theta_t.T @ Phi)
    return float(-lam_q * ((ne - d1) ** 2 - d1**2) - nu * lam_bqb * ((nw - d2) ** 2 - d2**2))


def theta_star_phi_38_as_printed(Theta_star: Mat, Phi: Mat) -> Mat:
    """Eq. (38) as printed writes ``||Theta* Phi||`` (defined only for ``m = p``)."""
    return Theta_star @ Phi


def terminal_error_21(w_star: Mat, eps: Mat, w_dot: Mat, P: Mat, B: Mat, Am: Mat, Q: Mat) -> Mat:
    """(21) solved for ``Delta`` with (24): ``Q^-1 (S w_dot - P B (Theta*' Phi + eps))``."""
    return ca.solve(Q, steady_S_24(Am, B, P) @ w_dot - P @ B @ (w_star + eps))


def w_rate_22_as_printed(e: Mat, Theta: Mat, Theta_star: Mat, Phi: Mat, J: Mat, xm_dot: Mat,
                         eps: Mat, Gamma: Mat, P: Mat, B: Mat, Am: Mat, nu: Mat) -> Mat:
    """Eq. (22), first line: ``-B' p Phi' Gamma Phi + Theta' dPhi/dx [x_m_dot - B (Theta~'
    Phi - eps)]`` with ``p`` of (25); ``J = dPhi/dx``."""
    p = adjoint_25(e, Theta.T @ Phi, P, Am, B, nu)
    s = Phi.T @ Gamma @ Phi
    return -(B.T @ p) @ s + Theta.T @ J @ (xm_dot - B @ ((Theta - Theta_star).T @ Phi - eps))


def w_rate_22(e: Mat, Theta: Mat, Theta_star: Mat, Phi: Mat, J: Mat, xm_dot: Mat, eps: Mat,
              Gamma: Mat, P: Mat, B: Mat, Am: Mat, nu: Mat) -> Mat:
    """Eq. (22) corrected: ``x_dot = x_m_dot - e_dot`` also carries ``-A_m e``."""
    return (w_rate_22_as_printed(e, Theta, Theta_star, Phi, J, xm_dot, eps, Gamma, P, B, Am, nu)
            - Theta.T @ J @ Am @ e)


def _K(P: Mat, B: Mat, Am: Mat) -> Mat:
    """``K = B' A_m^-T P B``."""
    return B.T @ _inv_T(Am, P @ B)


def w_tilde_rate_66(e: Mat, w_t: Mat, varphi: Mat, beta: Mat, gamma: Mat, P: Mat, B: Mat,
                    Am: Mat, nu: Mat) -> Mat:
    """Eq. (66), right side: ``-gamma B' P e + gamma nu K (w~ - varphi - (gamma nu K)^-1
    beta)``."""
    K = _K(P, B, Am)
    return -gamma * B.T @ P @ e + gamma * nu * K @ (w_t - varphi - ca.solve(gamma * nu * K, beta))


def e_dot_67(e: Mat, w_t: Mat, d: Mat, Am: Mat, B: Mat) -> Mat:
    """Eq. (67) as an equality: ``A_m (e - d) + B w~``, ``d = |A_m^-1 B delta_eps|``."""
    return Am @ (e - d) + B @ w_t


def eq68(e: Mat, e_dot: Mat, e_ddot: Mat, d: Mat, varphi: Mat, beta: Mat, gamma: Mat, P: Mat,
         B: Mat, Am: Mat, nu: Mat) -> tuple[Mat, Mat]:
    """Eq. (68) as an equality: its left and right sides."""
    K = _K(P, B, Am)
    AtP = _inv_T(Am, P)  # A_m^-T P
    lhs = (e_ddot - (Am + gamma * nu * B @ B.T @ AtP) @ e_dot
           + (gamma * B @ B.T @ P + gamma * nu * B @ B.T @ AtP @ Am) @ e)
    rhs = (-gamma * nu * B @ K @ (varphi + ca.solve(gamma * nu * K, beta))
           + gamma * nu * B @ B.T @ AtP @ Am @ d)
    return lhs, rhs


def eq69(e: Mat, d: Mat, varphi: Mat, beta: Mat, gamma: Mat, P: Mat, B: Mat, Am: Mat,
         nu: Mat) -> tuple[Mat, Mat]:
    """Eq. (69) as an equality: its left and right sides."""
    K = _K(P, B, Am)
    return ((Am.T @ P + nu * P @ Am) @ e,
            -nu * P @ B @ (varphi + ca.solve(gamma * nu * K, beta)) + nu * P @ Am @ d)


def fast_limit_41(e: Mat, P: Mat, Am: Mat, nu: Mat) -> Mat:
    """Eq. (41): ``B Theta' Phi -> (1/nu) P^-1 A_m' P e`` (square ``B`` only)."""
    return ca.solve(P, Am.T @ P @ e) / nu


def fast_limit_42(P: Mat, Am: Mat, nu: Mat) -> Mat:
    """Eq. (42): ``-P^-1 [((1+nu)/(2nu)) Q - ((1-nu)/(2nu)) S]``, ``S = A_m' P - P A_m``."""
    Q = Q_of(P, Am)
    S = Am.T @ P - P @ Am
    return -ca.solve(P, (1 + nu) / (2 * nu) * Q - (1 - nu) / (2 * nu) * S)


def p_88(Kp: Mat, Ki: Mat) -> np.ndarray:
    """Eq. (88): ``P`` of the rate loop (86)-(87) with ``Q = 2 I`` (diagonal ``K_p, K_i``)."""
    Kp, Ki = np.asarray(Kp, float), np.asarray(Ki, float)
    eye = np.eye(Kp.shape[0])
    iKi, iKp = np.linalg.inv(Ki), np.linalg.inv(Kp)
    return np.block([[iKi @ Kp + iKp @ (Ki + eye), iKi], [iKi, iKp @ (eye + iKi)]])


def am_inv_89(Kp: Mat, Ki: Mat) -> np.ndarray:
    """Eq. (89): ``A_m^-1 = [[-K_i^-1 K_p, -K_i^-1], [I, 0]]``."""
    Kp, Ki = np.asarray(Kp, float), np.asarray(Ki, float)
    k = Kp.shape[0]
    iKi = np.linalg.inv(Ki)
    return np.block([[-iKi @ Kp, -iKi], [np.eye(k), np.zeros((k, k))]])


def btpainvb_90(Ki: Mat) -> np.ndarray:
    """Eq. (90): ``B' P A_m^-1 B = -K_i^-2``."""
    iKi = np.linalg.inv(np.asarray(Ki, float))
    return -iKi @ iKi
