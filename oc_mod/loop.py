"""The damaged-GTM flight-control loop of Section III, assembled symbolically.

Controller, plant, actuators, delay buffer and integrator are one CasADi graph:

* reference model (82), ``x_m_dot = -K_p x_m - K_i int(x_m) + G r`` with ``G = K_i``;
* PI + dynamic inversion (83) on the *design* model,
  ``u_c = B1^-1 [-(K_p + K_i/s) x + G r - A11 x - A12 z - Theta' Phi]``;
* actuators (84), ``u_dot = Lambda (sat(u_c) - u)``, position-limited;
* an input delay ``tau`` between actuators and the *truth* plant (92)-(93);
* the weight update from the Table 1 Function of the chosen law, on the error
  ``e = [int(x_m - x); x_m - x]`` with ``A_m, B`` of (86)-(87) and ``P`` from (23);
* ``J_dot = ||x_m - x||^2`` for the tracking-error L2 norm of Fig. 8.

A fixed-step explicit Runge-Kutta step (RK4 by default) is folded over the horizon with
nested ``mapaccum`` into one Function, so one call runs a whole simulation.
"""

from __future__ import annotations

import hashlib
import pickle
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import casadi as ca
import numpy as np

from oc_mod.controller import controller_function, controller_params
from oc_mod.errors import OcModInputError
from oc_mod.integrate import METHODS, STABILITY_LIMIT, Horizon, build_horizon, delay_weights
from oc_mod.models.basis import BASIS_SIZE, QbarScaling
from oc_mod.models.command import PitchDoublets
from oc_mod.models.gtm import Actuators, AircraftModel, Trim, damaged_gtm, symmetric_part
from oc_mod.models.reference import GTM_OMEGA, GTM_ZETA, ReferenceModel, gtm_rate_loop
from oc_mod.validation import check_positive

__all__ = ["METHODS", "OUTPUTS", "STATE", "GTMLoop", "LoopFunctions", "build_loop",
           "delay_weights"]  # METHODS and delay_weights re-exported from oc_mod.integrate

LawKind = Literal["baseline", "mrac", "sigma", "emod", "ocm"]
Method = Literal["rk4", "heun", "euler"]

M_BASIS, P_IN = BASIS_SIZE, 3
#: Continuous state layout: name -> length.
STATE: dict[str, int] = {"x": 3, "z": 6, "u": 3, "xm": 3, "ixm": 3, "ix": 3,
                         "Theta": M_BASIS * P_IN, "J": 1}
#: Per-step output layout: name -> length.
OUTPUTS: dict[str, int] = {"x": 3, "xm": 3, "ixm": 3, "z": 6, "u": 3, "uc": 3,
                           "theta_norm": 1, "J": 1}


def _offsets(layout: dict[str, int]) -> dict[str, slice]:
    out, i = {}, 0
    for k, n in layout.items():
        out[k] = slice(i, i + n)
        i += n
    return out


STATE_SLICES = _offsets(STATE)
OUTPUT_SLICES = _offsets(OUTPUTS)
N_STATE = sum(STATE.values())
N_OUT = sum(OUTPUTS.values())


