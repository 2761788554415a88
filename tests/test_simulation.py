"""The GTM loop simulation against exact solutions and a second integrator."""

import bisect
import dataclasses

import casadi as ca
import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp

from oc_mod import (
    MRAC,
    OCM,
    EpsMod,
    OcModInputError,
    SigmaMod,
    SimulationResult,
    gtm_loop,
    simulate,
)
from oc_mod.loops.functions import loop_functions
from oc_mod.models.command import PitchDoublets
from oc_mod.models.gtm import SurfaceActuators, damaged_gtm
from oc_mod.numerics import Numerics

GTM = gtm_loop()

X0 = np.r_[0.05, 0.02, -0.03, np.zeros(6)]
QUIET = PitchDoublets(count=0)
LINEAR = gtm_loop(command=QUIET, saturation=False)


def _layout(loop, law=None):
    fns = loop_functions(loop, law)
    return fns, fns.states, fns.states["J"].stop

SECTION_IV = {"baseline": None, "mrac": MRAC(60.0),
              "eps1": EpsMod(800.0, 0.1), "ocm": OCM(2580.0, 0.1)}


def _state(res: SimulationResult, loop) -> np.ndarray:
    """[x; z] at the last sample, in the model's units (rad, rad/s)."""
    return res["x"][-1]


def _exact_linear(loop, tf: float) -> np.ndarray:
    """expm solution of the baseline loop without saturation or command (linear)."""
    fns, st, ny = _layout(loop)
    y = ca.SX.sym("y", ny)
    ydot = fns.rhs(y, ca.DM.zeros(3), y[st["u_act"]], 0, 0)[0]
    keep = np.r_[0:st["Theta"].start]  # every state but the weights (zero) and J
    jac = ca.Function("A", [y], [ca.jacobian(ydot, y)])
    A = np.array(jac(np.zeros(ny)))[np.ix_(keep, keep)]
    y0 = np.zeros(keep.size)
    y0[:9] = X0
    yT = sla.expm(A * tf) @ y0
    return yT[:9]


@pytest.mark.parametrize(("method", "order", "dts"), [
    ("rk4", 4, (0.02, 0.01, 0.005, 0.0025)),
    ("heun", 2, (0.005, 0.0025, 0.00125, 0.000625)),
    ("euler", 1, (0.005, 0.0025, 0.00125, 0.000625)),
])
def test_integrator_order_loglog(method, order, dts):
    tf = 2.0
    exact = _exact_linear(LINEAR, tf)
    errs = [np.max(np.abs(_state(simulate(LINEAR, None, tf=tf, x0=X0,
                                          numerics=Numerics(dt=dt, method=method)), LINEAR)
                          - exact)) for dt in dts]
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(slope - order) < 0.25, (slope, errs)


def _scipy_run(loop, law_name, law, tf, delay=0.0):
    """The same loop through solve_ivp (DOP853), from the same rhs Function."""
    gamma, k = (0.0, 0.0) if law is None else (law.gamma, law.parameter)
    fns, st, ny = _layout(loop, law)
    f, u_sl = fns.rhs, st["u_act"]

    def rhs(t, y):
        return np.asarray(f(y, loop.command(t), y[u_sl], gamma, k)[0]).ravel()

    return solve_ivp(rhs, (0.0, tf), np.zeros(ny), method="DOP853", rtol=1e-10,
                     atol=1e-12, dense_output=True, max_step=0.01)


@pytest.mark.parametrize("law_name", ["baseline", "mrac", "ocm"])
def test_closed_loop_against_solve_ivp(law_name):
    loop, tf = gtm_loop(), 12.0
    law = SECTION_IV[law_name]
    res = simulate(loop, law, tf=tf, numerics=Numerics(dt=0.001))
    sol = _scipy_run(loop, law_name, law, tf)
    y = sol.sol(res.t)
    rates = np.degrees(y[:3])
    got = np.vstack([res["p"], res["q"], res["r"]])
    # Tolerance: 1e-4 deg/s on rates peaking near 15 deg/s. RK4 at dt = 1 ms loses its
    # order at the saturation kinks; measured max difference ~1e-6 deg/s.
    assert np.max(np.abs(got - rates)) < 1e-4


