"""Theorem 2 of the paper: the fast-adaptation limit (40)-(42), for any full-column-rank B.

Dividing law (11) by ``Phi' Gamma Phi`` gives (40). As ``Phi' Gamma Phi -> inf`` with
``Phi' Theta_dot`` bounded, the bracket of (40) tends to zero:

    ``B' P e - nu B' A_m^-T P B w = 0``,   ``w = Theta' Phi``,

a p x p linear system in ``w`` whose matrix ``B' A_m^-T P B`` has the negative-definite
symmetric part ``B' M B`` (eq. 34) and so is invertible whenever ``B`` has full column
rank. The paper's (41) divides by ``B`` instead, which needs ``B`` square (PAPER_NOTES).
Substituting ``w`` into (10) gives the closed-loop error matrix ``A_f`` of the limit;
for square ``B`` it reduces to (42).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from oc_mod.memo import cached
from oc_mod.symbolic._util import solve_linear, sym
from oc_mod.symbolic.optimal_control import derive_ocm

__all__ = ["FastLimitDerivation", "derive_fast_limit"]


@dataclass(frozen=True)
class FastLimitDerivation:
    """Functions of the fast-adaptation limit.

    Attributes
    ----------
    bracket_40 : casadi.Function
        The right-hand side of (40), transposed: ``Phi' Theta_dot / (Phi' Gamma Phi)`` as
        a p-vector in ``e`` and ``w = Theta' Phi``, taken from law (11); inputs ``e, w, P,
        B, Am, nu``.
    w_limit : casadi.Function
        ``w = Theta' Phi`` zeroing the bracket (the general-``B`` form of (41)); inputs
        ``e, P, B, Am, nu``.
    A_f : casadi.Function
        The closed-loop error matrix of the limit, ``d e_dot / d e`` of (10) with
        ``w_limit`` substituted (the general-``B`` form of (42)); inputs ``P, B, Am, nu``.
    W_L : casadi.Function
        ``d w_limit / d e`` (``w_limit`` is linear in ``e``); inputs ``P, B, Am, nu``. In the
        limit ``e = -(sI - A_f)^-1 B (Theta*' Phi + eps)`` and ``Theta~' Phi = W_L e -
        Theta*' Phi``: a filter of ``Theta*' Phi + eps`` that is not low-pass.
    A_f_with_f : casadi.Function
        Theorem 2 with the uncertainty in the loop: ``d e_dot / d e`` of the limit when
        ``Theta*' Phi(x) + eps(x)`` is linearised as ``F x``, ``x = x_m - e``, i.e. ``A_f +
        B F``; inputs ``P, B, Am, nu, F`` (``F`` is p x n).
    """

    bracket_40: ca.Function
    w_limit: ca.Function
    A_f: ca.Function
    W_L: ca.Function
    A_f_with_f: ca.Function


@cached
def derive_fast_limit(n: int, p: int) -> FastLimitDerivation:
    """Derive the fast-adaptation limit of law (11) for ``n`` states and ``p`` inputs.

    Parameters
    ----------
    n, p : int
        States and inputs (``B`` is n x p). The basis dimension drops out of the limit.

    Returns
    -------
    FastLimitDerivation
        The bracket of (40), the limiting ``Theta' Phi`` and the closed-loop matrix.

    Examples
    --------
    >>> import oc_mod
    >>> d = oc_mod.derive_fast_limit(2, 1)
    >>> d.w_limit.name_in()
    ['e', 'P', 'B', 'Am', 'nu']
    """
    d = derive_ocm(n, 1, p)
    e, w, P, B, Am, nu = sym("e", n), sym("w", p), sym("P", n, n), sym("B", n, p), \
        sym("Am", n, n), sym("nu")
    # Law (11) is -Gamma Phi c(e, Theta' Phi)' with a row c' that sees Phi only through
    # w = Theta' Phi, so Phi' Theta_dot / (Phi' Gamma Phi) = -c'. With one basis function
    # Phi = 1, Gamma = 1 and Theta = w' the law returns that bracket itself; the checks
    # confirm (40) numerically for general m, Phi and Gamma.
    bracket = d.law_11(e, 1.0, w.T, 1.0, P, B, Am, nu).T
    w_lim = solve_linear(bracket, w)
    e_dot = Am @ e + B @ w_lim  # eq. (10) with the limiting adaptive signal, forcing aside
    A_f = ca.jacobian(e_dot, e)
    # Theta*' Phi(x) + eps(x) ~ F x with x = x_m - e: the uncertainty feeds back through x.
    F, xm = sym("F", p, n), sym("xm", n)
    e_dot_f = Am @ e + B @ (w_lim - F @ (xm - e))
    return FastLimitDerivation(
        bracket_40=ca.Function("bracket_40", [e, w, P, B, Am, nu], [bracket],
                               ["e", "w", "P", "B", "Am", "nu"], ["bracket"]),
        w_limit=ca.Function("w_limit_41", [e, P, B, Am, nu], [w_lim],
                            ["e", "P", "B", "Am", "nu"], ["w"]),
        A_f=ca.Function("A_f_42", [P, B, Am, nu], [A_f], ["P", "B", "Am", "nu"], ["A_f"]),
        W_L=ca.Function("W_L_41", [P, B, Am, nu], [ca.jacobian(w_lim, e)],
                        ["P", "B", "Am", "nu"], ["W_L"]),
        A_f_with_f=ca.Function("A_f_with_f", [P, B, Am, nu, F], [ca.jacobian(e_dot_f, e)],
                               ["P", "B", "Am", "nu", "F"], ["A_f"]),
    )
