"""Issue 22's loops: a rate-limited short-period loop, python-control systems taken as they
are (or refused with one line), a basis defined only where the loop flies."""

import math

import casadi as ca
import control
import numpy as np
import pytest

import oc_mod
from oc_mod import MRAC, OCM, Actuators, AdaptiveLoop, OcModInputError

DEG = math.pi / 180
A = np.array([[-1.2, 1.0], [-6.0, -1.8]])  # short period: alpha, q (rad, rad/s)
B = np.array([[-0.15], [-14.0]])  # elevator, rad
KX = np.array([[0.4, 0.12]])
AM = A + B @ KX
BM = B @ np.linalg.inv((np.linalg.inv(AM) @ B)[0:1, :])  # unit DC gain on alpha


def _short_period(rate_limit):
    act = Actuators(bandwidth=(20.0,), lower=(-25 * DEG,), upper=(25 * DEG,),
                    rate_limit=rate_limit)
    return AdaptiveLoop.matched(
        A=A, B=B, Am=AM, Bm=BM, basis=lambda x: ca.vertcat(x[0], x[1], x[0] ** 2),
        theta_star=[[0.8], [0.1], [2.0]], actuators=act, delay=0.02, tf=20.0, dt=1e-3,
        command=lambda t: 5 * DEG * np.sign(np.sin(0.5 * t)),
        state_names=("alpha", "q"), input_names=("de",), command_names=("alpha_cmd",),
        input_units=("rad",))


@pytest.mark.parametrize("law", [MRAC(100.0), OCM(100.0, 0.2)], ids=["mrac", "ocm"])
def test_a_60_deg_s_rate_limit_is_never_exceeded(law):
    free = oc_mod.simulate(_short_period(None), law).metrics()["peak_rate_de"]
    limited = oc_mod.simulate(_short_period((60 * DEG,)), law)
    peak = limited.metrics()["peak_rate_de"]
    assert limited.stable
    assert free > 3 * 60 * DEG  # without the limit the elevator moves at ~218 deg/s
    # RK4 combines clipped stage rates with positive weights: at most the limit, round-off
    assert peak <= 60 * DEG * (1 + 1e-12)
    assert peak >= 60 * DEG * (1 - 1e-9)  # and the limit is reached: the test can fail


def test_a_rate_limit_needs_a_bandwidth_and_one_entry_per_input():
    with pytest.raises(OcModInputError, match=r"^rate_limit: .*bandwidth"):
        Actuators(rate_limit=(1.0,))
    with pytest.raises(OcModInputError, match=r"^rate_limit: .*one entry per input"):
        Actuators(bandwidth=(20.0,), rate_limit=(1.0, 2.0))
    with pytest.raises(OcModInputError, match=r"^rate_limit\[0\]"):
        Actuators(bandwidth=(20.0,), rate_limit=(-1.0,))


def test_python_control_systems_keep_their_names():
    plant = control.ss([[-1.0]], [[0.5]], [[1.0]], [[0.0]], states=["alpha"], inputs=["de"],
                       outputs=["alpha"])
    ref = control.ss([[-2.0]], [[2.0]], [[1.0]], [[0.0]], inputs=["alpha_cmd"])
    loop = AdaptiveLoop.matched(plant=plant, reference=ref, basis=lambda x: [x[0]],
                                theta_star=[[0.2]], tf=2.0,
                                command=lambda t: np.sign(np.sin(0.3 * t)))
    res = oc_mod.simulate(loop, MRAC(1.0))
    assert (loop.state_names, loop.input_names, loop.command_names) == (
        ("alpha",), ("de",), ("alpha_cmd",))
    assert {"alpha", "alpha_m", "de", "alpha_cmd"} <= set(res.signals)
    # python-control's default labels (x[0], u[0]) leave the loop's own defaults
    plain = AdaptiveLoop.matched(plant=control.ss([[-1.0]], [[0.5]], [[1.0]], [[0.0]]),
                                 Am=[[-2.0]], Bm=[[2.0]], basis=lambda x: [x[0]])
    assert plain.state_names == ("x1",)


