"""Time-delay margins by simulation (the paper's Fig. 16 method), for any loop.

A :class:`~oc_mod.analysis.probe.LoopProbe` runs the loop's robustness scenario at a delay
and judges its quiet tail, extending the run while the verdict is undecided; the margin is
bracketed by doubling and bisected to a stated resolution (:mod:`oc_mod.analysis.search`),
and each row carries the evidence at the bracket's two ends (:func:`tdm_task`). A search
that meets an undecided delay, or reaches its cap, claims no margin. Many searches advance
together in lock-step batches (:func:`lockstep_delay_margins`). Exact and linear-theory
margins: :mod:`oc_mod.analysis.lti`; a check against longer runs:
:mod:`oc_mod.analysis.margin_check`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from oc_mod.analysis.delay_search import (
    TDMResult,
    delay_margin,
    delay_search,
    lockstep_delay_margins,
)
from oc_mod.analysis.probe import LoopProbe, QuietAfter, margin_command, saturated
from oc_mod.analysis.stability import Verdict
from oc_mod.analysis.sweep import run_sweep
from oc_mod.errors import OcModInputError
from oc_mod.laws import KINDS, law_fields, make_law
from oc_mod.sim.backends.compiled import resolve_backend
from oc_mod.validation import check_positive

__all__ = ["LoopProbe", "QuietAfter", "TDMTask", "margin_command", "saturated", "tdm_curve",
           "tdm_task"]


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
        ``loop``, ``law``, ``gamma``, the law's parameter by name (``nu``...),
        ``status`` (``margin``, ``stable up to the cap`` or ``undecided``), ``tdm_s``
        (``None`` unless a margin), ``lower_s``, ``upper_s``, ``resolution_s``,
        ``evaluations``; the evidence ``verdict_at_lower`` / ``_upper``, ``rate_at_...``,
        ``horizon_at_...``, ``amplitude_at_upper``, ``frequency_at_upper``,
        ``rate_tolerance``; ``limited_by`` (``loop`` or ``integrator``) and
        ``stiffness_ratio`` of the verdict that stands; ``scenario`` (how the command was
        chosen), ``weight_step``, ``dt``, ``backend`` (where the simulations ran). A value
        not measured is ``None``.
    """
    backend = resolve_backend(task.backend)
    probe = task.probe(backend)
    r = delay_margin(probe, resolution=task.resolution, tau_max=task.tau_max)
    return _tdm_row(task, r, backend, probe)


def _tdm_row(task: TDMTask, r: TDMResult, backend: str, probe: LoopProbe
             ) -> dict[str, object]:
    row: dict[str, object] = {"loop": probe.loop.name,
                              **law_fields(task.law, task.gamma, task.k)}
    lo, hi = r.at_lower, r.at_upper
    row.update(status=r.status, tdm_s=r.tdm_s, lower_s=r.lower_s, upper_s=r.upper_s,
               resolution_s=r.resolution, evaluations=r.evaluations,
               verdict_at_lower=lo.reason if lo else None,
               rate_at_lower=lo.growth_rate if lo else None,
               horizon_at_lower=lo.horizon if lo else None,
               verdict_at_upper=r.verdict_at_upper or None,
               rate_at_upper=hi.growth_rate if hi else None,
               horizon_at_upper=hi.horizon if hi else None,
               amplitude_at_upper=hi.amplitude if hi and not hi.stable else None,
               frequency_at_upper=hi.frequency if hi and not hi.stable else None,
               rate_tolerance=(hi or lo).tolerance if (hi or lo) else None,
               limited_by=r.limited_by, stiffness_ratio=r.stiffness,
               scenario=probe.command[1], weight_step=task.weight_step,
               dt=probe.scenario[0], backend=backend)
    # a number that was not measured is None (NaN never compares equal, and JSON has none)
    return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in row.items()}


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


    if tasks[0].backend == "vm" or resolve_backend(tasks[0].backend) != "compiled":
        return run_sweep(tdm_task, tasks, executor="serial", progress=progress,
                         desc=f"TDM {tasks[0].law}")
    probes = [t.probe("compiled") for t in tasks]
    searches = [delay_search(resolution=t.resolution, tau_max=t.tau_max) for t in tasks]

    # one width for every round: as few lanes as the searches fill (a narrower library
    # compiles sooner), and one library for the curve
    width = min(8, 1 << (len(tasks) - 1).bit_length())

    def probe_many(ids: list[int], taus: list[float]) -> list[Verdict]:
        return probes[0].many([probes[i].law for i in ids], taus, threads=threads,
                              width=width)

    with tqdm(total=len(tasks), desc=f"TDM {tasks[0].law} (lock-step)",
              disable=None if progress else True, leave=False) as bar:
        results = lockstep_delay_margins(searches, probe_many, on_done=lambda _: bar.update())
    return [_tdm_row(t, r, "batch", p) for t, r, p in zip(tasks, results, probes, strict=True)]

