"""Lemmas 1 and 2 of the paper, eqs. (43)-(64), where they are algebra.

Lemma 1: ``y_dot = -s(t) y`` with ``s = Phi' Gamma Phi >= 0``; ``V = y^2 / 2`` (46) has
``V_dot = -2 s V`` (47), so ``V(t + T0) = V(t) exp(-2 int s)`` (48), ``<= V(t) e^{-2 gamma
T0}`` when the window mean of ``s`` is at least ``gamma`` (44). (55)-(56): ``dV/V = 2
dy/y``.

Lemma 2: ``y_dot = A y + g`` (58) against ``z_dot = A (z - alpha |A^-1 c|)`` (59),
``c = sup |g|``. (60)-(61) are the variation-of-constants solutions; (62) uses ``int_0^t
e^{A (t - tau)} A d tau = e^{A t} - I``. The step (63) needs ``e^{A t} - I <= 0``
element-wise (and the proof splits on the sign of ``A^-1 c`` as a whole, leaving mixed
signs out): true for ``n = 1``, false for many Hurwitz ``A`` with ``n > 1``, where ``y <=
z`` fails (the checks show a counterexample).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from oc_mod.memo import cached
from oc_mod.symbolic._util import sym

__all__ = ["Lemmas", "derive_lemmas"]


@dataclass(frozen=True)
class Lemmas:
    """Functions of Lemmas 1 and 2.

    Attributes
    ----------
    V_46 : casadi.Function
        ``V = y^2 / 2``; input ``y``.
    Vdot_47 : casadi.Function
        ``V_dot`` along (43) by CasADi, inputs ``y, s`` (``s = Phi' Gamma Phi``).
    dlogV_56 : casadi.Function
        ``(dV/dy) / V`` (56 says ``2 / y``); input ``y``.
    z_dot_59 : casadi.Function
        The comparison system (59); inputs ``z, A, c, alpha``.
    """

    V_46: ca.Function
    Vdot_47: ca.Function
    dlogV_56: ca.Function
    z_dot_59: ca.Function


@cached
def derive_lemmas(n: int) -> Lemmas:
    """Build the Functions of Lemmas 1-2 (Lemma 2 for ``n`` states).

    Parameters
    ----------
    n : int
        Size of Lemma 2's ``y``.

    Returns
    -------
    Lemmas
    """
    y, s = ca.SX.sym("y"), ca.SX.sym("s")
    V = 0.5 * y**2  # eq. (46)
    Vdot = ca.jtimes(V, y, -s * y)  # along eq. (43)
    z, A, c, alpha = sym("z", n), sym("A", n, n), sym("c", n), ca.SX.sym("alpha")
    z_dot = A @ (z - alpha * ca.fabs(ca.solve(A, c)))  # eq. (59)
    return Lemmas(
        V_46=ca.Function("V_46", [y], [V], ["y"], ["V"]),
        Vdot_47=ca.Function("Vdot_47", [y, s], [Vdot], ["y", "s"], ["Vdot"]),
        dlogV_56=ca.Function("dlogV_56", [y], [ca.gradient(V, y) / V], ["y"], ["dlogV"]),
        z_dot_59=ca.Function("z_dot_59", [z, A, c, alpha], [z_dot], ["z", "A", "c", "alpha"],
                             ["z_dot"]),
    )