@dataclass(frozen=True)
class GTMLoop:
    """Everything about the loop except the adaptive law and the run settings.

    Parameters
    ----------
    truth : AircraftModel
        Plant simulated: the damaged GTM (92)-(93) by default.
    design : AircraftModel or None
        Model the dynamic inversion (83) uses; ``None`` takes the symmetric part of
        ``truth`` (PAPER_NOTES default).
    trim : Trim
        Trim condition.
    actuators : Actuators
        Rates and absolute position limits.
    omega, zeta : tuple of float
        Reference-model natural frequencies (rad/s) and damping, roll/pitch/yaw.
    q : float
        ``Q = q I`` in eq. (12).
    qbar_scaling : {"normalized", "raw", "none"}
        Dynamic-pressure factor of the basis (see :func:`sigma_pi_basis`).
    command : PitchDoublets
        Pilot command.
    saturation : bool
        Apply the actuator position limits.
    """

    truth: AircraftModel = field(default_factory=damaged_gtm)
    design: AircraftModel | None = None
    trim: Trim = field(default_factory=Trim)
    actuators: Actuators = field(default_factory=Actuators)
    omega: tuple[float, float, float] = GTM_OMEGA
    zeta: tuple[float, float, float] = GTM_ZETA
    q: float = 2.0
    qbar_scaling: QbarScaling = "normalized"
    command: PitchDoublets = field(default_factory=PitchDoublets)
    saturation: bool = True

    def __post_init__(self) -> None:
        if self.design is None:
            object.__setattr__(self, "design", symmetric_part(self.truth))
        if self.qbar_scaling not in ("normalized", "raw", "none"):
            raise OcModInputError("qbar_scaling", "must be normalized, raw or none, got "
                                  f"{self.qbar_scaling!r}")
        self.reference_model  # noqa: B018 - validates omega, zeta, q now
        self.actuators.perturbation_limits(self.trim)

    @cached_property
    def reference_model(self) -> ReferenceModel:
        """The error model ``(A_m, B, Q)`` of eqs. (86)-(87)."""
        return gtm_rate_loop(self.omega, self.zeta, self.q)

    @cached_property
    def P(self) -> np.ndarray:
        """``P`` of eq. (23) for the rate loop, from the derived Function."""
        return self.reference_model.P

    def digest(self) -> str:
        """A hash of every parameter: two loops with equal digests build the same graph."""
        return hashlib.sha256(pickle.dumps((self.truth, self.design, self.trim, self.actuators,
                                            self.omega, self.zeta, self.q, self.qbar_scaling,
                                            self.saturation))).hexdigest()[:16]


@dataclass(frozen=True)
class LoopFunctions:
    """The compiled-graph pieces of one loop configuration.

    Attributes
    ----------
    rhs : casadi.Function
        ``(y, r, u_p, gamma, k) -> (y_dot, uc, u_out)``: the continuous closed loop with
        the plant input ``u_p`` given (so a delay, or none, can be put in front of it);
        ``uc`` is the unsaturated command, ``u_out`` what the actuators deliver.
    step : casadi.Function
        ``(s, R) -> (s_next, out)``: one integrator step on the carried state
        ``s = [y; vec(buffer); gamma; k; vec(W)]``; ``R`` holds the command at each
        distinct stage time (``3 x len(stages)``, stacked).
    horizon : casadi.Function
        ``step`` folded over ``n_padded`` steps (two nested folds): ``(s0, R[all]) ->
        (s_final, OUT)``.
    n_steps, n_padded : int
        Steps asked for and steps the nested fold runs (the tail is discarded).
    n_buffer : int
        Delay samples kept.
    stages : tuple of float
        Distinct stage fractions of the method (rows of ``R`` per step, columns of ``W``).
    h : Horizon
        The generic horizon object (:mod:`oc_mod.integrate`).
    """

    rhs: ca.Function
    step: ca.Function
    horizon: ca.Function
    n_steps: int
    n_padded: int
    n_buffer: int
    stages: tuple[float, ...]
    h: Horizon


def _rhs(loop: GTMLoop, law: str) -> ca.Function:
    y, r, u_p = ca.SX.sym("y", N_STATE), ca.SX.sym("r", 3), ca.SX.sym("u_p", 3)
    gamma, k = ca.SX.sym("gamma"), ca.SX.sym("k")
    S = {name: y[sl] for name, sl in STATE_SLICES.items()}
    x, z, u = S["x"], S["z"], S["u"]
    xc = y[STATE_SLICES["xm"].start:STATE_SLICES["Theta"].stop]  # [x_m; int x_m; int x; Theta]
    # The controller is the parametric Function the generated C comes from; its numeric
    # parameters fold into constants here.
    p_num = controller_params(loop, 0.0, 0.0)
    p = ca.vertcat(ca.DM(p_num[:-2]), gamma, k)
    uc, uc_sat, xc_dot = controller_function(law)(xc, x, z, u, r, p)
    t = loop.truth
    u_dot = ca.DM(np.diag(loop.actuators.rate)) @ (uc_sat - u)  # eq. (84)
    x_dot = t.A11 @ x + t.A12 @ z + t.B1 @ u_p  # eq. (92)
    z_dot = t.A21 @ x + t.A22 @ z + t.B2 @ u_p  # eq. (93)
    J_dot = ca.sumsqr(S["xm"] - x)
    y_dot = ca.vertcat(x_dot, z_dot, u_dot, xc_dot, J_dot)
    u_out = uc_sat if loop.actuators.ideal else u  # what the actuators deliver to the plant
    return ca.Function("gtm_rhs", [y, r, u_p, gamma, k], [y_dot, uc, u_out],
                       ["y", "r", "u_p", "gamma", "k"], ["y_dot", "uc", "u_out"])