@pytest.mark.parametrize(("system", "words"), [
    (control.ss([[-1.0]], [[0.5]], [[1.0]], [[0.0]], dt=0.01), "discrete-time (dt = 0.01)"),
    (control.ss([[-1.0]], [[0.5]], [[2.0]], [[0.0]]), "output matrix C that is not the ident"),
    (control.ss([[-1.0, 0.0], [0.0, -2.0]], [[0.5], [1.0]], [[1.0, 0.0]], [[0.0]]),
     "C that is not the identity (shape 1x2)"),
])
def test_a_system_that_would_be_read_as_another_is_refused(system, words):
    with pytest.raises(OcModInputError) as info:
        AdaptiveLoop.matched(plant=system, Am=-2.0 * np.eye(system.nstates),
                             Bm=np.ones((system.nstates, 1)), basis=lambda x: [x[0]])
    assert info.value.parameter == "plant" and words in str(info.value)


def test_a_basis_defined_only_where_the_loop_flies_is_taken():
    kw = {"A": [[1.0]], "B": [[1.0]], "Am": [[-1.0]], "Bm": [[1.0]], "tf": 1.0,
          "basis": lambda x: [ca.log(x[0] - 0.5)]}
    loop = AdaptiveLoop.matched(x0=[1.0], **kw)  # log(x - 0.5) is finite at x0 = 1
    assert loop.m == 1 and oc_mod.simulate(loop, MRAC(1.0), tf=0.2).stable
    with pytest.raises(OcModInputError, match=r"^basis: .*the loop's x0"):
        AdaptiveLoop.matched(**kw)  # x0 = 0: NaN at every point tried


def test_a_command_table_is_interpolated_as_python_control_does():
    from scipy.interpolate import interp1d

    from oc_mod.loops._inputs import TableCommand

    T = np.linspace(0.0, 10.0, 101)  # python-control's example samples its command at 0.1 s
    U = np.sign(np.sin(2 * np.pi * 0.05 * T))[None, :]
    t = np.linspace(-0.5, 10.7, 997)  # inside, between the points, and beyond both ends
    ref = interp1d(T, U, fill_value="extrapolate")(t)  # python-control's stated equivalent
    np.testing.assert_allclose(TableCommand(T, U)(t), ref, rtol=0, atol=1e-14)
    loop = AdaptiveLoop.matched(A=[[-1.0]], B=[[0.5]], Am=[[-2.0]], Bm=[[2.0]],
                                basis=lambda x: [x[0]], command=(T, U[0]), tf=10.0, dt=0.01)
    res = oc_mod.simulate(loop, MRAC(1.0))
    np.testing.assert_allclose(res["r"][:, 0], np.interp(res.t, T, U[0]), rtol=0, atol=1e-14)
    again = oc_mod.simulate(loop, MRAC(1.0), command=(T, 2 * U))  # a table per run, too
    np.testing.assert_allclose(again["r"][:, 0], 2 * res["r"][:, 0], rtol=0, atol=1e-14)
    with pytest.raises(OcModInputError, match=r"^command: .*increasing"):
        TableCommand([0.0, 0.0, 1.0], [1.0, 2.0, 3.0])
    with pytest.raises(OcModInputError, match=r"^command: .*one column per time"):
        TableCommand([0.0, 1.0], [1.0, 2.0, 3.0])


