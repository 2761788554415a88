"""Every figure renders non-empty and labelled: units on both axes, a legend beside the axes,
Fig. 13's aileron stops, Fig. 5's reference on top, Fig. 16's MRAC point and linear theory."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg
import matplotlib.pyplot as plt
import numpy as np
import pytest

from oc_mod.app.compare import compare
from oc_mod.app.loopspec import load_loop
from oc_mod.app.plotting import FIGURES, limits_of, plot_tdm_curve, render_figures
from oc_mod.laws import MRAC, OCM


@pytest.fixture(scope="module")
def gtm_runs():
    return compare(tf=10.0)


def _check_labelled(fig: plt.Figure, path) -> None:
    (ax,) = fig.axes
    assert ax.get_title()
    assert ax.get_xlabel().endswith(")") and "(" in ax.get_xlabel()
    ylabel = ax.get_ylabel()
    assert ylabel.endswith(")") and ylabel[ylabel.rindex("(") + 1:-1], ylabel
    data = [ln for ln in ax.get_lines() if len(ln.get_xdata()) > 1]
    assert data and all(np.all(np.isfinite(ln.get_ydata())) for ln in data)
    leg = ax.get_legend()
    assert leg is not None and leg.get_texts()
    fig.canvas.draw()
    box, axbox = leg.get_window_extent(), ax.get_window_extent()
    assert box.x0 >= axbox.x1 - 1, "the legend overlaps the axes"
    fig.savefig(path, dpi=60)
    img = mpimg.imread(path)
    assert img.size and float(np.std(img[..., :3])) > 0.01  # not blank


def test_every_gtm_figure_renders_labelled(gtm_runs, tmp_path):
    stems = []
    for stem, fig in render_figures(gtm_runs):
        _check_labelled(fig, tmp_path / f"{stem}.png")
        stems.append(stem)
        plt.close(fig)
    assert stems == [f[0] for f in FIGURES] + ["weights"]  # the paper's, then the weights


def test_fig13_marks_the_aileron_stops(gtm_runs):
    from oc_mod.models.gtm import SurfaceActuators, Trim

    figs = dict(render_figures(gtm_runs))
    ax = figs["fig13_aileron"].axes[0]
    stops = [ln for ln in ax.get_lines() if ln.get_linestyle() == ":"]
    assert len(stops) == 2
    # independently: the trim deflection plus the perturbation limits, in degrees
    trim = Trim()
    lo, hi = (np.degrees(b[0]) + trim.delta_a_deg
              for b in SurfaceActuators().perturbation_limits(trim))
    assert sorted(float(ln.get_ydata()[0]) for ln in stops) == pytest.approx(sorted([lo, hi]),
                                                                             abs=1e-9)
    assert limits_of(gtm_runs[0], "delta_a") == pytest.approx((min(lo, hi), max(lo, hi)))
    assert any("actuator stops" in t.get_text() for t in ax.get_legend().get_texts())
    # the aileron reaches its stop in these runs: the marks are where the data is cut off
    da = gtm_runs[-1]["delta_a"]
    assert np.max(da) == pytest.approx(max(lo, hi), abs=1e-6)
    for f in figs.values():
        plt.close(f)


def test_fig5_reference_stays_visible_over_ocm(gtm_runs):
    figs = dict(render_figures(gtm_runs))
    ax = figs["fig05_pitch_rate"].axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    ref = lines["reference model"]
    ocm = next(ln for k, ln in lines.items() if k.startswith("optimal control"))
    assert ref.get_linestyle() == "--" and ref.get_zorder() > ocm.get_zorder()
    # OCM tracks it within the line width: without the order the reference would be hidden
    assert np.max(np.abs(ocm.get_ydata() - ref.get_ydata())) < 0.5
    for f in figs.values():
        plt.close(f)


@pytest.mark.parametrize("name", ["scalar", "wing-rock"])
def test_benchmark_figures_have_units(name, tmp_path):
    from oc_mod import simulate
    from oc_mod.laws import MRAC, OCM

    loop = load_loop(name)
    runs = [simulate(loop, MRAC(), tf=2.0), simulate(loop, OCM(), tf=2.0)]
    for stem, fig in render_figures(runs):
        _check_labelled(fig, tmp_path / f"{stem}.png")
        plt.close(fig)


def test_fig16_shows_mrac_and_linear_theory(tmp_path):
    from oc_mod.analysis.delay_margin import tdm_curve
    from oc_mod.analysis.lti import fast_limit_margin

    loop = load_loop("scalar")
    # a coarse search: this tests the figure; the margins have their own tests
    kw = {"executor": "serial", "progress": False, "resolution": 0.02}
    ocm = tdm_curve(loop, OCM(10.0), [0.2, 0.5], **kw)
    mrac = tdm_curve(loop, MRAC(10.0), **kw)
    linear = [{"nu": nu, "tdm_s": fast_limit_margin(loop, nu).tau} for nu in (0.2, 0.5)]
    fig = plot_tdm_curve(ocm, linear=linear, points=mrac)
    _check_labelled(fig, tmp_path / "fig16.png")
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any(t.startswith("linear theory") for t in labels)
    # the law named as every legend names it (its label), the gain typeset
    assert any(t.startswith("MRAC, $\\Gamma$ = 10") for t in labels)
    marker = next(ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("MRAC"))
    assert mrac[0]["status"] == "margin"
    assert list(marker.get_xdata()) == [0.0] and marker.get_ydata()[0] == mrac[0]["tdm_s"]
    plt.close(fig)


def test_the_weights_are_drawn_one_by_one_where_few_and_typeset():
    import oc_mod
    from oc_mod.app.plotting import plot_weights

    res = oc_mod.simulate(oc_mod.rohrs_loop(), oc_mod.MRAC(1.0), tf=5.0, extended=True,
                          numerics=oc_mod.Numerics(weight_step="coupled"))
    ax = plot_weights([res]).axes[0]
    assert len(ax.lines) == 2  # k_y and k_r: Rohrs' two gains
    np.testing.assert_array_equal(ax.lines[0].get_ydata(), res.generic("Theta")[:, 0])
    assert "$\\Gamma$ = 1" in ax.lines[0].get_label() and "$\\Theta_{1}$" in ax.lines[0].get_label()
    norm = plot_weights([oc_mod.simulate(oc_mod.rohrs_loop(), oc_mod.MRAC(1.0), tf=1.0)])
    assert len(norm.axes[0].lines) == 1 and "$\\|\\Theta\\|_F$" in norm.axes[0].get_ylabel()


def test_figures_in_svg_or_pdf_and_at_a_print_resolution(tmp_path, capsys):
    from oc_mod.app.cli import main

    svg = tmp_path / "svg"
    assert main(["simulate", "--loop", "scalar", "--tf", "2", "--plot", str(svg),
                 "--format", "svg"]) == 0
    files = sorted(f for f in svg.iterdir() if not f.name.startswith("."))  # the folder's mark
    assert files and all(f.suffix == ".svg" for f in files)
    assert files[0].read_text()[:200].lstrip().startswith("<?xml")
    low, high = tmp_path / "low", tmp_path / "high"
    for out, dpi in ((low, "50"), (high, "200")):
        assert main(["simulate", "--loop", "scalar", "--tf", "2", "--plot", str(out),
                     "--dpi", dpi]) == 0
    a = mpimg.imread(sorted(low.glob("*.png"))[0])
    b = mpimg.imread(sorted(high.glob("*.png"))[0])
    assert b.shape[0] == pytest.approx(4 * a.shape[0], rel=0.02)  # pixels scale with dpi
    pdf = tmp_path / "curve.pdf"
    assert main(["tdm", "--linear", "--nu", "0.5", "--plot", str(pdf)]) == 0
    assert pdf.read_bytes()[:5] == b"%PDF-"
    capsys.readouterr()
    assert main(["simulate", "--loop", "scalar", "--tf", "2", "--plot",
                 str(tmp_path / "bad"), "--dpi", "0"]) == 2
    err = capsys.readouterr().err
    assert "dpi" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "bad").exists() or not any((tmp_path / "bad").iterdir())
    with pytest.raises(SystemExit) as exc:  # argparse's own refusal of a choice
        main(["simulate", "--loop", "scalar", "--plot", str(tmp_path / "x"), "--format", "gif"])
    assert exc.value.code == 2 and "--format" in capsys.readouterr().err