def _method_of_steps(loop, tau, tf):
    """Delayed loop by the method of steps: solve_ivp segment by segment, the delayed
    actuator position read from the previous segments' dense output (history: trim)."""
    fns, st, ny = _layout(loop)
    f, u_sl = fns.rhs, st["u_act"]
    segs, y0, t0 = [], np.zeros(ny), 0.0

    ends = []  # segment i covers [start_i, ends[i]]; contiguous, so bisect finds it

    def seg(t):
        # the earliest segment that holds t (within 1e-12), as a scan from the first would
        i = bisect.bisect_left(ends, t - 1e-12)
        a, b, s = segs[i]
        assert a - 1e-12 <= t <= b + 1e-12, t
        return a, b, s

    def u_past(t):
        if t <= 0:
            return np.zeros(3)
        a, b, s = seg(t)
        return s(min(max(t, a), b))[u_sl]

    while t0 < tf - 1e-12:
        t1 = min(t0 + tau, tf)

        def rhs(t, y):
            return np.asarray(f(y, loop.command(t), u_past(t - tau), 0, 0)[0]).ravel()

        sol = solve_ivp(rhs, (t0, t1), y0, method="DOP853", rtol=1e-11, atol=1e-13,
                        dense_output=True, max_step=0.005)
        segs.append((t0, t1, sol.sol))
        ends.append(t1)
        y0, t0 = sol.y[:, -1], t1
    return lambda t: seg(t)[2](t)


@pytest.mark.parametrize(("tau", "tf", "dts"), [(0.05, 4.0, (0.002, 0.001)),
                                               (0.0537, 4.0, (0.002, 0.001)),
                                               (0.0007, 1.5, (0.001, 0.0005))])
def test_delay_buffer_against_method_of_steps(tau, tf, dts):
    loop = gtm_loop(saturation=False, command=PitchDoublets(start=0.2, ramp=0.3, hold=0.5))
    ref = _method_of_steps(loop, tau, tf)
    errs = []
    for dt in dts:
        res = simulate(loop, None, tf=tf, numerics=Numerics(dt=dt), delay=tau)
        rates = np.degrees(np.column_stack([ref(t)[:3] for t in res.t]))
        got = np.vstack([res["p"], res["q"], res["r"]])
        errs.append(np.max(np.abs(got - rates)))
    # The buffer interpolates linearly (RK4's midpoints fall between samples even when tau
    # is a multiple of dt): second order. Measured 2.4e-6 to 2.6e-6 deg/s at dt = 1 ms on
    # rates peaking near 5 deg/s, ratio 4.0-4.4 per halving (tau < dt: asymptotic from
    # dt = 1 ms on, ratio 5.0 from 1 to 0.5 ms).
    assert errs[1] < 5e-6
    assert 1.6 < np.log2(errs[0] / errs[1]) < 2.6


def test_delay_changes_the_response_and_zero_delay_is_no_delay():
    a = simulate(GTM, None, tf=5.0)
    b = simulate(GTM, None, tf=5.0, delay=1e-12)
    c = simulate(GTM, None, tf=5.0, delay=0.1)
    assert np.max(np.abs(a["p"] - b["p"])) < 1e-9
    assert np.max(np.abs(a["p"] - c["p"])) > 0.1


def test_design_equal_truth_tracks_reference_exactly():
    truth = damaged_gtm()
    loop = gtm_loop(design=truth, saturation=False, actuators=SurfaceActuators(ideal=True))
    res = simulate(loop, None, tf=20.0)
    for a in "pqr":
        assert np.max(np.abs(res[a] - res[f"{a}_m"])) < 1e-10
    assert res["tracking_error_l2"][-1] < 1e-10
    # with real (50 /s) actuators the error is small but not zero, and shrinks with rate
    errs = []
    for lam in (50.0, 500.0):
        lp = gtm_loop(design=truth, saturation=False, actuators=SurfaceActuators(rate=(lam,) * 3))
        r = simulate(lp, None, tf=20.0, numerics=Numerics(dt=0.001))
        errs.append(max(np.max(np.abs(r[a] - r[f"{a}_m"])) for a in "pqr"))
    assert errs[1] < errs[0] / 5


