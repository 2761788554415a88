"""The delay-margin search, apart from what is simulated: bracket by doubling, bisect to
a resolution (:mod:`oc_mod.analysis.search`), one search at a time or many in lock-step
batches. The probes that judge a delay are in :mod:`oc_mod.analysis.delay_margin`."""

from __future__ import annotations

from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass

from oc_mod.analysis.search import Bracket, bracket_bisect, drive
from oc_mod.analysis.stability import Verdict
from oc_mod.validation import check_positive

__all__ = ["TDMResult", "delay_margin", "delay_search", "lockstep_delay_margins"]


@dataclass(frozen=True)
class TDMResult:
    """A delay margin found by simulation.

    Attributes
    ----------
    tdm_s : float
        Largest delay found stable, s (the lower end of the final bracket).
    upper_s : float
        Smallest delay found unstable (``inf`` if none up to ``tau_max``).
    resolution : float
        Bisection resolution, s.
    evaluations : int
        Simulations run.
    verdict_at_upper : str
        Why the run at ``upper_s`` was judged unstable.
    limited_by : str
        ``"loop"``, or ``"integrator"`` when the verdict at ``upper_s`` stayed near the
        step's stability bound at the smallest step tried.
    stiffness : float
        The largest stiffness ratio of the runs of the search.
    """

    tdm_s: float
    upper_s: float
    resolution: float
    evaluations: int
    verdict_at_upper: str = ""
    limited_by: str = "loop"
    stiffness: float = 0.0


def delay_search(*, resolution: float = 1e-3, tau_max: float = 2.0, tau_start: float = 0.02
                 ) -> Generator[float, Verdict, TDMResult]:
    """The margin search as a generator: it yields each delay to try, is sent the verdict,
    and returns the :class:`TDMResult`. No delay first, then doubling from ``tau_start``,
    then bisection.

    Parameters
    ----------
    resolution, tau_max, tau_start : float, optional
        As for :func:`delay_margin`.

    Returns
    -------
    generator
    """
    resolution = check_positive("resolution", resolution)
    tau_max = check_positive("tau_max", tau_max)
    check_positive("tau_start", tau_start)
    return _verdicts(bracket_bisect(0.0, tau_start, tau_max, grow=lambda t: 2 * t,
                                    mid=lambda a, b: 0.5 * (a + b),
                                    converged=lambda a, b: b - a <= resolution), resolution)


def _verdicts(search: Generator, resolution: float) -> Generator[float, Verdict, TDMResult]:
    tau = next(search)
    seen: dict[float, Verdict] = {}
    try:
        while True:
            v = yield tau
            seen[tau] = v
            tau = search.send((v.stable, v.reason))
    except StopIteration as stop:
        b: Bracket = stop.value
        lo = 0.0 if b.lo is None else b.lo
        at = seen.get(b.hi)
        return TDMResult(lo, 0.0 if b.lo is None else b.hi, resolution, b.evaluations, b.why,
                         at.limited_by if at is not None else "loop",
                         max((getattr(v, "stiffness", 0.0) for v in seen.values()),
                             default=0.0))


def delay_margin(probe: Callable[[float], Verdict], *, resolution: float = 1e-3,
                 tau_max: float = 2.0, tau_start: float = 0.02) -> TDMResult:
    """Bracket and bisect the largest stable delay.

    Parameters
    ----------
    probe : callable
        ``probe(tau) -> Verdict``; one simulation.
    resolution : float, optional
        Width of the final bracket, s.
    tau_max : float, optional
        Largest delay tried; the margin is reported as ``>= tau_max`` beyond.
    tau_start : float, optional
        First delay of the doubling bracket search.

    Returns
    -------
    TDMResult
    """
    search = delay_search(resolution=resolution, tau_max=tau_max, tau_start=tau_start)
    return drive(search, probe)  # type: ignore[arg-type]


def lockstep_delay_margins(searches: Sequence[Generator[float, Verdict, TDMResult]],
                           probe_many: Callable[[list[int], list[float]], list[Verdict]],
                           on_done: Callable[[int], None] | None = None) -> list[TDMResult]:
    """Advance several :func:`delay_search` searches together, one batch per round.

    Each search sees the verdicts it would see on its own: the margins equal those of
    :func:`delay_margin`.

    Parameters
    ----------
    searches : sequence of generator
        From :func:`delay_search`.
    probe_many : callable
        ``probe_many(ids, taus) -> verdicts``: judge search ``ids[i]`` at ``taus[i]``.
    on_done : callable, optional
        Called with a search's index when it finishes (a progress bar).

    Returns
    -------
    list of TDMResult
        In the order of ``searches``.
    """
    pending = {i: next(s) for i, s in enumerate(searches)}
    done: dict[int, TDMResult] = {}
    while pending:
        ids = list(pending)
        verdicts = probe_many(ids, [pending[i] for i in ids])
        for i, v in zip(ids, verdicts, strict=True):
            try:
                pending[i] = searches[i].send(v)
            except StopIteration as stop:
                done[i] = stop.value
                del pending[i]
                if on_done is not None:
                    on_done(i)
    return [done[i] for i in range(len(searches))]
