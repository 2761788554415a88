"""Margins you can trust (issue 20): verdicts against three-times-longer runs and the
Gamma -> inf linear theory, the scenario guard, the search cap, both gain-limit criteria,
limited_by past the bound, one library per search, the weight step's order."""

import itertools
import json
import logging
import math
import shutil

import numpy as np
import pytest

from oc_mod import MRAC, OCM, AdaptiveLoop, OcModInputError, Robustness, memo, simulate
from oc_mod.analysis.delay_margin import QuietAfter, TDMTask, tdm_curve, tdm_task
from oc_mod.analysis.gain_limit import gain_limit
from oc_mod.analysis.lti import fast_limit_margin
from oc_mod.analysis.margin_check import check_margin
from oc_mod.app.cli import main
from oc_mod.laws import EpsMod
from oc_mod.models import gtm_loop, scalar_loop, two_state_loop, wing_rock_loop
from oc_mod.numerics import Numerics

needs_cc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
GTM = gtm_loop()
NUS = [round(0.1 * i, 10) for i in range(1, 11)]


@needs_cc
@pytest.mark.parametrize("gamma", [60.0, 1e3, 1e5])
def test_fig16_margins_agree_with_runs_three_times_longer(gamma):
    rows = tdm_curve(GTM, OCM(gamma), NUS, executor="lockstep", progress=False)
    for r in rows:
        assert r["status"] == "margin", r
        assert r["upper_s"] - r["lower_s"] <= r["resolution_s"] + 1e-12
        # the evidence at both ends is in the row
        assert r["verdict_at_lower"] in ("decays", "settled")
        assert r["verdict_at_upper"] in ("growing oscillation", "saturated oscillation",
                                         "sustained oscillation", "diverged")
        assert r["horizon_at_lower"] >= 35.0 and r["limited_by"] == "loop"
        # judged at the step the answer held at half of (the row's dt)
        c = check_margin(TDMTask(GTM, OCM(gamma, r["nu"]), numerics=Numerics(dt=r["dt"]))
                         .probe(), r, factor=3.0)
        assert r["step_converged"] is True and r["tdm_half_step_s"] is not None
        assert c["agrees"], (r["nu"], c)
    assert rows[-1]["tdm_s"] > rows[0]["tdm_s"]  # Fig. 16: the margin grows with nu
    if gamma >= 1e4:
        # Gamma -> inf: below the linear theory by the 5 ms step's effect, at most 3.5 ms
        # (measured 2.4-3.1 ms; see the step-refinement test), where no surface saturates
        for r in rows:
            lin = fast_limit_margin(GTM, r["nu"]).tau
            if r["verdict_at_upper"] != "saturated oscillation":
                assert lin - 3.5e-3 <= r["tdm_s"] <= lin + r["resolution_s"], (r["nu"], lin)


@needs_cc
def test_gtm_margin_at_a_large_gain_tends_to_the_linear_theory_as_the_step_shrinks():
    lin = fast_limit_margin(GTM, 0.9).tau  # 0.15617 s
    # the search's answer at each step asked for (the row's first step tried; the row
    # reports the answer that held at half its step)
    margins = [tdm_task(TDMTask(GTM, OCM(1e5, 0.9), numerics=Numerics(dt=dt),
                                resolution=5e-4))["steps_tried"][0][1]
               for dt in (0.005, 0.0025, 0.00125)]
    # measured 0.15344, 0.15469, 0.15531 s: the gap halves with the step (first order, the
    # delay's sampling), and the extrapolation to dt = 0 lands on the theory
    assert margins[0] < margins[1] < margins[2] <= lin + 5e-4
    assert lin - margins[2] <= 1.5e-3
    assert abs(2 * margins[2] - margins[1] - lin) <= 1e-3


@needs_cc
@pytest.mark.parametrize("make", [scalar_loop, two_state_loop, wing_rock_loop],
                         ids=["scalar", "two_state", "wing_rock"])
@pytest.mark.parametrize(("gamma", "nu"), [(1e4, 0.5), (1e5, 1.0)])
def test_benchmark_margins_agree_with_long_runs_and_the_linear_theory(make, gamma, nu):
    loop = make()
    task = TDMTask(loop, OCM(gamma, nu))
    r = tdm_task(task)
    assert r["status"] == "margin"
    assert check_margin(task.probe(), r)["agrees"]
    lin = fast_limit_margin(loop, nu).tau
    # measured: within the 0.6 ms bracket or 0.6 ms beyond it
    assert r["lower_s"] - 1e-3 <= lin <= r["upper_s"] + 1e-3, (r["lower_s"], lin)


def _square(t):
    return np.sign(np.sin(0.5 * np.asarray(t, dtype=float)))


