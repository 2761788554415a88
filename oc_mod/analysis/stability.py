"""When a simulated run counts as unstable, decided from successive windows of its quiet
tail, or left undecided.

PAPER_NOTES: with position limits in the loop, an adaptive law past its useful gain tends
to end in a bounded limit cycle, not in divergence, so "stable" needs more than "did not
blow up". The criterion looks at the *quiet tail* of a run, from ``tf - tail`` (the command
has ended) to the run's horizon, cut into windows of ``tail / 2``. In each window every
tracking-error channel is detrended by a least-squares polynomial of degree ``detrend``
(a delay destabilises the loop through an oscillation, while a loop can carry very slow
real modes that no delay creates: the damaged GTM under rate control has one), and the
envelope is ``a = ||e||``; a window's evidence is the RMS of ``a``, the slope of ``log``
of its peaks, and whether a surface command sits at a position limit there. The rate
between windows is that of the RMS, compared with ``rho_tol = ln(1 + change) / span``
(``change`` 5 %: a smaller change over the span is not read as a trend). The outcomes:

1. **decays** - the run settled below ``floor``; or the last two pairs of windows both decay
   (the RMS falls faster than ``rho_tol`` and the last window's envelope falls) and the
   RMS has fallen to ``settle_fraction`` (10 %) of the largest window's: a slower growing
   mode is then unlikely to hide under the decaying transient. Or, at the horizon cap, the
   trend of ``log RMS`` over the later half of the quiet span (a least-squares slope over
   its windows) is negative by more than ``tol``: twice its standard error, and at least
   ``ln(1 + change) / tail`` (5 % per tail).
2. **diverges** - the run left the model's range (at once); or, at the cap, that slope is
   positive by more than ``tol`` (a growing oscillation).
3. **sustained oscillation** - at the cap, a surface at a position limit in the last two
   windows, each running into the limits twice or still oscillating above ``settle_ratio``
   of the largest error before the tail (a limit cycle held up by saturation, whose
   envelope cannot grow, and whose RMS wanders); or a slope within ``tol`` of 0
   with the windows' RMS within ``change`` of the fit and a periodic part about the
   error's final value (its frequency found from the zero crossings of the deviation).
   Reported with its amplitude and frequency.
4. **settles to an offset** - at the cap, where the error holds a constant (the OCM's
   bias by design, Theorem 3; any steady offset): judged against that equilibrium, not
   against zero, the deviation from it is below ``floor`` or its RMS falls by more than
   ``tol`` over the later half of the quiet span. Stable, with the offset in the verdict.
5. **undecided** - before the cap, anything that is not a decay by rule 1 (the run is then
   continued: :meth:`OscillationCriterion.horizons`, up to ``cap`` times the scenario's
   horizon); at the cap, a slope within ``tol`` and an amplitude that wanders by more than
   ``change`` about the fit (a beat).

A failure is thus never read from the first windows after the command: it must last to the
cap (on the damaged GTM a saturated oscillation can run for 40 s and die out; a decay can
turn into growth after 50 s). Where the evidence cannot decide, the verdict says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from oc_mod.analysis.verdict import Verdict, evidence_fields
from oc_mod.loops.parts import Robustness
from oc_mod.memo import cached
from oc_mod.validation import check_positive

__all__ = ["OscillationCriterion", "Verdict", "envelope_growth_rate", "evidence_fields"]
# Verdict and evidence_fields live in oc_mod.analysis.verdict (re-exported here)


def envelope_growth_rate(t: np.ndarray, a: np.ndarray, floor: float) -> float:
    """Growth rate (1/s) of the envelope of a non-negative signal ``a(t)``.

    Parameters
    ----------
    t : numpy.ndarray
        Times.
    a : numpy.ndarray
        Signal magnitude, same length.
    floor : float
        Added inside the logarithm (round-off level).

    Returns
    -------
    float
        Slope of ``log`` of the local maxima against their times (four or more maxima),
        else of ``log(a + floor)`` against ``t``.
    """
    inner = (a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:])
    idx = np.flatnonzero(inner) + 1
    if idx.size >= 4:
        return _slope(t[idx], np.log(a[idx] + floor))
    return _slope(t, np.log(a + floor))


def _slope(x: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope of ``y(x)`` (``polyfit(x, y, 1)[0]`` without its Vandermonde and
    SVD: the verdict takes one for every window of every run)."""
    xc = x - x.mean()
    return float(xc @ (y - y.mean()) / (xc @ xc))


