"""The bounds of Proposition 1 and Theorem 1, and the equilibrium the OCM settles to.

* (21)-(22): the terminal error ``Delta`` solved from the derived (21) with the steady
  ``S`` of (24), and the rate ``d(Theta' Phi)/dt`` of (22) by the chain rule along (10)
  and law (11);
* (26): the bound on ``||Delta||`` (``nu = 1``), a function of the constants;
* (27)-(29): the set ``W``, its ``Delta_1``, ``Delta_2``, and the radii ``e_W``, ``w_W``
  that the Lyapunov argument honestly gives (``V`` decreases wherever ``|e| > e_W``);
* (38)-(39): the bound on ``V_dot`` and its completed squares, as functions of the norms;
* the OCM equilibrium under a constant ``Phi``: ``Theta' Phi -> (K' + nu K)^-1 K'
  (Theta*' Phi + eps)``, ``K = B' A_m^-T P B`` (``(Theta*' Phi + eps) / (1 + nu)`` when
  ``K`` is symmetric, e.g. ``p = 1``): the weights do not converge to ``Theta*``.

Eigenvalues and singular values have no symbolic form in CasADi, so the structural
constants of the bounds are numbers, computed in one place: :func:`structural_constants`.
Every bound is a Function of those constants and of the measured ones; nothing outside
this package re-types a bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from oc_mod.memo import cached
from oc_mod.symbolic._util import solve_linear, sym
from oc_mod.symbolic.fast_adaptation import derive_fast_limit
from oc_mod.symbolic.optimal_control import derive_ocm

__all__ = ["CONSTANT_NAMES", "Bounds", "derive_bounds", "scalar_function",
           "structural_constants"]

#: The structural constants, in the order :func:`structural_constants` returns them.
CONSTANT_NAMES: tuple[str, ...] = (
    "lambda_min_Q", "lambda_max_P", "norm_B", "c2", "sigma_BPAinvB", "sigma_min_Am",
    "sigma_min_AtP_nuPA", "norm_Am", "norm_Am_inv", "norm_inv_K",
)


def structural_constants(Am: np.ndarray, B: np.ndarray, P: np.ndarray, Q: np.ndarray,
                         nu: float) -> dict[str, float]:
    """The constants of the bounds that depend on the error model only.

    Parameters
    ----------
    Am, B, P, Q : numpy.ndarray
        The error model (10) and the Lyapunov pair of (12).
    nu : float
        Modification weight.

    Returns
    -------
    dict
        ``lambda_min_Q``, ``lambda_max_P``, ``norm_B`` (spectral norm), ``c2 =
        lambda_min(B' A_m^-T Q A_m^-1 B)`` (27)-(29), ``sigma_BPAinvB = sigma_max(B' P
        A_m^-1 B)`` (29), ``sigma_min_Am`` (26), ``sigma_min_AtP_nuPA = sigma_min(A_m' P + nu
        P A_m)`` (65), ``norm_Am``, ``norm_Am_inv``, ``norm_inv_K = ||(B' A_m^-T P B)^-1||``
        (65).
    """
    Am, B, P, Q = (np.asarray(a, dtype=float) for a in (Am, B, P, Q))
    Ai = np.linalg.inv(Am)
    BQB = B.T @ Ai.T @ Q @ Ai @ B
    K = B.T @ Ai.T @ P @ B
    sv = np.linalg.svd(Am, compute_uv=False)
    return {
        "lambda_min_Q": float(np.linalg.eigvalsh(0.5 * (Q + Q.T))[0]),
        "lambda_max_P": float(np.linalg.eigvalsh(0.5 * (P + P.T))[-1]),
        "norm_B": float(np.linalg.norm(B, 2)),
        "c2": float(np.linalg.eigvalsh(0.5 * (BQB + BQB.T))[0]),
        "sigma_BPAinvB": float(np.linalg.norm(B.T @ P @ Ai @ B, 2)),
        "sigma_min_Am": float(sv[-1]),
        "sigma_min_AtP_nuPA": float(np.linalg.svd(Am.T @ P + nu * P @ Am,
                                                  compute_uv=False)[-1]),
        "norm_Am": float(sv[0]),
        "norm_Am_inv": float(1.0 / sv[-1]),
        "norm_inv_K": float(np.linalg.norm(np.linalg.inv(K), 2)),
    }


def scalar_function(name: str, expr: ca.SX, inputs: dict[str, ca.SX], out: str) -> ca.Function:
    """A Function of named scalar inputs (the constants of a bound).

    Parameters
    ----------
    name : str
        Function name (carries the equation number).
    expr : casadi.SX
        The expression.
    inputs : dict
        Input name -> scalar symbol, in call order.
    out : str
        Output name.

    Returns
    -------
    casadi.Function
    """
    return ca.Function(name, list(inputs.values()), [expr], list(inputs), [out])


def named_scalars(*names: str) -> dict[str, ca.SX]:
    return {k: ca.SX.sym(k) for k in names}


@dataclass(frozen=True)
class Bounds:
    """Functions of the bounds of Proposition 1 and Theorem 1 and of the OCM equilibrium.

    Attributes
    ----------
    terminal_error_21 : casadi.Function
        ``Delta`` solving the derived (21) with ``S`` of (24) (``nu = 1``); inputs
        ``w_star, eps, w_dot, P, B, Am, Q``.
    bound_26 : casadi.Function
        (26) of the constants ``lambda_max_P, norm_B, lambda_min_Q, varphi, delta_eps,
        sigma_t, sigma_min_Am``.
    w_rate_22 : casadi.Function
        ``d(Theta' Phi)/dt`` along (10) and (11): ``Theta_dot' Phi + Theta' (dPhi/dx)
        x_dot`` with ``x_dot = x_m_dot - e_dot`` (``e = x_m - x``); inputs ``e, Theta,
        Theta_star, Phi, dPhi_dx, xm_dot, eps, Gamma, P, B, Am, nu``.
    Delta_1_28, Delta_2_29 : casadi.Function
        (28) and (29) of the constants.
    W_27 : casadi.Function
        The left side of (27) (``W`` is where it is ``<= 0``) in ``norm_e, norm_w``.
    radii_W : casadi.Function
        ``e_W`` (the largest ``|e|`` in ``W``, reached at ``|Theta~' Phi| = Delta_2``) and
        ``w_W`` (the largest ``|Theta~' Phi|``, at ``|e| = Delta_1``).
    vdot_bound_38, vdot_bound_39 : casadi.Function
        (38) and (39) in ``norm_e, norm_w, delta_eps, varphi`` and the constants.
    ocm_equilibrium : casadi.Function
        The equilibrium of (10) and law (11) under a constant ``Phi != 0``: ``w =
        Theta' Phi`` zeroing the bracket of (40) and ``e`` zeroing (10); inputs ``w_star,
        eps, P, B, Am, nu``; outputs ``w``, ``e``.
    """

    terminal_error_21: ca.Function
    bound_26: ca.Function
    w_rate_22: ca.Function
    Delta_1_28: ca.Function
    Delta_2_29: ca.Function
    W_27: ca.Function
    radii_W: ca.Function
    vdot_bound_38: ca.Function
    vdot_bound_39: ca.Function
    ocm_equilibrium: ca.Function


def _scalar_bounds() -> dict[str, ca.Function]:
    c = named_scalars("lambda_max_P", "norm_B", "lambda_min_Q", "varphi", "delta_eps", "sigma_t",
                 "sigma_min_Am")
    # eq. (26): ||Delta|| <= ||Q^-1|| (||A_m^-T P B|| sigma_t + ||P B|| (varphi + delta_eps)),
    # with ||A_m^-T|| = 1 / sigma_min(A_m), ||P B|| <= lambda_max(P) ||B||.
    b26 = (c["lambda_max_P"] * c["norm_B"] / c["lambda_min_Q"]
           * (c["varphi"] + c["delta_eps"] + c["sigma_t"] / c["sigma_min_Am"]))
    out = {"bound_26": scalar_function("bound_26", b26, c, "bound")}

    c1 = named_scalars("lambda_max_P", "norm_B", "delta_eps", "lambda_min_Q")
    d1 = c1["lambda_max_P"] * c1["norm_B"] * c1["delta_eps"] / c1["lambda_min_Q"]  # (28)
    out["Delta_1_28"] = scalar_function("Delta_1_28", d1, c1, "Delta_1")
    c2 = named_scalars("sigma_BPAinvB", "varphi", "c2")
    d2 = c2["sigma_BPAinvB"] * c2["varphi"] / c2["c2"]  # (29)
    out["Delta_2_29"] = scalar_function("Delta_2_29", d2, c2, "Delta_2")

    w = named_scalars("norm_e", "norm_w", "lambda_min_Q", "c2", "nu", "Delta_1", "Delta_2")
    ne, nw, lq, k2, nu, D1, D2 = w.values()
    W = lq * ((ne - D1) ** 2 - D1**2) + nu * k2 * ((nw - D2) ** 2 - D2**2)  # (27)
    out["W_27"] = scalar_function("W_27", W, w, "W")
    # The extreme points of W: W is smallest in |w~| at the root of dW/d|w~| (affine),
    # and in |e| likewise; the largest |e| (|w~|) is then the larger root of the quadratic.
    nw_star = solve_linear(ca.gradient(W, nw), nw)
    ne_star = solve_linear(ca.gradient(W, ne), ne)
    qa_e = ca.substitute(W, nw, nw_star)  # lq ne^2 - 2 lq D1 ne - nu k2 D2^2
    qa_w = ca.substitute(W, ne, ne_star)
    e_W = _larger_root(qa_e, ne)
    w_W = _larger_root(qa_w, nw)
    rin = {k: w[k] for k in ("lambda_min_Q", "c2", "nu", "Delta_1", "Delta_2")}
    out["radii_W"] = ca.Function("radii_W_27", list(rin.values()), [e_W, w_W], list(rin),
                                 ["e_W", "w_W"])

    v = named_scalars("norm_e", "norm_w", "delta_eps", "varphi", "lambda_min_Q", "lambda_max_P",
                 "norm_B", "c2", "sigma_BPAinvB", "nu")
    # eq. (38): (37) bounded term by term; the paper's ||Theta* Phi|| is ||Theta*' Phi||.
    b38 = (-v["lambda_min_Q"] * v["norm_e"] ** 2
           + 2 * v["norm_e"] * v["lambda_max_P"] * v["norm_B"] * v["delta_eps"]
           - v["nu"] * v["c2"] * v["norm_w"] ** 2
           + 2 * v["nu"] * v["sigma_BPAinvB"] * v["varphi"] * v["norm_w"])
    out["vdot_bound_38"] = scalar_function("vdot_bound_38", b38, v, "bound")
    D1v = out["Delta_1_28"](v["lambda_max_P"], v["norm_B"], v["delta_eps"], v["lambda_min_Q"])
    D2v = out["Delta_2_29"](v["sigma_BPAinvB"], v["varphi"], v["c2"])
    b39 = -out["W_27"](v["norm_e"], v["norm_w"], v["lambda_min_Q"], v["c2"], v["nu"], D1v, D2v)
    out["vdot_bound_39"] = scalar_function("vdot_bound_39", b39, v, "bound")
    return out


def _larger_root(q: ca.SX, x: ca.SX) -> ca.SX:
    """The larger root of ``q(x) = a x^2 + b x + c`` (``a > 0``), coefficients by CasADi."""
    a = 0.5 * ca.hessian(q, x)[0]
    b = ca.substitute(ca.gradient(q, x), x, 0)
    c = ca.substitute(q, x, 0)
    return (-b + ca.sqrt(b**2 - 4 * a * c)) / (2 * a)


@cached
def derive_bounds(n: int, m: int, p: int) -> Bounds:
    """Build the Functions of the bounds for ``n`` states, ``m`` basis functions, ``p`` inputs.

    Parameters
    ----------
    n, m, p : int
        Dimensions (``B`` is n x p).

    Returns
    -------
    Bounds
    """
    d = derive_ocm(n, m, p)
    e, Phi, Theta, Theta_star = sym("e", n), sym("Phi", m), sym("Theta", m, p), \
        sym("Theta_star", m, p)
    Gamma, P, B, Am, Q, nu = sym("Gamma", m, m), sym("P", n, n), sym("B", n, p), \
        sym("Am", n, n), sym("Q", n, n), sym("nu")
    eps, w_star, w_dot, Delta = sym("eps", p), sym("w_star", p), sym("w_dot", p), \
        sym("Delta", n)
    J, xm_dot = sym("dPhi_dx", m, n), sym("xm_dot", n)

    # (21) at the steady S of (24) (nu = 1), solved for the terminal error.
    E21 = d.eq21(w_star, eps, w_dot, P, d.steady_S(Am, B, P), B, Q, Delta)
    Delta_21 = solve_linear(E21, Delta)
    terminal = ca.Function("terminal_error_21", [w_star, eps, w_dot, P, B, Am, Q], [Delta_21],
                           ["w_star", "eps", "w_dot", "P", "B", "Am", "Q"], ["Delta"])

    # (22): the chain rule along the loop; e = x_m - x, so x_dot = x_m_dot - e_dot.
    Theta_dot = d.law_11(e, Phi, Theta, Gamma, P, B, Am, nu)
    e_dot = Am @ e + B @ ((Theta - Theta_star).T @ Phi - eps)  # eq. (10)
    rate = Theta_dot.T @ Phi + Theta.T @ (J @ (xm_dot - e_dot))
    r_in = [e, Theta, Theta_star, Phi, J, xm_dot, eps, Gamma, P, B, Am, nu]
    r_names = ["e", "Theta", "Theta_star", "Phi", "dPhi_dx", "xm_dot", "eps", "Gamma", "P", "B",
               "Am", "nu"]
    w_rate = ca.Function("w_rate_22", r_in, [rate], r_names, ["w_dot"])

    # The OCM equilibrium under a constant Phi != 0: Theta_dot = -Gamma Phi c' vanishes
    # exactly when the bracket c of (40) does, whatever Gamma; with e_dot = 0 in (10) the
    # pair (e, w) solves a linear system.
    w = sym("w", p)
    bracket = derive_fast_limit(n, p).bracket_40(e, w, P, B, Am, nu)
    ew = ca.vertcat(e, w)
    sol = solve_linear(ca.vertcat(Am @ e + B @ (w - w_star - eps), bracket), ew)
    equilibrium = ca.Function("ocm_equilibrium", [w_star, eps, P, B, Am, nu],
                              [sol[n:], sol[:n]], ["w_star", "eps", "P", "B", "Am", "nu"],
                              ["w", "e"])
    return Bounds(terminal_error_21=terminal, w_rate_22=w_rate, ocm_equilibrium=equilibrium,
                  **_scalar_bounds())
