"""Delay margins (exact, linear theory, by simulation), the instability criterion, gain
limits and the sweep runner."""

import math

import control
import numpy as np
import pytest

from oc_mod import MRAC, OCM, OcModInputError, simulate
from oc_mod.analysis.delay_margin import LoopProbe, TDMTask, tdm_curve, tdm_task
from oc_mod.analysis.delay_search import search_margin
from oc_mod.analysis.gain_limit import gain_limit
from oc_mod.analysis.lti import fast_limit_margin, lti_delay_margin, scalar_delay_margin
from oc_mod.analysis.stability import OscillationCriterion
from oc_mod.analysis.sweep import run_sweep
from oc_mod.app.tables import parse_grid, write_table
from oc_mod.models import gtm_loop, scalar_loop, two_state_loop
from oc_mod.numerics import Numerics

SCALAR = scalar_loop(a=1.0, b=1.0, theta_star=0.5, am=-1.0)
GTM = gtm_loop()


def test_simulated_margin_of_lti_loop_equals_phase_margin_over_crossover():
    # Baseline (no adaptation): x_dot = 1.5 x + u(t - tau), u = -2 x: L(s) = 2 / (s - 1.5).
    Kx = SCALAR.controller.Kx.item()
    L = control.tf([-Kx * SCALAR.B.item()],
                   [1.0, -(SCALAR.A.item() + SCALAR.B.item() * SCALAR.theta_star.item())])
    _, pm, _, wc = control.margin(L)
    exact = math.radians(pm) / wc
    res = 1e-3
    r = search_margin(LoopProbe(SCALAR, None), resolution=res)
    assert r.status == "margin" and r.upper_s - r.tdm_s <= res
    # A rate within the criterion's tolerance counts as sustained, so the simulated margin
    # sits below the exact one by at most that tolerance over the rate's sensitivity to
    # the delay at the crossing, d Re(s) / d tau of s = alpha + beta exp(-s tau)
    beta = -L.num[0][0][0]
    s = 1j * wc
    drate = (-beta * s * np.exp(-s * exact) / (1 + beta * exact * np.exp(-s * exact))).real
    band = r.at_upper.tolerance / drate  # measured: 1.03 ms
    assert drate > 0 and r.at_upper.tolerance > 0
    assert r.tdm_s <= exact + res  # a stable verdict never beyond the exact margin
    assert exact - band - res <= r.tdm_s  # below it by the stated band at most


def test_two_state_lti_margin_by_simulation_and_by_the_characteristic_equation():
    p = two_state_loop()
    # baseline: x_dot = (A + B Theta*') x + B Kx x(t - tau)
    Kx = p.controller.Kx
    A0 = p.A + p.B @ p.theta_star.T
    A1 = p.B @ Kx
    exact = lti_delay_margin(A0, A1).tau
    # python-control: loop broken at the plant input, L = -Kx (sI - A0)^-1 B
    L = control.ss(A0, p.B, -Kx, 0)
    _, pm, _, wc = control.margin(L)
    assert math.isclose(exact, math.radians(pm) / wc, rel_tol=1e-6)
    r = search_margin(LoopProbe(p, None), resolution=1e-3)
    assert r.tdm_s - 1e-3 <= exact <= r.upper_s + 1e-3


@pytest.mark.parametrize(("alpha", "beta"), [(-1.0, -3.0), (1.5, -2.0), (0.0, -1.0), (-0.2, -5.0)])
def test_scalar_delay_margin_closed_form_and_sweep(alpha, beta):
    closed = scalar_delay_margin(alpha, beta)
    swept = lti_delay_margin([[alpha]], [[beta]])
    assert math.isclose(closed, swept.tau, rel_tol=1e-9)
    # at the margin, s = j w solves s = alpha + beta exp(-s tau)
    s = 1j * swept.omega
    assert abs(s - alpha - beta * np.exp(-s * closed)) < 1e-9


def test_scalar_delay_margin_special_cases():
    assert scalar_delay_margin(1.0, -0.5) == 0.0  # unstable without delay
    assert math.isinf(scalar_delay_margin(-2.0, -1.0))  # |beta| <= -alpha: any delay
    assert math.isinf(lti_delay_margin([[-2.0]], [[-1.0]]).tau)