def _feedforward_loop(inputs):
    # python-control's examples/mrac_siso_lyapunov.py: plant x' = -x + 0.5 u, reference
    # x_m' = -2 x_m + 2 r, a 0.05 Hz square wave sampled at 0.1 s; designed on b = 1 (the sign)
    T = np.arange(0.0, 100.0 + 1e-9, 0.1)
    U = np.where(np.sin(2 * np.pi * 0.05 * T) >= 0, 1.0, -1.0)
    basis = (lambda x: ca.vertcat(x[0])) if inputs == "x" else (
        lambda x, r: ca.vertcat(x[0], r[0]))
    loop = AdaptiveLoop.matched(A=[[-1.0]], B=[[1.0]], Am=[[-2.0]], Bm=[[2.0]],
                                truth=lambda x, u: -x + 0.5 * u, basis=basis,
                                basis_inputs=inputs, command=(T, U), tf=100.0, dt=0.01)
    return loop, T, U


def test_a_basis_that_reads_the_command_adapts_the_feedforward_gain():
    from scipy.integrate import solve_ivp

    loop, T, U = _feedforward_loop("x,r")
    gamma = 5.0
    # coupled: RK4 on the weights too, fourth order (the exact weight step is split, second)
    res = oc_mod.simulate(loop, MRAC(gamma), extended=True,
                          numerics=oc_mod.Numerics(weight_step="coupled"))

    def rhs(t, s):  # the same loop by hand: u = Kx x + Kr r - Theta' [x; r], e = x_m - x
        x, xm, th = s[0], s[1], s[2:]
        r = np.interp(t, T, U)
        e = xm - x
        u = -1.0 * x + 2.0 * r - th @ [x, r]
        return [-x + 0.5 * u, -2.0 * xm + 2.0 * r, *(-gamma * np.array([x, r]) * e * 0.25)]

    sol = solve_ivp(rhs, (0.0, 100.0), [0.0, 0.0, 0.0, 0.0], t_eval=res.t, method="DOP853",
                    rtol=1e-11, atol=1e-13, max_step=0.01)
    np.testing.assert_allclose(res["x"][:, 0], sol.y[0], rtol=0, atol=1e-6)
    np.testing.assert_allclose(res["Theta"][-1], sol.y[2:, -1], rtol=0, atol=1e-6)
    # with the command in the regressor the feedforward gain adapts: Theta -> [1, -2]
    # (u = -2 x + 4 r); without it the error stays (measured 0.067 against 0.180 rms)
    plain, _, _ = _feedforward_loop("x")
    rms = {k: float(np.sqrt(np.mean((r["x"][:, 0] - r["x_m"][:, 0]) ** 2)))
           for k, r in (("x,r", res), ("x", oc_mod.simulate(plain, MRAC(gamma))))}
    assert rms["x,r"] < 0.5 * rms["x"]
    assert np.linalg.norm(res["Theta"][-1] - [1.0, -2.0]) < 0.5 * np.linalg.norm([1.0, -2.0])


def test_the_plots_show_the_rate_and_its_limit():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from oc_mod.app.plotting import render_figures

    res = oc_mod.simulate(_short_period((60 * DEG,)), MRAC(100.0), tf=4.0)
    figs = dict(render_figures([res]))
    ax = figs["rate_de"].axes[0]
    assert "rate of de (rad/s)" == ax.get_ylabel()
    limits = [line for line in ax.get_lines() if line.get_linestyle() == ":"]
    assert sorted(float(line.get_ydata()[0]) for line in limits) == pytest.approx(
        [-60 * DEG, 60 * DEG])
    drawn = ax.get_lines()[0].get_ydata()
    assert np.max(np.abs(drawn)) <= 60 * DEG * (1 + 1e-12)  # the curve is the run's rate
    for fig in figs.values():
        plt.close(fig)


# ---------------------------------------------------------------- unknown effectiveness
A2 = np.array([[0.0, 1.0], [-1.0, -0.5]])
B2 = np.array([[1.0, 0.0], [0.5, 1.0]])
AM2 = np.array([[-2.0, 1.0], [-1.0, -3.0]])


def _two_input(**kw):
    return AdaptiveLoop.matched(A=A2, B=B2, Am=AM2, Bm=np.eye(2), Q=np.eye(2),
                                basis=lambda x: ca.vertcat(x[0] * x[1], ca.tanh(x[1])),
                                theta_star=[[0.3, -0.2], [0.1, 0.4]], **kw)


