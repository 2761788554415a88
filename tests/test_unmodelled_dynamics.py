"""The loop as the user wrote it: truth plants with states of their own (Rohrs'
counterexample), actuator models, initial weights, and the loop's own delay in every tool.

Each numeric claim is checked against the equations written out here and integrated by
SciPy's ``solve_ivp`` at tight tolerances.
"""

import shutil
import subprocess
from pathlib import Path

import casadi as ca
import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import oc_mod
from oc_mod import MRAC, OCM, Actuators, AdaptiveLoop, Numerics, OcModInputError, Truth, simulate
from oc_mod.analysis.gain_limit import GainCriterion, gain_limit
from oc_mod.app.campaign import campaign
from oc_mod.codegen import write_controller
from oc_mod.codegen.fmu import fmu_variables
from oc_mod.sim.sampled import python_controller

needs_cc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")


def _rohrs_reference(r, gamma, tf, theta0=(0.65, -1.14)):
    """Rohrs' loop written out: y' = -y + 2 v, v'' = -30 v' - 229 v + 229 u, x_m' = -3 x_m
    + 3 r, u = -Theta' [y; r], Theta' = -Gamma [y; r] e P B with P B = 1 (Q = 3),
    e = x_m - y. Returns the solution and the time ||Theta|| reaches 1e6 (None: never)."""

    def f(t, s):
        y, v, vd, xm, t1, t2 = s
        rr = r(t)
        u = -(t1 * y + t2 * rr)
        e = xm - y
        return [-y + 2 * v, vd, -229 * v - 30 * vd + 229 * u, -3 * xm + 3 * rr,
                -gamma * y * e, -gamma * rr * e]

    def blow(t, s):
        return np.hypot(s[4], s[5]) - 1e6
    blow.terminal = True
    sol = solve_ivp(f, (0, tf), [0, 0, 0, 0, *theta0], method="DOP853", rtol=1e-11,
                    atol=1e-12, events=blow, dense_output=True)
    t_blow = float(sol.t_events[0][0]) if sol.t_events[0].size else None
    return sol, t_blow


def test_rohrs_mrac_bursts_under_the_sinusoid_when_the_written_out_equations_do():
    loop = oc_mod.rohrs_loop("sine")
    assert (loop.n, loop.n_plant) == (1, 3)
    _, t_ref = _rohrs_reference(loop.command, 1.0, 40.0)
    assert t_ref is not None and 15.0 < t_ref < 30.0  # the classic burst
    for ws in ("exact", "coupled"):
        res = simulate(loop, MRAC(1.0), tf=40.0, numerics=Numerics(weight_step=ws))
        assert not res.stable
        # cut at the first sample past the weight limit: within two steps of the event
        assert abs(res.diverged_at - t_ref) <= 2e-3, (ws, res.diverged_at, t_ref)


def test_rohrs_mrac_under_the_constant_command_converges_to_the_written_out_gains():
    loop = oc_mod.rohrs_loop("step")
    sol, t_ref = _rohrs_reference(loop.command, 1.0, 60.0)
    assert t_ref is None
    res = simulate(loop, MRAC(1.0), tf=60.0, extended=True,
                   numerics=Numerics(weight_step="coupled"))
    assert res.stable
    theta = res.generic("Theta")
    np.testing.assert_allclose(theta[-1], sol.y[4:, -1], rtol=0, atol=1e-8)
    # the unmodelled states are in the result, and y = x_t[0]
    xt = res.generic("x_truth")
    assert xt.shape == (res.t.size, 3)
    np.testing.assert_array_equal(xt[:, 0], res.generic("x")[:, 0])
    np.testing.assert_allclose(xt[-1], sol.sol(60.0)[:3], rtol=0, atol=1e-8)
    # the gains converged: the last 10 s move by less than 1e-6
    assert np.max(np.abs(theta[-1] - theta[res.t.searchsorted(50.0)])) < 1e-6