@pytest.mark.parametrize("nu", [0.2, 0.5, 1.0])
def test_linear_theory_margin_of_the_scalar_plant(nu):
    a, b, ts, am = 1.0, 1.0, 0.5, -1.0
    # Gamma -> inf: Theta' Phi -> a_m e / (nu b), so x_dot = (a + b theta*) x
    #   + ((a_m - a) + a_m / nu) x(t - tau) + (terms in x_m, r)
    closed = scalar_delay_margin(a + b * ts, (am - a) + am / nu)
    assert math.isclose(fast_limit_margin(SCALAR, nu).tau, closed, rel_tol=1e-9)


@pytest.mark.parametrize("nu", [0.2, 0.5])
def test_simulated_margins_approach_the_linear_limit(nu):
    # A bias in the basis keeps Phi' Gamma Phi >= Gamma after the command ends, so the
    # fast-adaptation limit holds in the quiet tail the criterion judges.
    p = scalar_loop(basis="linear_bias").replace(theta_star=[[0.5], [0.0]])
    limit = fast_limit_margin(p, nu).tau
    assert math.isclose(limit, fast_limit_margin(SCALAR, nu).tau, rel_tol=1e-12)
    gaps = {g: abs(search_margin(LoopProbe(p, OCM(g, nu)),
                                resolution=1e-3).tdm_s - limit) for g in (3.0, 100.0)}
    # measured: nu = 0.2: 0.091 -> 0.0001 s; nu = 0.5: 0.0051 -> 0.0005 s
    assert gaps[100.0] <= 2e-3
    assert gaps[3.0] > 5 * gaps[100.0]


def test_gtm_linear_theory_margin_grows_with_nu():
    taus = [fast_limit_margin(GTM, nu).tau for nu in (0.1, 0.5, 1.0)]
    assert 0 < taus[0] < taus[1] < taus[2] < 1.0


def _t(n=4000, dt=0.005):
    return dt * np.arange(n)


def test_criterion_on_synthetic_signals():
    t = _t()
    c = OscillationCriterion(tail=10.0, detrend=-1, floor=1e-9)
    grow = np.exp(0.05 * t) * np.sin(3 * t)
    decay = np.exp(-0.05 * t) * np.sin(3 * t)
    assert not c.assess(t, grow[None], t[-1]).stable
    assert c.assess(t, decay[None], t[-1]).stable
    assert c.assess(t, 0 * t[None], t[-1]).reason == "settled"
    assert c.assess(t, decay[None], t[-1], diverged_at=3.0).reason == "diverged"
    # constant-amplitude oscillation on a stop: a limit cycle, whatever its fitted slope
    sat = np.abs(np.sin(3 * t)) > 0.95
    assert c.assess(t, np.sin(3 * t)[None], t[-1], saturated=sat).reason == \
        "saturated oscillation"
    # a drift onto a stop with the oscillation gone is not an oscillation
    drift_sat = t > 15.0
    quiet = np.where(t < 5, np.sin(3 * t), 1e-12)
    assert c.assess(t, quiet[None], t[-1], saturated=drift_sat).stable
    # a slow real mode does not count once detrended (the GTM's), a growing oscillation does
    c2 = OscillationCriterion(tail=10.0, detrend=2, floor=1e-9)
    slow = 1e-3 * np.exp(0.03 * t) + np.exp(-0.5 * t) * np.sin(3 * t)
    assert c2.assess(t, slow[None], t[-1]).stable
    assert not c2.assess(t, (slow + 1e-2 * grow)[None], t[-1]).stable


