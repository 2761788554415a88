"""Theorem 1's argument with an unknown control effectiveness ``Lambda`` (a toolkit
extension, not in the paper).

The plant is ``x' = A x + B Lambda (u + f(x))`` with ``Lambda`` diagonal and positive and
unknown to the law, which keeps the designer's ``B`` (Lavretsky and Wise, ch. 9-10). The
error dynamics (10) become ``e' = A_m e + B Lambda (Theta~' Phi - eps)``, and the Lyapunov
function (30) takes ``Lambda`` into its weight term: ``V = e' P e + trace(Theta~' Gamma^-1
Theta~ Lambda)``. ``Vdot`` is CasADi's directional derivative along these and law (11) (the
Table 1 laws at ``nu = 0`` and their OCM form): the cross term ``e' P B Lambda Theta~' Phi``
still cancels, since only ``sign(Lambda) = I`` is needed, and what is left is

    Vdot = -e' Q e - 2 e' P B Lambda eps + 2 nu w' (B' P A_m^-1 B Lambda) w~,

with ``w = Theta' Phi`` and ``w~ = Theta~' Phi`` (:attr:`Effectiveness.Vdot_reduced`). The
paper's argument uses that ``B' P A_m^-1 B`` has a negative definite symmetric part
(``M < 0``, eq. 34); with ``Lambda`` it is ``sym(B' P A_m^-1 B Lambda)`` that must be, which
holds for ``Lambda = lambda I`` and can fail for a general diagonal ``Lambda`` (checked in
:mod:`oc_mod.verify.checks_effectiveness`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from oc_mod.memo import cached
from oc_mod.symbolic._util import quad, sym
from oc_mod.symbolic.laws import eps1_rate, sigma_rate
from oc_mod.symbolic.optimal_control import derive_ocm

__all__ = ["Effectiveness", "derive_effectiveness"]

#: Input names of the ``Vdot`` Functions.
INPUTS = ["e", "Theta_tilde", "Theta_star", "Phi", "eps", "Am", "B", "P", "nu", "Gamma",
          "lam"]
#: Input names of the damped laws' ``Vdot`` Functions (``param``: ``sigma`` or ``mu``).
DAMPED_INPUTS = ["e", "Theta_tilde", "Theta_star", "Phi", "eps", "Am", "B", "P", "param",
                 "Gamma", "lam"]
#: Output names of the damped ``Vdot`` Functions: Table 1's rows with a damping term.
DAMPED_ROWS = ("sigma_rate", "eps1_rate")


@dataclass(frozen=True)
class Effectiveness:
    """Functions of Theorem 1 with ``Lambda = diag(lam)`` for one set of dimensions.

    Attributes
    ----------
    V : casadi.Function
        ``V = e' P e + trace(Theta~' Gamma^-1 Theta~ Lambda)``; inputs ``e, Theta_tilde, P,
        Gamma, lam``.
    Vdot : casadi.Function
        ``dV/dt`` along ``e' = A_m e + B Lambda (Theta~' Phi - eps)`` and law (11), by
        CasADi; inputs :data:`INPUTS`.
    Vdot_reduced : casadi.Function
        ``-e' Q e - 2 e' P B Lambda eps + 2 nu w' (B' P A_m^-1 B Lambda) w~`` with ``Q =
        -(P A_m + A_m' P)``; inputs :data:`INPUTS`.
    sym_K_Lambda : casadi.Function
        ``sym(B' P A_m^-1 B Lambda)``, the matrix whose sign the OCM term needs; inputs
        ``P, Am, B, lam``.
    Vdot_damped : casadi.Function
        ``dV/dt`` along the sigma- and eps1-modifications (Table 1) with ``Lambda``, by
        CasADi; outputs ``sigma``, ``eps1``; inputs :data:`DAMPED_INPUTS`.
    Vdot_damped_reduced : casadi.Function
        Their reduced forms: ``-e' Q e - 2 e' P B Lambda eps - 2 c trace(Theta~' Theta
        Lambda)`` with ``c = sigma``, or ``mu ||e' P B||``.
    """

    V: ca.Function
    Vdot: ca.Function
    Vdot_reduced: ca.Function
    sym_K_Lambda: ca.Function
    Vdot_damped: ca.Function
    Vdot_damped_reduced: ca.Function


@cached
def derive_effectiveness(n: int, m: int, p: int) -> Effectiveness:
    """Build the Functions of Theorem 1 with an unknown effectiveness for ``n, m, p``.

    Parameters
    ----------
    n, m, p : int
        States, basis functions, inputs.

    Returns
    -------
    Effectiveness
    """
    d = derive_ocm(n, m, p)
    e, Theta_t, Theta_star, Phi = sym("e", n), sym("Theta_tilde", m, p), \
        sym("Theta_star", m, p), sym("Phi", m)
    eps, Am, B, P, Gamma, nu = sym("eps", p), sym("Am", n, n), sym("B", n, p), \
        sym("P", n, n), sym("Gamma", m, m), sym("nu")
    lam = sym("lam", p)
    L = ca.diag(lam)

    V = quad(e, P) + ca.trace(Theta_t.T @ ca.solve(Gamma, Theta_t) @ L)
    e_dot = Am @ e + B @ L @ (Theta_t.T @ Phi - eps)  # (10) with the plant's B Lambda
    Theta = Theta_t + Theta_star
    Theta_dot = d.law_11(e, Phi, Theta, Gamma, P, B, Am, nu)  # the designer's B
    z = ca.vertcat(e, ca.vec(Theta_t))
    Vdot = ca.jtimes(V, z, ca.vertcat(e_dot, ca.vec(Theta_dot)))

    Q = -(P @ Am + Am.T @ P)
    K = B.T @ ca.solve(Am.T, P.T).T @ B  # B' P A_m^-1 B
    w, w_t = Theta.T @ Phi, Theta_t.T @ Phi
    reduced = -quad(e, Q) - 2 * e.T @ P @ B @ L @ eps + 2 * nu * w.T @ K @ L @ w_t
    KL = K @ L
    args = [e, Theta_t, Theta_star, Phi, eps, Am, B, P, nu, Gamma, lam]
    # the damped rows of Table 1 on the designer's B: their terms -Gamma c Theta stay
    # negative in Theta~ for any positive diagonal Lambda (trace(Theta~' Theta~ Lambda) > 0)
    k = sym("param")
    damped, reduced_d = [], []
    for rate, c in ((sigma_rate, k), (eps1_rate, k * ca.norm_2(B.T @ P.T @ e))):
        f = rate(e, Phi, Theta, Gamma, P, B, Am, k)
        damped.append(ca.jtimes(V, z, ca.vertcat(e_dot, ca.vec(f))))
        reduced_d.append(-quad(e, Q) - 2 * e.T @ P @ B @ L @ eps
                         - 2 * c * ca.trace(Theta_t.T @ Theta @ L))
    dargs = [e, Theta_t, Theta_star, Phi, eps, Am, B, P, k, Gamma, lam]
    return Effectiveness(
        V=ca.Function("V_lambda", [e, Theta_t, P, Gamma, lam], [V],
                      ["e", "Theta_tilde", "P", "Gamma", "lam"], ["V"]),
        Vdot=ca.Function("Vdot_lambda", args, [Vdot], INPUTS, ["Vdot"]),
        Vdot_reduced=ca.Function("Vdot_lambda_reduced", args, [reduced], INPUTS, ["Vdot"]),
        sym_K_Lambda=ca.Function("sym_K_Lambda", [P, Am, B, lam], [0.5 * (KL + KL.T)],
                                 ["P", "Am", "B", "lam"], ["S"]),
        Vdot_damped=ca.Function("Vdot_lambda_damped", dargs, damped, DAMPED_INPUTS,
                                list(DAMPED_ROWS)),
        Vdot_damped_reduced=ca.Function("Vdot_lambda_damped_reduced", dargs, reduced_d,
                                        DAMPED_INPUTS, list(DAMPED_ROWS)),
    )
