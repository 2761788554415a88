"""The loop's digest: a hash of what its laws' Functions are built from, and of no law's
Functions (so computing it builds nothing a run does not need). The one memo is keyed by
it (:mod:`oc_mod.memo`)."""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from oc_mod.loops.functions import param_layout

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["loop_digest"]


def loop_digest(loop: AdaptiveLoop) -> str:
    """A hash of the loop's truth plant, basis, true ``f``, controller equations and numbers.

    The controller's equations are hashed on symbolic parameters, with every number they
    are given (controller blocks, ``P``, ``Q``, ``B``, ``A_m``, bounds, actuators,
    ``Theta*``) hashed beside them; user callables are not pickled, the expressions they
    produce are serialised.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.

    Returns
    -------
    str
        20 hexadecimal digits.
    """
    n, na = loop.n, loop.n_positions
    xdot, xs, us, xmeas = loop.plant_expression()
    x, ua = ca.SX.sym("x", n), ca.SX.sym("u_act", na)
    rb = ca.SX.sym("r", loop.n_command)
    fns = [ca.Function("truth", [xs, us], [xdot, xmeas]),
           ca.Function("basis", [x, ua, rb], [loop.basis_at(x, ua if na else None, rb)])]
    if loop.truth is None:
        fns.append(ca.Function("f", [x], [loop.uncertainty_at(x)]))
    q = {name: ca.SX.sym(name, a, b) for name, (a, b) in param_layout(loop).items()}
    xc, r = ca.SX.sym("xc", loop.controller.n_state), ca.SX.sym("r", loop.n_command)
    u_ad = ca.SX.sym("u_ad", loop.p)
    eq = loop.controller.equations(q, x, xc, r, u_ad)
    outs = [ca.SX(v) for v in (eq.uc, eq.xc_dot, eq.e, eq.B, eq.Am, eq.record)]
    fns.append(ca.Function("controller", [*q.values(), x, xc, r, u_ad], outs))
    h = hashlib.sha256()
    for f in fns:
        h.update(f.serialize().encode())
    rm, act = loop.reference, loop.actuators
    numbers: list[Any] = [*loop.controller.blocks().values(), rm.P, rm.Q, rm.B, rm.Am,
                          *loop.bounds, [loop.controller.n_tracked, loop.n_command]]
    if act is not None:
        numbers += [act.bandwidth or [], act.rate_limit or [], [float(act.ideal)]]
        for d in act.dynamics or ():
            numbers += [d.A, d.B, d.C]
    if loop.truth_has_states:
        numbers.append(loop.plant_initial_state())
    numbers.append([] if loop.theta_star is None else loop.theta_star)
    for v in numbers:
        a = np.asarray(v, dtype=float)
        h.update(repr(a.shape).encode() + a.tobytes())
    return h.hexdigest()[:20]
