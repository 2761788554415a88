"""The closed loop with its weights' structure: what the compiled step computes as loops
over arrays.

The loop reads its weights only through the adaptive signal ``v = Theta' Phi`` (eq. 9),
their norm, and their flow, which for a law affine in ``Theta`` (Table 1) is
``Theta_dot = d Theta + g c'`` with ``g = -gamma G Phi``, ``c = c0 + L v`` and
``d = -gamma a`` (:func:`oc_mod.symbolic.weight_step.derive_weight_flow`); the exact weight
step is ``Theta_next = alpha Theta - g w'``
(:func:`oc_mod.symbolic.weight_step.weight_step_terms`). So the right-hand side is a
Function of the state without the weights and of ``v``; the product ``Theta' Phi``, the
norm, and the outer products are left to the driver, as arrays. The pieces are built from
the same controller, plant and law expressions as :func:`oc_mod.loops.functions
.loop_functions`, and checked against its Functions at a random point before use.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from oc_mod.laws import Law, as_law
from oc_mod.loops.assembly import closed_loop_rhs, controller_expressions, weight_rates
from oc_mod.loops.functions import LoopFunctions, controller_params, loop_functions, loop_signals
from oc_mod.memo import loop_memo
from oc_mod.symbolic.weight_step import derive_weight_flow, weight_step_terms

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["WeightForm", "weight_form"]


@dataclass(frozen=True)
class WeightForm:
    """A loop's Functions with the weights' structure (:func:`weight_form`).

    Attributes
    ----------
    basis : casadi.Function
        ``(y, r) -> Phi``.
    core : casadi.Function
        ``(y, r, u_p, gamma, param, v, Phi) -> (y_dot, uc, u_out, g, c, d)``: the loop's
        right-hand side with ``Theta' Phi = v`` (the rows of ``Theta`` zero) and the weight
        flow's terms, ``Theta_dot = d Theta + g c'``, given the basis ``Phi`` at ``y``.
    record : casadi.Function
        ``(y, r, gamma, param, v, Phi, tsq) -> out``: the recorded signals
        (:attr:`LoopFunctions.out`), ``tsq`` the sum of the weights' squares.
    step : casadi.Function or None
        ``(y, r, h, gamma, param, Phi, v) -> (alpha, g, w)``: the exact weight step,
        ``Theta_next = alpha Theta - g w'``; None where the loop has none.
    theta : slice
        The rows of ``vec(Theta)`` in ``y``.
    m, p : int
        Basis functions and inputs (``Theta`` is ``m x p``).
    damped : bool
        Whether ``d`` and ``alpha`` matter (sigma, eps1); else ``d = 0``, ``alpha = 1``.
    """

    basis: ca.Function
    core: ca.Function
    record: ca.Function
    step: ca.Function | None
    theta: slice
    m: int
    p: int
    damped: bool


def weight_form(loop: AdaptiveLoop, law: Law | None) -> WeightForm | None:
    """``loop`` under ``law`` with its weights' structure, where it has it.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law or None
        The law.

    Returns
    -------
    WeightForm or None
        None where the law has no weights, its flow is not affine in ``Theta`` (a
        projection), its adaptive signal is not ``Theta' Phi``, its update reads more than
        Table 1's inputs, a damped law has a matrix gain, a piece reads the weights
        themselves, or the pieces do not reproduce the loop's Functions.
    """
    law = as_law(law)
    memo = loop_memo(loop)
    key = ("weight_form", law.key)
    if key not in memo:
        memo[key] = _built(loop, law)
    return memo[key]


def _built(loop: AdaptiveLoop, law: Law) -> WeightForm | None:
    if not law.adapts or law.weight_flow_law is not law or law.takes("x") \
            or law.takes("Phi_x") or type(law).command is not Law.command:
        return None
    n_ref, p, m = loop.reference.n, loop.p, loop.m
    flow = derive_weight_flow(law, n_ref, p)
    if flow.has_damping and law.gamma_shape is not None:
        return None
    fns = loop_functions(loop, law)
    states = fns.states
    ny = states["J"].stop
    v, Phi_s = ca.SX.sym("v", p), ca.SX.sym("Phi", m)
    ce = controller_expressions(loop, law, u_ad=v)
    q, eq = ce.q, ce.eq
    a, c0, L = flow.terms(eq.e, q["P"], eq.B, eq.Am, q["param"])
    # the basis given (the driver has it): the stages do not compute it again
    g, c, d = -q["gamma"] * (ce.G @ Phi_s), c0 + L @ v, -q["gamma"] * a
    ctrl_in = [ce.xc, ce.sensors, ce.r, ce.p, v, Phi_s]
    # the stiffness estimate's rates (loop_signals), from the basis given
    rates = weight_rates(q["gamma"], q["gamma"] * a, Phi_s, ce.G)
    ctrl_v = ca.Function("ctrl_v", ctrl_in,
                         [eq.uc, ce.uc_sat, ca.vertcat(eq.xc_dot, ca.SX.zeros(m * p)), g, c, d,
                          rates])
    y, r, u_p = ca.SX.sym("y", ny), ca.SX.sym("r", loop.n_command), ca.SX.sym("u_p", p)
    gamma, param = ca.SX.sym("gamma"), ca.SX.sym("param")
    pnum = controller_params(loop, law, 0.0, 0.0)
    pp = ca.vertcat(ca.DM(pnum[:-2]), gamma, param)
    held: list[ca.SX] = []

    def ctrl(xcf: ca.SX, sens: ca.SX, rr: ca.SX, pv: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        out = ctrl_v(xcf, sens, rr, pv, v, Phi_s)
        held[:] = out[3:]
        return out[0], out[1], out[2]

    y_dot, uc, u_out, sensors = closed_loop_rhs(loop, states, y, r, u_p, pp, ctrl)
    core_in = [y, r, u_p, gamma, param, v, Phi_s]
    core = ca.Function("loop_core", core_in, [y_dot, uc, u_out, *held[:3]],
                       ["y", "r", "u_p", "gamma", "param", "v", "Phi"],
                       ["y_dot", "uc", "u_out", "g", "c", "d"])
    if ca.depends_on(sensors, u_p):  # a measurement with feedthrough: no structure
        return None
    Phi = ca.Function("phi", [ce.sensors, ce.r], [ce.Phi])(sensors, r)
    basis = ca.Function("loop_basis", [y, r], [Phi], ["y", "r"], ["Phi"])
    tsq = ca.SX.sym("tsq")
    uc_o, u_o = core(y, r, ca.SX.zeros(p), gamma, param, v, Phi_s)[1:3]
    rates_o = ca.Function("rates", core_in, [held[3]])(y, r, ca.SX.zeros(p), gamma, param, v,
                                                       Phi_s)
    sig, _ = loop_signals(loop, law, states, y, r, gamma, param, (uc_o, u_o), ca.sqrt(tsq),
                          rates=rates_o)
    record = ca.Function("loop_record", [y, r, gamma, param, v, Phi_s, tsq],
                         [ca.densify(sig)], ["y", "r", "gamma", "param", "v", "Phi", "tsq"],
                         ["out"])
    step = None
    terms = weight_step_terms(law, n_ref, m, p, None if law.gamma_shape is None
                              else tuple(map(tuple, law.gamma_shape.tolist())))
    if fns.weights is not None and terms is not None:
        h = ca.SX.sym("h")
        tw = terms(eq.e, Phi_s, v, h, q["gamma"], q["P"], eq.B, eq.Am, q["param"], q["lam"],
                   q["R"])
        at = ca.Function("terms", [*ctrl_in, h], list(tw))
        xcf = y[states["xc"].start:states["Theta"].stop]
        step = ca.Function("loop_weight_step", [y, r, h, gamma, param, Phi_s, v],
                           list(at(xcf, sensors, r, pp, v, Phi_s, h)),
                           ["y", "r", "h", "gamma", "param", "Phi", "v"], ["alpha", "g", "w"])
    form = WeightForm(basis=basis, core=core, record=record, step=step,
                      theta=states["Theta"], m=m, p=p, damped=flow.has_damping)
    # the driver gives the pieces no weights (it need not keep them in every stage's state)
    theta = y[states["Theta"]]
    outs = [*core.call([y, r, u_p, gamma, param, v, Phi_s]), basis(y, r),
            record(y, r, gamma, param, v, Phi_s, tsq)]
    if step is not None:
        outs += step.call([y, r, ca.SX.sym("h"), gamma, param, Phi_s, v])
    if any(ca.depends_on(o, theta) for o in outs if o.numel()):
        return None
    return form if _reproduces(form, fns, ny, loop.n_command) else None


def _reproduces(form: WeightForm, fns: LoopFunctions, ny: int, nr: int) -> bool:
    """Whether the pieces give the loop's own Functions at a random point (to 1e-9)."""
    rng = np.random.default_rng(0)
    y, r, u_p = rng.uniform(-0.2, 0.2, ny), rng.uniform(-0.2, 0.2, nr), \
        rng.uniform(-0.2, 0.2, form.p)
    gamma, param, h = 3.7, 0.3, 0.01
    th, m, p = form.theta, form.m, form.p
    Theta = y[th].reshape(p, m).T
    Phi = np.asarray(form.basis(y, r)).ravel()
    v = Theta.T @ Phi
    y_dot, uc, u_out, g, c, d = (np.asarray(x, dtype=float).ravel()
                                 for x in form.core(y, r, u_p, gamma, param, v, Phi))
    T_dot = np.outer(g, c) + (float(d[0]) * Theta if form.damped else 0.0)
    y_dot[th] = T_dot.T.ravel()
    ref = [np.asarray(x, dtype=float).ravel() for x in fns.rhs(y, r, u_p, gamma, param)]
    got = [y_dot, uc, u_out]
    got.append(np.asarray(form.record(y, r, gamma, param, v, Phi, float(np.sum(Theta ** 2))),
                          dtype=float).ravel())
    ref.append(np.asarray(fns.out(y, r, gamma, param), dtype=float).ravel())
    if form.step is not None and fns.weights is not None:
        alpha, gs, w = (np.asarray(x, dtype=float).ravel()
                        for x in form.step(y, r, h, gamma, param, Phi, v))
        nxt = y.copy()
        nxt[th] = (float(alpha[0]) * Theta - np.outer(gs, w)).T.ravel()
        got.append(nxt)
        ref.append(np.asarray(fns.weights(y, r, h, gamma, param), dtype=float).ravel())
    return all(a.shape == b.shape and np.allclose(a, b, rtol=1e-9, atol=1e-12, equal_nan=True)
               for a, b in zip(got, ref, strict=True))
