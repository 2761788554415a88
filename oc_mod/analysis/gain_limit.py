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
from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt

from oc_mod.analysis.search import bracket_bisect, drive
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
    k : float
        The law's parameter used.
    """

    law: str
    dt: float
    method: str
    gamma_max: float
    gamma_fail: float
    reason: str
    evaluations: int
    backend: str = "vm"
    k: float = 0.0


@dataclass(frozen=True)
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

    def __call__(self, gamma: float) -> tuple[bool, str]:
        from oc_mod.sim.run import simulate

        res = simulate(self.loop, make_law(self.kind, gamma, self.k), tf=self.tf, dt=self.dt,
                       method=self.method, backend=self.backend)
        if not res.stable:
            return False, f"diverged at {res.diverged_at:g} s ({res.divergence_reason})"
        ratio = hf_oscillation_ratio(res, self.cutoff)
        if ratio > self.criterion.hf_ratio:
            return False, f"high-frequency oscillation (ratio {ratio:.3g})"
        return True, f"ratio {ratio:.3g}"


def gain_limit(law: str, *, loop: object = None, k: float | None = None,
               dt: float | None = None, method: str = "rk4",
               criterion: GainCriterion | None = None, gamma_start: float = 1.0,
               gamma_cap: float = 1e7, rel_resolution: float = 0.01, tf: float | None = None,
               backend: str = "auto") -> GainLimit:
    """Largest ``Gamma`` for which ``law`` passes :class:`GainCriterion` on ``loop``.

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
        Largest gain tried.
    rel_resolution : float, optional
        Final ``gamma_fail / gamma_max - 1``.
    tf : float, optional
        Horizon of each run (the loop's by default).
    backend : {"auto", "vm", "compiled"}, optional
        ``auto``: compiled C (one library for every gain) when a compiler is present.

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
    dt = check_positive("dt", loop.dt if dt is None else dt)
    b = resolve_backend(backend)
    cutoff = criterion.hf_factor * float(np.max(np.abs(np.linalg.eigvals(loop.reference.Am))))
    run = _Run(law, float(k), dt, method, criterion, loop, loop.tf if tf is None else tf, b,
               cutoff)
    search = bracket_bisect(gamma_start, 2 * gamma_start, gamma_cap, grow=lambda g: 2 * g,
                            mid=lambda a, c: math.sqrt(a * c),
                            converged=lambda a, c: c / a - 1 <= rel_resolution)
    r = drive(search, run)
    return GainLimit(law, dt, method, 0.0 if r.lo is None else r.lo, r.hi, r.why,
                     r.evaluations, b, float(k))
