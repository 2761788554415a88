"""A verdict on one run, with its evidence, and the evidence of a search's two ends as the
fields of a row (delay margins and gain limits carry the same)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from oc_mod.sim.stiffness import NEAR

__all__ = ["Verdict", "evidence_fields"]


@dataclass(frozen=True)
class Verdict:
    """Outcome of :meth:`OscillationCriterion.assess`, with its evidence.

    Attributes
    ----------
    stable : bool or None
        The verdict (``None``: undecided).
    growth_rate : float
        The envelope's rate between the windows judged, 1/s (``nan`` when not computed).
    reason : str
        ``"settled"``, ``"decays"``, ``"diverged"``, ``"growing oscillation"``,
        ``"saturated oscillation"``, ``"sustained oscillation"`` or ``"undecided"``, or a
        gain-limit test's words.
    stiffness : float
        The run's largest stiffness ratio (:mod:`oc_mod.sim.stiffness`), 0 when unknown.
    bound : float
        The step's stability bound on that ratio (0 when unknown).
    dt : float
        The step of the run that gave the verdict, s (``nan`` when unknown).
    limited_by : str
        ``"loop"``, or ``"integrator"`` when the verdict's run came within a factor two of
        its step's stability bound (a failure: down to the smallest step tried) or passed
        it (see :func:`oc_mod.sim.stiffness.confirm`).
    horizon : float
        The horizon of the run that decided, s (``nan`` when unknown).
    amplitude : float
        Largest envelope in the last window (``nan`` when not computed).
    frequency : float
        Oscillation frequency in the last window, rad/s (from the zero crossings of its
        largest channel; ``nan`` when not computed).
    tolerance : float
        The ``rho_tol`` the rate was compared with, 1/s.
    window : tuple of float
        ``(start, end)`` of the span judged, s.
    offset : float
        Norm of the constant the tracking error holds in the last window, in its units
        (``nan`` when not computed): a run that settles to it is stable.
    peak, peak_at : float
        The largest window RMS of the quiet span and the centre of its window, s: a
        transient that grew and then decayed peaked there (``nan`` when not computed).
    """

    stable: bool | None
    growth_rate: float
    reason: str
    stiffness: float = 0.0
    bound: float = 0.0
    dt: float = float("nan")
    limited_by: str = "loop"
    horizon: float = float("nan")
    amplitude: float = float("nan")
    frequency: float = float("nan")
    tolerance: float = float("nan")
    window: tuple[float, float] = field(default=(float("nan"), float("nan")))
    offset: float = float("nan")
    peak: float = float("nan")
    peak_at: float = float("nan")

    @property
    def near_bound(self) -> bool:
        """Whether the run came within a factor two of its step's stability bound."""
        return self.bound > 0 and self.stiffness >= NEAR * self.bound

    @property
    def past_bound(self) -> bool:
        """Whether the run's stiffness ratio exceeded its step's stability bound."""
        return self.bound > 0 and self.stiffness > self.bound

    def evidence(self) -> str:
        """One line: what was measured, over which window, against which threshold."""
        parts = [self.reason]
        if math.isfinite(self.growth_rate):
            parts.append(f"rate {self.growth_rate:+.3g} /s against +-{self.tolerance:.3g}")
        if math.isfinite(self.window[0]):
            parts.append(f"over {self.window[0]:g}-{self.window[1]:g} s")
        if math.isfinite(self.offset) and self.reason == "settles to an offset":
            parts.append(f"offset {self.offset:.3g}")
        if math.isfinite(self.amplitude) and not self.stable:
            parts.append(f"amplitude {self.amplitude:.3g}")
            if math.isfinite(self.frequency):
                parts.append(f"{self.frequency:.3g} rad/s")
        return ", ".join(parts)


def evidence_fields(lo: Verdict | None, hi: Verdict | None) -> dict[str, Any]:
    """The evidence of a search's two ends as row fields (margins and gain limits alike).

    Parameters
    ----------
    lo, hi : Verdict or None
        The verdicts at the largest passing and the smallest failing (or undecided) value.

    Returns
    -------
    dict
        ``verdict_at_lower``, ``rate_at_lower``, ``horizon_at_lower``, ``offset_at_lower``,
        ``peak_at_lower``, ``peak_time_at_lower`` (a transient's largest window RMS and when),
        ``verdict_at_upper``, ``rate_at_upper``, ``horizon_at_upper``,
        ``amplitude_at_upper``, ``frequency_at_upper``, and ``meaning``: what the verdicts
        say, with the horizons they were decided on.
    """
    def said(v: Verdict | None) -> str | None:
        if v is None:
            return None
        if not math.isfinite(v.horizon):
            return v.reason
        return f"{v.reason} {'within' if v.stable else 'by'} {v.horizon:g} s"

    return {"verdict_at_lower": lo.reason if lo else None,
            "rate_at_lower": lo.growth_rate if lo else None,
            "horizon_at_lower": lo.horizon if lo else None,
            "offset_at_lower": lo.offset if lo else None,
            "peak_at_lower": lo.peak if lo else None,
            "peak_time_at_lower": lo.peak_at if lo else None,
            "verdict_at_upper": hi.reason if hi else None,
            "rate_at_upper": hi.growth_rate if hi else None,
            "horizon_at_upper": hi.horizon if hi else None,
            "amplitude_at_upper": hi.amplitude if hi and not hi.stable else None,
            "frequency_at_upper": hi.frequency if hi and not hi.stable else None,
            "said_at_lower": said(lo), "said_at_upper": said(hi)}
