"""Checks of Lemmas 1-2 (eqs. 43-64), Theorem 3 (eqs. 65-70) and the OCM equilibrium, on
the Functions of :mod:`oc_mod.symbolic.lemmas` and :mod:`oc_mod.symbolic.theorem3`; their
table is :data:`oc_mod.verify.checks_theory.THEORY_CHECKS`."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.linalg as sla

from oc_mod.memo import cached
from oc_mod.symbolic import paper
from oc_mod.symbolic.bounds import derive_bounds
from oc_mod.symbolic.fast_adaptation import derive_fast_limit
from oc_mod.symbolic.instances import Instance
from oc_mod.symbolic.lemmas import derive_lemmas
from oc_mod.symbolic.optimal_control import derive_ocm
from oc_mod.symbolic.theorem3 import derive_theorem3
from oc_mod.verify._checktypes import Pair, dm
from oc_mod.verify._theory_extra import constant, excess, norm, num, state_of, w_star

#: None of these is API: the checks below are read by :mod:`oc_mod.verify.checks_theory`,
#: which lists them.
__all__: list[str] = []


def eq47(i: Instance) -> Pair:
    lm = derive_lemmas(1)
    y, s = float(i.e[0, 0]), float((i.Phi.T @ i.Gamma @ i.Phi).item())
    return lm.Vdot_47(y, s), -2 * s * float(lm.V_46(y))


def eq56(i: Instance) -> Pair:
    y = float(i.e[0, 0])
    return float(derive_lemmas(1).dlogV_56(y)) * y / 2, 1.0


def _s_of_t(i: Instance) -> Callable[[float], float]:
    w, s0 = 1.0 + float(abs(i.nu)), float((i.Phi.T @ i.Gamma @ i.Phi).item())
    return lambda t: s0 * (1 + 0.8 * np.sin(w * t))


def _integrate() -> Any:
    """scipy.integrate, imported by the first check that integrates: at the top it cost
    every command of the CLI about 1 s of start-up (this module is on reproduce's path)."""
    import scipy.integrate

    return scipy.integrate


def eq48(i: Instance) -> Pair:
    si = _integrate()
    s, T0, y0 = _s_of_t(i), 2.0, float(i.e[0, 0])
    sol = si.solve_ivp(lambda t, y: -s(t) * y, (0, T0), [y0], method="DOP853",
                       rtol=1e-12, atol=1e-14)
    integral = si.quad(s, 0, T0, epsabs=1e-13)[0]
    V = derive_lemmas(1).V_46
    return float(V(sol.y[0, -1])), float(V(y0)) * np.exp(-2 * integral)


def eq48_bound(i: Instance) -> Pair:
    si = _integrate()
    s, T0, y0 = _s_of_t(i), 2.0, float(i.e[0, 0])
    gamma = si.quad(s, 0, T0, epsabs=1e-13)[0] / T0  # the window mean (44), attained
    sol = si.solve_ivp(lambda t, y: -s(t) * y, (0, T0), [y0], method="DOP853",
                       rtol=1e-12, atol=1e-14)
    V = derive_lemmas(1).V_46
    return excess(float(V(sol.y[0, -1])), float(V(y0)) * np.exp(-2 * gamma * T0) * (1 + 1e-9))


def _lemma2_setup(i: Instance) -> tuple:
    A, y0 = i.Am, i.e.ravel()
    g0 = i.eps[0, 0] * np.ones(i.n) + i.Delta.ravel()
    return A, y0, g0


def eq60(i: Instance) -> Pair:
    si = _integrate()
    A, y0, g = _lemma2_setup(i)
    t = 1.3
    sol = si.solve_ivp(lambda _, y: A @ y + g, (0, t), y0, method="DOP853", rtol=1e-12,
                       atol=1e-13)
    E = sla.expm(A * t)
    return sol.y[:, -1], E @ y0 + np.linalg.solve(A, (E - np.eye(i.n)) @ g)


def eq61(i: Instance) -> Pair:
    si = _integrate()
    A, y0, g = _lemma2_setup(i)
    c, alpha, t = np.abs(g), 1.5, 1.3
    z_dot = _z_dot(i.n, A, c, alpha)
    sol = si.solve_ivp(lambda _, z: z_dot(z), (0, t), y0, method="DOP853", rtol=1e-12,
                       atol=1e-13)
    E = sla.expm(A * t)
    return sol.y[:, -1], E @ y0 - alpha * (E - np.eye(i.n)) @ np.abs(np.linalg.solve(A, c))


def _z_dot(n: int, A: np.ndarray, c: np.ndarray, alpha: float
           ) -> Callable[[np.ndarray], np.ndarray]:
    """(59) as a numpy callable: its Function is affine in ``z`` with Jacobian ``A``."""
    f = derive_lemmas(n).z_dot_59
    k = num(f(np.zeros(n), A, c, alpha))
    return lambda z: A @ z + k


def eq62(i: Instance) -> Pair:
    si = _integrate()
    A, t = i.Am, 1.3
    quad = si.quad_vec(lambda tau: sla.expm(A * (t - tau)) @ A, 0, t, epsabs=1e-13)[0]
    return quad, sla.expm(A * t) - np.eye(i.n)


def _lemma2_y_minus_z(i: Instance) -> float:
    """Largest element of ``y - z`` over 0..8 s, ``g = c sin`` per channel, ``alpha = 1``."""
    si = _integrate()
    A, y0, g0 = _lemma2_setup(i)
    c = np.abs(g0)
    z_dot = _z_dot(i.n, A, c, 1.0)
    w = 1.0 + np.arange(i.n)

    def rhs(t: float, yz: np.ndarray) -> np.ndarray:
        y, z = yz[: i.n], yz[i.n:]
        return np.concatenate([A @ y + c * np.sin(w * t), z_dot(z)])

    ts = np.linspace(0, 8, 161)
    # DOP853: half RK45's steps at this tolerance (the same counterexamples, 2.6e-10 apart)
    sol = si.solve_ivp(rhs, (0, 8), np.concatenate([y0, y0]), t_eval=ts, method="DOP853",
                       rtol=1e-10, atol=1e-12)
    return float(np.max(sol.y[: i.n] - sol.y[i.n:]))


def eq63(i: Instance) -> Pair:
    return excess(_lemma2_y_minus_z(i), 0.0)


# --- Theorem 3: (66)-(70), (65) --------------------------------------------------------------

def _cmp_args(i: Instance) -> tuple:
    x = state_of(i)
    d = np.abs(np.linalg.solve(i.Am, i.B @ x.delta_eps))
    return (i.e, i.Theta_tilde.T @ i.Phi, d, x.varphi, x.beta, x.gamma, i.P, i.B, i.Am, i.nu)


def eq66(i: Instance) -> Pair:
    a = _cmp_args(i)
    t3 = derive_theorem3(i.n, i.m, i.p)
    ours = t3.comparison(*a)[1]
    e, wt, _, varphi, beta, gamma, P, B, Am, nu = a
    return ours, paper.w_tilde_rate_66(dm(e), dm(wt), dm(varphi), dm(beta), gamma, dm(P),
                                       dm(B), dm(Am), nu)


def _gamma_of(i: Instance) -> float:
    return float((i.Phi.T @ i.Gamma @ i.Phi).item())


def eq66_printed(i: Instance) -> Pair:
    """(66) as printed, at an instant with Theta*' Phi = 0 and Theta~' Phi_dot = |Theta~|^2."""
    t3 = derive_theorem3(i.n, i.m, i.p)
    zero = np.zeros_like(i.Theta_star)
    Phi_dot = i.Theta_tilde  # p = 1: Theta~' Phi_dot = |Theta~|^2 > 0
    exact = num(t3.w_tilde_rate(i.e, i.Theta_tilde, zero, i.Phi, Phi_dot, i.Gamma, i.P, i.B,
                                 i.Am, i.nu))
    beta = np.abs(i.Theta_tilde.T @ Phi_dot)
    rhs = num(t3.comparison(i.e, i.Theta_tilde.T @ i.Phi, np.zeros((i.n, 1)), np.zeros((1, 1)),
                             beta, _gamma_of(i), i.P, i.B, i.Am, i.nu)[1])
    return excess(float(np.max(exact - rhs)), 0.0)


def eq66_corrected(i: Instance) -> Pair:
    """p = 1: the law's rate <= (66) with +beta, varphi = |Theta*' Phi|, gamma = Phi' Gamma Phi."""
    t3 = derive_theorem3(i.n, i.m, i.p)
    x = state_of(i)
    exact = num(t3.w_tilde_rate(i.e, i.Theta_tilde, i.Theta_star, i.Phi, x.Phi_dot, i.Gamma,
                                 i.P, i.B, i.Am, i.nu))
    beta = np.abs(i.Theta_tilde.T @ x.Phi_dot)
    rhs = num(t3.comparison(i.e, i.Theta_tilde.T @ i.Phi, np.zeros((i.n, 1)),
                             np.abs(w_star(i)), -beta, _gamma_of(i), i.P, i.B, i.Am, i.nu)[1])
    return excess(float(np.max(exact - rhs)), 0.0)


def eq67(i: Instance) -> Pair:
    t3 = derive_theorem3(i.n, i.m, i.p)
    d_signed = np.linalg.solve(i.Am, i.B @ i.eps)  # -B eps = -A_m (A_m^-1 B eps)
    a = list(_cmp_args(i))
    a[2] = d_signed
    return t3.comparison(*a)[0], i.Am @ i.e + i.B @ (i.Theta_tilde.T @ i.Phi - i.eps)


def eq68(i: Instance) -> Pair:
    t3 = derive_theorem3(i.n, i.m, i.p)
    a = _cmp_args(i)
    e_dot = t3.comparison(*a)[0]
    e_ddot = t3.e_ddot_68(*a)
    e, _, d, varphi, beta, gamma, P, B, Am, nu = a
    return paper.eq68(dm(e), e_dot, e_ddot, dm(d), dm(varphi), dm(beta), gamma, dm(P), dm(B),
                      dm(Am), nu)


def _steady(i: Instance) -> tuple:
    a = _cmp_args(i)
    e_ss, w_ss = derive_theorem3(i.n, i.m, i.p).comparison_steady(*a[2:])
    return a, num(e_ss)[:, None], num(w_ss)[:, None]


def eq68_steady(i: Instance) -> Pair:
    a, e_ss, _ = _steady(i)
    _, _, d, varphi, beta, gamma, P, B, Am, nu = a
    z = dm(np.zeros((i.n, 1)))
    return paper.eq68(dm(e_ss), z, z, dm(d), dm(varphi), dm(beta), gamma, dm(P), dm(B), dm(Am),
                      nu)


def eq69(i: Instance) -> Pair:
    a, e_ss, _ = _steady(i)
    _, _, d, varphi, beta, gamma, P, B, Am, nu = a
    return paper.eq69(dm(e_ss), dm(d), dm(varphi), dm(beta), gamma, dm(P), dm(B), dm(Am), nu)


def _step_68_69(i: Instance) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(68)'s steady left side ``M68 = gamma B B' (P + nu A_m^-T P A_m)``, (69)'s
    ``M69 = A_m' P + nu P A_m``, and the factor ``X = A_m' (gamma B B')^-1`` (square ``B``)."""
    gamma = state_of(i).gamma
    Am, B, P, nu = i.Am, i.B, i.P, i.nu
    M = P + nu * np.linalg.solve(Am.T, P @ Am)
    return gamma * B @ B.T @ M, Am.T @ P + nu * P @ Am, Am.T @ np.linalg.inv(gamma * B @ B.T)


def eq69_step(i: Instance) -> Pair:
    M68, M69, X = _step_68_69(i)
    return M69, X @ M68


def eq69_direction(i: Instance) -> Pair:
    # the inequality carries over only if X has no negative entry: the residual is the most
    # negative one (0 when none)
    _, _, X = _step_68_69(i)
    return np.array([min(float(np.min(X)), 0.0)]), np.zeros(1)


def _b65_args(i: Instance) -> tuple:
    x, c = state_of(i), constant(i)
    return (c["lambda_max_P"], c["norm_B"], c["norm_Am"], c["sigma_min_AtP_nuPA"], i.nu,
            norm(x.varphi), c["norm_Am_inv"], norm(x.delta_eps), c["norm_inv_K"],
            norm(x.beta), x.gamma)


def eq65(i: Instance) -> Pair:
    _, e_ss, _ = _steady(i)
    return excess(norm(e_ss), float(derive_theorem3(i.n, i.m, i.p).bound_65(*_b65_args(i))))


def eq70(i: Instance) -> Pair:
    _, _, w_ss = _steady(i)
    return excess(norm(w_ss), float(derive_theorem3(i.n, i.m, i.p).bound_70(*_b65_args(i))))


def eq65_limit(i: Instance) -> Pair:
    t3 = derive_theorem3(i.n, i.m, i.p)
    a = _b65_args(i)
    return t3.bound_65_limit(*a[:9]), t3.bound_65(*a[:10], 1e12 * a[10])


# --- the OCM equilibrium ---------------------------------------------------------------------

def equilibrium(i: Instance) -> tuple:
    w, e = derive_bounds(i.n, i.m, i.p).ocm_equilibrium(w_star(i), i.eps, i.P, i.B, i.Am, i.nu)
    return num(w)[:, None], num(e)[:, None]


def eq_zeroes(i: Instance) -> Pair:
    w, e = equilibrium(i)
    # a Theta with Theta' Phi = w: Theta* shifted along Phi
    Theta = i.Theta_star + i.Phi @ (w - w_star(i)).T / float((i.Phi.T @ i.Phi).item())

    Theta_dot = derive_ocm(i.n, i.m, i.p).law_11(e, i.Phi, Theta, i.Gamma, i.P, i.B, i.Am, i.nu)
    e_dot = i.Am @ e + i.B @ (Theta.T @ i.Phi - w_star(i) - i.eps)
    return np.concatenate([num(Theta_dot), e_dot.ravel()]), np.zeros(i.m * i.p + i.n)


def eq_closed(i: Instance) -> Pair:
    w, e = equilibrium(i)
    u = w_star(i) + i.eps
    return np.concatenate([w.ravel(), e.ravel()]), np.concatenate(
        [(u / (1 + i.nu)).ravel(), (i.nu / (1 + i.nu) * np.linalg.solve(i.Am, i.B @ u)).ravel()])


def eq_fast_limit(i: Instance) -> Pair:
    # The bracket's residual (a backward error), not w_limit(e) - w: solving for w_limit goes
    # through B' A_m^-T P B, whose condition number put that residual at 2e-10 on one BLAS
    # kernel and 6e-11 on another, against a tolerance of 1e-9.
    w, e = equilibrium(i)
    return derive_fast_limit(i.n, i.p).bracket_40(e, w, i.P, i.B, i.Am, i.nu), np.zeros((i.p, 1))


_L = "lemmas"  # the check group (as in checks_theory)
#: The matrix of the fixed counterexamples to Lemma 2 (Hurwitz, eigenvalues -2 +- 3i).
LEMMA2_A = ((-2.0, 3.0), (-3.0, -2.0))


def _worst_comparison(A: np.ndarray, c: np.ndarray, t_end: float = 10.0, k: int = 4001
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``sup_g y(t)`` over ``|g| <= c`` and ``(I - e^{A t}) |A^-1 c|`` on a grid, from
    ``y0 = z0 = 0``: the largest ``y_i(t)`` any admissible ``g`` reaches is
    ``int_0^t |e^{A s}| c ds`` (element-wise absolute value: ``g`` bang-bang), and (61)'s
    ``z(t) = alpha (I - e^{A t}) |A^-1 c|``."""
    ts = np.linspace(0.0, t_end, k)
    E = sla.expm(A[None] * ts[:, None, None])  # stacked: bitwise the per-t loop, 2x faster
    reach = np.abs(E) @ c
    sup_y = np.vstack([np.zeros(len(c)), np.cumsum(0.5 * (reach[1:] + reach[:-1])
                                                  * (ts[1] - ts[0]), axis=0)])
    lift = (np.eye(len(c)) - E) @ np.abs(np.linalg.solve(A, c))
    return sup_y, lift


@cached
def lemma2_counterexamples() -> tuple[tuple[str, str, str, str, bool], ...]:
    """Two fixed counterexamples to Lemma 2 on ``A = [[-2, 3], [-3, -2]]``, as structural
    rows ``(key, group, eq., statement, ok)`` (``ok``: the counterexample stands).

    Returns
    -------
    tuple of tuple
    """
    A = np.array(LEMMA2_A)
    c1 = np.array([1.0, 0.0])  # A^-1 c of mixed sign
    _, lift1 = _worst_comparison(A, c1)
    low = float(np.min(lift1[:, 0]))
    c2 = np.array([0.1, 1.0])  # A^-1 c < 0: the case the proof covers
    sup_y, lift2 = _worst_comparison(A, c2)
    gap = float(np.max(sup_y - lift2))
    with np.errstate(divide="ignore", invalid="ignore"):
        need = float(np.nanmax(np.where(lift2 > 1e-9, sup_y / lift2, np.nan)[1:]))
    return (
        # statements without '|': they are cells of the documents' tables
        ("lemma2_mixed_sign", _L, "(61), (63)", "A = [[-2, 3], [-3, -2]], c = [1, 0] (A^-1 c "
         f"of mixed sign): the first component of (I - e^(A t)) abs(A^-1 c) reaches {low:.3g} "
         "< 0, so with g = 0, y = 0 lies above z(t) = alpha (I - e^(A t)) abs(A^-1 c) there, "
         "for every alpha > 0", bool(low < 0)),
        ("lemma2_negative", _L, "(63)", "the same A, c = [0.1, 1] (A^-1 c < 0, the case the "
         "proof covers), y0 = z0 = 0: a g within abs(g) <= c drives y above z by "
         f"{gap:.3g} at alpha = 1; y <= z needs alpha >= {need:.3g}",
         bool(gap > 0 and np.all(np.linalg.solve(A, c2) < 0))),
    )
