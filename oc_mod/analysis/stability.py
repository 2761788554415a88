"""When a simulated run counts as unstable: divergence, a growing oscillation, or an
oscillation held up by the actuator limits.

PAPER_NOTES: with position limits in the loop, an adaptive law past its useful gain tends
to end in a bounded limit cycle, not in divergence, so "stable" needs more than "did not
blow up". The criterion looks at a *quiet tail* of the run, after the command has ended,
where a stable loop must settle back to trim:

1. **divergence** - the run left the model's range (non-finite or beyond its limits);
2. **growth** - the envelope of the tracking error ``||x_m - x||`` over the tail grows:
   the slope of ``log`` of its successive peaks (or of the signal itself when it has
   fewer than four peaks) is positive. A decaying oscillation, however slowly decaying,
   is stable; this is what makes the delay margin of a linear loop come out exactly;
3. **saturated oscillation** - a surface command is at a position limit during the last
   half of the tail, and either it runs into the limits at least twice there (two
   separate episodes: banging between stops) or the oscillation is still larger than
   ``settle_ratio`` (5 %) of the largest tracking error before the tail. Saturation makes
   the loop nonlinear: its envelope cannot grow, so a limit cycle is recognised by not
   settling. A surface that drifts onto a stop while the oscillation has died out (the
   GTM's slow mode) is a drift, not an oscillation, and is judged by rule 2.

A tail whose envelope stays below ``floor`` counts as settled (round-off level).

Before the envelope is taken, each channel of the tail is detrended by a least-squares
polynomial of degree ``detrend`` (2): a delay destabilises the loop through an oscillation
(a root crossing the imaginary axis at ``w > 0``), while a loop can also carry very slow
real modes (the damaged GTM under rate control has one, growing at about 0.03 /s for the
baseline) that no delay creates and a 10 s tail cannot resolve; the detrend keeps them out
of the verdict. A slow divergence is still caught when it leaves the model's range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oc_mod.validation import check_positive

__all__ = ["OscillationCriterion", "Verdict", "envelope_growth_rate"]


@dataclass(frozen=True)
class Verdict:
    """Outcome of :meth:`OscillationCriterion.assess`.

    Attributes
    ----------
    stable : bool
        The verdict.
    growth_rate : float
        Fitted envelope growth rate over the tail, 1/s (``nan`` when not computed).
    reason : str
        ``"settled"``, ``"decaying"``, ``"diverged"``, ``"growing oscillation"`` or
        ``"saturated oscillation"``.
    stiffness : float
        The run's largest stiffness ratio (:mod:`oc_mod.sim.stiffness`), 0 when unknown.
    bound : float
        The step's stability bound on that ratio (0 when unknown).
    dt : float
        The step of the run that gave the verdict, s (``nan`` when unknown).
    limited_by : str
        ``"loop"``, or ``"integrator"`` when a failure stayed near the step's bound down to
        the smallest step tried (see :func:`oc_mod.sim.stiffness.confirm`).
    """

    stable: bool
    growth_rate: float
    reason: str
    stiffness: float = 0.0
    bound: float = 0.0
    dt: float = float("nan")
    limited_by: str = "loop"

    @property
    def near_bound(self) -> bool:
        """Whether the run came within a factor two of its step's stability bound."""
        from oc_mod.sim.stiffness import NEAR

        return self.bound > 0 and self.stiffness >= NEAR * self.bound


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
        return float(np.polyfit(t[idx], np.log(a[idx] + floor), 1)[0])
    return float(np.polyfit(t, np.log(a + floor), 1)[0])


@dataclass(frozen=True)
class OscillationCriterion:
    """The instability test of a run's quiet tail (see the module text).

    Parameters
    ----------
    tail : float
        Length of the quiet tail analysed, s (it must follow the end of the command).
    floor : float
        Envelope level below which the tail counts as settled, in the signal's units.
    detrend : int
        Degree of the polynomial removed from each channel over the tail (-1: none).
    settle_ratio : float
        With saturation in the tail, the largest oscillation (relative to the peak error
        before the tail) that still counts as settling.
    """

    tail: float = 10.0
    floor: float = 1e-9
    detrend: int = 2
    settle_ratio: float = 0.05

    def __post_init__(self) -> None:
        check_positive("tail", self.tail)
        check_positive("floor", self.floor)

    def assess(self, t: np.ndarray, error: np.ndarray, tf: float,
               diverged_at: float | None = None,
               saturated: np.ndarray | None = None) -> Verdict:
        """Judge one run.

        Parameters
        ----------
        t : numpy.ndarray
            Sample times (cut at divergence).
        error : numpy.ndarray, shape (k, len(t))
            Tracking error channels.
        tf : float
            Requested horizon (the tail is ``[tf - tail, tf]``).
        diverged_at : float or None
            Divergence time reported by the simulation.
        saturated : numpy.ndarray of bool, optional
            Per sample: a surface command at or beyond a position limit.

        Returns
        -------
        Verdict
        """
        if diverged_at is not None:
            return Verdict(False, float("nan"), "diverged")
        in_tail = t >= tf - self.tail - 1e-12
        if np.count_nonzero(in_tail) < 8:
            raise ValueError("tail: the run is shorter than the tail analysed")
        tt = t[in_tail]
        E = np.atleast_2d(error)[:, in_tail]
        if self.detrend >= 0:
            x = (tt - tt[0]) / max(tt[-1] - tt[0], 1e-12)
            V = np.vander(x, self.detrend + 1)
            E = E - (V @ np.linalg.lstsq(V, E.T, rcond=None)[0]).T
        a = np.linalg.norm(E, axis=0)
        if saturated is not None:
            late = np.asarray(saturated)[t >= tf - 0.5 * self.tail].astype(int)
            if np.any(late):
                before = np.linalg.norm(np.atleast_2d(error)[:, ~in_tail], axis=0)
                peak = float(np.max(before)) if before.size else 0.0
                if np.count_nonzero(np.diff(late) == 1) >= 2 or \
                        np.max(a[a.size // 2:]) > self.settle_ratio * peak:
                    return Verdict(False, float("nan"), "saturated oscillation")
        if np.max(a[a.size // 2:]) < self.floor:
            return Verdict(True, float("nan"), "settled")
        rate = envelope_growth_rate(tt, a, self.floor)
        if rate > 0:
            return Verdict(False, rate, "growing oscillation")
        return Verdict(True, rate, "decaying")
