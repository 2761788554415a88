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
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TypeAlias

from oc_mod._progress import progress_bar
from oc_mod.analysis.delay_search import (
    InStep,
    TDMResult,
    confirm_search,
    converge_in_step,
    delay_search,
    lockstep_delay_margins,
)
from oc_mod.analysis.probe import LoopProbe, QuietAfter, margin_command, saturated
from oc_mod.analysis.rows import OneRow, Rows
from oc_mod.analysis.stability import Verdict, evidence_fields
from oc_mod.analysis.sweep import run_sweep
from oc_mod.errors import OcModInputError
from oc_mod.laws import Law, as_law
from oc_mod.numerics import Numerics, as_numerics
from oc_mod.sim.backends.compiled import resolve_backend
from oc_mod.sim.plan import check_loop, default_backend
from oc_mod.validation import check_positive

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["FIG16_GAMMA", "RESOLUTION", "TAU_MAX", "LoopProbe", "Margin", "QuietAfter",
           "TDMTask", "delay_margin", "margin_command", "saturated", "tdm_curve", "tdm_task"]

#: The bisection's resolution, s, where none is given.
RESOLUTION = 1e-3
#: The largest delay tried, s, where none is given.
TAU_MAX = 2.0
#: Fig. 16's adaptive gain: a margin curve's where none is given (the command line's).
FIG16_GAMMA = 60.0


@dataclass(frozen=True)
class TDMTask:
    """One delay margin to find by simulation (a picklable unit of a sweep).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law
        The law and its gains (not :class:`~oc_mod.laws.FastLimit`).
    numerics : Numerics, optional
        Step (the loop's robustness scenario's by default), method, weight step and
        backend (see :class:`LoopProbe`).
    resolution : float, optional
        Bisection resolution, s (:data:`RESOLUTION`).
    tau_max : float, optional
        Largest delay tried, s (:data:`TAU_MAX`).
    tf : float or None
        Horizon (the scenario's by default).
    """

    loop: AdaptiveLoop
    law: Law
    numerics: Numerics = field(default_factory=Numerics)
    resolution: float = RESOLUTION
    tau_max: float = TAU_MAX
    tf: float | None = None

    def __post_init__(self) -> None:
        check_loop(self.loop)
        law = as_law(self.law)
        if law.is_limit:
            raise OcModInputError("law", f"the {law.title}'s margin is the linear theory's "
                                  "(fast_limit_margin), not a search by simulation")
        object.__setattr__(self, "law", law)
        nm = as_numerics(self.numerics)
        backend = nm.backend_or(default_backend(batch=True))  # many runs: sim.plan's rule
        object.__setattr__(self, "numerics", nm.with_(backend=backend))
        check_positive("resolution", self.resolution)
        check_positive("tau_max", self.tau_max)
        if self.resolution < 1e-12 * max(1.0, self.tau_max):  # double precision's spacing
            raise OcModInputError("resolution", f"{self.resolution:g} s is below what a delay "
                                  f"up to tau_max = {self.tau_max:g} s resolves in double "
                                  "precision (1e-12 of it)")

    @property
    def backend(self) -> str:
        """Where the runs run (``auto`` unless the numerics say)."""
        return self.numerics.backend_or(default_backend(batch=True))

    def probe(self, backend: str | None = None, dt: float | None = None) -> LoopProbe:
        """The probe of this task (``backend`` and ``dt`` instead of the task's)."""
        nm = self.numerics if backend is None else self.numerics.with_(backend=backend)
        return LoopProbe(self.loop, self.law, numerics=nm if dt is None else nm.with_(dt=dt),
                         tf=self.tf)


