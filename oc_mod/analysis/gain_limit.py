"""The adaptive-gain limit: the largest ``Gamma`` a law takes on a loop at a step.

The paper's "numerical stability limit" of a gain depends on the integrator and its step,
which the paper does not give (PAPER_NOTES); every figure here names both. A run at a
gain **passes** when, over the loop's nominal run (Section IV's 40 s manoeuvre for the
GTM),

1. it does not diverge, and
2. it is free of high-frequency oscillation: the RMS of the tracking error (the loop's
   tracking channels) above ``hf_factor`` times the reference model's fastest mode
   (``max |eig(A_m)|``; 5 x 2 rad/s = 10 rad/s on the GTM; 4th-order Butterworth
   high-pass, zero phase) is at most ``hf_ratio`` (0.25) of the RMS of the references.

Measured on the GTM at dt = 0.005 s (RK4): MRAC 0.034 at ``Gamma = 20``, 0.094 at 40,
0.22 at 50, 0.50 at 60, 1.5 at 200; eps1 (``mu = 0.1``) 0.12 at 50, 1.1 at 200, 3.1 at 800;
OCM (``nu = 0.1``) 0.052 at 60, rising to 0.15 near 400 and falling again to 0.049 at 2580
and 0.026 at 5000 before RK4 itself goes unstable near 6000; sigma (``sigma = 0.1``) about
0.011 throughout. The limit is bracketed by doubling from ``gamma_start`` and bisected in
``log Gamma`` (:mod:`oc_mod.analysis.search`); it is the largest passing gain found (the
test need not be monotone in ``Gamma``; the search reports the first transition it
brackets).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from oc_mod.analysis.search import bracket_bisect, drive
from oc_mod.analysis.stability import Verdict
from oc_mod.laws import DEFAULT_K, KINDS, make_law
from oc_mod.validation import check_positive

__all__ = ["GainCriterion", "GainLimit", "gain_limit", "hf_oscillation_ratio"]


def hf_oscillation_ratio(res: object, cutoff: float) -> float:
    """RMS of the tracking error above ``cutoff`` (rad/s) over the references' RMS.

    Parameters
    ----------
    res : SimulationResult
        A run (its loop's tracking channels are read).
    cutoff : float
        High-pass corner, rad/s (below the Nyquist frequency of the step).

    Returns
    -------
    float
    """
    nyq = math.pi / res.dt
    from scipy.signal import butter, sosfiltfilt  # 1 s to import: only where a share is judged

    sos = butter(4, min(cutoff / nyq, 0.99), btype="high", output="sos")
    e, ref = res.tracking_channels()
    if e.shape[1] < 30:
        return math.inf
    return float(np.sqrt(np.mean(sosfiltfilt(sos, e, axis=1) ** 2))
                 / max(np.sqrt(np.mean(ref**2)), 1e-12))


@dataclass(frozen=True)
class GainCriterion:
    """Pass/fail test of one run at a gain (see the module text).

    Parameters
    ----------
    hf_factor : float
        High-pass corner as a multiple of the fastest reference-model mode.
    hf_ratio : float
        Largest admissible high-frequency RMS ratio.
    """

    hf_factor: float = 5.0
    hf_ratio: float = 0.25


@dataclass(frozen=True)
class GainLimit:
    """Result of :func:`gain_limit`.

    Attributes
    ----------
    law : str
        The law.
    dt : float
        Step, s.
    method : str
        Integrator.
    gamma_max : float or None
        Largest passing gain, every gain tried below it passing too; ``None`` when no gain
        up to ``searched_up_to`` failed (no limit found).
    gamma_fail : float
        Smallest failing gain found (``inf`` if none).
    reason : str
        Why ``gamma_fail`` failed.
    evaluations : int
        Simulations run (confirmations at smaller steps included).
    backend : str
        Where they ran (``vm`` or ``compiled``).
    k : float
        The law's parameter used.
    weight_step : str
        How the weights were stepped.
    limited_by : str
        ``"loop"``, or ``"integrator"`` when the failure at ``gamma_fail`` stayed near the
        step's stability bound down to the smallest step tried.
    stiffness : float
        The largest stiffness ratio of the runs.
    searched_up_to : float
        The cap of the search.
    """

    law: str
    dt: float
    method: str
    gamma_max: float | None
    gamma_fail: float
    reason: str
    evaluations: int
    backend: str = "vm"
    k: float = 0.0
    weight_step: str = "exact"
    limited_by: str = "loop"
    stiffness: float = 0.0
    searched_up_to: float = math.inf


@dataclass
class _Run:
    kind: str
    k: float
    dt: float
    method: str
    criterion: GainCriterion
    loop: object
    tf: float
    backend: str
    cutoff: float
    weight_step: str
    runs: int = 0
    verdicts: dict = field(default_factory=dict)

    def at(self, gamma: float, dt: float) -> Verdict:
        from oc_mod.sim.run import simulate

        self.runs += 1
        res = simulate(self.loop, make_law(self.kind, gamma, self.k), tf=self.tf, dt=dt,
                       method=self.method, backend=self.backend, weight_step=self.weight_step)
        facts = {"stiffness": res.stiffness, "bound": res.stiffness_bound, "dt": dt}
        if not res.stable:
            return Verdict(False, math.nan, f"diverged at {res.diverged_at:g} s "
                           f"({res.divergence_reason})", **facts)
        ratio = hf_oscillation_ratio(res, self.cutoff)
        if ratio > self.criterion.hf_ratio:
            return Verdict(False, math.nan, f"high-frequency oscillation (ratio {ratio:.3g})",
                           **facts)
        return Verdict(True, math.nan, f"ratio {ratio:.3g}", **facts)

    def __call__(self, gamma: float) -> tuple[bool, str]:
        from oc_mod.sim.stiffness import confirm

        v = self.verdicts.get(gamma)
        if v is None:
            v = self.verdicts[gamma] = confirm(lambda h: self.at(gamma, h), self.dt)
        return v.stable, v.reason + (f" (at dt {v.dt:g})" if v.dt != self.dt else "")


def gain_limit(law: str, *, loop: object = None, k: float | None = None,
               dt: float | None = None, method: str = "rk4",
               criterion: GainCriterion | None = None, gamma_start: float = 1.0,
               gamma_cap: float = 1e7, rel_resolution: float = 0.01, tf: float | None = None,
               backend: str = "auto", weight_step: str = "exact",
               confirm_points: int = 6) -> GainLimit:
    """Largest ``Gamma`` for which ``law`` passes :class:`GainCriterion` on ``loop``.

    The limit is bracketed by doubling and bisected in ``log Gamma``; a failure near the
    step's stability bound is confirmed at smaller steps before it counts
    (:func:`oc_mod.sim.stiffness.confirm`). The answer is then confirmed from below:
    ``confirm_points`` gains log-spaced over ``[gamma_max / 2, gamma_max)`` must pass too;
    a failure among them restarts the bisection below it, so an isolated passing point
    above a failure is never the answer.

    Parameters
    ----------
    law : {"mrac", "sigma", "emod", "ocm"}
        The law.
    loop : AdaptiveLoop, optional
        The loop; the damaged GTM by default.
    k : float, optional
        Its parameter (Section IV's: ``mu = 0.1``, ``nu = 0.1``; ``sigma = 0.1``).
    dt : float, optional
        Step, s (the loop's by default).
    method : str, optional
        Integrator.
    criterion : GainCriterion, optional
        The pass/fail test (the loop's ``robustness.hf_factor`` and ``hf_ratio`` by
        default).
    gamma_start : float, optional
        First gain tried (must pass).
    gamma_cap : float, optional
        Largest gain tried; no failure up to it gives ``gamma_max = None``.
    rel_resolution : float, optional
        Final ``gamma_fail / gamma_max - 1``.
    tf : float, optional
        Horizon of each run (the loop's by default).
    backend : {"auto", "vm", "compiled"}, optional
        ``auto``: compiled C (one library for every gain) when a compiler is present.
    weight_step : {"exact", "coupled"}, optional
        How the weights are stepped (:func:`oc_mod.simulate`).
    confirm_points : int, optional
        Gains below the answer that must pass too.

    Returns
    -------
    GainLimit
    """
    from oc_mod.codegen.compiled import resolve_backend
    from oc_mod.errors import OcModInputError
    from oc_mod.sim.run import resolve_loop

    loop = resolve_loop(loop)
    if law not in KINDS or law in ("baseline", "fast_limit"):
        raise OcModInputError("law", f"must be mrac, sigma, emod or ocm, got {law!r}")
    rb = loop.robustness
    criterion = GainCriterion(rb.hf_factor, rb.hf_ratio) if criterion is None else criterion
    k = (DEFAULT_K.get(law, 0.0) if k is None else k) if KINDS[law] else 0.0
    check_positive("rel_resolution", rel_resolution)
    check_positive("gamma_start", gamma_start)
    check_positive("gamma_cap", gamma_cap)
    dt = check_positive("dt", loop.dt if dt is None else dt)
    b = resolve_backend(backend)
    cutoff = criterion.hf_factor * float(np.max(np.abs(np.linalg.eigvals(loop.reference.Am))))
    run = _Run(law, float(k), dt, method, criterion, loop, loop.tf if tf is None else tf, b,
               cutoff, weight_step)
    lo, hi = gamma_start, 2 * gamma_start
    cap = gamma_cap
    while True:
        search = bracket_bisect(lo, min(hi, cap), cap, grow=lambda g: 2 * g,
                                mid=lambda a, c: math.sqrt(a * c),
                                converged=lambda a, c: c / a - 1 <= rel_resolution)
        r = drive(search, run)
        if r.lo is None or not math.isfinite(r.hi):
            break
        below = [g for g in r.lo * 2.0 ** (-np.arange(1, confirm_points + 1) / confirm_points)
                 if g >= gamma_start and g not in run.verdicts]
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
    at = run.verdicts.get(r.hi)
    stiff = max((v.stiffness for v in run.verdicts.values()), default=0.0)
    none_found = r.lo is not None and not math.isfinite(r.hi)
    return GainLimit(law, dt, method, None if none_found else (0.0 if r.lo is None else r.lo),
                     r.hi, r.why, run.runs, b, float(k), weight_step,
                     at.limited_by if at is not None else "loop", stiff, gamma_cap)