@cached
def _projector(n: int, degree: int) -> np.ndarray:
    """Orthonormal basis (n x degree+1) of the polynomials of ``degree`` on ``n`` evenly
    spaced samples: a window's trend is ``E Q Q'``."""
    x = np.arange(n) / max(n - 1, 1)
    Q, _ = np.linalg.qr(np.vander(x, degree + 1))
    Q.setflags(write=False)
    return Q


def detrended(tt: np.ndarray, E: np.ndarray, degree: int) -> np.ndarray:
    """``E`` less its least-squares polynomial trend of ``degree`` over ``tt`` (evenly
    spaced, as a fixed-step run's samples are)."""
    if degree < 0 or tt.size <= degree + 1:
        return E
    Q = _projector(tt.size, degree)
    return E - (E @ Q) @ Q.T


def _frequency(tt: np.ndarray, E: np.ndarray) -> float:
    """rad/s from the zero crossings of the largest channel."""
    ch = E[int(np.argmax(np.sqrt(np.mean(E**2, axis=1))))]
    crossings = np.count_nonzero(np.signbit(ch[1:]) != np.signbit(ch[:-1]))
    span = tt[-1] - tt[0]
    return float(math.pi * crossings / span) if crossings >= 2 and span > 0 else float("nan")


@dataclass(frozen=True)
class OscillationCriterion:
    """The instability test of a run's quiet tail (see the module text).

    Parameters
    ----------
    tail : float
        Length of the quiet tail analysed, s (it must follow the end of the command); its
        two halves are the windows compared.
    floor : float
        Envelope level below which the tail counts as settled, in the signal's units.
    detrend : int
        Degree of the polynomial removed from each channel of each window (-1: none).
    settle_ratio : float
        With saturation in the tail, the largest oscillation (relative to the peak error
        before the tail) that still counts as settling.
    change : float
        Relative change of the envelope's RMS per window below which no trend is read.
    settle_fraction : float
        How far the error's RMS must have fallen since the first quiet window before a
        persistent decay counts ahead of the cap.
    cap : float
        The longest horizon an undecided run is extended to, as a multiple of the
        scenario's.
    """

    # one set of defaults: the robustness scenario's (oc_mod.loops.parts.Robustness)
    tail: float = Robustness.tail
    floor: float = Robustness.floor
    detrend: int = Robustness.detrend
    settle_ratio: float = Robustness.settle_ratio
    change: float = Robustness.change
    settle_fraction: float = Robustness.settle_fraction
    cap: float = Robustness.cap

    @classmethod
    def of(cls, scenario: Robustness) -> OscillationCriterion:
        """The criterion of ``scenario`` (``loop.robustness``): the one place it is built."""
        return cls(tail=scenario.tail, floor=scenario.floor, detrend=scenario.detrend,
                   settle_ratio=scenario.settle_ratio, change=scenario.change,
                   settle_fraction=scenario.settle_fraction, cap=scenario.cap)

    def __post_init__(self) -> None:
        check_positive("tail", self.tail)
        check_positive("floor", self.floor)
        check_positive("change", self.change)
        check_positive("settle_fraction", self.settle_fraction)
        if not self.cap >= 1.0:
            raise ValueError(f"cap: must be at least 1, got {self.cap!r}")

    def horizons(self, tf: float) -> list[float]:
        """The horizons a run is tried at: one window past ``tf`` (three windows, two
        pairs: the least a verdict needs), then the added span doubled each time, up to
        ``cap * tf``.

        Parameters
        ----------
        tf : float
            The scenario's horizon, s (its last ``tail`` is the first quiet span).

        Returns
        -------
        list of float
        """
        half, last = 0.5 * self.tail, self.cap * tf
        out, add = [], half
        while tf + add < last - 1e-9:
            out.append(tf + add)
            add *= 2
        return [*out, max(last, tf + half)]

    def tolerance(self, span: float) -> float:
        """``rho_tol`` for windows whose centres are ``span`` seconds apart, 1/s."""
        return math.log1p(self.change) / span

    def assess(self, t: np.ndarray, error: np.ndarray, tf: float,
               diverged_at: float | None = None, saturated: np.ndarray | None = None, *,
               final: bool = True, quiet_from: float | None = None) -> Verdict:
        """Judge one run.

        Parameters
        ----------
        t : numpy.ndarray
            Sample times (cut at divergence).
        error : numpy.ndarray, shape (k, len(t))
            Tracking error channels.
        tf : float
            The run's horizon (the windows are the last ``tail``).
        diverged_at : float or None
            Divergence time reported by the simulation.
        saturated : numpy.ndarray of bool, optional
            Per sample: a surface command at or beyond a position limit.
        final : bool, optional
            Whether this is the last horizon allowed (a constant amplitude is then a
            sustained oscillation; before, it is undecided).
        quiet_from : float, optional
            Start of the quiet tail of the original horizon, s: at the cap the rate is taken
            from the first window there to the last (``tf - tail`` by default).

        Returns
        -------
        Verdict
        """
        half = 0.5 * self.tail
        if diverged_at is not None:
            return Verdict(False, float("nan"), "diverged", horizon=tf,
                           window=(float(diverged_at), float(diverged_at)))
        if np.count_nonzero(t >= tf - self.tail - 1e-12) < 16:
            raise ValueError("tail: the run is shorter than the tail analysed")
        E_all = np.atleast_2d(error)
        q0 = tf - self.tail if quiet_from is None else min(quiet_from, tf - self.tail)
        n_w = max(2, round((tf - q0) / half))
        q0 = tf - n_w * half
        sat = None if saturated is None else np.asarray(saturated).astype(int)
        ahead = np.linalg.norm(E_all[:, t < q0 - 1e-12], axis=0)
        peak = float(np.max(ahead)) if ahead.size else 0.0
        rms, slope, cyc = [], [], []
        for j in range(n_w):  # t is sorted: each window a slice, found by bisection
            sel = slice(int(np.searchsorted(t, q0 + j * half - 1e-12, "left")),
                        int(np.searchsorted(t, q0 + (j + 1) * half + 1e-12, "right")))
            tt = t[sel]
            E = detrended(tt, E_all[:, sel], self.detrend)
            amp = np.linalg.norm(E, axis=0)
            rms.append(float(np.sqrt(np.mean(amp**2))))
            slope.append(envelope_growth_rate(tt, amp, self.floor))
            late = sat[sel] if sat is not None else np.zeros(1, dtype=int)
            cyc.append(bool(np.any(late)) and (np.count_nonzero(np.diff(late) == 1) >= 2
                                               or float(np.max(amp)) > self.settle_ratio * peak))
        tol = self.tolerance(half)
        k_peak = int(np.argmax(rms))  # the transient's largest window and when it was
        ev: dict[str, Any] = {"horizon": tf, "amplitude": float(np.max(amp)),
                              "peak": rms[k_peak], "peak_at": q0 + (k_peak + 0.5) * half,
                              "frequency": _frequency(tt, E), "tolerance": tol,
                              "window": (q0 + max(n_w - 3, 0) * half, tf)}
        if ev["amplitude"] < self.floor:
            return Verdict(True, float("nan"), "settled", **ev)

        def rate(j: int, i: int) -> float:
            """The RMS's rate from window i to window j, 1/s."""
            return math.log(max(rms[j], self.floor) / max(rms[i], self.floor)) / (
                (j - i) * half)

        def decays(j: int) -> bool:
            return rate(j, j - 1) < -tol and slope[j] < 0

        # 1. decays, ahead of the cap: the last two pairs of windows decay and the error has
        #    fallen far (a slower growing mode could be hidden under a decaying transient)
        if n_w >= 3 and decays(n_w - 1) and decays(n_w - 2) and \
                rms[-1] <= self.settle_fraction * max(rms):
            return Verdict(True, rate(n_w - 1, n_w - 2), "decays", **ev)
        if not final:  # 2. anything else waits for the cap: slow transients can die out
            return Verdict(None, rate(n_w - 1, n_w - 2), "undecided", **ev)
        # 3. at the cap: the trend of log RMS over the later half of the quiet span, by
        #    least squares, with its standard error (the longer the span, the finer the rate
        #    it resolves)
        j0 = min(n_w // 2, n_w - 3) if n_w >= 3 else 0
        tc = q0 + (np.arange(j0, n_w) + 0.5) * half
        y = np.log(np.maximum(rms[j0:], self.floor))
        rho, se, scatter = _trend(tc, y)
        # significant twice over: beyond twice the slope's standard error, and beyond a
        # change of `change` per tail (a saturated cycle fading by 1 % in 10 s is sustained)
        tol = max(2 * se, self.tolerance(self.tail))
        ev.update(tolerance=tol, window=(q0 + j0 * half, tf))
        if cyc[-1] and cyc[-2]:  # still cycling on the stops at the cap, whatever the trend
            return Verdict(False, rho, "saturated oscillation", **ev)
        if rho < -tol:
            return Verdict(True, rho, "decays", **ev)
        if rho > tol:
            return Verdict(False, rho, "growing oscillation", **ev)
        # 4. judged against the equilibrium, not against zero: a run that settles to a
        #    constant (the OCM's bias by design, Theorem 3) is stable, and a sustained
        #    oscillation needs a periodic part about that constant
        offset, dev_rate, dev_amp, dev_freq = self._about_offset(t, E_all, q0 + j0 * half,
                                                                  n_w - j0, half)
        ev.update(offset=offset)
        if dev_amp < self.floor or dev_rate < -tol:
            return Verdict(True, dev_rate, "settles to an offset", **{
                **ev, "amplitude": dev_amp, "frequency": float("nan")})
        if scatter <= math.log1p(self.change):  # the amplitude constant within `change`
            if not math.isfinite(dev_freq):  # no periodic part found: not an oscillation
                return Verdict(None, rho, "undecided", **ev)
            return Verdict(False, rho, "sustained oscillation", **{
                **ev, "frequency": dev_freq})
        return Verdict(None, rho, "undecided", **ev)

    def _about_offset(self, t: np.ndarray, E_all: np.ndarray, start: float, n_w: int,
                      half: float) -> tuple[float, float, float, float]:
        """``(|offset|, rate, amplitude, frequency)`` of the error about the constant it
        holds in the last window: the deviation's RMS trend over the windows from
        ``start``, its largest value and frequency in the last window."""
        last = slice(int(np.searchsorted(t, t[-1] - half - 1e-12, "left")), None)
        offset = np.mean(E_all[:, last], axis=1, keepdims=True)
        rms, tc = [], []
        for j in range(n_w):
            sel = slice(int(np.searchsorted(t, start + j * half - 1e-12, "left")),
                        int(np.searchsorted(t, start + (j + 1) * half + 1e-12, "right")))
            d = np.linalg.norm(E_all[:, sel] - offset, axis=0)
            rms.append(float(np.sqrt(np.mean(d**2))) if d.size else 0.0)
            tc.append(start + (j + 0.5) * half)
        dev = E_all[:, last] - offset
        amp = float(np.max(np.linalg.norm(dev, axis=0)))
        y = np.log(np.maximum(rms, self.floor))
        rate = _trend(np.asarray(tc), y)[0] if len(rms) >= 2 else 0.0
        return (float(np.linalg.norm(offset)), rate, amp, _frequency(t[last], dev))


def _trend(t: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares slope of ``y(t)``, its standard error and the residuals' RMS."""
    if t.size < 3:
        slope = float((y[-1] - y[0]) / (t[-1] - t[0]))
        return slope, 0.0, 0.0
    A = np.vstack([t - t.mean(), np.ones_like(t)]).T
    (slope, _), *_ = np.linalg.lstsq(A, y, rcond=None)
    res = y - A @ np.array([slope, y.mean()])
    s2 = float(res @ res) / (t.size - 2)
    se = math.sqrt(s2 / float(np.sum((t - t.mean()) ** 2)))
    return float(slope), se, math.sqrt(float(res @ res) / t.size)
