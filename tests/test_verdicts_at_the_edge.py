"""Verdicts judged against the equilibrium, and no margin or limit of zero (issue 33,
items 2 and 4): a steady offset is stability, an oscillation needs a periodic part, and
a loop that fails without any delay (or at every gain) has no margin (no limit) at all."""

import numpy as np
import pytest

import oc_mod
from oc_mod import MRAC, OCM, Numerics, SigmaMod
from oc_mod.analysis.gain_limit import gain_limit
from oc_mod.analysis.stability import OscillationCriterion

CRIT = OscillationCriterion(tail=10.0, detrend=-1)
T = np.linspace(0.0, 60.0, 6001)


def _judge(e):
    return CRIT.assess(T, np.atleast_2d(e), 60.0, final=True, quiet_from=30.0)


def test_a_constant_offset_settles_and_states_it():
    v = _judge(0.02 + 0.0 * T)  # was "sustained oscillation" (judged against zero)
    assert v.stable is True and v.reason == "settles to an offset"
    assert v.offset == pytest.approx(0.02, rel=1e-12)
    assert "offset 0.02" in v.evidence()


def test_an_offset_with_a_decaying_transient_settles():
    v = _judge(0.3 + 0.05 * np.exp(-0.2 * T) * np.sin(3.0 * T))
    assert v.stable is True
    assert v.offset == pytest.approx(0.3, rel=1e-3)


def test_an_oscillation_about_an_offset_is_sustained_with_its_frequency():
    # no zero crossing of the error itself: the frequency is the deviation's
    v = _judge(0.5 + 0.1 * np.sin(2.0 * T))
    assert v.stable is False and v.reason == "sustained oscillation"
    # zero crossings over the last 5 s window: resolution pi / 5 rad/s
    assert abs(v.frequency - 2.0) <= np.pi / 5


def test_ocm_on_rohrs_loop_has_a_margin_beyond_its_bias():
    # OCM under r = 2 settles to its bias (Theorem 3): before, the zero-delay run read as a
    # sustained oscillation and the margin as 0.0
    m = oc_mod.delay_margin(oc_mod.rohrs_loop("step"), OCM(1.0, 0.1),
                            numerics=Numerics(dt=1e-3), resolution=4e-3, tau_max=1.0)
    row = m.to_dict()
    assert row["status"] == "margin" and row["tdm_s"] > 0.05
    assert row["verdict_at_lower"] in ("settles to an offset", "decays")


def test_a_loop_unstable_without_delay_has_no_margin_not_a_margin_of_zero():
    m = oc_mod.delay_margin(oc_mod.rohrs_loop("step"), SigmaMod(1.0, 0.1),
                            numerics=Numerics(dt=1e-3), resolution=4e-3, tau_max=1.0)
    row = m.to_dict()
    assert row["status"] == "unstable without delay"
    assert row["tdm_s"] is None and row["lower_s"] is None
    assert row["verdict_at_upper"] == "sustained oscillation"
    assert row["frequency_at_upper"] > 0  # a periodic part, found


def test_a_gain_search_failing_at_its_lowest_gain_has_no_limit():
    g = gain_limit(oc_mod.rohrs_loop("sine"), MRAC(1.0), numerics=Numerics(dt=1e-3),
                   criterion="oscillation", gamma_start=3.0, gamma_cap=100.0)
    assert g.status == "unstable at every gain tried"
    assert g.gamma_max is None and g.gamma_fail == 3.0


def test_a_divergence_that_does_not_move_with_the_step_is_the_loops():
    # Rohrs' burst: diverges at 21.289 s, 21.2885 s at half the step; the stiffness ratio
    # is 21 at the blow-up itself but 0.3 before it (was reported as NUMERICAL)
    loop = oc_mod.rohrs_loop("sine")
    res = oc_mod.simulate(loop, MRAC(1.0), tf=30.0)
    half = oc_mod.simulate(loop, MRAC(1.0), tf=30.0, numerics=Numerics(dt=5e-4))
    assert abs(half.diverged_at - res.diverged_at) <= 2 * res.dt
    assert res.stiffness > res.stiffness_bound > res.stiffness_before
    assert res.numerics()["limited_by"] == "loop"
    assert res.numerics()["stiffness_ratio_before_blowup"] == res.stiffness_before


def test_a_divergence_that_moves_with_the_step_is_the_integrators():
    # MRAC at Gamma = 1e6 with the weights integrated by RK4: past the step's bound before
    # the blow-up at dt = 0.01 s; in range at half the step
    loop = oc_mod.scalar_loop()
    res = oc_mod.simulate(loop, MRAC(1e6), tf=5.0,
                          numerics=Numerics(dt=0.01, weight_step="coupled"))
    half = oc_mod.simulate(loop, MRAC(1e6), tf=5.0,
                           numerics=Numerics(dt=0.005, weight_step="coupled"))
    assert not res.stable and half.stable
    assert res.stiffness_before > res.stiffness_bound
    assert res.numerics()["limited_by"] == "integrator"


def test_the_command_line_says_which_evidence_decided(capsys):
    from oc_mod.app.cli import main

    assert main(["simulate", "--loop", "rohrs", "--law", "mrac", "--gamma", "1",
                 "--tf", "30"]) == 0
    out = capsys.readouterr().out
    assert "the loop's, not the integrator's: at half the step it diverges at 21.2885 s" in out
    assert "before the blow-up" in out and "NUMERICAL" not in out
    assert main(["simulate", "--loop", "scalar", "--law", "mrac", "--gamma", "1e6",
                 "--dt", "0.01", "--tf", "5", "--weight-step", "coupled"]) == 0
    out = capsys.readouterr().out
    assert "NUMERICAL: in range at half the step" in out