@pytest.mark.parametrize("Lambda, words", [
    ([[1.0, 0.2], [0.0, 1.0]], "diagonal"), ([1.0, -0.5], "positive"), ([1.0, 0.0], "positive"),
    ([1.0, 2.0, 3.0], "2 diagonal entries"), (np.full((3, 3), 0.5), "2x2"),
    ([1.0, np.nan], "finite"),
])
def test_a_control_effectiveness_that_is_not_diagonal_and_positive_is_refused(Lambda, words):
    with pytest.raises(OcModInputError, match=r"^Lambda: .*" + words):
        _two_input(Lambda=Lambda)


def test_the_truth_plant_carries_the_effectiveness_the_law_does_not_know():
    lam = np.diag([0.5, 2.0])
    loop = _two_input(Lambda=[0.5, 2.0])
    f = ca.Function("f", list(loop.truth_expression()[1:]), [loop.truth_expression()[0]])
    rng = np.random.default_rng(3)
    for _ in range(5):
        x, u = rng.normal(size=2), rng.normal(size=2)
        fx = np.array([[0.3, -0.2], [0.1, 0.4]]).T @ np.array([x[0] * x[1], np.tanh(x[1])])
        np.testing.assert_allclose(f(x, u).full().ravel(), A2 @ x + B2 @ lam @ (u + fx),
                                   rtol=1e-12, atol=1e-12)
    # the law's error model keeps the designer's B; the theorem checks say Theta* is not
    # the whole story
    np.testing.assert_array_equal(loop.reference.B, B2)
    assert not loop.known_uncertainty
    # Lambda = I is the loop without it (same digest); another Lambda is another loop
    assert _two_input(Lambda=[1.0, 1.0]).digest() == _two_input().digest()
    assert loop.digest() != _two_input().digest()
    with pytest.raises(OcModInputError, match=r"^Lambda: .*truth"):
        AdaptiveLoop.matched(A=A2, B=B2, Am=AM2, Bm=np.eye(2), basis=lambda x: x,
                             truth=lambda x, u: A2 @ x + B2 @ u, Lambda=[0.5, 1.0])


@pytest.mark.parametrize("baseline", [True, False])
def test_the_ideal_adaptive_gains_match_the_reference_model(baseline):
    lam = np.diag([0.5, 2.0])
    loop = _two_input(Lambda=[0.5, 2.0], adaptive_gains=True, baseline=baseline)
    assert loop.basis_inputs == "x,r" and loop.m == 2 + 2 + 2
    ts, ctrl = loop.theta_star, loop.controller
    # u = Kx x + Kr r - Theta' [x; r; Phi]: with Theta = Theta* the loop is the reference
    # model and the uncertainty is cancelled
    np.testing.assert_allclose(A2 + B2 @ lam @ (ctrl.Kx - ts[:2].T), AM2, atol=1e-12)
    np.testing.assert_allclose(B2 @ lam @ (ctrl.Kr - ts[2:4].T), np.eye(2), atol=1e-12)
    np.testing.assert_allclose(ts[4:], [[0.3, -0.2], [0.1, 0.4]])
    if not baseline:
        assert not ctrl.Kx.any() and not ctrl.Kr.any()


def test_adaptive_gains_recover_the_tracking_a_halved_effectiveness_costs():
    cmd = lambda t: np.vstack([np.sign(np.sin(0.5 * t)), 0.5 * np.cos(0.3 * t)])  # noqa: E731
    rms = {}
    for name, kw in (("nominal", {}), ("halved", {"Lambda": 0.5}),
                     ("halved, adaptive gains", {"Lambda": 0.5, "adaptive_gains": True})):
        loop = _two_input(command=cmd, tf=40.0, dt=0.002, **kw)
        res = oc_mod.simulate(loop, MRAC(20.0))
        late = res.t > 20.0
        rms[name] = float(np.sqrt(np.mean(res.generic("tracking_error")[late] ** 2)))
    # measured: 0.0115 nominal, 0.0733 halved, 0.0335 halved with the gains adapted
    assert rms["halved"] > 4 * rms["nominal"]
    assert rms["halved, adaptive gains"] < 0.6 * rms["halved"]


