"""``simulate_batch``: many runs of one loop in lock-step groups of compiled C.

Runs of one law kind share one step Function; :mod:`oc_mod.sim.backends.batch` compiles it once
per hash into a library advancing ``width`` runs per vector operation, each with its own
delay, gains and initial state, and ``workers`` groups run at once (the library releases
the GIL). Each run's result is what :func:`oc_mod.simulate` with ``backend="compiled"``
returns.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from oc_mod._progress import progress_bar
from oc_mod.errors import OcModInputError
from oc_mod.laws import Law
from oc_mod.limits import check_run_memory
from oc_mod.loops._inputs import CommandLike
from oc_mod.loops.functions import loop_functions
from oc_mod.numerics import Numerics
from oc_mod.sim.advance import Checkpoint
from oc_mod.sim.backends.batch import batch_stepper
from oc_mod.sim.backends.compiled import resolve_backend
from oc_mod.sim.build import build_loop, n_steps_of
from oc_mod.sim.integrate import carried_state
from oc_mod.sim.plan import per_run, plan_runs
from oc_mod.sim.result import SimulationResult
from oc_mod.sim.run import (
    Resume,
    extension,
    initial_state,
    make_result,
    resumable,
    simulate,
    stage_command,
    with_resume,
)

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop
    from oc_mod.sim.backends.batch import BatchStepper
    from oc_mod.sim.integrate import Horizon

__all__ = ["extend_batch", "simulate_batch"]

T = TypeVar("T")


def simulate_batch(
    loop: AdaptiveLoop,
    laws: Sequence[Law | None] = (),
    *,
    tf: float | None = None,
    delay: float | Sequence[float] | None = None,
    numerics: Numerics | None = None,
    x0: object = None,
    xm0: object = None,
    width: int = 8,
    workers: int | None = None,
    summarize: Callable[[SimulationResult], T] | None = None,
    progress: bool = False,
    command: CommandLike = None,
) -> list[Any]:
    """Simulate many runs of ``loop`` in lock-step groups of compiled C.

    Parameters
    ----------
    loop : AdaptiveLoop
        Shared by every run, with its command.
    laws : sequence of Law or None
        One law per run (laws may be mixed; ``None`` is the baseline).
    tf : float, optional
        Horizon, s (the loop's by default).
    delay : float or sequence of float, optional
        Input delay of every run, or one per run, s.
    numerics : Numerics, optional
        Step, method and weight step as for :func:`oc_mod.simulate`; ``backend``:
        ``compiled``, lock-step compiled C (a compiler is required); ``vm``, one
        :func:`oc_mod.simulate` per run on CasADi's virtual machine; ``auto`` (the
        default), compiled when a C compiler is present, else ``vm`` with one warning.
    x0 : array_like, optional
        Initial plant state, shared, or one row per run (the loop's by default).
    xm0 : array_like, optional
        Initial controller state, shared, or one row per run (the loop's by default).
    width : int, optional
        Runs per lock-step group (a power of two; 8 fills an AVX-512 register).
    workers : int, optional
        Groups run concurrently (threads: the library releases the GIL); the number of
        CPUs by default.
    summarize : callable, optional
        ``summarize(result)`` is returned instead of each result, computed in the worker
        thread as soon as its group is done; the signal buffers are then reused from group
        to group. What it returns must not keep views of the result's signals.
    progress : bool, optional
        A progress bar over the runs (tqdm).
    command : callable, optional
        A command instead of the loop's.

    Returns
    -------
    list of SimulationResult, or of what ``summarize`` returns
        In the order of ``laws``; ``meta["backend"]`` is ``"batch"``, ``run_s`` the
        group's wall time shared out over its runs.

    Examples
    --------
    >>> import oc_mod
    >>> runs = oc_mod.simulate_batch(oc_mod.scalar_loop(), [oc_mod.MRAC(g) for g in (5.0, 10.0)],
    ...                              tf=2.0, numerics=oc_mod.Numerics(backend="vm"))
    >>> [r.stable for r in runs]
    [True, True]
    """
    plan = plan_runs(loop, list(laws), tf=tf, delay=delay, numerics=numerics, batch=True)
    loop, runs, delays = plan.loop, list(plan.laws), list(plan.delays)
    n, nm, tf, dt, n_steps = len(runs), plan.numerics, plan.tf, plan.dt, plan.n_steps
    method, weight_step = plan.method, plan.weight_step
    x0s, xm0s = per_run("x0", x0, n, loop.n), per_run("xm0", xm0, n, loop.controller.n_state)

    for law in {r.key: r for r in runs}.values():  # the memory budget, before allocating
        fns = loop_functions(loop, law)
        check_run_memory(n_steps, fns.states["J"].stop, fns.out.size1_out(0), tf=tf, dt=dt,
                         delay_steps=math.ceil(max(delays) / dt))
    threads = _workers(workers)
    backend = "vm" if resolve_backend(plan.backend) == "vm" else "batch"
    bar = progress_bar(n, "runs", progress)
    try:
        if backend == "vm":
            out_vm: list[Any] = []
            for i, law in enumerate(runs):
                res = simulate(loop, law, tf=tf, delay=delays[i],
                               numerics=nm.with_(dt=dt, backend="vm"), x0=x0s[i],
                               xm0=xm0s[i], command=command)
                out_vm.append(res if summarize is None else summarize(res))
                bar.update()
            return out_vm
        return _run_batches(loop, runs, delays, x0s, xm0s, tf, dt, method, width,
                            threads, summarize, bar, command, weight_step)
    finally:
        bar.close()


def _run_batches(loop: AdaptiveLoop, runs: list[Law], delays: list[float],
                 x0s: list, xm0s: list, tf: float, dt: float, method: str,
                 width: int, threads: int,
                 summarize: Callable | None, bar: Any, command: CommandLike,
                 weight_step: str = "exact") -> list:
    """The lock-step part of :func:`simulate_batch` (inputs checked there)."""

    n_steps = n_steps_of(tf, dt)
    by_kind: dict[tuple, list[int]] = {}
    for i, law in enumerate(runs):  # one step Function per law key (class, projection bound)
        by_kind.setdefault(law.key, []).append(i)
    jobs = []
    for idx in by_kind.values():
        t0 = time.perf_counter()
        hs = [build_loop(loop, runs[idx[0]], dt, n_steps, delay=delays[i], method=method,
                         weight_step=weight_step) for i in idx]
        h = hs[0]  # every run of the kind shares its stepper; the delay is per run
        stepper = batch_stepper(h.stepper, width)
        build_s = time.perf_counter() - t0
        R_all = stage_command(loop, h, dt, command)
        S = np.stack([carried_state(hj, initial_state(loop, h, x0s[i], xm0s[i], i),
                                    runs[i].gain, runs[i].parameter)
                      for hj, i in zip(hs, idx, strict=True)],
                     axis=1)
        taps = [hj.taps[1:] for hj in hs]
        jobs.append(_Group(idx, S, taps, [None] * len(idx), [None] * len(idx), R_all, 0,
                           stepper, h, build_s))
    return _run_groups(jobs, len(runs), loop, [(law, delays[i], tf)
                                              for i, law in enumerate(runs)],
                       dt, method, width, threads, summarize, bar, command, weight_step)


@dataclass
class _Group:
    """Runs of one kind sharing a step library and a command: the lock-step unit."""

    idx: list[int]  # the runs' positions in the answer
    S: np.ndarray  # carried states, a column per run
    taps: list  # each run's delay taps
    history: list  # each run's delay history (None: a fresh run)
    before: list  # each run's signals so far (None: a fresh run)
    R_all: np.ndarray  # stage command of the whole horizon
    done: int  # steps already run
    stepper: BatchStepper
    h: Horizon
    build_s: float


def _run_groups(groups: list[_Group], n: int, loop: AdaptiveLoop, runs: list[tuple],
                dt: float, method: str, width: int, threads: int, summarize: Callable | None,
                bar: Any, command: CommandLike, weight_step: str) -> list:
    """Advance every group in lock-step lanes of ``width``, ``threads`` at a time; each run's
    result (continued ones with their earlier signals in front)."""
    from concurrent.futures import ThreadPoolExecutor

    results: list = [None] * n
    local = threading.local()  # each worker thread's reused signal buffer (summarize)
    lock = threading.Lock()
    jobs = []
    for g in groups:
        R = np.ascontiguousarray(g.R_all[:, g.done:].T)
        r = g.R_all[:loop.n_command]
        t_all = dt * np.arange(g.R_all.shape[1])
        t_all.setflags(write=False)  # shared by every result of the group
        for j in range(0, len(g.idx), width):
            jobs.append((g, slice(j, j + width), R, r, t_all))

    def advance(job: tuple) -> None:
        g, lanes, R, r, t_all = job
        members = g.idx[lanes]
        cols = g.S[:, lanes]
        pad = np.repeat(cols[:, :1], width - cols.shape[1], axis=1)  # discarded lanes
        stepper = g.stepper
        fresh = g.before[lanes][0] is None
        buf = None
        if summarize is not None and fresh:
            buf = getattr(local, "out", None)
            if buf is None or buf.shape != (width, stepper.n_out, R.shape[0]):
                buf = local.out = np.empty((width, stepper.n_out, R.shape[0]))
        t1 = time.perf_counter()
        ran = stepper.run(np.hstack([cols, pad]), R, out=buf, taps=g.taps[lanes],
                          history=g.history[lanes])
        wall = time.perf_counter() - t1
        for lane, i in enumerate(members):
            law_i, delay, tf = runs[i]
            before = g.before[lanes][lane]
            out = ran.out[lane] if before is None else np.hstack([before, ran.out[lane]])
            peak, total = ran.peak[lane], ran.total[lane]
            if before is not None:  # the stats of the earlier part join the new part's
                peak = np.fmax(peak, np.nanmax(np.abs(before), axis=1, initial=0.0))
                total = total + before.sum(axis=1)
            res = make_result(
                out, loop, g.h, r, law=law_i, delay=delay, dt=dt,
                tf=tf, method=method, build_s=g.build_s, run_s=wall / len(members),
                meta={"backend": "batch", "width": width},
                peak=peak, total=total, t=t_all, weight_step=weight_step)
            if summarize is None:  # keeps its own signals: it can be continued
                cp = Checkpoint(ran.state[:, lane].copy(), ran.history[lane],
                                g.done + R.shape[0])
                res = with_resume(res, Resume(cp, out, command, False, weight_step,
                                              "compiled"))
            results[i] = res if summarize is None else summarize(res)
        with lock:
            bar.update(len(members))

    if threads == 1 or len(jobs) == 1:
        for job in jobs:
            advance(job)
    else:
        with ThreadPoolExecutor(max_workers=min(threads, len(jobs))) as pool:
            list(pool.map(advance, jobs))  # list(): re-raises a worker's exception
    return results


def _workers(workers: int | None) -> int:
    n = (os.cpu_count() or 1) if workers is None else int(workers)
    if n < 1:
        raise OcModInputError("workers", f"must be at least 1, got {workers}")
    return n


def extend_batch(results: Sequence[SimulationResult], tf: float, *, width: int = 8,
                 workers: int | None = None, summarize: Callable[[SimulationResult], T] | None
                 = None) -> list[Any]:
    """Continue many runs to a longer horizon in lock-step groups of compiled C: what
    :func:`oc_mod.sim.run.extend` gives each, without simulating their past again.

    Parameters
    ----------
    results : sequence of SimulationResult
        Runs of one loop that can be continued (from :func:`simulate_batch` without
        ``summarize``, or :func:`oc_mod.simulate`), each to the same ``tf``.
    tf : float
        The new horizon, s.
    width : int, optional
        Runs per lock-step group (a power of two).
    workers : int, optional
        Groups run concurrently; the number of CPUs by default.
    summarize : callable, optional
        As for :func:`simulate_batch` (the continued results then keep no checkpoint).

    Returns
    -------
    list of SimulationResult, or of what ``summarize`` returns
        In the order of ``results``.

    Raises
    ------
    OcModInputError
        A result cannot be continued, or the results are of different loops.
    """
    results = list(results)
    if not results:
        raise OcModInputError("results", "give at least one run")
    recs = [resumable(r) for r in results]  # a clear error first for one that cannot go on
    loop = recs[0][1]
    if any(r.loop is not loop for r in results):
        raise OcModInputError("results", "must all be runs of one loop")
    threads = _workers(workers)
    shared: dict = {}
    plans = [extension(r, tf, shared) for r in results]
    groups: dict[tuple, _Group] = {}
    for i, (res, (h, R_all, done), (rec, _)) in enumerate(zip(results, plans, recs,
                                                              strict=True)):
        key = (res.law.key, res.dt, res.method, rec.weight_step, rec.extended, done,
               id(rec.command), h.stepper.step.name())
        g = groups.get(key)
        if g is None:
            t0 = time.perf_counter()
            g = groups[key] = _Group([], np.zeros((h.stepper.n_carried, 0)), [], [], [], R_all,
                                     done, batch_stepper(h.stepper, width), h,
                                     time.perf_counter() - t0)
        g.idx.append(i)
        g.S = np.hstack([g.S, rec.checkpoint.state[:, None]])
        g.taps.append(h.taps[1:])
        g.history.append(rec.checkpoint.history)
        g.before.append(rec.out)
    first = results[0]
    commands = {id(rec.command): rec.command for rec, _ in recs}
    if len(commands) > 1:
        raise OcModInputError("results", "must all share one command")
    weight_steps = {rec.weight_step for rec, _ in recs}
    if len(weight_steps) > 1 or len({r.dt for r in results}) > 1 \
            or len({r.method for r in results}) > 1:
        raise OcModInputError("results", "must share one step, method and weight step")
    runs = [(r.law, r.delay, float(tf)) for r in results]
    bar = progress_bar(len(results), enabled=False)
    try:
        return _run_groups(list(groups.values()), len(results), loop, runs, first.dt,
                           first.method, width, threads, summarize, bar,
                           recs[0][0].command, recs[0][0].weight_step)
    finally:
        bar.close()