@dataclass(frozen=True)
class Margin(OneRow):
    """A delay margin of a loop under a law, with its evidence (:func:`delay_margin`).

    Attributes
    ----------
    loop : str
        The loop's name.
    law : Law
        The law and its gains.
    result : TDMResult
        The search's answer: ``status``, ``tdm_s`` (None unless a margin), the bracket
        and the verdicts at its two ends.
    scenario : str
        How the margin runs' command was chosen.
    dt : float
        Step of the runs, s.
    weight_step, backend : str
        How the weights were stepped and where the runs ran.
    loop_delay_s : float
        The loop's own delay, s: every run carried it, and ``tdm_s`` is the delay tolerated
        beyond it.
    in_step : InStep or None
        The answer checked at half its step (:func:`~oc_mod.analysis.delay_search.
        converge_in_step`): ``dt`` is the step of the answer reported.
    """

    loop: str
    law: Law
    result: TDMResult
    scenario: str
    dt: float
    weight_step: str
    backend: str
    loop_delay_s: float = 0.0
    in_step: InStep | None = field(default=None, compare=False)

    @property
    def tdm_s(self) -> float | None:
        """The margin, s (None unless ``status`` is ``"margin"``)."""
        return self.result.tdm_s

    @property
    def status(self) -> str:
        """``"margin"``, ``"stable up to the cap"`` or ``"undecided"``."""
        return self.result.status

    def to_dict(self) -> dict[str, Any]:
        """The JSON row (:func:`tdm_task`): the law's fields, the answer and its evidence.

        Returns
        -------
        dict
        """
        r = self.result
        row: dict[str, Any] = {"loop": self.loop, **self.law.fields(),
                               "loop_delay_s": self.loop_delay_s}
        lo, hi = r.at_lower, r.at_upper
        ev = evidence_fields(lo, hi)
        said_lo, said_hi = ev.pop("said_at_lower"), ev.pop("said_at_upper")
        row.update(status=r.status, tdm_s=r.tdm_s, lower_s=r.lower_s, upper_s=r.upper_s,
                   resolution_s=r.resolution, evaluations=r.evaluations, **ev)
        row["verdict_at_upper"] = r.verdict_at_upper or None
        row.update(rate_tolerance=next((v.tolerance for v in (hi, lo) if v), None),
                   limited_by=r.limited_by, stiffness_ratio=r.stiffness,
                   scenario=self.scenario, weight_step=self.weight_step, dt=self.dt,
                   backend=self.backend,
                   meaning=_meaning(r, self.loop_delay_s, said_lo, said_hi))
        st = self.in_step  # the answer at half its step
        row.update(tdm_half_step_s=st.half.tdm_s if st and st.half else None,
                   step_converged=st.converged if st else None,
                   steps_tried=[[h, a.tdm_s, a.status] for h, a in st.steps] if st else None)
        # a number not measured is None (NaN never compares equal, and JSON has none)
        return {k: None if isinstance(v, float) and math.isnan(v) else v
                for k, v in row.items()}


def _meaning(r: TDMResult, own: float, said_lo: str | None, said_hi: str | None) -> str:
    """What a margin row's verdicts say, with the horizons they were decided on."""
    lo = f"{r.lower_s:g} s beyond the loop's own {own:g} s" if r.lower_s is not None else ""
    if r.status == "margin":
        return f"stable with {lo} ({said_lo}); not with {r.upper_s:g} s ({said_hi})"
    if r.status == "unstable without delay":
        return f"unstable without delay ({said_hi})"
    if r.status == "stable up to the cap":
        return f"stable with every delay up to {lo} ({said_lo})"
    return f"undecided at {r.upper_s:g} s ({said_hi})" + (
        f"; stable with {lo} ({said_lo})" if lo else "")