def test_a_channel_may_take_a_generic_name():
    loop = AdaptiveLoop.matched(A=[[-1.0]], B=[[1.0]], Am=[[-2.0]], Bm=[[2.0]],
                                basis=lambda x: x, state_names=("x",), input_names=("u",),
                                command_names=("e",), command=lambda t: np.ones_like(t))
    res = oc_mod.simulate(loop, MRAC(5.0), tf=2.0, extended=True)
    assert res["x"].shape == (res.t.size,)  # the channel, 1-D
    assert res.generic("x").shape == (res.t.size, 1)  # the generic state, 2-D
    np.testing.assert_array_equal(res["x"], res.generic("x")[:, 0])
    np.testing.assert_array_equal(res["e"], 1.0)  # the command channel named e
    np.testing.assert_allclose(res.generic("e")[:, 0], res.generic("x_m")[:, 0]
                               - res.generic("x")[:, 0])
    with pytest.raises(OcModInputError, match="used twice"):
        AdaptiveLoop.matched(A=[[-1.0]], B=[[1.0]], Am=[[-2.0]], Bm=[[2.0]],
                             basis=lambda x: x, state_names=("x",), input_names=("x",))


@pytest.mark.parametrize("tau", [0.02, 0.0237])  # whole samples, and a fraction of one
def test_the_sampled_loop_takes_the_input_delay(tau):
    from oc_mod.numerics import Numerics
    from oc_mod.sim.sampled import python_controller, simulate_sampled

    loop = oc_mod.scalar_loop()
    gaps = {}
    for dt in (0.004, 0.001):
        nm = Numerics(dt=dt)
        cont = oc_mod.simulate(loop, OCM(), tf=5.0, delay=tau, numerics=nm).generic("x")
        for d in (tau, 0.0):
            run = simulate_sampled(loop, python_controller(loop, OCM(), numerics=nm), tf=5.0,
                                   delay=d, numerics=nm)
            gaps[dt, d] = float(np.max(np.abs(run.z[:, :1] - cont)))
    # measured 1.22e-3 / 3.0e-4 (20 ms) and 1.26e-3 / 3.1e-4 (23.7 ms) at 4 / 1 ms: the
    # zero-order hold's gap to the continuous loop, first order in the step; 1.1e-2 and
    # 1.3e-2 when the delay is ignored
    assert gaps[0.004, tau] < 2e-3
    assert gaps[0.001, tau] < gaps[0.004, tau] / 3
    assert gaps[0.004, 0.0] > 5 * gaps[0.004, tau]


def test_the_theorem_step_takes_the_loop_scale():
    import dataclasses

    from oc_mod.analysis.theorems import TheoremTask, theorem_rows

    loop = dataclasses.replace(_short_period(None), delay=0.0)

    def ocm_rows(**kw):
        rows = [r.to_dict() for r in theorem_rows(TheoremTask(loop, 100.0, 0.2, tf=60.0, **kw))]
        return [r for r in rows if r["theorem"].startswith("OCM:")]

    # by default the step is the loop's command peak, 5 deg of alpha: both rows hold
    # (measured 0.1 % and 0.5 % from the derived equilibrium)
    rows = ocm_rows()
    assert len(rows) == 2 and all(r["holds"] for r in rows)
    assert "step command [0.087266]" in rows[0]["note"]
    # a step of 1 loop unit is 57 deg of alpha: the run leaves the loop's range, no row
    assert ocm_rows(step_command=1.0) == []
    with pytest.raises(OcModInputError, match=r"^step_command"):
        ocm_rows(step_command=(1.0, 2.0))
