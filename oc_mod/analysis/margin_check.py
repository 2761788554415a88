"""An independent check of a delay margin: the runs at the bracket's two ends, longer.

A margin row says the loop is stable at ``lower_s`` and not at ``upper_s``. Here each of
the two delays is run again over ``factor`` times the scenario's horizon and judged by a
plainer statistic than :class:`~oc_mod.analysis.stability.OscillationCriterion`'s: the RMS
of the detrended tracking error over the last ``tail`` against the ``tail`` before it (an
energy trend; no window pairs, envelope slopes or saturation rules). The row agrees when
the lower end's error does not grow by more than ``change`` and the upper end's does not
fall by more than ``change`` (or it diverged, or a surface still saturates at the end).

``python examples/check_fig16_margins.py [--gamma 60] [--factor 3]`` prints the check of
the GTM's Fig. 16 curve at that gain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from oc_mod.analysis.delay_margin import LoopProbe, saturated
from oc_mod.analysis.stability import detrended
from oc_mod.sim.run import simulate
from oc_mod.validation import check_positive

__all__ = ["LongRun", "check_margin", "long_run"]


@dataclass(frozen=True)
class LongRun:
    """One long run's energy trend.

    Attributes
    ----------
    tau : float
        Delay, s.
    horizon : float
        Its horizon, s.
    ratio : float
        RMS of the detrended error over the last tail over that of the tail before (``inf``
        when the run diverged, 0 when it settled below the floor).
    saturating : bool
        A surface command at a position limit in the last tail.
    diverged_at : float or None
        When the run left the model's range, s.
    """

    tau: float
    horizon: float
    ratio: float
    saturating: bool
    diverged_at: float | None


def long_run(probe: LoopProbe, tau: float, *, factor: float = 3.0) -> LongRun:
    """The margin scenario at delay ``tau`` over ``factor`` times its horizon.

    Parameters
    ----------
    probe : LoopProbe
        The loop, law, step and scenario of the margin.
    tau : float
        Delay, s.
    factor : float, optional
        The horizon as a multiple of the scenario's.

    Returns
    -------
    LongRun
    """
    check_positive("factor", factor)
    loop = probe.loop
    dt, tf = probe.scenario
    rb = loop.robustness
    T = factor * tf
    # tau is beyond the loop's own delay, as the margin counts it
    res = simulate(loop, probe.law, tf=T, delay=probe.total_delay(tau), command=probe.command[0],
                   numerics=probe.numerics.with_(dt=dt))
    if res.diverged_at is not None:
        return LongRun(tau, T, math.inf, False, res.diverged_at)
    e, _ = res.tracking_channels()

    def rms(a: float, b: float) -> float:
        sel = (res.t >= a - 1e-9) & (res.t <= b + 1e-9)
        E = detrended(res.t[sel], e[:, sel], rb.detrend)
        return float(np.sqrt(np.mean(np.sum(E**2, axis=0))))

    last, previous = rms(T - rb.tail, T), rms(T - 2 * rb.tail, T - rb.tail)
    sat = saturated(res, loop)
    late = bool(sat is not None and np.any(sat[res.t >= T - rb.tail]))
    ratio = 0.0 if last < rb.floor else last / max(previous, rb.floor)
    return LongRun(tau, T, ratio, late, None)


def check_margin(probe: LoopProbe, row: dict, *, factor: float = 3.0) -> dict[str, Any]:
    """Whether ``factor``-times-longer runs agree with a margin row's two ends.

    Parameters
    ----------
    probe : LoopProbe
        The margin's probe.
    row : dict
        A row of :func:`oc_mod.analysis.delay_margin.tdm_task` (``lower_s``, ``upper_s``).
    factor : float, optional
        Horizon multiple.

    Returns
    -------
    dict
        ``lower_ratio``, ``upper_ratio`` (the energy trends), ``lower_agrees``,
        ``upper_agrees`` (``None`` where the row has no such end), ``agrees``.
    """
    change = probe.loop.robustness.change
    out: dict[str, Any] = {"factor": factor}
    lo, hi = row.get("lower_s"), row.get("upper_s")
    if lo is not None and math.isfinite(lo):
        r = long_run(probe, lo, factor=factor)
        out["lower_ratio"] = r.ratio
        out["lower_agrees"] = r.diverged_at is None and r.ratio <= 1 + change
    else:
        out["lower_ratio"] = out["lower_agrees"] = None
    if row.get("status") == "margin" and hi is not None and math.isfinite(hi):
        r = long_run(probe, hi, factor=factor)
        out["upper_ratio"] = r.ratio
        out["upper_agrees"] = r.diverged_at is not None or r.saturating or \
            r.ratio >= 1 - change
    else:
        out["upper_ratio"] = out["upper_agrees"] = None
    out["agrees"] = all(v is not False for v in (out["lower_agrees"], out["upper_agrees"]))
    return out
