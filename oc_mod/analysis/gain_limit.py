"""The adaptive-gain limit: the largest ``Gamma`` a law takes on the GTM loop at a step.

The paper's "numerical stability limit" of a gain depends on the integrator and its step,
which the paper does not give (PAPER_NOTES); every figure here names both. A run at a
gain **passes** when, over Section IV's 40 s manoeuvre,

1. it does not diverge, and
2. it is free of high-frequency oscillation: the RMS of the rate tracking error above
   ``hf_factor`` times the reference model's fastest natural frequency (5 x 2 rad/s =
   10 rad/s by default; 4th-order Butterworth high-pass, zero phase) is at most
   ``hf_ratio`` (0.25) of the RMS of the reference rates.

Measured at dt = 0.005 s (RK4): MRAC 0.034 at ``Gamma = 20``, 0.094 at 40, 0.22 at 50,
0.50 at 60, 1.5 at 200; eps1 (``mu = 0.1``) 0.12 at 50, 1.1 at 200, 3.1 at 800; OCM
(``nu = 0.1``) 0.052 at 60, rising to 0.15 near 400 and falling again to 0.049 at 2580
and 0.026 at 5000 before RK4 itself goes unstable near 6000; sigma (``sigma = 0.1``)
about 0.011 throughout. The threshold sits above OCM's non-monotone bump, which comes from
its transients on the aileron stop, and below the sustained oscillations of MRAC and eps1.
The limit is bracketed by doubling from ``gamma_start`` and bisected in
``log Gamma`` to a relative resolution; it is the largest passing gain found (the test
need not be monotone in ``Gamma``; the search reports the first transition it brackets).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt

from oc_mod.laws import AdaptiveLaw
from oc_mod.validation import check_positive

__all__ = ["GainCriterion", "GainLimit", "gain_limit", "hf_oscillation_ratio"]


def hf_oscillation_ratio(res: object, cutoff: float) -> float:
    """RMS of the rate tracking error above ``cutoff`` (rad/s) over the reference rates' RMS.

    Parameters
    ----------
    res : SimulationResult
        A GTM run.
    cutoff : float
        High-pass corner, rad/s (below the Nyquist frequency of the step).

    Returns
    -------
    float
    """
    nyq = math.pi / res.dt
    sos = butter(4, min(cutoff / nyq, 0.99), btype="high", output="sos")
    e = np.vstack([res[f"{a}_m"] - res[a] for a in "pqr"])
    ref = np.vstack([res[f"{a}_m"] for a in "pqr"])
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
        High-pass corner as a multiple of the fastest reference-model frequency.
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
    gamma_max : float
        Largest passing gain found.
    gamma_fail : float
        Smallest failing gain found (``inf`` if none up to ``gamma_cap``).
    reason : str
        Why ``gamma_fail`` failed.
    evaluations : int
        Simulations run.
    backend : str
        Where they ran (``vm`` or ``compiled``).
    """

    law: str
    dt: float
    method: str
    gamma_max: float
    gamma_fail: float
    reason: str
    evaluations: int
    backend: str = "vm"


@dataclass(frozen=True)
class _Run:
    kind: str
    k: float
    dt: float
    method: str
    criterion: GainCriterion
    loop: object = None
    tf: float = 40.0
    backend: str = "vm"

    def __call__(self, gamma: float) -> tuple[bool, str]:
        from oc_mod.simulate import simulate

        res = simulate(AdaptiveLaw(self.kind, gamma, self.k), loop=self.loop, tf=self.tf,
                       dt=self.dt, method=self.method, backend=self.backend)
        if not res.stable:
            return False, f"diverged at {res.diverged_at:g} s ({res.divergence_reason})"
        from oc_mod.loop import GTMLoop

        omega = max((self.loop or GTMLoop()).omega)
        ratio = hf_oscillation_ratio(res, self.criterion.hf_factor * omega)
        if ratio > self.criterion.hf_ratio:
            return False, f"high-frequency oscillation (ratio {ratio:.3g})"
        return True, f"ratio {ratio:.3g}"


def gain_limit(law: str, *, k: float | None = None, dt: float = 0.005, method: str = "rk4",
               criterion: GainCriterion | None = None,
               gamma_start: float = 1.0, gamma_cap: float = 1e7, rel_resolution: float = 0.01,
               loop: object = None, backend: str = "auto") -> GainLimit:
    """Largest ``Gamma`` for which ``law`` passes :class:`GainCriterion` on the GTM loop.

    Parameters
    ----------
    law : {"mrac", "sigma", "emod", "ocm"}
        The law.
    k : float, optional
        Its parameter (Section IV's: ``mu = 0.1``, ``nu = 0.1``; ``sigma = 0.1``).
    dt : float, optional
        Step, s.
    method : str, optional
        Integrator.
    criterion : GainCriterion, optional
        The pass/fail test.
    gamma_start : float, optional
        First gain tried (must pass).
    gamma_cap : float, optional
        Largest gain tried.
    rel_resolution : float, optional
        Final ``gamma_fail / gamma_max - 1``.
    loop : GTMLoop, optional
        The loop; Section IV's by default.
    backend : {"auto", "vm", "compiled"}, optional
        ``auto``: compiled C (one library for every gain) when a compiler is present.

    Returns
    -------
    GainLimit
    """
    criterion = GainCriterion() if criterion is None else criterion
    k = {"mrac": 0.0, "sigma": 0.1, "emod": 0.1, "ocm": 0.1}[law] if k is None else k
    check_positive("rel_resolution", rel_resolution)
    from oc_mod.codegen.compiled import resolve_backend

    b = resolve_backend(backend)
    run = _Run(law, float(k), check_positive("dt", dt), method, criterion, loop, backend=b)
    n = 1
    ok, why = run(gamma_start)
    if not ok:
        return GainLimit(law, dt, method, 0.0, gamma_start, why, n, b)
    lo, hi = gamma_start, 2 * gamma_start
    while True:
        ok, why = run(hi)
        n += 1
        if not ok:
            break
        lo = hi
        if hi >= gamma_cap:
            return GainLimit(law, dt, method, lo, math.inf, "", n, b)
        hi = min(2 * hi, gamma_cap)
    reason = why
    while hi / lo - 1 > rel_resolution:
        mid = math.sqrt(lo * hi)
        ok, why = run(mid)
        n += 1
        if ok:
            lo = mid
        else:
            hi, reason = mid, why
    return GainLimit(law, dt, method, lo, hi, reason, n, b)
