"""The delay-margin search, apart from what is simulated: bracket by doubling, bisect to
a resolution (:mod:`oc_mod.analysis.search`), one search at a time or many in lock-step
batches. The probes that judge a delay are in :mod:`oc_mod.analysis.delay_margin`."""

from __future__ import annotations

import math
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field

from oc_mod.analysis.search import Bracket, bracket_bisect, drive
from oc_mod.analysis.stability import Verdict
from oc_mod.validation import check_positive

__all__ = ["STATUSES", "InStep", "TDMResult", "confirm_search", "converge_in_step",
           "delay_search", "lockstep_delay_margins", "search_margin"]


#: What a margin search ended in.
STATUSES = ("margin", "stable up to the cap", "unstable without delay", "undecided")


@dataclass(frozen=True)
class TDMResult:
    """A delay margin found by simulation, with the evidence at the bracket's two ends.

    Attributes
    ----------
    tdm_s : float or None
        The margin: the largest delay found stable, s (the lower end of the final
        bracket). ``None`` unless ``status`` is ``"margin"`` (a loop that fails without
        any delay is ``"unstable without delay"``): no number is passed off as a margin.
    upper_s : float
        Smallest delay found unstable (``inf`` if none up to ``tau_max``; the undecided
        delay when ``status`` is ``"undecided"``).
    resolution : float
        Bisection resolution, s.
    evaluations : int
        Delays judged.
    verdict_at_upper : str
        Why the run at ``upper_s`` was judged unstable (or undecided).
    limited_by : str
        ``"loop"``, or ``"integrator"`` when the verdict at ``upper_s`` (or, for a search
        that reached its cap, at ``lower_s``) stands on a run near or past its step's
        stability bound.
    stiffness : float
        The stiffness ratio of the run whose verdict stands at ``upper_s`` (at ``lower_s``
        when no delay failed).
    status : str
        One of :data:`STATUSES`.
    lower_s : float
        The largest delay found stable (``tau_max`` for ``"stable up to the cap"``; ``None``
        when none was).
    at_lower, at_upper : Verdict or None
        The verdicts at ``lower_s`` and ``upper_s`` (their rates, windows and horizons).
    """

    tdm_s: float | None
    upper_s: float
    resolution: float
    evaluations: int
    verdict_at_upper: str = ""
    limited_by: str = "loop"
    stiffness: float = 0.0
    status: str = "margin"
    lower_s: float | None = None
    # evidence, not identity (its rates may be NaN, which never compares equal)
    at_lower: Verdict | None = field(default=None, compare=False)
    at_upper: Verdict | None = field(default=None, compare=False)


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


def _limited_by(v: Verdict | None) -> str:
    if v is None:
        return "loop"
    if v.limited_by == "integrator" or v.past_bound:
        return "integrator"
    return "loop"


def _verdicts(search: Generator[float, tuple[bool, str], Bracket], resolution: float
              ) -> Generator[float, Verdict, TDMResult]:
    tau = next(search)
    seen: dict[float, Verdict] = {}
    try:
        while True:
            v = yield tau
            seen[tau] = v
            if v.stable is None:  # the evidence cannot decide: no margin is claimed
                search.close()
                stable = [t for t, w in seen.items() if w.stable]
                lo = max(stable) if stable else None
                return TDMResult(None, tau, resolution, len(seen), v.reason, _limited_by(v),
                                 v.stiffness, "undecided", lo,
                                 None if lo is None else seen.get(lo), v)
            tau = search.send((v.stable, v.reason))
    except StopIteration as stop:
        b: Bracket = stop.value
        lo = b.lo
        at_lo, at_hi = None if lo is None else seen.get(lo), seen.get(b.hi)
        if not math.isfinite(b.hi):  # the cap: stable up to it, which is not a margin
            return TDMResult(None, b.hi, resolution, b.evaluations, "", _limited_by(at_lo),
                             at_lo.stiffness if at_lo else 0.0, "stable up to the cap", lo,
                             at_lo, None)
        if lo is None:  # it fails without any delay: no margin at all, not a margin of 0
            return TDMResult(None, b.hi, resolution, b.evaluations, b.why, _limited_by(at_hi),
                             at_hi.stiffness if at_hi else 0.0, "unstable without delay",
                             None, None, at_hi)
        return TDMResult(lo, b.hi, resolution, b.evaluations, b.why,
                         _limited_by(at_hi), at_hi.stiffness if at_hi else 0.0, "margin", lo,
                         at_lo, at_hi)