def _out(loop: GTMLoop, rhs: ca.Function) -> ca.Function:
    y, r = ca.SX.sym("y", N_STATE), ca.SX.sym("r", 3)
    gamma, k = ca.SX.sym("gamma"), ca.SX.sym("k")
    _, uc, _ = rhs(y, r, y[STATE_SLICES["u"]], gamma, k)
    Y = {name: y[sl] for name, sl in STATE_SLICES.items()}
    # what the signals of a result need (int(x) is not one): every recorded row costs
    # memory and time in batches of thousands of runs
    sig = ca.vertcat(Y["x"], Y["xm"], Y["ixm"], Y["z"], Y["u"], uc,
                     ca.norm_fro(Y["Theta"]), Y["J"])
    return ca.Function("gtm_out", [y, r, gamma, k], [sig], ["y", "r", "gamma", "k"], ["out"])


_CACHE: dict[tuple, LoopFunctions] = {}


def build_loop(loop: GTMLoop, law: str, dt: float, n_steps: int, *, delay: float = 0.0,
               method: str = "rk4", delay_max: float | None = None) -> LoopFunctions:
    """Build (or fetch from the in-process cache) the Functions of one loop configuration.

    Parameters
    ----------
    loop : GTMLoop
        Models and settings.
    law : {"baseline", "mrac", "sigma", "emod", "ocm"}
        Adaptive law (``"baseline"``: no adaptation).
    dt : float
        Fixed step, s.
    n_steps : int
        Number of steps of the whole-horizon Function.
    delay : float, optional
        Input delay between actuators and plant, s (built into the Function).
    delay_max : float, optional
        Build with run-time delay weights instead, for any delay up to this.
    method : {"rk4", "heun", "euler"}, optional
        Explicit Runge-Kutta method.

    Returns
    -------
    LoopFunctions
    """
    if law not in ("baseline", "mrac", "sigma", "emod", "ocm", "fast_limit"):
        raise OcModInputError("law", f"must be baseline, mrac, sigma, emod or ocm, got {law!r}")
    if method not in METHODS:
        raise OcModInputError("method", f"must be one of {', '.join(METHODS)}, got {method!r}")
    dt = check_positive("dt", dt)
    lam = max(loop.actuators.rate)
    if lam * dt > STABILITY_LIMIT[method]:
        raise OcModInputError(
            "dt", f"{dt:g} s is larger than the actuators allow: {method} on a {lam:g} /s "
            f"actuator is unstable above {STABILITY_LIMIT[method] / lam:.4g} s")
    if n_steps < 1:
        raise OcModInputError("tf", "must cover at least one step")
    delay = check_positive("delay", delay, allow_zero=True)
    key = (loop.digest(), law, float(dt), int(n_steps), float(delay), method, delay_max)
    if key in _CACHE:
        return _CACHE[key]
    rhs = _rhs(loop, law)
    # Two nested folds of about sqrt(n) steps: memory and build time stay small (a flat
    # mapaccum of 40 000 steps costs about 500 MB).
    h = build_horizon(rhs, _out(loop, rhs), dt, n_steps, delay=delay, method=method,
                      name="gtm", delay_max=delay_max)
    fns = LoopFunctions(rhs=rhs, step=h.step, horizon=h.horizon, n_steps=n_steps,
                        n_padded=h.n_padded, n_buffer=h.n_buffer, stages=h.stages, h=h)
    if len(_CACHE) > 24:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = fns
    return fns