def test_a_state_space_truth_with_unmodelled_states_before_the_modelled_part():
    # x_t = [w, x]: a lag w = 5/(s+5) u before the design model x' = -x + 2 w; C = [0 1]
    truth = ct.ss([[-5.0, 0.0], [2.0, -1.0]], [[5.0], [0.0]], [[0.0, 1.0]], [[0.0]])
    loop = AdaptiveLoop.matched([[-1.0]], [[2.0]], [[-3.0]], [[3.0]], basis=lambda x: x,
                                truth=truth, command=lambda t: np.ones_like(t), tf=5.0,
                                x0=[0.2])
    assert loop.n_plant == 2
    np.testing.assert_allclose(loop.plant_initial_state(), [0.0, 0.2])  # least norm
    res = simulate(loop, OCM(10.0, 0.2), numerics=Numerics(weight_step="coupled"),
                   extended=True)
    P = loop.P[0, 0]
    B = 2.0

    def f(t, s):
        w, x, xm, th = s
        u = -1.0 * x + 1.5 - th * x  # K_x = -1, K_r = 1.5 (matching), r = 1
        e = xm - x
        thd = -10.0 * x * (e * P - 0.2 * x * th * B * P / -3.0) * B  # eq. (11)
        return [-5 * w + 5 * u, 2 * w - x, -3 * xm + 3.0, thd]

    sol = solve_ivp(f, (0, 5.0), [0, 0.2, 0.2, 0], method="DOP853", rtol=1e-12, atol=1e-13,
                    t_eval=res.t)
    np.testing.assert_allclose(res.generic("x_truth"), sol.y[:2].T, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.generic("Theta")[:, 0], sol.y[3], rtol=0, atol=1e-9)


def test_a_state_space_truth_equal_to_the_design_model_changes_nothing():
    kw = dict(basis=lambda x: ca.vertcat(x[0], x[1] ** 2), command=lambda t: np.sin(t),
              tf=4.0, x0=[0.1, -0.2])
    A, B = [[0.0, 1.0], [-2.0, -1.0]], [[0.0], [1.0]]
    Am, Bm = [[0.0, 1.0], [-4.0, -2.8]], [[0.0], [4.0]]
    plain = AdaptiveLoop.matched(A, B, Am, Bm, **kw)
    same = AdaptiveLoop.matched(A, B, Am, Bm, truth=ct.ss(A, B, np.eye(2), 0), **kw)
    for law in (MRAC(20.0), OCM(20.0, 0.3)):
        a, b = simulate(plain, law), simulate(same, law)
        np.testing.assert_allclose(b.generic("x"), a.generic("x"), rtol=0, atol=1e-14)


def test_a_nonlinear_truth_of_its_own_and_the_linear_theory_on_the_whole_plant():
    # a cubic stiffness on an unmodelled mode: the truth takes CasADi symbols
    t = Truth(f=lambda z, u: ca.vertcat(-z[0] + 2 * z[1], z[2],
                                        -400 * z[1] - 28 * z[2] - 10 * z[1] ** 3 + 400 * u[0]),
              h=lambda z: z[0], n_states=3)
    loop = AdaptiveLoop.matched([[-1.0]], [[2.0]], [[-3.0]], [[3.0]], basis=lambda x: x,
                                truth=t, command=lambda s: np.ones_like(s), tf=10.0)
    res = simulate(loop, OCM(5.0, 0.1))
    assert res.stable and res.generic("x_truth").shape[1] == 3
    # the linearised fast-limit loop has the truth's states: 3 plant + 1 reference
    from oc_mod.analysis.lti import linear_delay_system
    A0, A1 = linear_delay_system(loop, 0.5)
    assert A0.shape == A1.shape == (4, 4)
    # the plant block is the truth's Jacobian at rest; the (delayed) input enters its third
    # row only, and the delay-free loop A0 + A1 is Hurwitz here
    np.testing.assert_allclose(A0[:3, :3], [[-1, 2, 0], [0, 0, 1], [0, -400, -28]], atol=1e-12)
    assert np.all(A1[[0, 1, 3]] == 0) and np.any(A1[2] != 0)
    assert np.max(np.linalg.eigvals(A0 + A1).real) < 0


