"""The closed loop's expressions, shared by its Functions (:mod:`oc_mod.loops.functions`)
and by the weights' structure (:mod:`oc_mod.loops.weight_form`): the controller in its
symbols, and the plant, actuators and controller closed around a state ``y``."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import casadi as ca

from oc_mod.laws import Law
from oc_mod.limits import check_build_size
from oc_mod.loops.params import param_layout

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["ControllerExpressions", "closed_loop_rhs", "controller_expressions", "weight_rates"]


class ControllerExpressions(NamedTuple):
    """The controller's symbols and expressions (:func:`controller_expressions`)."""

    xc: ca.SX
    sensors: ca.SX
    r: ca.SX
    p: ca.SX
    q: dict
    x: ca.SX
    Theta: ca.SX
    Phi: ca.SX
    eq: Any
    uc_sat: ca.SX
    G: ca.SX | ca.DM


def controller_expressions(loop: AdaptiveLoop, law: Law, u_ad: ca.SX | None = None
                           ) -> ControllerExpressions:
    """The controller's expressions in its symbols ``(xc, sensors, r, p)``
    (:func:`controller_function`), the adaptive signal the law's (eq. 9) or ``u_ad``.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law
        The law.
    u_ad : casadi.SX, optional
        The adaptive signal, as a symbol of its own: the weights' structure
        (:mod:`oc_mod.loops.weight_form`) computes ``Theta' Phi`` outside.

    Returns
    -------
    ControllerExpressions
    """
    check_build_size(loop.m, loop.p)  # before the expressions take the memory
    n, p, m, nc = loop.n, loop.p, loop.m, loop.controller.n_state
    na = loop.n_positions
    layout = param_layout(loop)
    xc = ca.SX.sym("xc", nc + m * p)
    sens = ca.SX.sym("sensors", n + na)
    r = ca.SX.sym("r", loop.n_command)
    pv = ca.SX.sym("p", sum(a * b for a, b in layout.values()))
    q, i = {}, 0
    for name, (a, b) in layout.items():
        q[name] = ca.reshape(pv[i:i + a * b], a, b)
        i += a * b
    x, ua = sens[:n], sens[n:]
    Theta = ca.reshape(xc[nc:], m, p)
    Phi = loop.basis_at(x, ua if na else None, r)
    if u_ad is None:
        pre = loop.controller.equations(q, x, xc[:nc], r, ca.SX.zeros(p))  # e reads no u_ad
        u_ad = law.command(Theta, Phi, pre.e, q["P"], pre.B, pre.Am, q["param"])  # eq. (9)
    eq = loop.controller.equations(q, x, xc[:nc], r, u_ad)
    uc_sat = ca.fmin(ca.fmax(eq.uc, q["lo"]), q["hi"])
    G = law.gamma_shape  # Gamma = gamma G: G fixed in the Functions, gamma a run-time input
    if G is not None:
        law.gamma_matrix(m)  # its size checked against the basis
    Gm = ca.SX.eye(m) if G is None else ca.DM(G)
    return ControllerExpressions(xc, sens, r, pv, q, x, Theta, Phi, eq, uc_sat, Gm)


def closed_loop_rhs(loop: AdaptiveLoop, states: dict[str, slice], y: ca.SX, r: ca.SX,
                    u_p: ca.SX, pp: ca.SX, ctrl: Any) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """The closed loop's ``y_dot``, ``uc``, ``u_out`` and the controller's sensors at ``y``.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    states : dict of str to slice
        The parts of ``y`` (:attr:`LoopFunctions.states`).
    y, r, u_p, pp : casadi.SX
        State, command, plant input and the controller's parameter vector.
    ctrl : callable
        ``(xc, sensors, r, p) -> (uc, uc_sat, xc_dot)``, as :func:`controller_function`.

    Returns
    -------
    (y_dot, uc, u_out, sensors)
    """
    na, k_tr = loop.n_actuator_states, loop.controller.n_tracked
    xt, ua = y[states["x"]], y[states["u_act"]]
    xcf = y[states["xc"].start:states["Theta"].stop]
    act = loop.actuators
    x_dot, x = loop.plant_at(xt, u_p)  # truth plant; x what the controller measures
    pos = act.position(ua) if na and act is not None else ca.SX(0, 1)
    read = pos if loop.n_positions else ca.SX(0, 1)  # positions only where the basis reads them
    sensors = ca.vertcat(x, read)
    uc, uc_sat, xc_dot = ctrl(xcf, sensors, r, pp)
    xm = y[states["xc"].start:states["xc"].start + k_tr]
    parts = [x_dot]
    if na and act is not None:  # na > 0 only with actuators
        parts.append(act.state_rate(uc_sat, ua))  # eq. (84), rate-limited
    J_dot = ca.sumsqr(xm - x[:k_tr])  # tracking-error L2 norm (Fig. 8)
    parts += [xc_dot, J_dot]
    u_out = pos if na and act is not None and not act.ideal else uc_sat
    return ca.vertcat(*parts), uc, u_out, sensors


def weight_rates(gamma: ca.SX, own: ca.SX, Phi: ca.SX, G: ca.SX | ca.DM) -> ca.SX:
    """The weight flow's rates the stiffness estimate reads: ``[gamma a, gamma Phi' G Phi]``
    (``own``, the first, is ``gamma a`` or a bound on the flow's own decay). ``G``'s largest
    eigenvalue is 1, so ``gamma a`` bounds the decay.

    Parameters
    ----------
    gamma, own : casadi.SX
        The gain and the flow's own decay rate.
    Phi : casadi.SX
        The basis.
    G : casadi.SX or casadi.DM
        The gain's shape (``Gamma = gamma G``).

    Returns
    -------
    casadi.SX, shape (2, 1)
    """
    return ca.vertcat(own, gamma * (Phi.T @ G @ Phi))
