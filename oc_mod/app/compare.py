"""Section IV's four controllers side by side, and the summary table of the comparison."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from oc_mod.app.loopspec import default_loop
from oc_mod.app.vocabulary import row_law_parameter
from oc_mod.laws import MRAC, OCM, Baseline, EpsMod, Law
from oc_mod.numerics import Numerics
from oc_mod.sim.result import SimulationResult
from oc_mod.sim.run import simulate

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["SECTION_IV", "compare", "summary_markdown"]

#: Section IV: baseline; MRAC Gamma 60; eps1-mod. mu 0.1 Gamma 800; OCM nu 0.1 Gamma 2580.
SECTION_IV: tuple[Law, ...] = (Baseline(), MRAC(60.0), EpsMod(800.0, 0.1), OCM(2580.0, 0.1))


def compare(
    laws: Sequence[Law | None] = SECTION_IV,
    *,
    loop: AdaptiveLoop | None = None,
    tf: float | None = None,
    delay: float | None = None,
    numerics: Numerics | None = None,
) -> list[SimulationResult]:
    """Simulate each controller on the same loop.

    Parameters
    ----------
    laws : sequence of Law or None
        Section IV's four by default (None: the baseline).
    loop : AdaptiveLoop, optional
        Shared loop; the damaged GTM by default (:func:`oc_mod.app.loopspec.default_loop`).
    tf, delay : float, optional
        Horizon and input delay, s (the loop's by default).
    numerics : Numerics, optional
        Step, method, weight step, backend (:func:`oc_mod.simulate`'s by default).

    Returns
    -------
    list of SimulationResult
    """
    shared = default_loop() if loop is None else loop
    return [simulate(shared, law, tf=tf, delay=delay, numerics=numerics) for law in laws]


_COLUMNS = (
    ("law", "law", "{}"), ("gamma", "Gamma", "{:g}"), ("law_parameter", "mu / nu", "{:g}"),
    ("stable", "stable", "{}"), ("peak_roll_rate_deg_s", "peak roll rate (deg/s)", "{:.2f}"),
    ("peak_yaw_rate_deg_s", "peak yaw rate (deg/s)", "{:.2f}"),
    ("pitch_rate_rms_error_deg_s", "pitch-rate RMS error (deg/s)", "{:.3f}"),
    ("tracking_error_l2", "tracking-error L2 norm at tf (deg/s s^0.5)", "{:.2f}"),
    ("bank_angle_min_deg", "bank min (deg)", "{:.2f}"),
    ("bank_angle_max_deg", "bank max (deg)", "{:.2f}"),
    ("peak_sideslip_deg", "peak sideslip (deg)", "{:.2f}"),
    ("aileron_saturated_fraction", "aileron saturated (fraction of time)", "{:.3f}"),
)


def summary_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The metrics of several runs as a Markdown table.

    Parameters
    ----------
    rows : sequence of dict
        :meth:`SimulationResult.metrics` of each run (the GTM's columns when they are
        there, else every column the rows share).

    Returns
    -------
    str
    """
    rows = [{**r, "law_parameter": row_law_parameter(r)} for r in rows]
    cols = _COLUMNS if all(all(k in r for k, _, _ in _COLUMNS) for r in rows) else tuple(
        (k, k, "{:.4g}" if isinstance(v, float) else "{}") for k, v in rows[0].items()
        if k not in ("build_s", "run_s", "dt", "method", "tf", "delay")
        and all(k in r for r in rows))
    head = "| " + " | ".join(h for _, h, _ in cols) + " |"
    sep = "|" + "---|" * len(cols)
    body = ["| " + " | ".join("-" if r[k] is None else fmt.format(r[k]) for k, _, fmt in cols)
            + " |" for r in rows]
    return "\n".join([head, sep, *body])