def delay_margin(loop: AdaptiveLoop, law: Law | None, *, numerics: Numerics | None = None,
                 resolution: float | None = RESOLUTION, tau_max: float | None = TAU_MAX,
                 tf: float | None = None) -> Margin:
    """The delay margin of ``loop`` under ``law`` by simulation, with its evidence.

    :func:`tdm_curve` takes the same arguments (and the law parameter's values).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law or None
        The law and its gains (None: the baseline).
    numerics : Numerics, optional
        Step (the loop's robustness scenario's by default), method, weight step, and where
        the runs run (compiled C when a compiler is present, by default).
    resolution : float, optional
        Bisection resolution, s (None: :data:`RESOLUTION`).
    tau_max : float, optional
        Largest delay tried, s: a loop stable up to it gets no margin
        (``"stable up to the cap"``; None: :data:`TAU_MAX`).
    tf : float, optional
        Horizon of each run (the scenario's by default).

    Returns
    -------
    Margin

    Examples
    --------
    >>> import oc_mod
    >>> m = oc_mod.delay_margin(oc_mod.scalar_loop(), oc_mod.OCM(100.0, 0.5), resolution=0.01)
    >>> m.status, round(m.tdm_s, 2)
    ('margin', 0.31)
    """
    return _margin(TDMTask(loop, as_law(law), numerics=as_numerics(numerics),
                           resolution=RESOLUTION if resolution is None else resolution,
                           tau_max=TAU_MAX if tau_max is None else tau_max, tf=tf))


def _margin(task: TDMTask) -> Margin:
    backend = resolve_backend(task.backend)
    (step,), (probe,) = _searched([task], backend, lockstep=False)
    return _wrap(task, step, backend, probe)


#: Judges search ``ids[i]`` at delay ``taus[i]``: ``(ids, taus) -> verdicts``.
Evaluator: TypeAlias = Callable[[list[int], list[float]], list[Verdict]]


def _searched(tasks: list[TDMTask], backend: str, *, lockstep: bool, threads: int | None = None,
              width: int = 8, on_done: Callable[[int], None] | None = None
              ) -> tuple[list[InStep], list[LoopProbe]]:
    """The margin search of every task, and its answer checked at half the step: the one
    search, whatever judges its delays (one run after another, or lock-step batches of
    every search's next delay)."""

    def evaluator(probes: list[LoopProbe]) -> Evaluator:
        if lockstep:  # one batch of every search's next delay
            return lambda ids, taus: probes[0].many([probes[i].law for i in ids], taus,
                                                    workers=threads, width=width)
        return lambda ids, taus: [probes[i](t) for i, t in zip(ids, taus, strict=True)]

    probes = [t.probe(backend) for t in tasks]
    searches = [delay_search(resolution=t.resolution, tau_max=t.tau_max) for t in tasks]
    first = lockstep_delay_margins(searches, evaluator(probes), on_done=on_done)

    def again(ids: list[int], prev: list[TDMResult], h: float) -> list[TDMResult]:
        # the same searches continued at half the step
        at_h = [tasks[i].probe(backend, dt=h) for i in ids]
        return lockstep_delay_margins(
            [confirm_search(p, resolution=tasks[i].resolution, tau_max=tasks[i].tau_max)
             for i, p in zip(ids, prev, strict=True)], evaluator(at_h))

    return converge_in_step(first, probes[0].scenario[0], again), probes


def _wrap(task: TDMTask, step: InStep, backend: str, probe: LoopProbe) -> Margin:
    return Margin(probe.loop.name, task.law, step.result, probe.command[1], step.dt,
                  probe.numerics.weight_step, backend, loop_delay_s=probe.loop.delay,
                  in_step=step)


def tdm_task(task: TDMTask) -> dict[str, Any]:
    """Find one delay margin; the row of a Fig. 16 table (:meth:`Margin.to_dict`).

    Parameters
    ----------
    task : TDMTask
        What to find.

    Returns
    -------
    dict
        ``loop``, ``law``, ``gamma``, the law's parameter by name (``nu``...),
        ``loop_delay_s`` (the loop's own delay, which every run carries: ``tdm_s`` is
        the delay tolerated beyond it), ``status`` (``margin``, ``stable up to the cap``
        or ``undecided``), ``tdm_s`` (``None`` unless a margin), ``lower_s``,
        ``upper_s``, ``resolution_s``, ``evaluations``; the evidence ``verdict_at_lower``
        / ``_upper``, ``rate_at_...``,
        ``horizon_at_...``, ``amplitude_at_upper``, ``frequency_at_upper``,
        ``rate_tolerance``; ``limited_by`` (``loop`` or ``integrator``) and
        ``stiffness_ratio`` of the verdict that stands; ``scenario`` (how the command was
        chosen), ``weight_step``, ``dt``, ``backend`` (where the simulations ran). A value
        not measured is ``None``.
    """
    return _margin(task).to_dict()