def test_gain_limits_are_the_loops_at_either_step():
    """MRAC's limit is a property of the loop: the same at 5 and 10 ms and with either
    weight step. The OCM has none up to the cap with the exact weight step; with RK4 on the
    weights its 'limit' is RK4's, found only after confirming at smaller steps, and flagged
    as the integrator's (measured 39821 at 5 ms, 20019 at 10 ms: Gamma dt about 200)."""
    for dt in (0.005, 0.01):
        mrac = gain_limit(GTM, MRAC(), numerics=Numerics(dt=dt), criterion="oscillation")
        assert mrac.gamma_max == pytest.approx(54.4, rel=0.01) and mrac.limited_by == "loop"
        assert "oscillation" in mrac.reason
        ocm = gain_limit(GTM, OCM(), numerics=Numerics(dt=dt), criterion="oscillation")
        assert ocm.gamma_max is None and ocm.searched_up_to == 1e7 and ocm.limited_by == "loop"
        assert ocm.stiffness < 1.0  # half the exact step's bound
    coupled = gain_limit(GTM, OCM(), numerics=Numerics(weight_step="coupled", dt=0.01),
                         criterion="oscillation")
    # RK4's limit, not the loop's: it moves with the step (20019 at 10 ms, 39821 at 5 ms),
    # so no limit is claimed; the ratio before the blow-up is within a factor two of RK4's
    # bound 2.785 at both steps
    assert coupled.status == "undecided" and coupled.gamma_max is None
    assert coupled.limited_by == "integrator" and coupled.step_converged is False
    (h1, g1, _), (h2, g2, _) = coupled.steps
    assert (h1, h2) == (0.01, 0.005) and g2 / g1 == pytest.approx(2.0, rel=0.02)
    assert coupled.stiffness > 0.5 * 2.785 and "not converged in the step" in coupled.reason


def test_gain_limit_confirms_below_its_answer(monkeypatch):
    """An isolated passing point above a failure is not the answer: a criterion that fails
    only on [600, 700) (inside the half-decade below the bisection's answer) makes the
    search restart below 600."""
    import importlib

    from oc_mod.analysis.stability import Verdict

    gl = importlib.import_module("oc_mod.analysis.gain_limit")  # the module, not the function

    def fake(self, gamma, dt):
        self.runs += 1
        ok = not (600 <= gamma < 700 or gamma >= 1000)
        return Verdict(ok, float("nan"), "fake", 0.01, 2.0, dt)

    monkeypatch.setattr(gl._Run, "at", fake)
    r = gl.gain_limit(SCALAR, MRAC(), numerics=Numerics(dt=0.01), criterion="oscillation")
    # doubling 1, 2, ..., 512 passes and 1024 fails: bisection alone would answer ~1000
    assert r.gamma_max < 600 <= r.gamma_fail < 700 and r.gamma_fail / r.gamma_max < 1.02


def test_sweep_same_results_serial_process_and_dask(executors):
    tasks = [TDMTask(SCALAR, OCM(20.0, nu), numerics=Numerics(dt=0.002), resolution=5e-3)
             for nu in (0.3, 0.6, 1.0)]
    serial = run_sweep(tdm_task, tasks, executor="serial", progress=False)
    pool = run_sweep(tdm_task, tasks, executor=executors["process"], progress=False)
    dask = run_sweep(tdm_task, tasks, executor=executors["dask"], progress=False)
    assert serial == pool == dask
    assert [r["nu"] for r in dask] == [0.3, 0.6, 1.0]
    assert serial[0]["tdm_s"] < serial[2]["tdm_s"]


def test_write_table(tmp_path):
    rows = [{"law": "ocm", "nu": 0.1, "tdm_s": 0.05}, {"law": "mrac", "tdm_s": 0.0}]
    csv_path, json_path = write_table(rows, tmp_path / "t")
    assert csv_path.read_text().splitlines()[0] == "law,nu,tdm_s"
    import json

    assert json.loads(json_path.read_text()) == rows


@pytest.mark.parametrize(("text", "name", "words"), [
    ("", "nu", "empty"), (" , ", "nu", "empty"), ("0,0.5", "nu", "MRAC"),
    ("-0.1", "nu", "> 0"), ("a,b", "nu", "not numbers"), ("1,0.5,...,2", "nu", "increase"),
    ("0.1,...,1", "nu", "range"),
])
def test_bad_grids(text, name, words):
    with pytest.raises(OcModInputError, match=words):
        parse_grid(text, name)