@pytest.mark.parametrize("given, problem", [
    (ct.ss([[-1.0, 0], [0, -2]], [[1.0], [1.0]], np.eye(2), np.zeros((2, 1))), "C of shape"),
    (ct.ss([[-1.0, 0], [0, -2]], [[1.0], [1.0]], [[1.0, 0.0]], [[0.5]]), "feedthrough"),
    ("not a plant", "must be a callable"),
])
def test_a_truth_that_does_not_fit_is_named(given, problem):
    with pytest.raises(OcModInputError, match="truth") as err:
        AdaptiveLoop.matched([[-1.0]], [[2.0]], [[-3.0]], [[3.0]], basis=lambda x: x,
                             truth=given)
    assert problem in str(err.value)


def test_a_second_order_rate_limited_actuator_against_the_equations_written_out():
    wn, zeta, rate = 20.0, 0.6, 1.5
    act = Actuators(dynamics=(ct.tf([wn**2], [1, 2 * zeta * wn, wn**2]),), lower=(-1.0,),
                    upper=(0.8,), rate_limit=(rate,))
    loop = AdaptiveLoop.matched([[-1.0]], [[2.0]], [[-3.0]], [[3.0]], basis=lambda x: x,
                                actuators=act, command=lambda t: 0.6 * np.sin(3.0 * t),
                                tf=4.0)
    assert loop.n_actuator_states == 2
    res = simulate(loop, MRAC(5.0), numerics=Numerics(dt=1e-3, weight_step="coupled"))
    P, B = loop.P[0, 0], 2.0

    def f(t, s):
        x, pos, vel, xm, th = s
        r = 0.6 * np.sin(3.0 * t)
        uc = min(max(-x + 1.5 * r - th * x, -1.0), 0.8)
        e = xm - x
        return [-x + 2 * pos, min(max(vel, -rate), rate),
                wn**2 * (uc - pos) - 2 * zeta * wn * vel, -3 * xm + 3 * r, -5.0 * x * e * P * B]

    sol = solve_ivp(f, (0, 4.0), [0] * 5, method="LSODA", rtol=1e-10, atol=1e-12,
                    t_eval=res.t, max_step=1e-3, first_step=1e-4)
    # the kinks of the limits (rate, position) cost RK4 its order at a few steps
    np.testing.assert_allclose(res.generic("x")[:, 0], sol.y[0], rtol=0, atol=2e-5)
    np.testing.assert_allclose(res.generic("u")[:, 0], sol.y[1], rtol=0, atol=2e-5)
    assert np.max(np.abs(np.diff(res.generic("u")[:, 0]))) <= rate * 1e-3 * (1 + 1e-9)
    if shutil.which("gcc"):  # the compiled step is the same step
        cc = simulate(loop, MRAC(5.0), numerics=Numerics(dt=1e-3, weight_step="coupled",
                                                         backend="compiled"))
        np.testing.assert_array_equal(cc.generic("u"), res.generic("u"))


@pytest.mark.parametrize("dynamics, problem", [
    ((ct.tf([1.0, 2.0], [1.0, 3.0]),), "not strictly proper"),
    ((ct.tf([1.0], [1.0, -1.0]),), "not stable"),
    ((229.0,), "must be a control"),
])
def test_an_actuator_model_that_does_not_fit_is_named(dynamics, problem):
    with pytest.raises(OcModInputError, match=r"dynamics\[0\]") as err:
        Actuators(dynamics=dynamics)
    assert problem in str(err.value)
    with pytest.raises(OcModInputError, match="bandwidth"):  # the old mistake, one line
        Actuators(bandwidth=(ct.tf([229], [1, 30, 229]),))
    with pytest.raises(OcModInputError, match="zeros"):  # a rate limit needs a rate state
        Actuators(dynamics=(ct.tf([1.0, 5.0], [1.0, 6.0, 5.0]),), rate_limit=(1.0,))


def test_initial_weights_in_the_run_and_where_sigma_leaks_to():
    loop = oc_mod.scalar_loop().replace(theta0=[[0.4]], command=lambda t: np.zeros_like(t),
                                        x0=[0.0], tf=30.0)
    res = simulate(loop, oc_mod.SigmaMod(1.0, 0.5), extended=True)
    th = res.generic("Theta")[:, 0]
    assert th[0] == 0.4
    # x = x_m = 0 stays: e = 0, Phi = 0, so Theta' = -Gamma sigma Theta: it leaks to 0
    np.testing.assert_allclose(th, 0.4 * np.exp(-0.5 * res.t), rtol=1e-9, atol=1e-12)
    with pytest.raises(OcModInputError, match=r"theta0: must have shape \(1, 1\)"):
        loop.replace(theta0=[1.0, 2.0])