def tdm_curve(loop: AdaptiveLoop, law: Law, values: Sequence[float] | None = None, *,
              numerics: Numerics | None = None, resolution: float | None = RESOLUTION,
              tau_max: float | None = TAU_MAX, tf: float | None = None,
              executor: Executor | str = "process", workers: int | None = None,
              progress: bool = True) -> Rows:
    """Delay margin against the law's parameter (Fig. 16 for OCM), in parallel.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law
        The law and its gains, e.g. ``OCM(gamma=2580)``.
    values : sequence of float, optional
        Values of the law's own parameter (``nu`` for OCM), one margin each; omitted (or
        a law without a parameter): the one margin of ``law`` as given.
    numerics : Numerics, optional
        Step, method, weight step and backend, as for :func:`delay_margin`.
    resolution : float, optional
        Bisection resolution, s (None: :data:`RESOLUTION`).
    tau_max : float, optional
        Largest delay tried, s (None: :data:`TAU_MAX`).
    tf : float, optional
        Horizon of each run (the scenario's by default).
    executor : Executor, "process", "serial" or "lockstep", optional
        See :func:`oc_mod.analysis.sweep.run_sweep`. ``"lockstep"``: every value's search
        advanced together in this process, each round's runs one
        :func:`oc_mod.simulate_batch` on ``workers`` threads (the margins equal the other
        executors'; without a C compiler it runs serially on the virtual machine).
    workers : int, optional
        Process-pool size (threads for ``"lockstep"``).
    progress : bool, optional
        Progress bar.

    Returns
    -------
    Rows
        One :meth:`Margin.to_dict` row per value (a list of dicts).

    Examples
    --------
    >>> import oc_mod
    >>> rows = oc_mod.tdm_curve(oc_mod.scalar_loop(), oc_mod.OCM(100.0), [0.5, 1.0],
    ...                         resolution=0.01, executor="serial", progress=False)
    >>> [r["status"] for r in rows]
    ['margin', 'margin']
    """
    law = as_law(law)
    laws = [law] if values is None or law.parameter_name is None else \
        [law.with_parameter(float(v)) for v in values]
    nm = as_numerics(numerics)
    resolution = RESOLUTION if resolution is None else resolution  # None: the defaults
    tau_max = TAU_MAX if tau_max is None else tau_max
    tasks = [TDMTask(loop, one, numerics=nm, resolution=resolution, tau_max=tau_max, tf=tf)
             for one in laws]
    if executor == "lockstep":
        return Rows(_tdm_lockstep(tasks, workers, progress))
    return Rows(run_sweep(tdm_task, tasks, executor=executor, workers=workers, progress=progress,
                     desc=f"TDM {law.name}"))


def _tdm_lockstep(tasks: list[TDMTask], threads: int | None, progress: bool
                  ) -> list[dict[str, Any]]:
    if tasks[0].backend == "vm" or resolve_backend(tasks[0].backend) != "compiled":
        return run_sweep(tdm_task, tasks, executor="serial", progress=progress,
                         desc=f"TDM {tasks[0].law.name}")
    # one width for every round: as few lanes as the searches fill (a narrower library
    # compiles sooner), and one library for the curve
    width = min(8, 1 << (len(tasks) - 1).bit_length())
    with progress_bar(len(tasks), f"TDM {tasks[0].law.name} (lock-step)", progress) as bar:
        steps, probes = _searched(tasks, "compiled", lockstep=True, threads=threads,
                                  width=width, on_done=lambda _: bar.update())
    return [_wrap(t, st, "batch", p).to_dict()
            for t, st, p in zip(tasks, steps, probes, strict=True)]