def test_an_endless_command_is_cut_and_said_or_refused():
    loop = AdaptiveLoop.matched([[1.0]], [[1.0]], [[-1.0]], [[1.0]], basis=lambda x: x,
                                theta_star=np.array([[0.5]]), command=_square, tf=30.0,
                                name="square")
    r = tdm_task(TDMTask(loop, OCM(100.0, 0.3), resolution=0.01))
    assert r["scenario"].startswith("built: the loop's command up to 15 s")
    assert r["status"] == "margin" and r["tdm_s"] > 0.05  # not 0.0 from one run
    assert r["evaluations"] > 2
    own = loop.replace(robustness=Robustness(command=_square))
    with pytest.raises(OcModInputError, match=r"command: .*not over before the judged tail"):
        tdm_task(TDMTask(own, OCM(100.0, 0.3)))
    # the remedy the message names works
    fixed = loop.replace(robustness=Robustness(command=QuietAfter(_square, 15.0)))
    assert tdm_task(TDMTask(fixed, OCM(100.0, 0.3), resolution=0.01))["tdm_s"] == \
        r["tdm_s"]


def test_a_search_cap_is_not_a_margin(capsys):
    assert main(["tdm", "--loop", "scalar", "--gamma", "100", "--nu", "0.3", "--tau-max",
                 "1e-6", "--json"]) == 0
    out = capsys.readouterr()
    row = json.loads(out.out)[0]
    assert row["status"] == "stable up to the cap"
    assert row["tdm_s"] is None and row["lower_s"] == 1e-6 and row["upper_s"] is None
    assert "no margin: stable up to the cap" in out.err


@needs_cc
def test_gain_limits_state_their_criterion_and_both_hold_from_long_runs():
    from oc_mod.analysis.delay_margin import LoopProbe
    from oc_mod.analysis.margin_check import long_run

    osc = gain_limit(GTM, MRAC(), criterion="oscillation")
    stab = gain_limit(GTM, MRAC(), criterion="stability")
    assert osc.criterion == "oscillation" and stab.criterion == "stability"
    assert osc.status == stab.status == "limit"
    assert osc.gamma_max == pytest.approx(54.4, abs=0.05)  # the high-frequency share's 0.25
    assert "high-frequency" in osc.reason
    # stable without delay up to about 26 (measured 25.77; fails at 25.9: a sustained
    # oscillation), a different and lower number than the oscillation threshold's
    assert 20.0 < stab.gamma_max < osc.gamma_max
    assert stab.gamma_fail / stab.gamma_max - 1 <= 0.01
    assert osc.step_converged is True and stab.step_converged is True  # at 2.5 ms too
    # independently: the run below the limit decays over three horizons, the one at the
    # failing gain does not
    below = long_run(LoopProbe(GTM, MRAC(0.98 * stab.gamma_max)), 0.0)
    above = long_run(LoopProbe(GTM, MRAC(stab.gamma_fail)), 0.0)
    assert below.ratio <= 1.05 and above.ratio >= 0.95


def test_limited_by_is_the_integrator_past_the_bound():
    # eps1 on the scalar loop at dt = 0.01: its runs pass the split step's bound (2) at the
    # largest gains; oc_mod 0.3 reported limited_by "loop" with a ratio of 19.6 here
    for kind in ("oscillation", "stability"):
        g = gain_limit(scalar_loop(), EpsMod(), numerics=Numerics(dt=0.01), criterion=kind)
        assert g.stiffness > 2.0
        assert g.limited_by == "integrator", (kind, g)


@needs_cc
def test_a_one_state_mrac_margin_compiles_one_library(caplog, monkeypatch, tmp_path):
    # oc_mod 0.3 compiled a library per step size and delay buffer: over 180 s and 2 GB
    monkeypatch.setenv("OC_MOD_CACHE", str(tmp_path))  # from an empty cache
    memo.clear()  # and nothing loaded in this process
    loop = scalar_loop()
    with caplog.at_level(logging.INFO, logger="oc_mod.compile"):
        rows = tdm_curve(loop, MRAC(100.0), [0.0], executor="serial", progress=False)
    assert rows[0]["status"] == "margin" and rows[0]["evaluations"] > 5
    compiles = [r for r in caplog.records if r.getMessage().startswith("compiling")]
    assert len(compiles) == 1  # every delay, step and horizon of the search: one library


@needs_cc
@pytest.mark.parametrize(("gamma", "order"), [(1e4, 2), (1e6, 1)])
def test_the_weight_step_order_numerics_states_is_the_measured_one(gamma, order):
    law = OCM(gamma, 0.1)
    ref = simulate(GTM, law, tf=10.0, numerics=Numerics(dt=0.000125, backend="compiled"))
    errs, stated = [], set()
    for dt in (0.005, 0.0025, 0.00125):
        r = simulate(GTM, law, tf=10.0, numerics=Numerics(dt=dt, backend="compiled"))
        stated.add(r.numerics()["order"])
        s = round(dt / 0.000125)
        errs.append(max(float(np.max(np.abs(r[c] - ref[c][::s]))) for c in ("p", "q", "r")))
    rates = [math.log2(a / b) for a, b in itertools.pairwise(errs)]
    assert stated == {order}
    # measured: 1.9, 2.0 at 1e4; 1.2, 1.3 at 1e6
    assert all(abs(q - order) <= 0.4 for q in rates), rates