@needs_cc
def test_the_generated_c_starts_from_the_initial_weights(tmp_path):
    loop = oc_mod.rohrs_loop("step")
    law = MRAC(1.0)
    out = tmp_path / "ctrl"
    write_controller(loop, law, out, numerics=Numerics(dt=1e-3, weight_step="coupled"))
    subprocess.run(["make", "-C", str(out), "CC=gcc"], capture_output=True, check=True)
    n = 50
    rows = np.column_stack([0.1 * np.sin(np.arange(n) * 0.1), np.full(n, 2.0)])
    text = "\n".join(" ".join(f"{v:.17g}" for v in row) for row in rows)
    run = subprocess.run([str(out / "controller_demo"), str(n)], input=text, capture_output=True,
                         text=True, check=True)
    got = np.array([[float(v) for v in ln.split()] for ln in run.stdout.split("\n")[:n]])
    step = python_controller(loop, law, numerics=Numerics(dt=1e-3, weight_step="coupled"))
    want = np.array([step(r[:1], r[1:]) for r in rows])
    np.testing.assert_allclose(got[:, 1], want[:, 0], rtol=1e-12, atol=1e-15)
    # the first command is Rohrs' gains at t = 0: u = -0.65 y + 1.14 r
    assert got[0, 1] == pytest.approx(-0.65 * rows[0, 0] + 1.14 * 2.0, rel=1e-12)


def test_the_fmu_exposes_only_what_its_step_reads():
    act = Actuators(bandwidth=(20.0,), lower=(-1.0,), upper=(1.0,))
    loop = AdaptiveLoop.matched([[-1.0]], [[2.0]], [[-3.0]], [[3.0]], basis=lambda x: x,
                                actuators=act)
    names = [v["name"] for v in fmu_variables(loop, MRAC(1.0))]
    assert not any(n.endswith("_position") for n in names)
    assert "sensor.x1" in names
    gtm = oc_mod.gtm_loop()  # its basis reads the actuator positions (C3)
    assert sum(v["name"].endswith("_position") for v in fmu_variables(gtm, OCM())) == 3


# ------------------------------------------------------------------ the loop's own delay
def _delayed(delay):
    return oc_mod.scalar_loop().replace(delay=delay)


def test_a_margin_is_the_delay_beyond_the_loops_own():
    law = MRAC(10.0)
    nm = Numerics(dt=2e-3)
    bare = oc_mod.delay_margin(_delayed(0.0), law, numerics=nm, resolution=2e-3)
    own = 0.1
    carried = oc_mod.delay_margin(_delayed(own), law, numerics=nm, resolution=2e-3)
    row = carried.to_dict()
    assert row["loop_delay_s"] == own and bare.to_dict()["loop_delay_s"] == 0.0
    assert bare.status == carried.status == "margin"
    assert abs(carried.tdm_s + own - bare.tdm_s) <= 2 * 2e-3 + 1e-12


def test_a_campaign_row_is_simulates_metrics_with_the_loops_delay():
    loop = _delayed(0.05).replace(tf=6.0)
    rows = campaign(loop, MRAC(10.0), delays=(0.0, 0.02), numerics=Numerics(dt=2e-3))
    for row, added in zip(rows, (0.0, 0.02), strict=True):
        assert row["loop_delay_s"] == 0.05 and row["added_delay_s"] == added
        want = simulate(loop, MRAC(10.0), delay=0.05 + added,
                        numerics=Numerics(dt=2e-3)).metrics()
        for k in ("tracking_error_l2", "delay"):
            if k in want:
                assert row[k] == pytest.approx(want[k], rel=1e-12, abs=1e-15), k


