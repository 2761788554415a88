"""Time-delay margins by simulation (the paper's Fig. 16 method), for any loop.

A :class:`LoopProbe` runs the loop's robustness scenario (``loop.robustness``: a command
that ends, a horizon, a step) at a delay and judges its quiet tail with
:class:`~oc_mod.analysis.stability.OscillationCriterion`; the margin is bracketed by
doubling and bisected to a stated resolution (:mod:`oc_mod.analysis.search`). Many
searches advance together in lock-step batches (:func:`lockstep_delay_margins`). Exact
and linear-theory margins: :mod:`oc_mod.analysis.lti`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from oc_mod.analysis.delay_search import (
    TDMResult,
    delay_margin,
    delay_search,
    lockstep_delay_margins,
)
from oc_mod.analysis.stability import OscillationCriterion, Verdict
from oc_mod.errors import OcModInputError
from oc_mod.laws import KINDS, AdaptiveLaw, make_law
from oc_mod.validation import check_positive

__all__ = ["LoopProbe", "TDMTask", "saturated", "tdm_curve", "tdm_task"]


def _backend(backend: str) -> str:
    from oc_mod.codegen.compiled import resolve_backend

    return resolve_backend(backend)


@dataclass(frozen=True)
class LoopProbe:
    """Run a loop's robustness scenario at a delay and judge its quiet tail (picklable).

    Parameters
    ----------
    loop : AdaptiveLoop or None
        The loop (the damaged GTM by default); ``loop.robustness`` sets the command,
        horizon, step and criterion.
    law : AdaptiveLaw or None
        The law (``None``: baseline).
    dt, tf : float, optional
        Step and horizon instead of the scenario's.
    backend : {"auto", "vm", "compiled"}
        ``auto``: compiled C when a compiler is present (one library per loop and law
        serves every delay and step of a search).
    weight_step : {"exact", "coupled"}
        How the weights are stepped (:func:`oc_mod.simulate`).
    """

    loop: object = None
    law: AdaptiveLaw | None = None
    dt: float | None = None
    tf: float | None = None
    backend: str = "auto"
    weight_step: str = "exact"

    def __post_init__(self) -> None:
        from oc_mod.sim.run import resolve_loop

        object.__setattr__(self, "loop", resolve_loop(self.loop))  # once, not per run

    def _loop(self) -> object:
        return self.loop

    @property
    def scenario(self) -> tuple[float, float, float]:
        """``(dt, tf, delay_max)`` of the runs."""
        loop = self._loop()
        rb = loop.robustness
        dt = self.dt or rb.dt or loop.dt
        tf = self.tf or rb.tf or loop.tf
        return dt, tf, rb.delay_max

    @property
    def criterion(self) -> OscillationCriterion:
        """The instability test of the scenario."""
        rb = self._loop().robustness
        return OscillationCriterion(tail=rb.tail, floor=rb.floor, detrend=rb.detrend,
                                    settle_ratio=rb.settle_ratio)

    def __call__(self, tau: float) -> Verdict:
        """Judge the run at delay ``tau``; a failure near the step's stability bound is
        confirmed at smaller steps first (:func:`oc_mod.sim.stiffness.confirm`)."""
        from oc_mod.sim.stiffness import confirm

        return confirm(lambda h: self.run_at(tau, h), self.scenario[0])

    def run_at(self, tau: float, dt: float) -> Verdict:
        """Judge one run at delay ``tau`` and step ``dt`` (no confirmation).

        Parameters
        ----------
        tau, dt : float
            Delay and step, s.

        Returns
        -------
        Verdict
        """
        from oc_mod.sim.run import simulate

        loop = self._loop()
        _, tf, _ = self.scenario
        res = simulate(loop, self.law, tf=tf, dt=dt, delay=tau,
                       command=loop.robustness.command, weight_step=self.weight_step,
                       backend=_backend(self.backend))
        return self.judge(res)

    def many(self, laws: Sequence[AdaptiveLaw | None], taus: Sequence[float], *,
             threads: int | None = None) -> list[Verdict]:
        """Judge run ``i`` under ``laws[i]`` at delay ``taus[i]``, lock-step batched.

        The runs go through one :func:`oc_mod.simulate_batch` (the library
        :meth:`__call__` uses, so each verdict is the one :meth:`__call__` gives).

        Parameters
        ----------
        laws : sequence of AdaptiveLaw or None
            One law per run.
        taus : sequence of float
            One delay per run, s.
        threads : int, optional
            Groups run at once (all CPUs by default).

        Returns
        -------
        list of Verdict
        """
        from oc_mod.sim.batch import simulate_batch

        loop = self._loop()
        dt, tf, _ = self.scenario
        verdicts: list[Verdict | None] = [None] * len(taus)
        batch = simulate_batch(loop, list(laws), tf=tf, dt=dt, delay=list(taus),
                               threads=threads, summarize=self.judge, backend="batch",
                               command=loop.robustness.command, weight_step=self.weight_step)
        for i, v in enumerate(batch):
            if not v.stable and v.near_bound:  # confirmed at smaller steps, one by one
                from oc_mod.sim.stiffness import HALVINGS, confirm

                one = replace(self, law=laws[i])
                v = confirm(lambda h, one=one, i=i: one.run_at(taus[i], h), dt / 2,
                            halvings=HALVINGS - 1)
            verdicts[i] = v
        for i, tau in enumerate(taus):
            if verdicts[i] is None:
                verdicts[i] = replace(self, law=laws[i])(tau)
        return verdicts  # type: ignore[return-value]

    def judge(self, res: object) -> Verdict:
        """The verdict on one result: tracking error on the quiet tail, saturation.

        Parameters
        ----------
        res : SimulationResult
            A run of the loop.

        Returns
        -------
        Verdict
        """
        loop = self._loop()
        err, _ = res.tracking_channels()
        v = self.criterion.assess(res.t, err, self.scenario[1], res.diverged_at,
                                  saturated(res, loop))
        return replace(v, stiffness=res.stiffness, bound=res.stiffness_bound, dt=res.dt)


def saturated(res: object, loop: object) -> np.ndarray | None:
    """Per sample: an input command at or beyond a position limit (``None``: no limits).

    Compared in the command channels' units (``u_c`` channels) with a 1e-9 tolerance.

    Parameters
    ----------
    res : SimulationResult
        The run.
    loop : AdaptiveLoop
        Its loop.

    Returns
    -------
    numpy.ndarray of bool or None
    """
    lo, hi = loop.bounds
    if not (np.any(np.isfinite(lo)) or np.any(np.isfinite(hi))):
        return None
    by_input = {c.index: c for c in loop.channels if c.source == "u_c"}
    sat = np.zeros(res.t.size, dtype=bool)
    for j in range(loop.p):
        c = by_input.get(j)
        if c is not None:
            cmd, l, h = res[c.name], c.convert(np.array(lo[j])), c.convert(np.array(hi[j]))
        else:
            cmd, l, h = res["u_c"][:, j], lo[j], hi[j]
        sat |= (cmd <= l + 1e-9) | (cmd >= h - 1e-9)
    return sat


@dataclass(frozen=True)
class TDMTask:
    """One delay margin to find by simulation (a picklable unit of a sweep).

    Parameters
    ----------
    law : str
        ``baseline``, ``mrac``, ``sigma``, ``emod`` or ``ocm``.
    gamma : float
        Adaptive gain.
    k : float
        The law's parameter (``nu``, ``mu`` or ``sigma``; 0 for MRAC and baseline).
    dt : float or None
        Step, s (the loop's robustness scenario by default).
    resolution : float
        Bisection resolution, s.
    tau_max : float
        Largest delay tried, s.
    loop : AdaptiveLoop or None
        The loop (the damaged GTM by default).
    tf : float or None
        Horizon (the scenario's by default).
    backend : {"auto", "vm", "compiled"}
        Where the simulations run (see :class:`LoopProbe`).
    weight_step : {"exact", "coupled"}
        How the weights are stepped (:func:`oc_mod.simulate`).
    """

    law: str
    gamma: float
    k: float = 0.0
    dt: float | None = None
    resolution: float = 1e-3
    tau_max: float = 2.0
    loop: object = None
    tf: float | None = None
    backend: str = "auto"
    weight_step: str = "exact"

    def __post_init__(self) -> None:
        if self.law not in KINDS or self.law == "fast_limit":
            raise OcModInputError("law", f"must be one of baseline, mrac, sigma, emod, ocm, got "
                                  f"{self.law!r}")
        check_positive("gamma", self.gamma, allow_zero=self.law == "baseline")
        if self.dt is not None:
            check_positive("dt", self.dt)
        check_positive("resolution", self.resolution)
        check_positive("tau_max", self.tau_max)
        if KINDS[self.law]:
            check_positive(KINDS[self.law], self.k)

    def probe(self, backend: str | None = None) -> LoopProbe:
        """The probe of this task."""
        law = make_law(self.law, self.gamma, self.k if KINDS[self.law] else None) \
            if self.law != "baseline" else None
        return LoopProbe(self.loop, law, dt=self.dt, tf=self.tf,
                         backend=backend or self.backend, weight_step=self.weight_step)


def tdm_task(task: TDMTask) -> dict[str, object]:
    """Find one delay margin; the row of a Fig. 16 table.

    Parameters
    ----------
    task : TDMTask
        What to find.

    Returns
    -------
    dict
        ``law``, ``gamma``, the law's parameter by name (``nu``...), ``tdm_s``,
        ``upper_s``, ``resolution_s``, ``evaluations``, ``verdict_at_upper``,
        ``limited_by`` (``loop`` or ``integrator``), ``stiffness_ratio`` (the largest of
        the search), ``weight_step``, ``dt``, ``backend`` (where the simulations ran).
    """
    from oc_mod.codegen.compiled import resolve_backend

    backend = resolve_backend(task.backend)
    probe = task.probe(backend)
    r = delay_margin(probe, resolution=task.resolution, tau_max=task.tau_max)
    return _tdm_row(task, r, backend, probe)


def _tdm_row(task: TDMTask, r: TDMResult, backend: str, probe: LoopProbe
             ) -> dict[str, object]:
    from oc_mod.vocabulary import law_fields

    row: dict[str, object] = {"loop": probe.loop.name,
                              **law_fields(task.law, task.gamma, task.k)}
    row.update(tdm_s=r.tdm_s, upper_s=r.upper_s, resolution_s=r.resolution,
               evaluations=r.evaluations, verdict_at_upper=r.verdict_at_upper,
               limited_by=r.limited_by, stiffness_ratio=r.stiffness,
               weight_step=task.weight_step, dt=probe.scenario[0], backend=backend)
    return row


def tdm_curve(law: str, gamma: float, values: list[float], *, loop: object = None,
              executor: object = "process", workers: int | None = None, progress: bool = True,
              **kw: object) -> list[dict[str, object]]:
    """Delay margin against the law's parameter (Fig. 16 for ``law="ocm"``), in parallel.

    Parameters
    ----------
    law : str
        The law.
    gamma : float
        Adaptive gain.
    values : list of float
        The law's parameter values (``nu`` for OCM); ignored for MRAC and the baseline.
    loop : AdaptiveLoop, optional
        The loop (the damaged GTM by default).
    executor : Executor, "process", "serial" or "lockstep", optional
        See :func:`oc_mod.analysis.sweep.run_sweep`. ``"lockstep"``: every value's search
        advanced together in this process, each round's runs one
        :func:`oc_mod.simulate_batch` on ``workers`` threads (the margins equal the other
        executors'; without a C compiler it runs serially on the virtual machine).
    workers : int, optional
        Process-pool size (threads for ``"lockstep"``).
    progress : bool, optional
        Progress bar.
    **kw
        Further :class:`TDMTask` fields (``dt``, ``resolution``, ``tau_max``, ``tf``).

    Returns
    -------
    list of dict
    """
    from oc_mod.analysis.sweep import run_sweep

    if law in KINDS and KINDS[law] is None:
        values = [0.0]
    tasks = [TDMTask(law, float(gamma), float(v), loop=loop, **kw)  # type: ignore[arg-type]
             for v in values]
    if executor == "lockstep":
        return _tdm_lockstep(tasks, workers, progress)
    return run_sweep(tdm_task, tasks, executor=executor, workers=workers, progress=progress,
                     desc=f"TDM {law}")


def _tdm_lockstep(tasks: list[TDMTask], threads: int | None, progress: bool
                  ) -> list[dict[str, object]]:
    from tqdm.auto import tqdm

    from oc_mod.analysis.sweep import run_sweep
    from oc_mod.codegen.compiled import resolve_backend

    if tasks[0].backend == "vm" or resolve_backend(tasks[0].backend) != "compiled":
        return run_sweep(tdm_task, tasks, executor="serial", progress=progress,
                         desc=f"TDM {tasks[0].law}")
    probes = [t.probe("compiled") for t in tasks]
    searches = [delay_search(resolution=t.resolution, tau_max=t.tau_max) for t in tasks]

    def probe_many(ids: list[int], taus: list[float]) -> list[Verdict]:
        return probes[0].many([probes[i].law for i in ids], taus, threads=threads)

    with tqdm(total=len(tasks), desc=f"TDM {tasks[0].law} (lock-step)", disable=not progress,
              leave=False) as bar:
        results = lockstep_delay_margins(searches, probe_many, on_done=lambda _: bar.update())
    return [_tdm_row(t, r, "batch", p) for t, r, p in zip(tasks, results, probes, strict=True)]

