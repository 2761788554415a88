"""Figures of simulation results: the analogues of the paper's Figs. 5-15 for the GTM, and
the tracked states and inputs of any loop, named and in the units of the loop's channels.
Computes nothing."""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.laws import LAWS
from oc_mod.loops.loop import AdaptiveLoop
from oc_mod.sim.result import SimulationResult
from oc_mod.validation import check_positive

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["DPI", "FIGURES", "FORMATS", "figures_of", "limits_of", "plot_figure", "plot_rate",
           "plot_tdm_curve", "pyplot", "render_figures", "save_figures", "symbol", "unit_of"]


#: The figure file formats the commands write.
FORMATS = ("png", "svg", "pdf")
#: The figures' default resolution, dots per inch (on screen; 300 for print).
DPI = 110.0

def pyplot() -> Any:
    """matplotlib.pyplot, imported on the first figure: the command line's start-up does
    not pay for it (about 1 s of a refused command's time otherwise).

    Returns
    -------
    module
    """
    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:  # a script or the CLI: files only, no window
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: (file stem, paper figure, title, signal, reference signal or None)
FIGURES: tuple[tuple[str, str, str, str, str | None], ...] = (
    ("fig05_pitch_rate", "Fig. 5", "Pitch rate", "q", "q_m"),
    ("fig06_roll_rate", "Fig. 6", "Roll rate", "p", "p_m"),
    ("fig07_yaw_rate", "Fig. 7", "Yaw rate", "r", "r_m"),
    ("fig08_tracking_error_norm", "Fig. 8", "Tracking-error L2 norm of the rates",
     "tracking_error_l2", None),
    ("fig09_pitch_angle", "Fig. 9", "Pitch angle", "theta", "theta_m"),
    ("fig10_bank_angle", "Fig. 10", "Bank angle", "phi", None),
    ("fig11_angle_of_attack", "Fig. 11", "Angle of attack", "alpha", None),
    ("fig12_sideslip", "Fig. 12", "Sideslip angle", "beta", None),
    ("fig13_aileron", "Fig. 13", "Aileron deflection", "delta_a", None),
    ("fig14_elevator", "Fig. 14", "Elevator deflection", "delta_e", None),
    ("fig15_rudder", "Fig. 15", "Rudder deflection", "delta_r", None),
)


#: Parameter names typeset as Greek letters (matplotlib's mathtext).
_GREEK = set("alpha beta gamma delta epsilon eta theta kappa lambda mu nu xi rho sigma tau phi "
             "chi psi omega".split())


def symbol(name: str) -> str:
    """A parameter's name as mathtext where it is a Greek letter (``nu``: ``$\\nu$``).

    Parameters
    ----------
    name : str
        The name.

    Returns
    -------
    str
    """
    return f"$\\{name}$" if name in _GREEK else name


def _label(r: SimulationResult) -> str:
    law = r.law
    name = law.label
    if not law.adapts and law.parameter_name is None:
        return name
    extra = law.parameter_name
    gain = f", $\\Gamma$ = {law.gain:g}" if law.adapts else ""
    return f"{name}{gain}" + (f", {symbol(extra)} = {law.parameter:g}" if extra else "")


def unit_of(res: SimulationResult, signal: str) -> str:
    """The unit of ``signal`` in ``res``'s loop (``-`` when not a named channel).

    Parameters
    ----------
    res : SimulationResult
        A run.
    signal : str
        Signal name.

    Returns
    -------
    str
    """
    if signal == "theta_norm":
        return "-"
    for c in getattr(res.loop, "channels", None) or ():
        if c.name == signal:
            return c.unit
    return "-"


def limits_of(res: SimulationResult, signal: str) -> tuple[float, float] | None:
    """The actuator stops of ``signal`` in its own units, when it is an input with finite
    limits (Fig. 13's aileron), else None.

    Parameters
    ----------
    res : SimulationResult
        A run.
    signal : str
        Signal name.

    Returns
    -------
    (low, high) or None
    """
    loop = res.loop
    if loop is None:
        return None
    for c in loop.channels:
        if c.name == signal and c.source in ("u", "u_c"):
            lo, hi = (float(b[c.index]) for b in loop.bounds)
            if not (np.isfinite(lo) or np.isfinite(hi)):
                return None
            low, high = sorted(float(c.convert(np.array([v]))[0]) for v in (lo, hi))
            return low, high
    return None


def figures_of(res: SimulationResult) -> tuple[tuple[str, str, str, str, str | None], ...]:
    """The figures of a run's loop: :data:`FIGURES` for the GTM, else one per tracked state
    (with its reference), one per input, and the tracking-error norm.

    Parameters
    ----------
    res : SimulationResult
        A run.

    Returns
    -------
    tuple of (stem, figure, title, signal, reference)
    """
    if all(f[3] in res.signals for f in FIGURES) and all(
            f[4] is None or f[4] in res.signals for f in FIGURES):
        return FIGURES
    loop = _loop_of(res)
    out: list[tuple[str, str, str, str, str | None]] = [
        (f"{b}", "", b, b, a) for a, b in loop.tracking]
    out += [(f"input_{u}", "", f"input {u}", u, None) for u in loop.input_names]
    out.append(("tracking_error_norm", "", "Tracking-error L2 norm", "tracking_error_l2", None))
    return tuple(out)


