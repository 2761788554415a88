"""Theorem 1 of the paper: the Lyapunov function (30) and its derivative along the loop.

``Vdot`` is obtained by CasADi as the directional derivative of ``V`` along the closed
loop: the error dynamics (10) and the weight dynamics of law (11) (``Theta~_dot =
Theta_dot`` since ``Theta*`` is constant). The paper's hand-reduced forms (31)-(37) are in
:mod:`oc_mod.symbolic.paper` and are checked against it. The decomposition (33)-(35) of
``P A_m^-1`` into symmetric ``M`` and antisymmetric ``N`` is derived here from its
definition.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from oc_mod.memo import cached
from oc_mod.symbolic._util import quad, sym
from oc_mod.symbolic.optimal_control import derive_ocm

__all__ = ["Theorem1", "derive_theorem1"]

#: Input names of every ``Vdot`` Function (derived and printed forms alike).
VDOT_INPUTS = ["e", "Theta_tilde", "Theta_star", "Phi", "eps", "Am", "B", "P", "nu"]


@dataclass(frozen=True)
class Theorem1:
    """Functions of Theorem 1 for one set of dimensions.

    Attributes
    ----------
    V : casadi.Function
        (30) ``V = e' P e + trace(Theta~' Gamma^-1 Theta~)``; inputs ``e, Theta_tilde, P,
        Gamma``.
    Vdot : casadi.Function
        ``dV/dt`` along (10) and (11), by CasADi; inputs :data:`VDOT_INPUTS` plus ``Gamma``.
    MN : casadi.Function
        (33)-(35): ``M = sym(P A_m^-1)``, ``N = skew(P A_m^-1)``; inputs ``P, Am``.
    """

    V: ca.Function
    Vdot: ca.Function
    MN: ca.Function


@cached
def derive_theorem1(n: int, m: int, p: int) -> Theorem1:
    """Build the Functions of Theorem 1 for dimensions ``n, m, p``.

    Parameters
    ----------
    n, m, p : int
        States, basis functions, inputs.

    Returns
    -------
    Theorem1
        ``V``, ``Vdot`` and the ``M``/``N`` decomposition.

    Examples
    --------
    >>> import oc_mod
    >>> t = oc_mod.derive_theorem1(2, 1, 1)
    >>> t.V.name_out()
    ['V']
    """
    d = derive_ocm(n, m, p)
    e, Theta_t, Theta_star, Phi = sym("e", n), sym("Theta_tilde", m, p), \
        sym("Theta_star", m, p), sym("Phi", m)
    eps, Am, B, P, Gamma, nu = sym("eps", p), sym("Am", n, n), sym("B", n, p), \
        sym("P", n, n), sym("Gamma", m, m), sym("nu")

    V = quad(e, P) + ca.trace(Theta_t.T @ ca.solve(Gamma, Theta_t))  # eq. (30)
    e_dot = Am @ e + B @ (Theta_t.T @ Phi - eps)  # eq. (10)
    Theta_dot = d.law_11(e, Phi, Theta_t + Theta_star, Gamma, P, B, Am, nu)  # eq. (11)
    z = ca.vertcat(e, ca.vec(Theta_t))
    Vdot = ca.jtimes(V, z, ca.vertcat(e_dot, ca.vec(Theta_dot)))

    PAinv = ca.solve(Am.T, P.T).T  # P A_m^-1
    M = 0.5 * (PAinv + PAinv.T)  # eq. (34), left-hand definition
    N = 0.5 * (PAinv - PAinv.T)  # eq. (35)
    return Theorem1(
        V=ca.Function("V_30", [e, Theta_t, P, Gamma], [V], ["e", "Theta_tilde", "P", "Gamma"],
                      ["V"]),
        Vdot=ca.Function(
            "Vdot", [e, Theta_t, Theta_star, Phi, eps, Am, B, P, nu, Gamma], [Vdot],
            [*VDOT_INPUTS, "Gamma"], ["Vdot"],
        ),
        MN=ca.Function("MN_33", [P, Am], [M, N], ["P", "Am"], ["M", "N"]),
    )