@pytest.mark.skipif(__import__("shutil").which("gcc") is None, reason="gcc not installed")
def test_a_transient_that_grows_and_then_decays_is_stable_in_a_gain_limit():
    # MRAC on the damaged GTM at Gamma = 32 without delay: its 6-7 rad/s mode grows for
    # about 90 s and then decays. The margin scenario's cap (3 x 30 s) reads the growth as
    # instability; the gain limit's (10 x) sees the decay, and says when the peak was
    from oc_mod.analysis.gain_limit import GAIN_LIMIT_CAP
    from oc_mod.analysis.probe import LoopProbe

    gtm = oc_mod.gtm_loop()
    short = LoopProbe(gtm, MRAC(32.0)).run_at(0.0, 0.005)
    long = LoopProbe(gtm, MRAC(32.0), cap=GAIN_LIMIT_CAP).run_at(0.0, 0.005)
    assert short.stable is False and short.reason == "growing oscillation"
    assert long.stable is True and long.reason == "decays" and long.horizon > 90.0
    assert 60.0 < long.peak_at < long.horizon
    # independently: the tracking error of one run to the decided horizon, in 15 s windows
    res = oc_mod.simulate(gtm, MRAC(32.0), tf=long.horizon,
                          command=LoopProbe(gtm, MRAC(32.0)).command[0])
    e, _ = res.tracking_channels()
    win = [float(np.sqrt(np.mean(e[:, (res.t >= a) & (res.t < a + 15.0)] ** 2)))
           for a in np.arange(15.0, long.horizon - 14.9, 15.0)]
    k = int(np.argmax(win))
    assert 0 < k < len(win) - 1 and win[-1] < 0.2 * win[k]  # grew, then fell


@pytest.mark.skipif(__import__("shutil").which("gcc") is None, reason="gcc not installed")
def test_gain_limit_rows_carry_a_margin_rows_evidence_and_say_what_they_mean():
    g = gain_limit(oc_mod.rohrs_loop("step"), MRAC(1.0), criterion="stability", gamma_cap=64.0,
                   rel_resolution=0.1).to_dict()
    m = oc_mod.delay_margin(oc_mod.rohrs_loop("step"), MRAC(1.0), resolution=4e-3).to_dict()
    for row in (g, m):
        for key in ("verdict_at_lower", "rate_at_lower", "horizon_at_lower",
                    "verdict_at_upper", "rate_at_upper", "horizon_at_upper",
                    "amplitude_at_upper", "frequency_at_upper", "peak_time_at_lower",
                    "meaning"):
            assert key in row, key
    assert g["status"] == "limit" and g["verdict_at_lower"] is not None
    # the limit holds at half its step: both ends judged again there
    assert g["step_converged"] is True and g["gamma_max_half_step"] == g["gamma_max"]
    assert [s[0] for s in g["steps_tried"]] == [g["dt"], g["dt"] / 2]
    assert f"within {g['horizon_at_lower']:g} s" in g["meaning"]
    assert m["meaning"].startswith(f"stable with {m['lower_s']:g} s beyond the loop's own 0 s")
    assert f"by {m['horizon_at_upper']:g} s" in m["meaning"]


@pytest.mark.skipif(__import__("shutil").which("gcc") is None, reason="gcc not installed")
def test_the_gtm_margin_at_a_large_gain_is_the_one_that_holds_at_half_the_step():
    # OCM, Gamma = 1e5, nu = 0.1: 0.0181 s at dt = 5 ms, which moves at 2.5 ms; the answer
    # reported is 2.5 ms's, which holds at 1.25 ms, and a whole search at a quarter of the
    # step (1.25 ms) finds it too
    from oc_mod.analysis.delay_margin import TDMTask
    from oc_mod.analysis.delay_search import search_margin

    row = oc_mod.tdm_curve(oc_mod.gtm_loop(), OCM(1e5), [0.1], executor="lockstep",
                           progress=False)[0]
    assert row["steps_tried"][0][:2] == [0.005, pytest.approx(0.0181, abs=6e-4)]
    assert row["step_converged"] is True and row["dt"] == 0.0025
    assert abs(row["tdm_half_step_s"] - row["tdm_s"]) <= row["resolution_s"] + 1e-12
    quarter = search_margin(TDMTask(oc_mod.gtm_loop(), OCM(1e5, 0.1),
                                    numerics=Numerics(dt=0.00125)).probe(), resolution=1e-3)
    assert quarter.status == "margin"
    assert abs(quarter.tdm_s - row["tdm_s"]) <= 1e-3 + 1e-12


def test_an_answer_that_moves_at_every_halving_is_undecided():
    from oc_mod.analysis.delay_search import TDMResult, converge_in_step

    def margin(tau):
        return TDMResult(tau, tau + 1e-3, 1e-3, 5, "growing oscillation", lower_s=tau)

    # each halving moves the answer by 5 ms: no step is trusted
    answers = {0.01: 0.10, 0.005: 0.105, 0.0025: 0.11, 0.00125: 0.115}
    got = converge_in_step([margin(0.10)], 0.01,
                           lambda ids, prev, h: [margin(answers[h]) for _ in ids])[0]
    assert got.converged is False and got.result.status == "undecided"
    assert got.result.tdm_s is None and "not converged in the step" in got.result.verdict_at_upper
    held = converge_in_step([margin(0.10)], 0.01,
                            lambda ids, prev, h: [margin(0.1005) for _ in ids])[0]
    assert held.converged is True and held.result.tdm_s == 0.10 and held.dt == 0.01