@pytest.mark.parametrize("kind", ["stability", "oscillation"])
def test_the_gain_limit_sees_the_loops_delay(kind, monkeypatch):
    import importlib

    gl = importlib.import_module("oc_mod.analysis.gain_limit")  # the package names a function so
    pr = importlib.import_module("oc_mod.analysis.probe")

    seen = []
    for mod in (gl, pr):
        real = mod.simulate

        def spy(*a, _real=real, **kw):
            seen.append(kw.get("delay"))
            return _real(*a, **kw)
        monkeypatch.setattr(mod, "simulate", spy)
    loop = _delayed(0.03).replace(tf=8.0)
    gain_limit(loop, MRAC(1.0), numerics=Numerics(dt=2e-3, backend="vm"),
               criterion=GainCriterion(kind=kind), gamma_cap=4.0, rel_resolution=0.2,
               confirm_points=1)
    assert seen and all(d in (None, 0.03) for d in seen), seen
    assert kind == "oscillation" or 0.03 in seen  # the stability runs name it


def test_to_nlsys_refuses_a_delayed_loop_in_one_line():
    with pytest.raises(OcModInputError, match=r"^delay: the loop carries an input delay of "
                       r"0\.02 s") as err:
        _delayed(0.02).to_nlsys(MRAC(1.0))
    assert "\n" not in str(err.value)
    sys_ = _delayed(0.0).to_nlsys(MRAC(1.0))
    assert sys_.nstates > 0


def test_loop_files_written_with_todays_keywords_run_unchanged():
    loop = AdaptiveLoop.matched(
        [[0.0, 1.0], [-1.0, -0.5]], [[0.0], [1.0]], [[0.0, 1.0], [-4.0, -2.8]], [[0.0], [4.0]],
        basis=lambda x: ca.vertcat(1, x[0], x[1]), x0=[0.1, 0.0],
        command=lambda t: 0.2 * np.sign(np.sin(0.5 * t)), tf=6.0, dt=2e-3, delay=0.01,
        actuators=Actuators(bandwidth=(30.0,), lower=(-2.0,), upper=(2.0,)),
        state_names=("theta", "q"), state_units=("rad", "rad/s"), input_names=("de",),
        input_units=("rad",), command_names=("theta_cmd",), command_units=("rad",),
        name="short_period")
    res = simulate(loop, OCM(50.0, 0.2))
    assert res.stable and res.delay == 0.01 and res.dt == 2e-3 and res.t[-1] == 6.0
    assert res["theta"].shape == res.t.shape


def test_theorem_rows_state_the_loops_delay():
    from oc_mod.analysis.theorems import TheoremTask, theorem_rows

    loop = oc_mod.scalar_loop().replace(delay=0.01)
    rows = theorem_rows(TheoremTask(loop, 10.0, 0.5, tf=6.0))
    assert rows and all(r.loop_delay_s == 0.01 for r in rows)
    assert all(r.to_dict()["loop_delay_s"] == 0.01 for r in rows)


def test_analyze_answers_for_the_whole_loop_against_python_control():
    # OCM at Gamma -> inf on Rohrs' plant, nu = 0.5: u = 1.5 e / nu = 3 (x_m - y) (B' P
    # A_m^-1 B = -2/3, P B = 1), so the loop the delay breaks is L(s) = 3 * 2/(s + 1) *
    # 229/(s^2 + 30 s + 229), whose delay margin python-control gives as pm / w_c
    loop = oc_mod.rohrs_loop("step")
    a = oc_mod.analyze(loop, nu=0.5)
    want = np.sort_complex(np.r_[np.roots([1, 31, 259, 1603]), -3.0])
    np.testing.assert_allclose(np.sort_complex(a.loop_eigenvalues), want, rtol=1e-9)
    L = ct.tf([3 * 2 * 229], np.polymul([1, 1], [1, 30, 229]))
    _, pm, _, _, wc, _ = ct.stability_margins(L)
    assert a.loop_delay_margin_s == pytest.approx(np.radians(pm) / wc, rel=1e-6)
    # the loop's own delay is counted: the margin beyond it is that much smaller
    b = oc_mod.analyze(loop.replace(delay=0.05), nu=0.5)
    assert b.loop_delay_s == 0.05
    assert b.loop_delay_margin_s == pytest.approx(a.loop_delay_margin_s - 0.05, rel=1e-9)
    assert oc_mod.analyze(loop.reference, nu=0.5).loop_eigenvalues is None  # a bare model


