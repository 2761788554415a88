"""A loop and a law, assembled into CasADi Functions.

* :func:`controller_function` - the controller as one parametric Function
  ``(xc, sensors, r, p) -> (uc, uc_sat, xc_dot)``: reference model, baseline command,
  the basis, the weight update from the Table 1 Function. Its numeric data sit in ``p``
  (:func:`param_layout`), so the generated C is re-parameterised without regeneration;
  the simulation folds them into constants.
* :func:`loop_functions` - the closed loop ``rhs(y, r, u_p, gamma, param) -> (y_dot,
  uc, u_out)`` with the plant input ``u_p`` left open for the delay, and the recorded signals
  ``out(y, r, gamma, param)``; state ``y = [x; u_act; xc; vec(Theta); J]``.
* :func:`weight_step_of` - the weights over ``h`` with ``e`` and ``Phi`` held, in closed
  form (:func:`oc_mod.symbolic.weight_step.weight_step_function`), on the controller's
  state; the simulation's Strang splitting and the embedded C use it.
* :func:`weight_spectrum` - the spectral data of the OCM's coupling that the exact step
  reads from the parameter vector.

The simulation's step is built from these in :mod:`oc_mod.sim.build`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.laws import LAWS as _REGISTRY
from oc_mod.laws import Law, as_law
from oc_mod.limits import check_build_size
from oc_mod.loops.assembly import closed_loop_rhs, controller_expressions, weight_rates
from oc_mod.loops.params import controller_params, param_layout, weight_spectrum
from oc_mod.memo import loop_memo
from oc_mod.numerics import WEIGHT_STEPS as _WEIGHT_STEPS
from oc_mod.symbolic.weight_step import derive_weight_flow, weight_step_function

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["LAWS", "WEIGHT_STEPS", "LoopFunctions", "c_name", "controller_function",
           "controller_params",
           "loop_functions", "loop_signals", "param_layout", "weight_spectrum", "weight_step_of",
           "weight_step_of_rates"]

#: Laws a loop is built for: no adaptation, the four of Table 1, and the optimal control
#: modification at Gamma -> inf (Theta' Phi replaced by its limit (41)).
LAWS = tuple(_REGISTRY)
#: How the weights are stepped: ``"exact"``, the frozen-``e`` weight flow solved in closed
#: form and split with the plant's step (Strang); ``"coupled"``, integrated with the plant
#: by the Runge-Kutta method (stable only while the weight dynamics times dt stay inside
#: the method's region).
WEIGHT_STEPS = _WEIGHT_STEPS


def controller_function(loop: AdaptiveLoop, law: Law | None) -> ca.Function:
    """The controller ``(xc, sensors, r, p) -> (uc, uc_sat, xc_dot)``.

    ``xc = [controller states; vec(Theta)]``, ``sensors = [x; actuator positions]``.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law or None
        The law (its class: the gains are the Functions' inputs); None: the baseline.

    Returns
    -------
    casadi.Function
    """
    law = as_law(law)
    key = law.key
    memo = loop_memo(loop)
    if ("ctrl", key) in memo:
        return memo[("ctrl", key)]
    ce = controller_expressions(loop, law)
    xc, sens, r, pv, q, x, Theta, Phi, eq, uc_sat, Gm = ce
    m, p, nc, G = loop.m, loop.p, loop.controller.n_state, law.gamma_shape
    if not law.adapts:
        Theta_dot = ca.SX.zeros(m, p)
    else:  # Table 1 (eq. 91 for the GTM's OCM), Gamma = gamma G; a modifier's on top
        Theta_dot = law.update(eq.e, Phi, Theta, q["gamma"] * Gm, q["P"], eq.B,
                               eq.Am, q["param"], **_extra_inputs(law, x, Phi))
    f = ca.Function(f"{c_name(loop)}_controller", [xc, sens, r, pv],
                    [eq.uc, uc_sat, ca.vertcat(eq.xc_dot, ca.vec(Theta_dot))],
                    ["xc", "sensors", "r", "p"], ["uc", "uc_sat", "xc_dot"])
    if law.adapts:
        # the weight-flow rates of the stiffness estimate (see weight_rates)
        flow_law = law.weight_flow_law
        if flow_law is not None:
            a_term = derive_weight_flow(flow_law, loop.reference.n, p).terms(
                eq.e, q["P"], eq.B, eq.Am, q["param"])[0]
            own = q["gamma"] * a_term
        else:  # no affine flow to read it from: its own decay bounded by the Jacobian's norm
            own = ca.norm_fro(ca.jacobian(ca.vec(Theta_dot), ca.vec(Theta)))
        rates = weight_rates(q["gamma"], own, Phi, Gm)
        if law.exact_step:
            h = ca.SX.sym("h")
            shape = None if G is None else tuple(map(tuple, G.tolist()))
            nxt = weight_step_function(law, loop.reference.n, m, p, shape)(
                eq.e, Phi, Theta, h, q["gamma"], q["P"], eq.B, eq.Am, q["param"], q["lam"],
                q["R"])
            memo[("wstep", key)] = ca.Function(
                f"{c_name(loop)}_weight_step", [xc, sens, r, pv, h],
                [ca.vertcat(xc[:nc], ca.vec(nxt)), rates],
                ["xc", "sensors", "r", "p", "h"], ["xc_next", "rates"])
        else:  # no weight step to read them from
            memo[("rates", key)] = ca.Function("weight_rates", [xc, sens, r, pv], [rates])
    memo[("ctrl", key)] = f  # last: a failure above leaves no half-built entry behind
    return f


def _extra_inputs(law: Law, x: ca.SX, Phi: ca.SX) -> dict[str, ca.SX]:
    """What a law's ``update`` asks for beyond the eight inputs of Table 1, by keyword:
    ``x`` (the design state) and ``Phi_x`` (``d Phi / d x``, by CasADi)."""
    out: dict[str, ca.SX] = {}
    if law.takes("x"):
        out["x"] = x
    if law.takes("Phi_x"):
        out["Phi_x"] = ca.jacobian(Phi, x)
    return out


def _spectrum_ready(loop: AdaptiveLoop, law: Law) -> bool:
    """Whether the law's exact step has what it reads: the spectral data of its coupling
    (the OCM's ``B' P A_m^-1 B``) where it has one, diagonalisable."""
    flow = derive_weight_flow(law, loop.reference.n, loop.p)
    return not flow.has_coupling or weight_spectrum(loop, law) is not None


def c_name(loop: AdaptiveLoop) -> str:
    """The loop's name as a C identifier (the prefix of its generated Functions).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.

    Returns
    -------
    str
    """
    name = "".join(c if c.isalnum() else "_" for c in loop.name).strip("_") or "loop"
    return name if name[0].isalpha() else f"loop_{name}"


@dataclass(frozen=True)
class LoopFunctions:
    """The closed loop of one law as Functions.

    Attributes
    ----------
    rhs : casadi.Function
        ``(y, r, u_p, gamma, param) -> (y_dot, uc, u_out)``.
    out : casadi.Function
        ``(y, r, gamma, param) -> signals`` recorded at each sample.
    layout : dict of str to slice
        Rows of ``out``: ``x``, ``x_m`` (and ``x_m_int``), ``u``, ``u_c``, ``theta_norm``,
        ``J``; with ``extended``: ``e``, ``Phi``, ``Theta``, ``f``, ``eps``, ``w_tilde``.
    states : dict of str to slice
        Parts of ``y``: ``x``, ``u_act``, ``xc``, ``Theta``, ``J``.
    frozen : casadi.Function or None
        ``rhs`` with the weights held (their rows of ``y_dot`` zero): the plant half of the
        exact weight step's splitting. ``None`` for laws without weights.
    weights : casadi.Function or None
        ``(y, r, h, gamma, param) -> y_next``: the exact weight step over ``h`` (only the
        ``Theta`` rows move).
    """

    rhs: ca.Function
    out: ca.Function
    layout: dict[str, slice]
    states: dict[str, slice]
    frozen: ca.Function | None = None
    weights: ca.Function | None = None


def _slices(sizes: dict[str, int]) -> dict[str, slice]:
    out, i = {}, 0
    for k, s in sizes.items():
        out[k] = slice(i, i + s)
        i += s
    return out


def loop_functions(loop: AdaptiveLoop, law: Law | None, *, extended: bool = False
                   ) -> LoopFunctions:
    """The closed loop of ``loop`` under ``law`` (cached per loop).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law or None
        The law (its class: the gains are the Functions' inputs); None: the baseline.
    extended : bool, optional
        Also record ``e``, ``Phi``, ``Theta``, the true ``f`` and ``eps``, and
        ``Theta~' Phi`` (what the theorem checks read).

    Returns
    -------
    LoopFunctions
    """
    law = as_law(law)
    key = law.key
    memo = loop_memo(loop)
    if ("loop", key, extended) in memo:
        return memo[("loop", key, extended)]
    check_build_size(loop.m, loop.p)  # before the expressions take the memory
    p, m, nc = loop.p, loop.m, loop.controller.n_state
    na = loop.n_actuator_states
    # the plant block is the truth's own state (n_plant >= n: unmodelled dynamics)
    states = _slices({"x": loop.n_plant, "u_act": na, "xc": nc, "Theta": m * p, "J": 1})
    ny = states["J"].stop
    y, r, u_p = ca.SX.sym("y", ny), ca.SX.sym("r", loop.n_command), ca.SX.sym("u_p", p)
    gamma, param = ca.SX.sym("gamma"), ca.SX.sym("param")
    ctrl = controller_function(loop, law)
    pnum = controller_params(loop, law, 0.0, 0.0)
    # the numeric parameters fold into constants; gamma and the law parameter stay symbols
    pp = ca.vertcat(ca.DM(pnum[:-2]), gamma, param)
    y_dot, uc, u_out, sensors = closed_loop_rhs(loop, states, y, r, u_p, pp, ctrl)
    xcf = y[states["xc"].start:states["Theta"].stop]
    rhs = ca.Function("loop_rhs", [y, r, u_p, gamma, param], [y_dot, uc, u_out],
                      ["y", "r", "u_p", "gamma", "param"], ["y_dot", "uc", "u_out"])
    frozen = weights = None
    th = states["Theta"]
    if law.adapts:
        held = ca.vertcat(y_dot[:th.start], ca.SX.zeros(m * p), y_dot[th.stop:])
        frozen = ca.Function("loop_rhs_held", [y, r, u_p, gamma, param], [held, uc, u_out],
                             ["y", "r", "u_p", "gamma", "param"], ["y_dot", "uc", "u_out"])
        if law.exact_step and _spectrum_ready(loop, law):
            h = ca.SX.sym("h")
            xc_next, _ = weight_step_of(loop, law)(xcf, sensors, r, pp, h)
            y_next = ca.vertcat(y[:th.start], xc_next[nc:], y[th.stop:])
            weights = ca.Function("loop_weights", [y, r, h, gamma, param], [y_next],
                                  ["y", "r", "h", "gamma", "param"], ["y_next"])
    yo, ro = ca.SX.sym("y", ny), ca.SX.sym("r", loop.n_command)
    g2, k2 = ca.SX.sym("gamma"), ca.SX.sym("param")
    _, uc_o, u_o = rhs(yo, ro, ca.SX.zeros(p), g2, k2)
    theta_norm = ca.norm_fro(ca.reshape(yo[states["Theta"]], m, p))
    sig, sizes = loop_signals(loop, law, states, yo, ro, g2, k2, (uc_o, u_o), theta_norm,
                              extended=extended)
    # dense: the zero-copy buffers read every entry (a structural zero, as the OCM's
    # damping rate, would otherwise shift the rows)
    out = ca.Function("loop_out", [yo, ro, g2, k2], [ca.densify(sig)],
                      ["y", "r", "gamma", "param"], ["out"])
    fns = LoopFunctions(rhs=rhs, out=out, layout=_slices(sizes), states=states, frozen=frozen,
                        weights=weights)
    memo[("loop", key, extended)] = fns
    return fns


def loop_signals(loop: AdaptiveLoop, law: Law, states: dict[str, slice], yo: ca.SX,
                 ro: ca.SX, gamma: ca.SX, param: ca.SX, commands: tuple[ca.SX, ca.SX],
                 theta_norm: ca.SX, *, extended: bool = False, rates: ca.SX | None = None
                 ) -> tuple[ca.SX, dict[str, int]]:
    """The signals recorded at ``yo`` (:attr:`LoopFunctions.out`) and their sizes.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law
        The law.
    states : dict of str to slice
        The parts of ``yo``.
    yo, ro, gamma, param : casadi.SX
        State, command, gain and the law's parameter.
    commands : (casadi.SX, casadi.SX)
        ``uc`` and the delivered input at ``yo``.
    theta_norm : casadi.SX
        ``|Theta|_F``.
    extended : bool, optional
        The theorem checks' signals too.
    rates : casadi.SX, optional
        ``[gamma a, gamma Phi' G Phi]`` at ``yo``; by default the law's weight-rates
        Function's.

    Returns
    -------
    (casadi.SX, dict of str to int)
    """
    n, p, m, k_tr = loop.n, loop.p, loop.m, loop.controller.n_tracked
    uc_o, u_o = commands
    act = loop.actuators
    xco = yo[states["xc"]]
    xo = loop.plant_at(yo[states["x"]], ca.SX.zeros(p))[1]  # the measured design state
    pos_o = act.position(yo[states["u_act"]]) if loop.n_positions and act else ca.SX(0, 1)
    sens_o = ca.vertcat(xo, pos_o)
    # the recorded controller states and the error, from the numeric blocks (u_ad aside)
    eq = loop.controller.equations(_numeric_blocks(loop), xo, xco, ro, ca.SX.zeros(p))
    record = eq.record
    Theta_o = ca.reshape(yo[states["Theta"]], m, p)
    sizes = {"x": n, "x_m": k_tr}
    if record.numel() > k_tr:
        sizes["x_m_int"] = record.numel() - k_tr
    sizes.update(u=p, u_c=p, theta_norm=1, J=1, weight_rates=2)
    if not law.adapts:
        rates = ca.SX.zeros(2)
    elif rates is None:  # gamma a and gamma |Phi|^2: the stiffness estimate's inputs
        xcf_o = yo[states["xc"].start:states["Theta"].stop]
        pnum = controller_params(loop, law, 0.0, 0.0)
        pp_o = ca.vertcat(ca.DM(pnum[:-2]), gamma, param)
        rates = weight_step_of_rates(loop, law)(xcf_o, sens_o, ro, pp_o)
    sig = [xo, record, u_o, uc_o, theta_norm, yo[states["J"]], rates]
    if extended:
        Phi = loop.basis_at(xo, pos_o if loop.n_positions else None, ro)
        w = law.command(Theta_o, Phi, eq.e, loop.P, eq.B, eq.Am, param)
        f_true = loop.uncertainty_at(xo) if loop.truth is None else ca.SX.nan(p)
        if loop.theta_star is not None:
            W = ca.DM(loop.theta_star)
            eps = f_true - W.T @ Phi
            w_tilde = (Theta_o - W).T @ Phi if law.adapts \
                else w - W.T @ Phi
        else:
            eps, w_tilde = ca.SX.nan(p), ca.SX.nan(p)
        sizes.update(e=eq.e.numel(), Phi=m, Theta=m * p, f=p, eps=p, w_tilde=p)
        sig += [eq.e, Phi, ca.vec(Theta_o), f_true, eps, w_tilde]
    if loop.truth_has_states:  # the unmodelled states too
        sizes["x_truth"] = loop.n_plant
        sig.append(yo[states["x"]])
    return ca.vertcat(*sig), sizes


def _numeric_blocks(loop: AdaptiveLoop) -> dict[str, ca.DM]:
    return {k: ca.DM(np.atleast_2d(v).T if np.ndim(v) == 1 else v)
            for k, v in loop.controller.blocks().items()}


def weight_step_of_rates(loop: AdaptiveLoop, law: Law) -> ca.Function:
    """``(xc, sensors, r, p) -> [gamma a, gamma |Phi|^2]`` of a law with weights.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law
        A law with weights (MRAC, SigmaMod, EpsMod, OCM).

    Returns
    -------
    casadi.Function
    """
    law = as_law(law)
    key = law.key
    memo = loop_memo(loop)
    if ("rates", key) not in memo:
        controller_function(loop, law)
    if ("rates", key) not in memo:  # an exact law's: its weight step's second output
        f = memo[("wstep", key)]
        xc, sens, r, pv, _ = f.sx_in()
        memo[("rates", key)] = ca.Function("weight_rates", [xc, sens, r, pv],
                                           [f(xc, sens, r, pv, 0.0)[1]])
    return memo[("rates", key)]


def weight_step_of(loop: AdaptiveLoop, law: Law) -> ca.Function:
    """The exact weight step of the controller: ``(xc, sensors, r, p, h) -> (xc_next, rates)``.

    Only ``vec(Theta)`` of ``xc`` moves, by the closed-form step of
    :func:`~oc_mod.symbolic.weight_step.weight_step_function` with ``e`` and ``Phi`` at
    ``(xc, sensors, r)``; ``rates = [gamma a, gamma |Phi|^2]`` feed the stiffness estimate.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law
        A law with weights (MRAC, SigmaMod, EpsMod, OCM).

    Returns
    -------
    casadi.Function

    Raises
    ------
    OcModInputError
        The OCM on a loop whose ``B' P A_m^-1 B`` is not diagonalisable.
    """
    law = as_law(law)
    if not law.adapts:
        raise OcModInputError("weight_step", f"law {law.name} has no weights to step")
    if not law.exact_step:
        raise OcModInputError("weight_step", f"{law.name} has no closed-form weight step: "
                              "use Numerics(weight_step='coupled')")
    if not _spectrum_ready(loop, law):
        raise OcModInputError("weight_step", "exact needs B' P A_m^-1 B diagonalisable; it is "
                              "not on this loop: use weight_step='coupled'")
    controller_function(loop, law)
    return loop_memo(loop)[("wstep", law.key)]