@pytest.mark.parametrize("law_name", ["mrac", "sigma", "eps1", "ocm"])
def test_weight_update_is_the_table1_function(law_name):
    loop = gtm_loop()
    law = {"sigma": SigmaMod(50.0, 0.3)}.get(law_name, SECTION_IV.get(law_name))
    fns, st, ny = _layout(loop, law)
    rng = np.random.default_rng(0)
    y = rng.normal(scale=0.05, size=ny)
    ydot = np.asarray(fns.rhs(y, np.zeros(3), y[st["u_act"]], law.gamma, law.parameter)[0]).ravel()
    xc = y[st["xc"]]
    S = {"x": y[0:3], "z": y[3:9], "u": y[st["u_act"]], "Theta": y[st["Theta"]],
         "xm": xc[0:3], "ixm": xc[3:6], "ix": xc[6:9]}
    e = np.concatenate([S["ixm"] - S["ix"], S["xm"] - S["x"]])
    from oc_mod.models.basis import sigma_pi_basis
    from oc_mod.models.gtm import Trim

    xs, zs, us = ca.SX.sym("x", 3), ca.SX.sym("z", 6), ca.SX.sym("u", 3)
    Phi = np.asarray(ca.Function("phi", [xs, zs, us], [sigma_pi_basis(xs, zs, us, Trim())])(
        S["x"], S["z"], S["u"])).ravel()
    Theta = S["Theta"].reshape(35, 3, order="F")
    rm = loop.reference
    want = law.theta_dot(e, Phi, Theta, loop.P, rm.B, rm.Am)
    got = ydot[st["Theta"]].reshape(35, 3, order="F")
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-14)
    if law_name == "ocm":  # eq. (91), typed: -Gamma Phi (e'PB + nu Phi'Theta K_i^-2)
        Ki = -rm.Am[3:, :3]
        eq91 = -law.gamma * np.outer(Phi, e @ loop.P @ rm.B
                                     + law.parameter * Phi @ Theta @ np.linalg.matrix_power(
                                         np.linalg.inv(Ki), 2))
        np.testing.assert_allclose(got, eq91, rtol=1e-10, atol=1e-12)


def test_divergence_is_reported_without_nan():
    # Without position limits a huge gain makes RK4 at 5 ms blow up numerically.
    res = simulate(gtm_loop(saturation=False), MRAC(1e5), numerics=Numerics(dt=0.005), tf=10.0)
    assert not res.stable
    assert res.diverged_at is not None and 0 < res.diverged_at < 10.0
    assert res.divergence_reason
    for v in res.signals.values():
        assert np.all(np.isfinite(v))
    assert res.t[-1] < res.diverged_at
    m = res.metrics()
    assert m["stable"] is False and np.isfinite(m["peak_roll_rate_deg_s"])


def test_save_load_roundtrip(tmp_path):
    res = simulate(GTM, SECTION_IV["ocm"], tf=2.0)
    p = res.save(tmp_path / "run")
    assert p.suffix == ".npz"
    back = SimulationResult.load(p)
    assert back.law.name == "ocm" and back.law.gain == 2580.0 and back.stable
    for k, v in res.signals.items():
        np.testing.assert_array_equal(back[k], v)
    with pytest.raises(OcModInputError, match="exists"):
        res.save(p)
    res.save(p, overwrite=True)


@pytest.mark.parametrize(("kwargs", "param"), [
    ({"delay": -0.1}, "delay"),
    ({"numerics": Numerics(dt=0.06)}, "dt"),
    ({"numerics": Numerics(dt=0.045, method="euler")}, "dt"),
    ({"numerics": "rk4"}, "numerics"),
    ({"tf": -1.0}, "tf"),
    ({"x0": [1.0, 2.0]}, "x0"),
    ({"xm0": np.zeros((2, 3))}, "xm0"),
])
def test_bad_simulation_parameters(kwargs, param):
    with pytest.raises(OcModInputError) as info:
        simulate(GTM, None, **{"tf": 1.0, **kwargs})
    assert info.value.parameter == param


def test_bad_law_and_models():
    with pytest.raises(OcModInputError, match="law"):
        simulate(GTM, "mrac", tf=1.0)
    with pytest.raises(OcModInputError, match="loop"):
        simulate(MRAC(60.0), tf=1.0)
    with pytest.raises(OcModInputError, match="loop"):
        simulate(42)
    # the Python API has no default loop (the command line's is chosen in app/)
    with pytest.raises(OcModInputError, match=r"loop: is missing.*gtm_loop\(\)"):
        simulate(None, MRAC(60.0))  # type: ignore[arg-type]
    with pytest.raises(OcModInputError, match="Gamma"):
        simulate(GTM, MRAC(np.eye(34)), tf=1.0)  # the GTM has 35 basis functions
    with pytest.raises(OcModInputError, match="A12"):
        dataclasses.replace(damaged_gtm(), A12=np.zeros((3, 5)))
    with pytest.raises(OcModInputError, match="B1"):
        dataclasses.replace(damaged_gtm(), B1=np.zeros((3, 3)))
    with pytest.raises(OcModInputError, match="rate"):
        SurfaceActuators(rate=(50.0, -1.0, 50.0))


