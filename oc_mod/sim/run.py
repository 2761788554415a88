"""``simulate``: one entry point for every loop, on CasADi's virtual machine or compiled C.

The loop's one step Function (:func:`oc_mod.sim.build.loop_stepper`) is advanced by a
driver (:func:`oc_mod.sim.advance.run_horizon`): compiled C, or CasADi's virtual machine
through zero-copy buffers. A run that
diverges is cut at the first sample that leaves the loop's range and says when and why,
never a NaN.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.laws import Law
from oc_mod.loops._inputs import CommandLike, evaluate_command
from oc_mod.loops.loop import AdaptiveLoop
from oc_mod.numerics import Numerics
from oc_mod.sim.advance import Checkpoint, run_horizon
from oc_mod.sim.backends.batch import batch_stepper
from oc_mod.sim.backends.compiled import resolve_backend
from oc_mod.sim.build import build_loop, n_steps_of
from oc_mod.sim.plan import check_loop, plan_runs
from oc_mod.sim.result import Signals, SimulationResult, blowup_onset, first_divergence
from oc_mod.sim.start import initial_state
from oc_mod.sim.stiffness import decay_ratio, stiffness_bound, stiffness_ratio
from oc_mod.validation import check_positive

if TYPE_CHECKING:  # types for signatures only
    from oc_mod.sim.integrate import Horizon

__all__ = [
    "Resume",
    "check_loop",
    "extend",
    "initial_state",
    "make_result",
    "resumable",
    "simulate",
    "stage_command",
]


@dataclass(frozen=True)
class Resume:
    """What a result keeps to be continued (:func:`extend`).

    Attributes
    ----------
    checkpoint : Checkpoint
        Carried state and delay history after the last step run.
    out : numpy.ndarray
        The signals recorded so far (rows x samples).
    command : callable or None
        The command the run used (None: the loop's).
    extended : bool
        Whether the extended signals are recorded.
    weight_step : str
        The weight step asked for.
    backend : str
        ``"vm"`` or ``"compiled"``: how the run continues.
    """

    checkpoint: Checkpoint
    out: np.ndarray
    command: CommandLike
    extended: bool
    weight_step: str
    backend: str


def stage_command(loop: AdaptiveLoop, h: Horizon, dt: float,
                  command: CommandLike = None) -> np.ndarray:
    """The command at every stage time of every step, stages stacked (rows).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    h : Horizon
        The run (its stages and steps).
    dt : float
        Step, s.
    command : callable, optional
        Instead of the loop's command.

    Returns
    -------
    numpy.ndarray, shape (n_command * len(stages), n_steps + 1)
    """
    tk = dt * np.arange(h.n_run)
    cmd = loop.command if command is None else command
    return np.concatenate([evaluate_command(cmd, tk + c * dt, loop.n_command, "command")
                           for c in h.stages], axis=0)


def make_result(out: np.ndarray, loop: AdaptiveLoop, h: Horizon, r: np.ndarray, *, law: Law,
                delay: float, dt: float, tf: float, method: str,
                build_s: float, run_s: float, meta: dict, peak: np.ndarray | None = None,
                total: np.ndarray | None = None, t: np.ndarray | None = None,
                weight_step: str = "exact") -> SimulationResult:
    """Cut ``out`` (signals x samples) at its first divergence and wrap it up.

    Parameters
    ----------
    out : numpy.ndarray
        Recorded rows at ``t_0 .. t_N``.
    loop : AdaptiveLoop
        The loop.
    h : Horizon
        The horizon that ran (its signal layout).
    r : numpy.ndarray, shape (n_command, N + 1)
        The command at the samples.
    law : Law
        The law and its gains.
    delay, dt, tf, method, build_s, run_s, meta
        The run's settings and timings.
    peak, total : numpy.ndarray, optional
        Per-row peak and sum from a batch run.
    t : numpy.ndarray, optional
        The sample times (shared read-only by the runs of a batch).
    weight_step : {"exact", "coupled"}, optional
        How the weights were stepped (for the stiffness ratio).

    Returns
    -------
    SimulationResult
    """
    layout = h.fns.layout
    t = dt * np.arange(out.shape[1]) if t is None else t
    first, reason = first_divergence(out, layout, loop.limits, loop.weight_limit, peak, total)
    if first is not None:
        out, t, r = out[:, :first], t[:first], r[:, :first]
    if not law.adapts:
        weight_step = "none"
    rates = out[layout["weight_rates"]]
    stiff = stiffness_ratio(loop, law, rates, dt, weight_step)
    before = None  # a diverged run's ratio before its blow-up (the evidence of whose it is)
    if first is not None:
        onset = blowup_onset(out, layout, loop.limits, loop.weight_limit)
        before = stiffness_ratio(loop, law, rates[:, :onset], dt, weight_step)
    sig = Signals(out, layout, r, loop.channels, loop.controller.n_tracked)
    return SimulationResult(
        t=t, signals=sig, law=law, delay=delay, dt=dt, tf=tf, method=method,
        stable=first is None, diverged_at=None if first is None else float(dt * first),
        divergence_reason=reason, build_s=build_s, run_s=run_s, meta=meta, loop=loop,
        weight_step=weight_step, stiffness=stiff, stiffness_before=before,
        decay_ratio=decay_ratio(loop, law, rates, dt),
        stiffness_bound=0.0 if weight_step == "none" else stiffness_bound(weight_step, method))


def simulate(loop: AdaptiveLoop, law: Law | None = None, *,
             tf: float | None = None, delay: float | None = None,
             numerics: Numerics | None = None, x0: object = None, xm0: object = None,
             extended: bool = False, command: CommandLike = None) -> SimulationResult:
    """Simulate ``loop`` under one adaptive law.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop (:func:`oc_mod.gtm_loop` for the damaged GTM of Section IV).
    law : Law, optional
        The law and its gains (scalar ``Gamma``), e.g. ``OCM(gamma=2580, nu=0.1)``;
        ``None`` (or ``Baseline()``) for no adaptation.
    tf : float, optional
        Horizon, s (the loop's ``tf`` by default).
    delay : float, optional
        Input delay, s, the whole of it (the loop's own ``delay`` by default).
    numerics : Numerics, optional
        Step (the loop's by default), method (RK4), weight step (``exact``: the weights
        stepped in closed form with ``e`` and ``Phi`` held, split with the plant's step,
        stable at any ``Gamma``; ``coupled``: integrated with the plant by the method, the
        toolkit's numbers before 0.3) and backend (by default CasADi's virtual machine;
        ``compiled``: the loop's step compiled to C with its driver loop, one cached library
        per loop, law and method whatever the step, delay, gains and horizon,
        :mod:`oc_mod.sim.backends.batch`). The result's ``stiffness`` says how close the run
        came to the step's stability bound.
    x0 : array_like, optional
        Initial plant state (the loop's by default).
    xm0 : array_like, optional
        Initial controller state: the reference model's (the loop's by default).
    extended : bool, optional
        Record ``e``, ``Phi``, ``Theta``, ``f``, ``eps`` and ``Theta~' Phi`` too.
    command : callable or tuple (T, U), optional
        A command instead of the loop's (a table is interpolated as python-control does).

    Returns
    -------
    SimulationResult

    Examples
    --------
    >>> import oc_mod
    >>> res = oc_mod.simulate(oc_mod.scalar_loop(), oc_mod.OCM(100.0, 0.5), tf=5.0)
    >>> res.stable, res.meta["backend"]
    (True, 'vm')
    """
    plan = plan_runs(loop, [law], tf=tf, delay=delay, numerics=numerics)
    loop, (law,), (delay,) = plan.loop, plan.laws, plan.delays
    tf, dt, n_steps, method, weight_step = plan.tf, plan.dt, plan.n_steps, plan.method, \
        plan.weight_step
    gamma = law.gain
    t0 = time.perf_counter()
    backend = resolve_backend(plan.backend)
    h = build_loop(loop, law, dt, n_steps, delay=delay, method=method, extended=extended,
                   weight_step=weight_step)
    if backend == "compiled":  # compiling or loading the library counts as building

        batch_stepper(h.stepper, 1)
    build_s = time.perf_counter() - t0
    y0 = initial_state(loop, h, x0, xm0)
    R = stage_command(loop, h, dt, command)
    t1 = time.perf_counter()
    out, cp = run_horizon(h, y0, R, gamma, law.parameter, backend=backend)
    run_s = time.perf_counter() - t1
    res = make_result(out, loop, h, R[:loop.n_command, :n_steps + 1], law=law, delay=delay,
                      dt=dt, tf=tf, method=method, build_s=build_s, run_s=run_s,
                      meta={"backend": backend}, weight_step=weight_step)
    return with_resume(res, Resume(cp, out, command, extended, weight_step, backend))


def with_resume(res: SimulationResult, rec: Resume) -> SimulationResult:
    """``res`` able to be continued, unless it was cut at a divergence (nothing to continue).

    Parameters
    ----------
    res : SimulationResult
        A finished run.
    rec : Resume
        Where it stopped.

    Returns
    -------
    SimulationResult
    """
    return res if not res.stable else replace(res, resume=rec)


def resumable(res: SimulationResult) -> tuple[Resume, AdaptiveLoop]:
    """``res``'s checkpoint and loop, or a clear error when it cannot be continued.

    Parameters
    ----------
    res : SimulationResult
        A run.

    Returns
    -------
    (Resume, AdaptiveLoop)

    Raises
    ------
    OcModInputError
        It diverged, or keeps no checkpoint.
    """
    rec, loop = res.resume, res.loop
    if rec is None or loop is None:
        why = (f"it diverged at {res.diverged_at:g} s" if not res.stable else
               "it keeps no checkpoint (loaded from a file, or a batch run whose buffers "
               "were shared)")
        raise OcModInputError("res", f"cannot be continued: {why}")
    return rec, loop


def extension(res: SimulationResult, tf: float, commands: dict | None = None
              ) -> tuple[Horizon, np.ndarray, int]:
    """What continuing ``res`` to ``tf`` needs: the longer run's horizon, its stage command
    and the number of steps already run (checks included).

    Parameters
    ----------
    res : SimulationResult
        A run that can be continued (``res.resume`` set).
    tf : float
        The new horizon, s, past ``res.tf``.
    commands : dict, optional
        Stage commands already evaluated, reused and filled in (runs continued together
        share theirs).

    Returns
    -------
    (Horizon, numpy.ndarray, int)
    """
    rec, loop = resumable(res)
    tf = check_positive("tf", tf)
    n_steps = n_steps_of(tf, res.dt)
    done = rec.checkpoint.n_run
    if n_steps + 1 <= done:
        raise OcModInputError("tf", f"must be past the run's horizon {res.tf:g} s, got {tf:g}")
    h = build_loop(loop, res.law, res.dt, n_steps, delay=res.delay, method=res.method,
                   extended=rec.extended, weight_step=rec.weight_step)
    key = (id(rec.command), res.dt, n_steps, h.stages)
    R = None if commands is None else commands.get(key)
    if R is None:
        R = stage_command(loop, h, res.dt, rec.command)
        if commands is not None:
            commands[key] = R
    return h, R, done


def extend(res: SimulationResult, tf: float) -> SimulationResult:
    """Continue a run to a longer horizon: the result a single run to ``tf`` gives, bit for
    bit, without simulating ``[0, res.tf]`` again.

    Parameters
    ----------
    res : SimulationResult
        A run from :func:`simulate` (or :func:`oc_mod.simulate_batch` without
        ``summarize``) that did not diverge.
    tf : float
        The new horizon, s, past ``res.tf`` (a whole number of steps).

    Returns
    -------
    SimulationResult

    Raises
    ------
    OcModInputError
        ``res`` cannot be continued (it diverged, or keeps no checkpoint), or ``tf`` is not
        past its horizon.
    """
    h, R, done = extension(res, tf)
    rec, loop = resumable(res)
    t1 = time.perf_counter()
    more, cp = run_horizon(h, None, R[:, done:], res.law.gain, res.law.parameter,
                           backend=rec.backend, start=rec.checkpoint)
    run_s = time.perf_counter() - t1
    out = np.hstack([rec.out, more])
    new = make_result(out, loop, h, R[:loop.n_command], law=res.law, delay=res.delay,
                      dt=res.dt, tf=float(tf), method=res.method, build_s=0.0,
                      run_s=res.run_s + run_s, meta=dict(res.meta), weight_step=rec.weight_step)
    return with_resume(new, replace(rec, checkpoint=cp, out=out))
