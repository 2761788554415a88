"""Proposition 1 of the paper, derived step by step in CasADi: eqs. (13)-(25) and (11).

Every step is a named :class:`casadi.Function`. Only the problem statement is typed:
the cost integrand (13), the plant error dynamics (10), the sweep ansatz and the
steady-state assumption. Derivatives come from CasADi (:func:`casadi.gradient`), the
split of the swept adjoint equation into (19)-(21) from CasADi Jacobians, and the steady
states (23)-(24) from solving the derived equations. The printed forms of the paper live
in :mod:`oc_mod.symbolic.paper` and are used only to check these.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from oc_mod.memo import cached
from oc_mod.symbolic._util import quad, solve_linear, sym

__all__ = ["Dims", "OCMDerivation", "derive_ocm"]


@dataclass(frozen=True)
class Dims:
    """Problem dimensions.

    Parameters
    ----------
    n : int
        Number of states (length of ``e``).
    m : int
        Number of basis functions (length of ``Phi``).
    p : int
        Number of inputs (columns of ``B``).
    """

    n: int
    m: int
    p: int

    def __post_init__(self) -> None:
        for name in ("n", "m", "p"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name}: must be a positive integer, got {v!r}")


@dataclass(frozen=True)
class OCMDerivation:
    """The Functions of Proposition 1, for one set of dimensions.

    Attributes
    ----------
    dims : Dims
        Dimensions the Functions were built for.
    cost : casadi.Function
        (13) integrand ``L = 1/2 (e - Delta)' Q (e - Delta)``; inputs ``e, Delta, Q``.
    hamiltonian : casadi.Function
        (14) ``H = L + p' (A_m e + B Theta~' Phi - B eps)``.
    adjoint : casadi.Function
        (15) ``p_dot = -dH/de``, by CasADi differentiation of ``H``.
    optimality : casadi.Function
        (16) ``dH/dTheta~`` (m x p) and ``dH/d(Theta~' Phi)`` (p), by differentiation.
    gradient_law : casadi.Function
        (17) ``Theta_dot = -Gamma dH/dTheta``.
    sweep_residual : casadi.Function
        (18) adjoint equation with ``p = P e + S Theta' Phi`` substituted, as
        ``lhs - rhs`` in the symbols ``e, w = Theta' Phi, w_star = Theta*' Phi, w_dot``.
    eq19, eq20, eq21 : casadi.Function
        The coefficient of ``e`` (19), of ``w`` (20) and the remainder (21) of the
        sweep residual, split by CasADi Jacobians.
    steady_P : casadi.Function
        (23) ``P`` solving (19) with ``P_dot = 0``; inputs ``Am, Q``.
    steady_S : casadi.Function
        (24) ``S`` solving (20) with ``S_dot = 0``; inputs ``Am, B, P``.
    sweep_rates : casadi.Function
        (19)-(20) solved for ``P_dot`` and ``S_dot``, the finite-horizon sweep integrated
        backward from ``P(t_f) = S(t_f) = 0``; inputs ``P, S, Am, B, Q``.
    adjoint_25 : casadi.Function
        (25) the steady swept adjoint with the weighting ``nu`` on its second term.
    law_11 : casadi.Function
        (11) the optimal control modification: (17) with (25) substituted; inputs
        ``e, Phi, Theta, Gamma, P, B, Am, nu``.
    """

    dims: Dims
    cost: ca.Function
    hamiltonian: ca.Function
    adjoint: ca.Function
    optimality: ca.Function
    gradient_law: ca.Function
    sweep_residual: ca.Function
    eq19: ca.Function
    eq20: ca.Function
    eq21: ca.Function
    steady_P: ca.Function
    steady_S: ca.Function
    sweep_rates: ca.Function
    adjoint_25: ca.Function
    law_11: ca.Function


@cached
def derive_ocm(n: int, m: int, p: int) -> OCMDerivation:
    """Derive Proposition 1 (eqs. 13-25 and 11) for dimensions ``n, m, p``.

    Parameters
    ----------
    n, m, p : int
        States, basis functions, inputs.

    Returns
    -------
    OCMDerivation
        Named Functions of every step; cached per dimensions.

    Examples
    --------
    >>> import oc_mod
    >>> d = oc_mod.derive_ocm(1, 1, 1)
    >>> d.law_11.name_out()
    ['Theta_dot']
    """
    dims = Dims(n, m, p)
    e, Delta, eps, pv = sym("e", n), sym("Delta", n), sym("eps", p), sym("p", n)
    Phi = sym("Phi", m)
    Theta, Theta_t = sym("Theta", m, p), sym("Theta_tilde", m, p)
    Am, B, Q, Gamma = sym("Am", n, n), sym("B", n, p), sym("Q", n, n), sym("Gamma", m, m)
    P, S, Pdot, Sdot = sym("P", n, n), sym("S", n, p), sym("Pdot", n, n), sym("Sdot", n, p)
    w, w_star, w_dot = sym("w", p), sym("w_star", p), sym("w_dot", p)
    nu = sym("nu")

    # Problem statement: tracking-error dynamics (10) and cost integrand (13).
    def e_dot(theta_tilde_phi: ca.SX) -> ca.SX:
        return Am @ e + B @ (theta_tilde_phi - eps)  # eq. (10)

    L = 0.5 * quad(e - Delta, Q)  # eq. (13)
    cost = ca.Function("cost_13", [e, Delta, Q], [L], ["e", "Delta", "Q"], ["L"])

    H = L + pv.T @ e_dot(Theta_t.T @ Phi)  # eq. (14)
    h_in = [e, Theta_t, Phi, pv, Am, B, Q, Delta, eps]
    h_names = ["e", "Theta_tilde", "Phi", "p", "Am", "B", "Q", "Delta", "eps"]
    hamiltonian = ca.Function("hamiltonian_14", h_in, [H], h_names, ["H"])

    p_dot = -ca.gradient(H, e)  # eq. (15), by differentiation
    adjoint = ca.Function("adjoint_15", h_in, [p_dot], h_names, ["p_dot"])

    # eq. (16): gradient with respect to the weights and to the adaptive signal Theta~' Phi.
    dH_dTheta = ca.gradient(H, Theta_t)
    u_sym = sym("u_ad_err", p)
    H_of_u = ca.substitute(H, Theta_t, ca.SX.zeros(m, p)) + pv.T @ B @ u_sym
    dH_du = ca.gradient(H_of_u, u_sym)
    optimality = ca.Function(
        "optimality_16", h_in, [dH_dTheta, dH_du], h_names, ["dH_dTheta", "dH_dw"]
    )

    # eq. (17): gradient method; Theta* constant so d/dTheta = d/dTheta~.
    Theta_dot = -Gamma @ dH_dTheta
    gradient_law = ca.Function(
        "gradient_law_17", [*h_in, Gamma], [Theta_dot], [*h_names, "Gamma"], ["Theta_dot"]
    )

    # eq. (18): sweep ansatz p = P e + S w substituted into the adjoint equation (15).
    p_sweep = P @ e + S @ w
    e_dot_sweep = e_dot(w - w_star)  # Theta~' Phi = Theta' Phi - Theta*' Phi
    lhs = Pdot @ e + P @ e_dot_sweep + Sdot @ w + S @ w_dot
    rhs = ca.substitute(p_dot, pv, p_sweep)
    R = lhs - rhs
    s_in = [e, w, w_star, eps, w_dot, P, S, Pdot, Sdot, Am, B, Q, Delta]
    s_names = ["e", "w", "w_star", "eps", "w_dot", "P", "S", "Pdot", "Sdot", "Am", "B", "Q",
               "Delta"]
    sweep_residual = ca.Function("sweep_residual_18", s_in, [R], s_names, ["R"])

    # Split: R = E19 e + E20 w + E21, R being affine in (e, w).
    E19 = ca.jacobian(R, e)
    E20 = ca.jacobian(R, w)
    E21 = ca.substitute(R, ca.vertcat(e, w), ca.SX.zeros(n + p))
    eq19 = ca.Function("eq19", [P, Pdot, Am, Q], [E19], ["P", "Pdot", "Am", "Q"], ["E19"])
    eq20 = ca.Function("eq20", [P, S, Sdot, Am, B], [E20], ["P", "S", "Sdot", "Am", "B"], ["E20"])
    eq21 = ca.Function(
        "eq21", [w_star, eps, w_dot, P, S, B, Q, Delta], [E21],
        ["w_star", "eps", "w_dot", "P", "S", "B", "Q", "Delta"], ["E21"],
    )

    # Steady states (23)-(24): P_dot = 0, S_dot = 0 in (19)-(20), solved for P and S.
    P_ss = solve_linear(ca.substitute(E19, Pdot, ca.SX.zeros(n, n)), P)
    steady_P = ca.Function("steady_P_23", [Am, Q], [P_ss], ["Am", "Q"], ["P"])
    S_ss = solve_linear(ca.substitute(E20, Sdot, ca.SX.zeros(n, p)), S)
    steady_S = ca.Function("steady_S_24", [Am, B, P], [S_ss], ["Am", "B", "P"], ["S"])
    # The finite-horizon sweep: (19)-(20) solved for the rates (affine in them).
    sweep_rates = ca.Function(
        "sweep_rates_19_20", [P, S, Am, B, Q],
        [solve_linear(E19, Pdot), solve_linear(E20, Sdot)],
        ["P", "S", "Am", "B", "Q"], ["Pdot", "Sdot"])

    # eq. (25): the steady adjoint, with nu weighting its second term.
    p25 = P @ e + nu * (steady_S(Am, B, P) @ w)
    adjoint_25 = ca.Function(
        "adjoint_25", [e, w, P, Am, B, nu], [p25], ["e", "w", "P", "Am", "B", "nu"], ["p"]
    )

    # eq. (11): the gradient law (17) evaluated at the adjoint (25), w = Theta' Phi.
    law = ca.substitute(Theta_dot, pv, adjoint_25(e, Theta.T @ Phi, P, Am, B, nu))
    law_in = [e, Phi, Theta, Gamma, P, B, Am, nu]
    law_names = ["e", "Phi", "Theta", "Gamma", "P", "B", "Am", "nu"]
    if ca.depends_on(law, ca.vertcat(ca.vec(Theta_t), ca.vec(Q), Delta, eps)):
        raise AssertionError("law (11) must not depend on Theta~, Q, Delta or eps")
    law_11 = ca.Function("law_11", law_in, [law], law_names, ["Theta_dot"])

    return OCMDerivation(
        dims=dims, cost=cost, hamiltonian=hamiltonian, adjoint=adjoint, optimality=optimality,
        gradient_law=gradient_law, sweep_residual=sweep_residual, eq19=eq19, eq20=eq20,
        eq21=eq21, steady_P=steady_P, steady_S=steady_S, sweep_rates=sweep_rates,
        adjoint_25=adjoint_25, law_11=law_11,
    )