# ---------------------------------------------------------------- a matrix adaptive gain
def _two_state_by_hand(law, tf):
    """The two-state benchmark under ``law`` written out in numpy (Phi = x, f = Theta*' x),
    Theta_dot from the law's own Table 1 row with its matrix Gamma, by solve_ivp."""
    from scipy.integrate import solve_ivp

    from oc_mod import two_state_loop

    loop = two_state_loop()
    c, rm, ts = loop.controller, loop.reference, np.asarray(loop.theta_star)
    n, m, p = loop.n, loop.m, loop.p

    def rhs(t, y):
        x, xm, Theta = y[:n], y[n:2 * n], y[2 * n:].reshape(m, p, order="F")
        r = np.ravel(loop.command(t))
        u = c.Kx @ x + c.Kr @ r - Theta.T @ x
        x_dot = loop.A @ x + loop.B @ (u + ts.T @ x)
        Theta_dot = law.theta_dot(xm - x, x, Theta, rm.P, rm.B, rm.Am)
        return np.concatenate([x_dot, rm.Am @ xm + c.Bm @ r, Theta_dot.ravel(order="F")])

    y0 = np.concatenate([loop.x0, loop.xm0, np.zeros(m * p)])
    return loop, solve_ivp(rhs, (0.0, tf), y0, method="DOP853", rtol=1e-11, atol=1e-13,
                           dense_output=True, max_step=0.01)


GAMMA_MATRIX = np.array([[50.0, 12.0], [12.0, 20.0]])


@pytest.mark.parametrize("law", [MRAC(GAMMA_MATRIX), OCM(GAMMA_MATRIX, 0.3),
                                 SigmaMod(GAMMA_MATRIX, 0.1)], ids=["mrac", "ocm", "sigma"])
def test_a_matrix_gain_against_the_loop_written_by_hand(law):
    # 5 s: the largest gaps are in the first transient (the same to three digits over 10 s)
    loop, sol = _two_state_by_hand(law, 5.0)
    ref = sol.sol(np.arange(0, 5001) * 1e-3)[:2].T
    for ws, tol in (("coupled", 1e-8), ("exact", 2e-6)):  # measured 7e-13 and 3.1e-7
        res = simulate(loop, law, tf=5.0, numerics=Numerics(dt=1e-3, weight_step=ws))
        assert np.max(np.abs(res.generic("x") - ref)) < tol, ws
    # Gamma = gamma G: the scale varies at run time, the shape is the law's
    assert law.gain == pytest.approx(np.max(np.linalg.eigvalsh(GAMMA_MATRIX)))
    np.testing.assert_allclose(law.with_gamma(2 * law.gain).gamma, 2 * GAMMA_MATRIX)


def test_a_matrix_gain_gamma_i_is_the_scalar_gain_and_every_backend_agrees():
    from oc_mod import simulate_batch, two_state_loop
    from oc_mod.laws import law_from_fields

    loop = two_state_loop()
    a = simulate(loop, OCM(30.0, 0.3), tf=5.0)
    b = simulate(loop, OCM(30.0 * np.eye(2), 0.3), tf=5.0)
    np.testing.assert_array_equal(a.generic("x"), b.generic("x"))
    law = OCM(GAMMA_MATRIX, 0.3)
    vm = simulate(loop, law, tf=5.0)
    for res in (simulate(loop, law, tf=5.0, numerics=Numerics(backend="compiled")),
                simulate_batch(loop, [law, law.with_gamma(10.0)], tf=5.0)[0]):
        np.testing.assert_allclose(res.generic("x"), vm.generic("x"), atol=1e-12)
    # saved and read back with its matrix
    back = law_from_fields(vm.law.fields())
    np.testing.assert_array_equal(back.gamma, GAMMA_MATRIX)
    assert back.key == law.key != OCM(30.0, 0.3).key