def _loop_of(res: SimulationResult) -> AdaptiveLoop:
    """The run's loop (a figure needs its channels, units and limits)."""
    if res.loop is None:
        raise OcModInputError("res", "keeps no loop (loaded from a file?): its figures need "
                              "the loop's channels; simulate it again")
    return res.loop


def plot_figure(results: Sequence[SimulationResult], signal: str, title: str,
                reference: str | None = None, quantity: str | None = None) -> Figure:
    """One signal of several runs against time, with the reference model's if given.

    Parameters
    ----------
    results : sequence of SimulationResult
        The runs.
    signal : str
        Signal name (a channel of the loop, or a generic scalar signal).
    title : str
        Figure title.
    reference : str, optional
        Reference signal drawn once, dashed (from the first run).
    quantity : str, optional
        Axis label before the unit; the title by default.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = pyplot().subplots(figsize=(9.5, 4.2), layout="constrained")
    for r in results:
        ax.plot(r.t, r[signal], lw=1.1, label=_label(r) + ("" if r.stable else " (diverged)"))
    unit = unit_of(results[0], signal)
    if reference is not None and results:
        # drawn last and dashed: visible where a law tracks it closely (Fig. 5's OCM)
        ax.plot(results[0].t, results[0][reference], "k--", lw=1.3, zorder=4,
                label="reference model")
    stops = limits_of(results[0], signal) if results else None
    if stops is not None:
        for i, v in enumerate(stops):
            if np.isfinite(v):
                ax.axhline(v, color="tab:red", ls=":", lw=1.4, zorder=3,
                           label=f"actuator stops ({stops[0]:.3g}, {stops[1]:.3g} {unit})"
                           if i == 0 or not np.isfinite(stops[0]) else None)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"{quantity or title} ({unit})")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    # beside the axes, never over the data
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig


def save_figures(results: Sequence[SimulationResult], out: str | Path, *,
                 fmt: str = "png", dpi: float = DPI) -> list[Path]:
    """Write the figures of ``results`` (:func:`figures_of`) into ``out``, one file each.

    Parameters
    ----------
    results : sequence of SimulationResult
        The runs (one or several).
    out : str or pathlib.Path
        Existing folder.
    fmt : {"png", "svg", "pdf"}, optional
        File format.
    dpi : float, optional
        Resolution, dots per inch (of raster images; 300 for print).

    Returns
    -------
    list of pathlib.Path

    Raises
    ------
    OcModInputError
        ``fmt`` is not one of the three, or ``dpi`` is not positive.
    """
    if fmt not in FORMATS:
        raise OcModInputError("format", f"must be one of {', '.join(FORMATS)}, got {fmt!r}")
    dpi = check_positive("dpi", dpi)
    out = Path(out)
    paths = []
    for stem, fig in render_figures(results):
        path = out / f"{stem}.{fmt}"
        fig.savefig(path, dpi=dpi)
        pyplot().close(fig)
        paths.append(path)
    return paths


def render_figures(results: Sequence[SimulationResult]) -> Iterator[tuple[str, Figure]]:
    """The figures of ``results`` (:func:`figures_of`), one at a time.

    Parameters
    ----------
    results : sequence of SimulationResult
        The runs (one or several).

    Yields
    ------
    (stem, figure) : tuple of (str, matplotlib.figure.Figure)
        The file stem and the figure; the caller closes it.
    """
    figures = figures_of(results[0])
    for stem, fig_no, title, sig, ref in figures:
        full = f"{title} ({fig_no} analogue)" if fig_no else title
        yield stem, plot_figure(results, sig, full, ref, quantity=title)
    if any(r.law.adapts for r in results):  # the weights: what an adaptive loop does
        yield "weights", plot_weights(results)
    loop = results[0].loop
    act = loop.actuators if loop is not None else None
    # a loop's actuator rates beside its inputs (the GTM's report keeps the paper's figures)
    if loop is not None and figures is not FIGURES and act is not None and act.dynamic \
            and not act.ideal:
        for j, name in enumerate(loop.input_names):
            yield f"rate_{name}", plot_rate(results, j)


#: Most weights drawn one by one; beyond, their norm alone.
MAX_WEIGHT_LINES = 12


def plot_weights(results: Sequence[SimulationResult]) -> Figure:
    """The adapted weights over time: each entry of ``Theta`` where the run recorded them
    (``extended``) and there are at most :data:`MAX_WEIGHT_LINES`, else their Frobenius
    norm (Rohrs' bursting is seen here first).

    Parameters
    ----------
    results : sequence of SimulationResult
        Runs of one loop.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = pyplot().subplots(figsize=(9.5, 4.2), layout="constrained")
    each = all("Theta" in r.signals and r.generic("Theta").shape[1] <= MAX_WEIGHT_LINES
               for r in results if r.law.adapts)
    for r in (r for r in results if r.law.adapts):
        tag = _label(r) + ("" if r.stable else " (diverged)")
        th = r.generic("Theta") if each else np.reshape(r.generic("theta_norm"), (-1, 1))
        for k in range(th.shape[1]):
            ax.plot(r.t, th[:, k], lw=1.1,
                    label=f"{tag}: $\\Theta_{{{k + 1}}}$" if th.shape[1] > 1 else tag)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(("weights $\\Theta$" if each else "$\\|\\Theta\\|_F$")  # Theta'Phi: u (9)
                  + " (u per unit of $\\Phi$)")
    ax.set_title("Adapted weights" if each else "Norm of the adapted weights")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig


def plot_rate(results: Sequence[SimulationResult], j: int) -> Figure:
    """The rate of actuator ``j`` between samples, with its rate limit if it has one.

    Parameters
    ----------
    results : sequence of SimulationResult
        Runs of one loop with actuator states.
    j : int
        Which input.

    Returns
    -------
    matplotlib.figure.Figure
    """
    loop = _loop_of(results[0])
    name = loop.input_names[j]
    base = unit_of(results[0], name)
    unit = "1/s" if base in ("-", "") else f"{base}/s"
    fig, ax = pyplot().subplots(figsize=(9.5, 4.2), layout="constrained")
    for r in results:
        if r.t.size > 1:
            rate = np.diff(r.generic("u")[:, j]) / r.dt  # the actuator state's rate over each step
            ax.plot(r.t[1:], rate, lw=1.1, label=_label(r) + ("" if r.stable else
                                                               " (diverged)"))
    limit = None if loop.actuators is None else loop.actuators.rate_limit
    if limit is not None:
        for v in (-limit[j], limit[j]):
            ax.axhline(v, color="tab:red", ls=":", lw=1.4, zorder=3,
                       label=f"rate limit (+-{limit[j]:.3g} {unit})" if v > 0 else None)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"rate of {name} ({unit})")
    ax.set_title(f"Actuator rate of {name}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig


def plot_tdm_curve(rows: Sequence[dict], *, linear: Sequence[dict] | None = None,
                   points: Sequence[dict] | None = None,
                   title: str = "Estimated time-delay margin (Fig. 16 analogue)") -> Figure:
    """Delay margin against ``nu`` (Fig. 16): one curve per ``Gamma``, the linear-theory
    limit and single points (MRAC's) if given.

    Parameters
    ----------
    rows : sequence of dict
        Rows of :func:`oc_mod.analysis.delay_margin.tdm_curve` (keys ``nu``, ``tdm_s``,
        ``gamma``), any number of gains.
    linear : sequence of dict, optional
        Rows with ``nu`` and ``tdm_s`` of the ``Gamma -> inf`` limit.
    points : sequence of dict, optional
        Rows drawn as single markers at ``nu = 0`` (``law``, ``gamma``, ``tdm_s``).
    title : str, optional
        Title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, ax = pyplot().subplots(figsize=(7, 4.2), layout="constrained")
    gains: dict[float, list[dict]] = {}
    for r in rows:
        gains.setdefault(r["gamma"], []).append(r)
    def margin(r: dict) -> float:
        return math.nan if r.get("tdm_s") is None else r["tdm_s"]

    for gamma, rs in gains.items():
        rs = sorted(rs, key=lambda r: r["nu"])
        line, = ax.plot([r["nu"] for r in rs], [margin(r) for r in rs], "o-",
                        label=f"simulation, $\\Gamma$ = {gamma:g}")
        # no margin claimed: the largest delay found stable, marked as a lower bound
        for status, mark in (("stable up to the cap", "^"), ("undecided", "x")):
            open_ = [r for r in rs if r.get("status") == status and r.get("lower_s")]
            if open_:
                ax.plot([r["nu"] for r in open_], [r["lower_s"] for r in open_], mark,
                        color=line.get_color(), label=f"$\\Gamma$ = {gamma:g}: {status} "
                        "(largest stable delay found)")
    if linear:
        ax.plot([r["nu"] for r in linear], [r["tdm_s"] for r in linear], "k--",
                label="linear theory, $\\Gamma \\to \\infty$")
    for r in points or ():
        label = LAWS[r["law"]].label if r["law"] in LAWS else r["law"]  # as the legends say
        ax.plot([0.0], [margin(r)], "D", label=f"{label}, $\\Gamma$ = {r['gamma']:g}")
    ax.set_xlabel("$\\nu$ (-)")
    ax.set_ylabel("time-delay margin (s)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return fig