def confirm_search(prev: TDMResult, *, resolution: float = 1e-3, tau_max: float = 2.0,
                   tau_start: float = 0.02) -> Generator[float, Verdict, TDMResult]:
    """The search at a smaller step, continued from ``prev``'s answer: its bracket's ends
    judged again (the upper first); where both verdicts hold, the same bracket (two runs);
    where one changed, a walk away from it by doubling strides and a bisection of the new
    bracket; where the evidence cannot decide, the whole search (:func:`delay_search`).

    Parameters
    ----------
    prev : TDMResult
        The answer at the larger step (an undecided one is searched for again whole).
    resolution, tau_max, tau_start : float, optional
        As for :func:`delay_search`.

    Returns
    -------
    generator
    """
    full = delay_search(resolution=resolution, tau_max=tau_max, tau_start=tau_start)
    return _confirmed(prev, full, resolution, tau_max)


def _confirmed(prev: TDMResult, full: Generator[float, Verdict, TDMResult],
               resolution: float, tau_max: float = 2.0
               ) -> Generator[float, Verdict, TDMResult]:
    if prev.status == "margin" and prev.lower_s is not None:
        v_hi = yield prev.upper_s  # first: it usually fails early, and a pass ends the check
        if v_hi.stable is None:
            return (yield from full)
        if v_hi.stable:  # the margin moved up with the step: search up from there
            return (yield from _walk(prev.upper_s, v_hi, +1, resolution, tau_max))
        v_lo = yield prev.lower_s
        if v_lo.stable is None:
            return (yield from full)
        if not v_lo.stable:  # moved down
            return (yield from _walk(prev.lower_s, v_lo, -1, resolution, tau_max))
        return TDMResult(prev.lower_s, prev.upper_s, resolution, 2, v_hi.reason,
                         _limited_by(v_hi), v_hi.stiffness, "margin", prev.lower_s, v_lo, v_hi)
    if prev.status == "unstable without delay":
        v = yield 0.0
        if v.stable is False:
            return TDMResult(None, 0.0, resolution, 1, v.reason, _limited_by(v), v.stiffness,
                             "unstable without delay", None, None, v)
    elif prev.status == "stable up to the cap" and prev.lower_s is not None:
        v = yield prev.lower_s
        if v.stable:
            return TDMResult(None, float("inf"), resolution, 1, "", _limited_by(v),
                             v.stiffness, "stable up to the cap", prev.lower_s, v, None)
    return (yield from full)


def _walk(start: float, v_start: Verdict, direction: int, resolution: float, tau_max: float
          ) -> Generator[float, Verdict, TDMResult]:
    """From a delay whose verdict changed with the step, step away from it (doubling the
    stride) until the verdict flips, then bisect: the new bracket near the old one."""
    n, stride = 0, 2 * resolution
    if direction > 0:
        a, va, b, vb = start, v_start, start, None
        while True:
            if a >= tau_max:  # stable up to the cap
                return TDMResult(None, float("inf"), resolution, n, "", _limited_by(va),
                                 va.stiffness, "stable up to the cap", a, va, None)
            b = min(a + stride, tau_max)
            v = yield b
            n += 1
            if v.stable is None:
                return _undecided(b, v, a, va, resolution, n)
            if not v.stable:
                vb = v
                break
            a, va, stride = b, v, 2 * stride
    else:
        a, va, b, vb = start, None, start, v_start
        while True:
            a = max(b - stride, 0.0)
            v = yield a
            n += 1
            if v.stable is None:
                return _undecided(a, v, None, None, resolution, n)
            if v.stable:
                va = v
                break
            if a == 0.0:
                return TDMResult(None, 0.0, resolution, n, v.reason, _limited_by(v),
                                 v.stiffness, "unstable without delay", None, None, v)
            b, vb, stride = a, v, 2 * stride
    while b - a > resolution:
        m = 0.5 * (a + b)
        if not a < m < b:
            break
        v = yield m
        n += 1
        if v.stable is None:
            return _undecided(m, v, a, va, resolution, n)
        if v.stable:
            a, va = m, v
        else:
            b, vb = m, v
    assert va is not None and vb is not None
    return TDMResult(a, b, resolution, n, vb.reason, _limited_by(vb), vb.stiffness, "margin",
                     a, va, vb)


