"""The adaptive-gain limit: the largest ``Gamma`` a law takes on a loop at a step, by a
stated criterion.

The paper's "numerical stability limit" of a gain depends on the integrator and its step,
which the paper does not give (PAPER_NOTES); every figure here names both, and the
criterion. A run at a gain **passes**

* ``criterion="stability"``: when the loop is stable without delay, judged as a delay
  margin judges each delay (:class:`oc_mod.analysis.stability.OscillationCriterion` on the
  margin scenario: the command, then a quiet tail, extended while undecided): it decays,
  and does not diverge, grow or hold a sustained oscillation;
* ``criterion="oscillation"``: when, over the loop's nominal run (Section IV's 40 s
  manoeuvre for the GTM), it does not diverge and is free of high-frequency oscillation:
  the RMS of the tracking error (the loop's tracking channels) above ``hf_factor`` times
  the reference model's fastest mode (``max |eig(A_m)|``; 5 x 2 rad/s = 10 rad/s on the
  GTM; 4th-order Butterworth high-pass, zero phase) is at most ``hf_ratio`` (0.25) of the
  RMS of the references. This is a handling-quality threshold, not a loss of stability:
  a loop past it may still be stable.

Measured on the GTM at dt = 0.005 s (RK4), the high-frequency share: MRAC 0.034 at
``Gamma = 20``, 0.094 at 40, 0.22 at 50, 0.50 at 60, 1.5 at 200; eps1 (``mu = 0.1``) 0.12 at
50, 1.1 at 200, 3.1 at 800; OCM (``nu = 0.1``) 0.052 at 60, rising to 0.15 near 400 and
falling again to 0.049 at 2580 and 0.026 at 5000 before RK4 itself goes unstable near
6000; sigma (``sigma = 0.1``) about 0.011 throughout. The limit is bracketed by doubling
from ``gamma_start`` and bisected in ``log Gamma`` (:mod:`oc_mod.analysis.search`); it is
the largest passing gain found, confirmed from below (the test need not be monotone in
``Gamma``; the search reports the first transition it brackets).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from oc_mod.analysis.delay_margin import LoopProbe
from oc_mod.analysis.gain_criterion import CRITERIA, GainCriterion, hf_oscillation_ratio
from oc_mod.analysis.rows import OneRow
from oc_mod.analysis.search import bracket_bisect, drive
from oc_mod.analysis.stability import Verdict, evidence_fields
from oc_mod.errors import OcModInputError
from oc_mod.laws import Law, as_law
from oc_mod.numerics import Numerics, as_numerics
from oc_mod.sim.backends.compiled import resolve_backend
from oc_mod.sim.plan import default_backend
from oc_mod.sim.run import check_loop, simulate
from oc_mod.sim.stiffness import HALVINGS, confirm
from oc_mod.validation import check_positive

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["CRITERIA", "GAIN_LIMIT_CAP", "PER_OCTAVE", "GainCriterion", "GainLimit",
           "gain_limit", "gain_limit_row", "hf_oscillation_ratio"]

#: How far a gain limit's stability run is extended while its verdict is undecided, as a
#: multiple of the scenario's horizon (a margin's runs stop at the scenario's ``cap``):
#: transient growth that turns into decay within it is stability.
GAIN_LIMIT_CAP = 10.0
#: The gains below a gain limit that must pass too: this many per doubling, from the first
#: gain tried up to the answer.
PER_OCTAVE = 4


@dataclass(frozen=True)
class GainLimit(OneRow):
    """Result of :func:`gain_limit`.

    Attributes
    ----------
    law : Law
        The law searched (its parameter used; its own ``gamma`` is not).
    dt : float
        Step, s.
    method : str
        Integrator.
    gamma_max : float or None
        Largest passing gain, every gain tried below it passing too; ``None`` when no gain
        up to ``searched_up_to`` failed (no limit found) or none passed.
    gamma_fail : float
        Smallest failing gain found (``inf`` if none).
    reason : str
        Why ``gamma_fail`` failed.
    evaluations : int
        Simulations run (confirmations at smaller steps included).
    backend : str
        Where they ran (``vm`` or ``compiled``).
    weight_step : str
        How the weights were stepped.
    limited_by : str
        ``"loop"``, or ``"integrator"`` when the verdict at ``gamma_fail`` (at
        ``gamma_max`` when nothing failed) stands on a run near or past its step's
        stability bound.
    stiffness : float
        The stiffness ratio of that run.
    searched_up_to : float
        The cap of the search.
    criterion : str
        ``"stability"`` or ``"oscillation"``.
    half_step : GainLimit or None
        The answer at half the step (its two ends judged again there; searched again
        where one moved).
    step_converged : bool or None
        Whether the answer held at half its step (``False``: it moved at every halving
        tried, and ``status`` is ``"undecided"``; ``None``: not checked).
    steps : tuple of (float, float or None, str)
        Each step tried, its ``gamma_max`` and status, coarsest first.
    status : str
        ``"limit"``, ``"none up to the cap"``, ``"unstable at every gain tried"`` (the
        lowest gain tried failed: ``gamma_max`` is ``None``, not 0) or ``"undecided"`` (a
        gain whose run the evidence could not judge: ``gamma_fail`` is that gain, and no
        limit is claimed).
    """

    law: Law
    dt: float
    method: str
    gamma_max: float | None
    gamma_fail: float
    reason: str
    evaluations: int
    backend: str = "vm"
    weight_step: str = "exact"
    limited_by: str = "loop"
    stiffness: float = 0.0
    searched_up_to: float = math.inf
    criterion: str = "oscillation"
    status: str = "limit"
    # evidence, not identity (its rates may be NaN, which never compares equal)
    at_lower: Verdict | None = field(default=None, compare=False)
    at_upper: Verdict | None = field(default=None, compare=False)
    half_step: GainLimit | None = field(default=None, compare=False)
    step_converged: bool | None = None
    steps: tuple = ()

    def to_dict(self) -> dict[str, Any]:
        """The limit as a JSON row (:func:`gain_limit_row`).

        Returns
        -------
        dict
        """
        return gain_limit_row(self)


class _UndecidedError(Exception):
    def __init__(self, gamma: float) -> None:
        self.gamma = gamma


@dataclass
class _Run:
    law: Law
    numerics: Numerics  # dt and backend resolved
    criterion: GainCriterion
    loop: AdaptiveLoop
    tf: float
    cutoff: float
    runs: int = 0
    verdicts: dict = field(default_factory=dict)

    def at(self, gamma: float, dt: float) -> Verdict:
        self.runs += 1
        law = self.law.with_gamma(gamma)
        if self.criterion.kind == "stability":  # growth may turn into decay late
            return LoopProbe(self.loop, law, numerics=self.numerics.with_(dt=dt),
                             cap=GAIN_LIMIT_CAP).run_at(0.0, dt)
        res = simulate(self.loop, law, tf=self.tf, numerics=self.numerics.with_(dt=dt))
        ratio = res.stiffness if res.stiffness_before is None else res.stiffness_before
        facts: dict[str, Any] = {"stiffness": ratio, "bound": res.stiffness_bound,
                                 "dt": dt, "horizon": self.tf}  # before a blow-up, not at it
        if not res.stable:
            return Verdict(False, math.nan, f"diverged at {res.diverged_at:g} s "
                           f"({res.divergence_reason})", **facts)
        ratio = hf_oscillation_ratio(res, self.cutoff)
        if ratio > self.criterion.hf_ratio:
            return Verdict(False, math.nan, f"high-frequency oscillation (ratio {ratio:.3g})",
                           **facts)
        return Verdict(True, math.nan, f"ratio {ratio:.3g}", **facts)

    def __call__(self, gamma: float) -> tuple[bool, str]:
        v = self.verdicts.get(gamma)
        if v is None:
            v = self.verdicts[gamma] = confirm(lambda h: self.at(gamma, h),
                                               self.numerics.step(self.loop.dt))  # resolved
        if v.stable is None:
            raise _UndecidedError(gamma)
        return v.stable, v.reason + (f" (at dt {v.dt:g})" if v.dt != self.numerics.dt else "")


def gain_limit(loop: AdaptiveLoop, law: Law, *, numerics: Numerics | None = None,
               criterion: GainCriterion | str | None = None, gamma_start: float = 1.0,
               gamma_cap: float = 1e7, rel_resolution: float = 0.01, tf: float | None = None,
               confirm_points: int = 6) -> GainLimit:
    """Largest ``Gamma`` for which ``law`` passes :class:`GainCriterion` on ``loop``.

    The answer holds at half its step: its two ends are judged again at half the step, and
    where one moved the search is run again there, down to ``dt / 2**HALVINGS``; the
    coarsest answer that held is reported (its ``dt``), or none (``"undecided"``).

    The limit is bracketed by doubling and bisected in ``log Gamma``; a failure near the
    step's stability bound is confirmed at smaller steps before it counts
    (:func:`oc_mod.sim.stiffness.confirm`). The answer is then confirmed from below: every
    gain of a grid of :data:`PER_OCTAVE` per doubling from ``gamma_start`` and
    ``confirm_points`` gains log-spaced over ``[gamma_max / 2, gamma_max)`` must pass too;
    the lowest failure among them restarts the bisection below it, so the answer is the
    first loss from below, never a passing point above a failing band. Under
    ``"stability"`` a run is extended while undecided up to :data:`GAIN_LIMIT_CAP` times
    the scenario's horizon: transient growth that turns into decay is stability.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law
        The law with its own parameter, e.g. ``OCM(nu=0.1)``; its ``gamma`` is searched
        for, not used.
    numerics : Numerics, optional
        Step (the loop's by default), method, weight step, and where the runs run
        (compiled C, one library for every gain, when a compiler is present, by default).
    criterion : GainCriterion or {"stability", "oscillation"}, optional
        The pass/fail test, or its kind with the loop's ``robustness.hf_factor`` and
        ``hf_ratio`` (``"stability"`` by default, as on the command line).
    gamma_start : float, optional
        First gain tried (must pass).
    gamma_cap : float, optional
        Largest gain tried; no failure up to it gives ``gamma_max = None``.
    rel_resolution : float, optional
        Final ``gamma_fail / gamma_max - 1``.
    tf : float, optional
        Horizon of each run (the loop's by default).
    confirm_points : int, optional
        Gains below the answer that must pass too.

    Returns
    -------
    GainLimit

    Examples
    --------
    >>> import oc_mod
    >>> g = oc_mod.gain_limit(oc_mod.scalar_loop(), oc_mod.MRAC(), criterion="stability",
    ...                       gamma_cap=100.0)
    >>> g.status
    'none up to the cap'
    """

    loop = check_loop(loop)
    law = as_law(law)
    if not law.adapts:
        raise OcModInputError("law", f"must adapt a gain (MRAC, SigmaMod, EpsMod, OCM), got "
                              f"{law!r}")
    rb = loop.robustness
    if criterion is None or isinstance(criterion, str):  # a kind, at the loop's thresholds
        criterion = GainCriterion(rb.hf_factor, rb.hf_ratio,
                                  *(() if criterion is None else (criterion,)))
    check_positive("rel_resolution", rel_resolution)
    check_positive("gamma_start", gamma_start)
    check_positive("gamma_cap", gamma_cap)
    nm = as_numerics(numerics)
    tf = loop.tf if tf is None else tf
    at = functools.partial(_search_at, loop, law, criterion=criterion, gamma_start=gamma_start,
                           gamma_cap=gamma_cap, rel_resolution=rel_resolution, tf=tf,
                           confirm_points=confirm_points)
    dt = nm.step(loop.dt)
    first = at(nm.with_(dt=dt))
    steps = [(dt, first)]
    for _ in range(HALVINGS):  # the answer must hold at half its step
        if first.status == "undecided":
            return first
        h0, prev = steps[-1]
        h = h0 / 2
        nxt = prev if _ends_hold(prev, loop, law, nm.with_(dt=h), criterion, tf) else \
            at(nm.with_(dt=h))
        steps.append((h, nxt))
        if _agree(prev, nxt, rel_resolution):
            return replace(prev, half_step=nxt, step_converged=True, steps=tuple(
                (a, r.gamma_max, r.status) for a, r in steps))
        if prev.limited_by == nxt.limited_by == "integrator":
            break  # the integrator's limit at both steps, and it moved: no finer step helps
    last = steps[-1][1]
    tried = tuple((a, r.gamma_max, r.status) for a, r in steps)
    return replace(last, gamma_max=None, status="undecided", half_step=last,
                   step_converged=False, steps=tried, reason="not converged in the step: "
                   + ", ".join(f"{g:.4g} at dt {a:g}" if g is not None else f"{st} at dt {a:g}"
                               for a, g, st in tried))


def _agree(a: GainLimit, b: GainLimit, rel: float) -> bool:
    if a.status != b.status:
        return False
    if a.gamma_max is None or b.gamma_max is None:
        return True
    return abs(b.gamma_max / a.gamma_max - 1) <= rel * (1 + 1e-9)


def _ends_hold(g: GainLimit, loop: AdaptiveLoop, law: Law, nm: Numerics,
               criterion: GainCriterion, tf: float) -> bool:
    """Whether the verdicts at ``g``'s two ends hold at ``nm``'s step (two runs)."""
    cutoff = criterion.hf_factor * float(np.max(np.abs(np.linalg.eigvals(loop.reference.Am))))
    run = _Run(law, nm.with_(backend=g.backend if g.backend != "batch" else "compiled"),
               criterion, loop, tf, cutoff)
    ends = [(g.gamma_max, True)] if g.gamma_max is not None else []
    if g.status in ("limit", "unstable at every gain tried"):
        ends.append((g.gamma_fail, False))
    try:
        return all(run(gamma)[0] is want for gamma, want in ends)
    except _UndecidedError:
        return False


def _search_at(loop: AdaptiveLoop, law: Law, nm: Numerics, *, criterion: GainCriterion,
               gamma_start: float, gamma_cap: float, rel_resolution: float, tf: float,
               confirm_points: int) -> GainLimit:
    """The search at ``nm``'s step (see :func:`gain_limit`)."""
    dt = nm.step(loop.dt)
    b = resolve_backend(nm.backend_or(default_backend(batch=True)))
    method, weight_step = nm.method, nm.weight_step
    cutoff = criterion.hf_factor * float(np.max(np.abs(np.linalg.eigvals(loop.reference.Am))))
    run = _Run(law, nm.with_(dt=dt, backend=b), criterion, loop,
               tf, cutoff)
    lo, hi = gamma_start, 2 * gamma_start
    cap = gamma_cap
    try:
        while True:
            search = bracket_bisect(lo, min(hi, cap), cap, grow=lambda g: 2 * g,
                                    mid=lambda a, c: math.sqrt(a * c),
                                    converged=lambda a, c: c / a - 1 <= rel_resolution)
            r = drive(search, run)
            if r.lo is None or not math.isfinite(r.hi):
                break
            # every gain below the answer on a grid of PER_OCTAVE a doubling from
            # gamma_start, and the confirm_points just below it, from the lowest up: the
            # limit is the first loss of the criterion from below, not a transition that
            # doubling happened to bracket above a band that fails (MRAC on the GTM)
            grid = gamma_start * 2.0 ** (np.arange(1, PER_OCTAVE * math.log2(
                r.lo / gamma_start) + 1e-9) / PER_OCTAVE)
            near = r.lo * 2.0 ** (-np.arange(1, confirm_points + 1) / confirm_points)
            below = sorted(g for g in {*grid.tolist(), *near.tolist()}
                           if gamma_start <= g < r.lo and g not in run.verdicts)
            failed = next((g for g in below if not run(g)[0]), None)
            if failed is None:
                break
            # a failure below the answer: the limit is below it
            passed = [g for g, v in run.verdicts.items() if v.stable and g < failed]
            lo, cap = (max(passed) if passed else gamma_start), failed
            hi = math.sqrt(lo * cap)
            if cap / lo - 1 <= rel_resolution:
                r = type(r)(lo, cap, r.evaluations, run.verdicts[failed].reason)
                break
    except _UndecidedError as und:
        v = run.verdicts[und.gamma]
        passed = [g for g, w in run.verdicts.items() if w.stable and g < und.gamma]
        return GainLimit(law, dt, method, None, und.gamma, v.evidence(), run.runs, b,
                         weight_step, _limited_by(v), v.stiffness, gamma_cap,
                         criterion.kind, "undecided",
                         run.verdicts[max(passed)] if passed else None, v)
    none_found = r.lo is not None and not math.isfinite(r.hi)
    at = run.verdicts.get(r.lo if none_found else r.hi)
    # failing at the lowest gain tried is no limit at all, not a limit of 0
    status = ("none up to the cap" if none_found else
              "unstable at every gain tried" if r.lo is None else "limit")
    return GainLimit(law, dt, method, None if none_found else r.lo,
                     r.hi, r.why, run.runs, b, weight_step, _limited_by(at),
                     at.stiffness if at is not None else 0.0, gamma_cap, criterion.kind,
                     status, None if r.lo is None else run.verdicts.get(r.lo),
                     run.verdicts.get(r.hi))


def _limited_by(v: Verdict | None) -> str:
    """``integrator`` when the verdict's run came near (a failure) or past its bound."""
    if v is None:
        return "loop"
    return "integrator" if v.limited_by == "integrator" or v.past_bound else "loop"


def gain_limit_row(g: GainLimit) -> dict[str, Any]:
    """A :class:`GainLimit` as a table row (its criterion and evidence included).

    Parameters
    ----------
    g : GainLimit
        The limit.

    Returns
    -------
    dict
    """
    fields = g.law.fields()
    del fields["gamma"]  # searched for, not given: gamma_max
    ev = evidence_fields(g.at_lower, g.at_upper)  # the evidence a margin row carries
    said_lo, said_hi = ev.pop("said_at_lower"), ev.pop("said_at_upper")
    fail = g.gamma_fail if math.isfinite(g.gamma_fail) else None
    meaning = {
        "limit": f"passes at Gamma = {g.gamma_max or 0:.4g} ({said_lo}); fails at "
                 f"{g.gamma_fail:.4g} ({said_hi})",
        "none up to the cap": f"passes at every gain tried up to {g.searched_up_to:.4g} "
                              f"({said_lo})",
        "unstable at every gain tried": f"fails already at the lowest gain tried, "
                                        f"{g.gamma_fail:.4g} ({said_hi})",
    }.get(g.status, f"undecided at Gamma = {g.gamma_fail:.4g} ({said_hi})")
    row = {**fields, "criterion": g.criterion, "status": g.status,
           "gamma_max": g.gamma_max, "gamma_fail": fail,
           "reason": g.reason or None, "limited_by": g.limited_by,
           "stiffness_ratio": g.stiffness, "searched_up_to": g.searched_up_to,
           "evaluations": g.evaluations, "dt": g.dt, "method": g.method,
           "weight_step": g.weight_step, "backend": g.backend, **ev, "meaning": meaning,
           "gamma_max_half_step": g.half_step.gamma_max if g.half_step else None,
           "step_converged": g.step_converged,
           "steps_tried": [list(t) for t in g.steps] or None}
    # a number not measured is None (NaN never compares equal, and JSON has none)
    return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in row.items()}
