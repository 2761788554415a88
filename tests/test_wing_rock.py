"""The wing-rock benchmark as a user builds it, beside python-control; bad loop input."""

import casadi as ca
import control as ct
import numpy as np
import pytest

import oc_mod
from oc_mod import MRAC, OCM, AdaptiveLoop, OcModInputError
from oc_mod.numerics import Numerics

W = [0.8, 0.2314, 0.6918, -0.6245, 0.0095, 0.0214]
A, B = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
Am, Bm = np.array([[0.0, 1.0], [-4.0, -2.8]]), np.array([[0.0], [4.0]])


def user_loop(**kw):
    """The issue's code, as written."""
    return AdaptiveLoop.matched(
        A=A, B=B, Am=Am, Bm=Bm, Q=np.eye(2),
        basis=lambda x: ca.vertcat(1, x[0], x[1], ca.fabs(x[0]) * x[1], ca.fabs(x[1]) * x[1],
                                   x[0]**3),
        theta_star=W, x0=[1.2, 1.0],
        command=lambda t: [0.35 * np.tanh(5 * np.sin(0.3 * t))], **kw)


@pytest.mark.parametrize("law", [MRAC(100.0), OCM(100.0, 0.1)],
                         ids=["mrac", "ocm"])
def test_wing_rock_against_python_control(law):
    loop = user_loop()
    res = oc_mod.simulate(loop, law, tf=10.0, numerics=Numerics(dt=1e-3, weight_step="coupled"))
    exact = oc_mod.simulate(loop, law, tf=10.0, numerics=Numerics(dt=1e-3))
    assert res["x"].shape == (10001, 2) and res.t[-1] == pytest.approx(10.0)
    np.testing.assert_allclose(res["x"][0], [1.2, 1.0])
    np.testing.assert_allclose(res["x_m"][0], [1.2, 1.0])  # x_m(0) = x0
    T = res.t
    resp = ct.input_output_response(loop.to_nlsys(law), T, loop.command_values(T),
                                    X0=loop.closed_loop_x0(),
                                    solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-12})
    # measured 4.6e-8 (OCM): RK4 at 1 ms against RK45 at rtol 1e-11, the command linearly
    # interpolated between samples by python-control
    assert np.max(np.abs(resp.outputs.T - res["x"])) < 1e-6
    # the exact weight step is second order (Strang): measured 1.9e-6 (MRAC) and 1.6e-6
    # (OCM) at 1 ms
    assert np.max(np.abs(resp.outputs.T - exact["x"])) < 1e-5
    assert res.stable and np.max(np.abs(res["x"][-2000:, 0] - res["x_m"][-2000:, 0])) < 0.05


def test_built_in_wing_rock_equals_the_user_loop_and_lanes_equal_runs():
    built = oc_mod.wing_rock_loop()
    law = OCM(100.0, 0.1)
    a = oc_mod.simulate(built, law, tf=5.0)
    b = oc_mod.simulate(user_loop(), law, tf=5.0)
    np.testing.assert_allclose(a["x"], b["x"], rtol=0, atol=1e-13)
    assert set(a.signals) >= {"phi", "p", "phi_m", "p_m", "x", "x_m", "u", "r"}
    laws = [MRAC(100.0), law, None]
    batch = oc_mod.simulate_batch(built, laws, tf=5.0)
    for lw, res in zip(laws, batch, strict=True):
        single = oc_mod.simulate(built, lw, tf=5.0, numerics=Numerics(backend="compiled"))
        assert np.max(np.abs(single["x"] - res["x"])) <= 1e-12


@pytest.mark.parametrize(("kw", "param"), [
    ({"basis": lambda x: ca.horzcat(x[0], x[1])}, "basis"),  # a row, not a column
    ({"basis": lambda x: np.array([float(x[0])])}, "basis"),  # numpy on a symbol
    ({"basis": "phi"}, "basis"),
    ({"A": np.array([[0.0, 1.0], [0.0, 0.0]]), "Am": np.array([[-1.0, 0.0], [0.0, -2.0]])}, "A"),
    ({"x0": [1.0, 2.0, 3.0]}, "x0"),
    ({"command": lambda t: [np.sin(t), np.cos(t)]}, "command"),
    ({"theta_star": np.zeros((5, 1))}, "theta_star"),
])
def test_bad_loop_input_names_the_parameter(kw, param):
    base = dict(A=A, B=B, Am=Am, Bm=Bm, basis=lambda x: ca.vertcat(1, x[0]),
                theta_star=[0.1, 0.2], x0=[0.0, 0.0])
    base.update(kw)
    with pytest.raises(OcModInputError) as info:
        AdaptiveLoop.matched(**base)
    assert info.value.parameter == param


def test_state_space_input_and_its_errors():
    loop = AdaptiveLoop.matched(plant=ct.ss(A, B, np.eye(2), 0), reference=ct.ss(Am, Bm, [1, 0],
                                0), basis=lambda x: ca.vertcat(1, x[0]), theta_star=[0.1, 0.2])
    np.testing.assert_allclose(loop.controller.Kx, [[-4.0, -2.8]])
    with pytest.raises(OcModInputError, match="feedthrough") as info:
        AdaptiveLoop.matched(plant=ct.ss(A, B, np.eye(2), [[1.0], [0.0]]), Am=Am, Bm=Bm,
                             basis=lambda x: x)
    assert info.value.parameter == "plant"
    with pytest.raises(OcModInputError) as info:
        AdaptiveLoop.matched(A=A, B=B, reference=ct.ss([[-1.0]], [[1.0]], [[1.0]], 0),
                             basis=lambda x: x)
    assert info.value.parameter == "reference"


def test_a_lambda_loop_pickles_by_value():
    import pickle

    loop = user_loop()
    back = pickle.loads(pickle.dumps(loop))
    assert back == loop or back.digest() == loop.digest()
