"""A loop as a sampled-data system: the discrete controller of the generated C (or of an FMU)
held over each sample, the plant integrated between samples.

This is how the controller runs on a flight computer and in an FMI co-simulation. It differs
from :func:`oc_mod.simulate`, which integrates the controller together with the plant (the
command moves inside each step's stages): the two agree to first order in the step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.laws import OCM, Law
from oc_mod.loops.discrete import controller_settings, controller_step
from oc_mod.loops.functions import controller_params
from oc_mod.memo import loop_memo
from oc_mod.numerics import Numerics, as_numerics
from oc_mod.sim.integrate import METHODS
from oc_mod.sim.plan import check_loop, plan_runs

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["SampledRun", "plant_function", "plant_sample", "python_controller",
           "simulate_sampled"]


def plant_function(loop: AdaptiveLoop) -> ca.Function:
    """The plant with its actuators: ``(z, uc_sat) -> z_dot``, ``z = [x; actuator states]``.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop (its true plant and actuators, eq. (84)).

    Returns
    -------
    casadi.Function
        Named ``plant`` with inputs ``z``, ``uc_sat`` and output ``z_dot``.
    """
    n, na = loop.n_plant, loop.n_actuator_states
    z, uc = ca.SX.sym("z", n + na), ca.SX.sym("uc_sat", loop.p)
    x, ua = z[:n], z[n:]
    act = loop.actuators  # na > 0 only with actuators
    pos = act.position(ua) if na and act is not None else uc
    u_p = pos if na and act is not None and not act.ideal else uc  # what the plant receives
    parts = [loop.plant_at(x, u_p)[0]]
    if na and act is not None:
        parts.append(act.state_rate(uc, ua))  # eq. (84), rate-limited
    return ca.Function("plant", [z, uc], [ca.vertcat(*parts)], ["z", "uc_sat"], ["z_dot"])


def sensor_function(loop: AdaptiveLoop) -> ca.Function:
    """What the controller reads from the plant side: ``z -> [x; actuator positions]``.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop (``z = [x_t; actuator states]``, ``x = h(x_t)``).

    Returns
    -------
    casadi.Function
    """
    n, na = loop.n_plant, loop.n_actuator_states
    z = ca.SX.sym("z", n + na)
    x = loop.plant_at(z[:n], ca.SX.zeros(loop.p))[1]
    act = loop.actuators
    pos = act.position(z[n:]) if loop.n_positions and act is not None else ca.SX(0, 1)
    return ca.Function("sensors", [z], [ca.vertcat(x, pos)], ["z"], ["sensors"])


def python_controller(loop: AdaptiveLoop, law: Law | None = OCM(), *,
                      numerics: Numerics | None = None
                      ) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """The generated controller's step (the same CasADi Function) as a Python callable.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law, numerics : optional
        As :func:`oc_mod.codegen.write_controller`.

    Returns
    -------
    callable
        ``step(sensors, r) -> uc_sat``; each call is one sample (its state kept inside).
    """

    nm = as_numerics(numerics)
    loop, law, dt = controller_settings(check_loop(loop), law, nm.dt, nm.method)
    f = controller_step(loop, law, dt, nm.method, nm.weight_step)
    p = controller_params(loop, law)
    xc = np.zeros(f.size1_in(0))
    xc[:loop.xm0.size] = loop.xm0
    xc[loop.xm0.size:loop.xm0.size + loop.theta0.size] = loop.theta0.ravel(order="F")

    def step(sensors: np.ndarray, r: np.ndarray) -> np.ndarray:
        nonlocal xc
        _, uc_sat, xn = f(xc, sensors, r, p)
        xc = np.asarray(xn).ravel()
        return np.asarray(uc_sat).ravel()

    return step


def plant_sample(loop: AdaptiveLoop, dt: float, substeps: int = 1) -> ca.Function:
    """The plant over one sample with the command held: ``(z, uc_sat) -> z_next`` by RK4.

    Built once per loop, step and ``substeps`` (one Function call per sample).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    dt : float
        Sample time, s.
    substeps : int, optional
        RK4 steps per sample.

    Returns
    -------
    casadi.Function
    """

    memo = loop_memo(loop)
    key = ("plant_sample", float(dt), int(substeps))
    if key not in memo:
        f = plant_function(loop)
        z, uc = f.sx_in()
        c, A, b = METHODS["rk4"]
        h, zi = dt / substeps, z
        for _ in range(substeps):  # zero-order hold: uc constant over the stages
            ks: list[ca.SX] = []
            for i in range(len(c)):
                ks.append(f(zi + h * sum((A[i][j] * ks[j] for j in range(i)),
                                         ca.SX.zeros(z.numel())), uc))
            zi = zi + h * sum((bi * ki for bi, ki in zip(b, ks, strict=True)),
                              ca.SX.zeros(z.numel()))
        memo[key] = ca.Function("plant_sample", [z, uc], [zi], ["z", "uc_sat"], ["z_next"])
    return memo[key]


@dataclass(frozen=True)
class SampledRun:
    """A sampled-data run.

    Attributes
    ----------
    t : numpy.ndarray, shape (N + 1,)
        Sample times, s.
    z : numpy.ndarray, shape (N + 1, n_plant + n_actuator_states)
        Plant (the truth's own states) and actuator states at the samples.
    u : numpy.ndarray, shape (N, p)
        The command held over each sample.
    """

    t: np.ndarray
    z: np.ndarray
    u: np.ndarray


def simulate_sampled(loop: AdaptiveLoop, step: Callable | None = None, *,
                     law: Law | None = OCM(), tf: float | None = None,
                     delay: float | None = None, numerics: Numerics | None = None,
                     substeps: int = 1) -> SampledRun:
    """Run ``loop`` with a discrete controller held over each sample of ``dt``.

    At each sample ``t_k`` the controller reads the plant state ``z_k`` and the command
    ``r(t_k)`` and returns ``u_k``; the plant is integrated over ``[t_k, t_k + dt]`` by RK4
    (``substeps`` steps) with the held input it receives then: ``u_k`` without delay, and
    with an input delay ``tau`` the held input of ``tau`` earlier, which switches from
    ``u_(k-d-1)`` to ``u_(k-d)`` at ``t_k + f dt`` for ``tau = (d + f) dt`` (zero before
    the first sample, as :func:`oc_mod.simulate` starts).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    step : callable, optional
        ``step(sensors, r) -> uc_sat``, one sample per call (a controller FMU, the
        compiled C...); :func:`python_controller` of ``law`` by default.
    law : Law, optional
        The default controller's law (Section IV's OCM).
    tf : float, optional
        Horizon, s (the loop's).
    delay : float, optional
        Input delay, s (the loop's).
    numerics : Numerics, optional
        ``dt``: the sample time, s (the loop's step); the method and weight step of the
        default controller.
    substeps : int, optional
        RK4 steps of the plant per sample.

    Returns
    -------
    SampledRun
    """

    plan = plan_runs(loop, [law], tf=tf, delay=delay, numerics=numerics)  # sim.plan's checks
    loop, nm, dt, tf, n_steps, (tau,) = plan.loop, plan.numerics, plan.dt, plan.tf, \
        plan.n_steps, plan.delays
    if int(substeps) != substeps or substeps < 1:
        raise OcModInputError("substeps", f"must be a positive integer, got {substeps!r}")
    step = python_controller(loop, law, numerics=nm.with_(backend=None)) if step is None \
        else step
    d = int(np.floor(tau / dt + 1e-9))  # whole samples of delay (round-off tolerated)
    f = tau / dt - d if tau / dt - d > 1e-9 else 0.0  # the rest, as a fraction of dt
    advance = plant_sample(loop, dt, int(substeps))
    first, rest = (plant_sample(loop, f * dt, int(substeps)),
                   plant_sample(loop, (1 - f) * dt, int(substeps))) if f else (None, None)
    t = dt * np.arange(n_steps + 1)
    r = np.atleast_2d(loop.command_values(t).T)  # (N + 1, n_command)
    if r.shape[0] != t.size:
        r = r.T
    z = np.zeros((n_steps + 1, loop.n_plant + loop.n_actuator_states))
    z[0, :loop.n_plant] = loop.plant_initial_state()
    sensors = sensor_function(loop)
    u = np.zeros((n_steps, loop.p))
    rest_u = np.zeros(loop.p)

    def held(k: int) -> np.ndarray:  # the controller's output of sample k (0 before t = 0)
        return u[k] if k >= 0 else rest_u

    for i in range(n_steps):
        u[i] = step(np.asarray(sensors(z[i])).ravel(), r[i])
        if first is not None and rest is not None:  # the held input switches at t_i + f dt
            zh = first(z[i], held(i - d - 1))
            zi = np.asarray(rest(zh, held(i - d))).ravel()
        else:
            zi = np.asarray(advance(z[i], held(i - d))).ravel()
        if not np.all(np.isfinite(zi)):
            raise FloatingPointError(f"the sampled-data loop diverged at t = {t[i + 1]:g} s "
                                     "(a state is not finite)")
        z[i + 1] = zi
    return SampledRun(t=t, z=z, u=u)