@needs_cc
def test_rohrs_through_every_tool(tmp_path, capsys):
    """Rohrs' loop (a truth with states of its own, initial weights) in each backend, a
    lock-step batch, a campaign, a gain limit, the theorem rows, the FMU in closed loop and
    the command line with its figures."""
    from test_fmu import _fmu_stepper

    from oc_mod.analysis.theorems import TheoremTask, theorem_rows
    from oc_mod.app.cli import main
    from oc_mod.codegen.fmu import write_fmu
    from oc_mod.sim.sampled import simulate_sampled

    loop = oc_mod.rohrs_loop("step")
    law = MRAC(1.0)
    vm = simulate(loop, law, tf=10.0)
    cc = simulate(loop, law, tf=10.0, numerics=Numerics(backend="compiled"))
    np.testing.assert_array_equal(cc.generic("x_truth"), vm.generic("x_truth"))
    lanes = oc_mod.simulate_batch(loop, [OCM(1.0, 0.1), law, MRAC(0.5)], tf=10.0,
                                  numerics=Numerics(backend="compiled"))
    np.testing.assert_array_equal(lanes[1].generic("x_truth"), cc.generic("x_truth"))
    rows = campaign(loop, law, gammas=(0.5, 1.0), tf=10.0, numerics=Numerics(dt=1e-3))
    assert rows[1]["tracking_error_l2"] == pytest.approx(vm.metrics()["tracking_error_l2"],
                                                         rel=1e-12)
    g = gain_limit(loop, law, criterion="oscillation", gamma_cap=64.0, rel_resolution=0.1)
    assert g.status == "limit" and 3.0 <= g.gamma_max < 10.0  # 10 diverges at 2.02 s
    th = theorem_rows(TheoremTask(loop, 1.0, 0.5, tf=10.0))  # Theta* unknown: structural
    assert th and all(r.bound is None or r.theorem.startswith("2") or "OCM" in r.theorem
                      or "peak" in r.theorem for r in th)
    # the FMU flies the third-order plant from Rohrs' gains, as the Python controller does
    path = write_fmu(loop, law, tmp_path / "rohrs.fmu")
    step, fmu, unzipped = _fmu_stepper(path, loop, law, loop.dt)
    try:
        co = simulate_sampled(loop, step, law=law, tf=5.0)
    finally:
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)
    py = simulate_sampled(loop, python_controller(loop, law), law=law, tf=5.0)
    assert co.z.shape[1] == 3  # the truth's states
    np.testing.assert_allclose(co.z, py.z, rtol=0, atol=1e-12)
    assert py.u[0, 0] == pytest.approx(1.14 * 2.0, rel=1e-12)  # k_r(0) r at y = 0
    figs = tmp_path / "figs"
    assert main(["simulate", "--loop", "rohrs-step", "--law", "mrac", "--gamma", "1",
                 "--tf", "10", "--plot", str(figs)]) == 0
    assert "stable" in capsys.readouterr().out and any(figs.glob("*.png"))


def test_the_linear_theory_and_the_long_run_check_count_the_loops_own_delay(capsys):
    import json

    from oc_mod.analysis.delay_margin import TDMTask
    from oc_mod.analysis.margin_check import check_margin
    from oc_mod.app.cli import main

    loop = oc_mod.rohrs_loop("step")
    bare = oc_mod.fast_limit_margin(loop, 0.5)
    own = oc_mod.fast_limit_margin(loop.replace(delay=0.05), 0.5)
    assert own.tau == bare.tau and own.loop_delay_s == 0.05
    assert own.beyond_loop_delay == pytest.approx(bare.tau - 0.05, rel=1e-12)
    # a delayed loop's margin, each end run again three times longer with the loop's delay
    # (the check ran the ends without it)
    task = TDMTask(_delayed(0.1), MRAC(10.0), numerics=Numerics(dt=2e-3), resolution=2e-3)
    row = oc_mod.analysis.delay_margin.tdm_task(task)
    assert row["status"] == "margin" and check_margin(task.probe(), row)["agrees"], row
    file = Path(__file__).with_name("data") / "rohrs_delayed.py"
    assert main(["tdm", "--linear", "--loop", f"{file}:loop", "--nu", "0.5", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)[0]
    assert r["loop_delay_s"] == 0.05
    assert r["tdm_s"] == pytest.approx(bare.tau - 0.05, rel=1e-9)
