"""The projection operator (Pomet and Praly; in the form of Lavretsky and Wise, Robust and
Adaptive Control, 2013, sec. 11.4) as a modifier of any law: a bound on each column of the
weights with a transition band.

For one column ``theta`` and the law's update ``y`` of it, with bound ``theta_max`` and
band ``eps > 0``, the convex function

    ``f(theta) = ((1 + eps) |theta|^2 - theta_max^2) / (eps theta_max^2)``

is 0 on the sphere ``|theta| = theta_max / sqrt(1 + eps)`` and 1 on ``|theta| = theta_max``;
the projected update is

    ``Proj(theta, y) = y - min(f, 1) (grad f grad f' / |grad f|^2) y``  where ``f > 0``
    and ``y' grad f > 0``, and ``y`` elsewhere.

(``f`` is clipped at 1, which changes nothing where the continuous-time solution lives,
``f <= 1``; where a fixed step overshoots, the outward part of ``y`` is removed rather
than ``f`` times it, which made explicit steps unstable: measured, a projected OCM run on
the GTM's controller at ``Gamma = 60`` grew to ``|Theta_j| = 4.8e5`` without the clip.)

Inside the band it removes the part of ``y`` that points out, in proportion to ``f``, so a
solution that starts with ``f <= 1`` keeps ``|theta| <= theta_max``; and for every
``theta*`` with ``f(theta*) <= 0``, ``(theta - theta*)' (Proj(theta, y) - y) <= 0``: the
sign condition that keeps the Lyapunov argument of the unprojected law.
"""

from __future__ import annotations

import casadi as ca

from oc_mod.memo import cached
from oc_mod.symbolic._util import sym

__all__ = ["projection_function"]


def _column(theta: ca.SX, y: ca.SX, theta_max: ca.SX, eps: ca.SX) -> ca.SX:
    f = ((1 + eps) * ca.sumsqr(theta) - theta_max**2) / (eps * theta_max**2)
    grad = 2 * (1 + eps) / (eps * theta_max**2) * theta
    push = ca.dot(y, grad)
    g2 = ca.sumsqr(grad)
    # f clipped at 1: the same operator where the solution lives (f <= 1); beyond, where
    # only a step's overshoot puts it, the outward part goes, not f times it (stiff)
    projected = y - ca.fmin(f, 1) * grad * push / ca.if_else(g2 > 0, g2, 1)
    return ca.if_else(ca.logic_and(f > 0, push > 0), projected, y)


@cached
def projection_function(m: int, p: int) -> ca.Function:
    """``Proj(Theta, Y)`` applied to each column of ``m x p`` weights.

    Parameters
    ----------
    m, p : int
        Basis functions and inputs.

    Returns
    -------
    casadi.Function
        ``projection`` with inputs ``Theta, Y, theta_max, eps`` and output ``Theta_dot``.
    """
    Theta, Y = sym("Theta", m, p), sym("Y", m, p)
    theta_max, eps = sym("theta_max"), sym("eps")
    cols = [_column(Theta[:, j], Y[:, j], theta_max, eps) for j in range(p)]
    return ca.Function("projection", [Theta, Y, theta_max, eps], [ca.horzcat(*cols)],
                       ["Theta", "Y", "theta_max", "eps"], ["Theta_dot"])