def _undecided(tau: float, v: Verdict, lo: float | None, v_lo: Verdict | None,
               resolution: float, n: int) -> TDMResult:
    return TDMResult(None, tau, resolution, n, v.reason, _limited_by(v), v.stiffness,
                     "undecided", lo, v_lo, v)


def search_margin(probe: Callable[[float], Verdict], *, resolution: float = 1e-3,
                 tau_max: float = 2.0, tau_start: float = 0.02) -> TDMResult:
    """Bracket and bisect the largest stable delay that ``probe`` finds (any probe: the
    loop-and-law form is :func:`oc_mod.analysis.delay_margin.delay_margin`).

    Parameters
    ----------
    probe : callable
        ``probe(tau) -> Verdict``; one simulation.
    resolution : float, optional
        Width of the final bracket, s.
    tau_max : float, optional
        Largest delay tried; a loop stable up to it is reported as ``"stable up to the
        cap"`` with no margin.
    tau_start : float, optional
        First delay of the doubling bracket search.

    Returns
    -------
    TDMResult
    """
    search = delay_search(resolution=resolution, tau_max=tau_max, tau_start=tau_start)
    return drive(search, probe)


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


@dataclass(frozen=True)
class InStep:
    """A search's answer checked at half its step (:func:`converge_in_step`).

    Attributes
    ----------
    result : TDMResult
        The answer reported: the coarsest that held at half its step; ``"undecided"``
        (``tdm_s`` None) when none did down to the finest step tried.
    dt : float
        The step ``result`` was found at, s.
    half : TDMResult or None
        The answer at half that step (None: not checked, ``result`` being undecided).
    converged : bool or None
        Whether the answer held at half its step (None: not checked).
    steps : tuple of (float, TDMResult)
        Every step tried and its answer, coarsest first.
    """

    result: TDMResult
    dt: float
    half: TDMResult | None
    converged: bool | None
    steps: tuple[tuple[float, TDMResult], ...]


def _agree(a: TDMResult, b: TDMResult) -> bool:
    if a.status != b.status:
        return False
    if a.status != "margin" or a.tdm_s is None or b.tdm_s is None:
        return True
    return abs(a.tdm_s - b.tdm_s) <= max(a.resolution, b.resolution) * (1 + 1e-9)


def converge_in_step(first: Sequence[TDMResult], dt: float,
                     confirm_many: Callable[[list[int], list[TDMResult], float],
                                            list[TDMResult]],
                     *, halvings: int = 3) -> list[InStep]:
    """Check each answer at half its step, refining where it moved by more than its
    resolution, down to ``dt / 2**halvings``.

    Parameters
    ----------
    first : sequence of TDMResult
        The answers at ``dt``.
    dt : float
        Their step, s.
    confirm_many : callable
        ``confirm_many(ids, previous, h)``: the answers of searches ``ids`` at step ``h``
        continued from ``previous`` (:func:`confirm_search`), in that order.
    halvings : int, optional
        The most halvings of the step.

    Returns
    -------
    list of InStep
        In the order of ``first``.
    """
    chains: list[list[tuple[float, TDMResult]]] = [[(dt, r)] for r in first]
    done: dict[int, InStep] = {i: InStep(r, dt, None, None, ((dt, r),))
                               for i, r in enumerate(first) if r.status == "undecided"}
    h = dt
    for _ in range(halvings):
        open_ = [i for i in range(len(first)) if i not in done]
        if not open_:
            break
        h /= 2
        for i, r in zip(open_, confirm_many(open_, [chains[i][-1][1] for i in open_], h),
                        strict=True):
            (h0, prev) = chains[i][-1]
            chains[i].append((h, r))
            if _agree(prev, r):
                done[i] = InStep(prev, h0, r, True, tuple(chains[i]))
    for i in range(len(first)):
        if i not in done:  # moved at every halving: no answer is claimed
            h_last, last = chains[i][-1]
            moved = TDMResult(None, last.upper_s, last.resolution,
                              sum(r.evaluations for _, r in chains[i]),
                              f"not converged in the step: {_moves(chains[i])}",
                              last.limited_by, last.stiffness, "undecided", last.lower_s,
                              last.at_lower, last.at_upper)
            done[i] = InStep(moved, h_last, last, False, tuple(chains[i]))
    return [done[i] for i in range(len(first))]


def _moves(chain: list[tuple[float, TDMResult]]) -> str:
    return ", ".join(f"{r.tdm_s:.4g} s at dt {h:g}" if r.tdm_s is not None else
                     f"{r.status} at dt {h:g}" for h, r in chain)