def test_grid_ranges():
    assert parse_grid("0.1,0.2,...,1", "nu") == pytest.approx([0.1 * i for i in range(1, 11)])
    assert parse_grid("0.5, 1, 2", "nu") == [0.5, 1.0, 2.0]


def test_bad_sweep_inputs():
    with pytest.raises(OcModInputError, match="empty"):
        run_sweep(tdm_task, [])
    with pytest.raises(OcModInputError, match="delay"):
        LoopProbe(SCALAR)(-0.1)
    with pytest.raises(OcModInputError, match="nu"):
        tdm_curve(GTM, OCM(10.0), [0.0], executor="serial", progress=False)
    with pytest.raises(OcModInputError, match="resolution"):
        search_margin(LoopProbe(SCALAR), resolution=0.0)


@pytest.mark.parametrize("gamma", [1e3, 3e3, 1e5])
def test_scalar_margin_at_large_gains_is_the_loops(gamma):
    """Issue 10's plant (a = b = 1, theta* = 2, a_m = -1, nu = 0.5): the margin is
    arccos(0.75) / sqrt(7) = 0.2732 s for every Gamma >= 10 (closed form of the fast-limit
    loop); RK4 on the weights reported 0.2156 s at 1e3 and 0.0444 s at 3e3 at dt = 1 ms.
    With the exact weight step: 0.2731 s at each gain (measured), the verdict the loop's."""
    loop = scalar_loop(a=1.0, b=1.0, theta_star=2.0, am=-1.0)
    r = tdm_task(TDMTask(loop, OCM(gamma, 0.5), numerics=Numerics(dt=1e-3)))
    assert abs(r["tdm_s"] - math.acos(0.75) / math.sqrt(7.0)) < 2e-3
    assert r["limited_by"] == "loop" and r["weight_step"] == "exact"
    assert r["stiffness_ratio"] < 1.0


def test_bisection_stops_at_the_floating_point_spacing():
    """A resolution below the spacing of the numbers around the margin ends (it never did)."""
    import time

    from oc_mod.analysis.stability import Verdict

    t0 = time.perf_counter()
    r = search_margin(lambda tau: Verdict(tau < 0.1, math.nan, "fake"), resolution=1e-300)
    assert time.perf_counter() - t0 < 5.0
    assert r.tdm_s < 0.1 <= r.upper_s and r.upper_s - r.tdm_s <= 2 * math.ulp(0.1)


def test_table_stems_keep_their_dots(tmp_path):
    csv_path, json_path = write_table([{"nu": 0.1}], tmp_path / "sweep_nu0.1")
    assert (csv_path.name, json_path.name) == ("sweep_nu0.1.csv", "sweep_nu0.1.json")


def test_a_delay_as_long_as_the_horizon_is_refused():
    from oc_mod import simulate

    with pytest.raises(OcModInputError, match=r"delay: .* not shorter than the horizon"):
        simulate(SCALAR, MRAC(10.0), tf=1.0, delay=1.0)


def test_past_the_scalar_margin_the_weight_is_pinned_at_the_fast_limit_value():
    # docs/robustness.md: after the command ends e ~ -x, the fixed point of (11) is
    # Theta = -a_m / (nu b) = 2, and a growing oscillation speeds its own adaptation
    loop = scalar_loop(a=1.0, b=1.0, theta_star=2.0, am=-1.0)
    res = simulate(loop, OCM(10.0, 0.5), tf=60.0, delay=0.29, numerics=Numerics(dt=0.001),
                   extended=True, command=loop.robustness.command)
    t, x = res.t, res.generic("x")[:, 0]
    theta, e = res.generic("Theta")[:, 0], res.generic("e")[:, 0]
    late = t >= 30.0
    assert np.median(e[late] / x[late]) == pytest.approx(-1.0, abs=1e-3)
    assert np.mean(theta[late]) == pytest.approx(2.0, abs=1e-3)
    rate = [np.mean(10.0 * x[(t >= a) & (t < a + 10.0)] ** 2) for a in (20.0, 30.0, 40.0)]
    assert rate[1] > 10 * rate[0] and rate[2] > 10 * rate[1]  # growing, ever faster adapted
