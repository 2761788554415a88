"""Proposition 1's sweep at a finite horizon (issue 24, item 1): (19)-(20) backward from
P(t_f) = S(t_f) = 0 against the closed form of the Lyapunov differential equation and an
independent integration, and its time to go against the eigenvalues of A_m."""

import math

import numpy as np
import pytest
import scipy.integrate as si
import scipy.linalg as sla

from oc_mod import OcModInputError, gtm_loop, scalar_loop, two_state_loop
from oc_mod.analysis.finite_sweep import finite_horizon_sweep

LOOPS = {"scalar": scalar_loop, "two-state": two_state_loop, "gtm": gtm_loop}


@pytest.fixture(scope="module", params=sorted(LOOPS))
def swept(request):
    rm = LOOPS[request.param]().reference
    return rm, finite_horizon_sweep(rm)


def test_P_is_the_closed_form_of_the_lyapunov_differential_equation(swept):
    rm, r = swept
    Am, P_ss = np.asarray(rm.Am), r.P_ss
    worst = 0.0
    for tau, P in zip(r.tau[::20], r.P[::20], strict=True):
        E = sla.expm(Am * tau)
        exact = P_ss - E.T @ P_ss @ E  # int_0^tau e^{Am' s} Q e^{Am s} ds
        worst = max(worst, float(np.max(np.abs(P - exact))) / float(np.max(np.abs(P_ss))))
    assert worst < 1e-9, worst


def test_S_against_an_independent_integration(swept):
    rm, r = swept
    Am, B, P_ss = np.asarray(rm.Am), np.asarray(rm.B), r.P_ss
    n, p = B.shape

    def rhs(tau, s):
        E = sla.expm(Am * tau)
        P = P_ss - E.T @ P_ss @ E
        return (Am.T @ s.reshape(n, p, order="F") + P @ B).ravel(order="F")

    sol = si.solve_ivp(rhs, (0.0, r.tau[-1]), np.zeros(n * p), t_eval=r.tau, method="DOP853",
                       rtol=1e-11, atol=1e-13)
    S_ind = sol.y.T.reshape(-1, n, p, order="F")
    scale = float(np.max(np.abs(r.S_ss)))
    assert float(np.max(np.abs(r.S - S_ind))) / scale < 1e-7


def test_the_sweep_settles_on_the_steady_states_at_the_eigenvalue_rates(swept):
    _, r = swept
    assert r.error_P[-1] < 1e-10 and r.error_S[-1] < 1e-10  # (23)-(24) at a long horizon
    assert r.rate_P == pytest.approx(2 * r.slowest, rel=0.02)
    assert r.rate_S == pytest.approx(r.slowest, rel=0.02)
    # the time to go, within the constant the eigenvalues leave out
    assert r.time_to_go_P == pytest.approx(r.predicted_P, rel=0.15)
    assert r.time_to_go_S == pytest.approx(r.predicted_S, rel=0.15)
    assert r.time_to_go_S > r.time_to_go_P  # S, driven by P, settles last


def test_the_scalar_sweep_meets_its_prediction_exactly():
    # a_m = -1: P's error is exactly e^{-2 tau}, so the time to go is ln(1/tol) / 2
    r = finite_horizon_sweep(scalar_loop().reference, tol=1e-4, samples=4000)
    assert r.time_to_go_P == pytest.approx(math.log(1e4) / 2, rel=1e-4)


@pytest.mark.parametrize("kw, name", [({"tol": 0.0}, "tol"), ({"tol": 1.5}, "tol"),
                                      ({"horizon": -1.0}, "horizon"), ({"samples": 3}, "samples")])
def test_bad_settings_are_named(kw, name):
    with pytest.raises(OcModInputError, match=rf"^{name}:"):
        finite_horizon_sweep(scalar_loop(), **kw)


def test_a_model_of_the_wrong_kind_is_named():
    with pytest.raises(OcModInputError, match=r"^model:"):
        finite_horizon_sweep("gtm")


def test_a_horizon_too_short_gives_no_time_to_go():
    r = finite_horizon_sweep(scalar_loop(), horizon=1.0, tol=1e-6)
    assert r.time_to_go_P is None and r.to_dict()["time_to_go_S"] is None


# ---------------------------------------------------------------- law (17) at a finite horizon
def test_the_steady_variant_is_law_11_as_simulate_runs_it():
    from oc_mod import OCM, Numerics, scalar_loop, simulate
    from oc_mod.analysis.finite_law import finite_horizon_run

    loop = scalar_loop()
    ss = finite_horizon_run(loop, OCM(100.0, 0.5), 10.0, dt=1e-3, steady=True)
    ref = simulate(loop, OCM(100.0, 0.5), tf=10.0, extended=True,
                   numerics=Numerics(dt=1e-3, weight_step="coupled"))
    np.testing.assert_allclose(ss.e, ref.generic("e"), atol=1e-12)
    np.testing.assert_allclose(ss.Theta, ref.generic("Theta"), atol=1e-12)


def test_the_finite_horizon_law_departs_only_in_the_last_seconds():
    from oc_mod import OCM, scalar_loop
    from oc_mod.analysis.finite_law import finite_horizon_run

    loop = scalar_loop()
    fin = finite_horizon_run(loop, OCM(100.0, 0.5), 40.0, dt=1e-3)
    ss = finite_horizon_run(loop, OCM(100.0, 0.5), 40.0, dt=1e-3, steady=True)
    early = fin.t <= 30.0  # S settles 7.6 s before the end (the sweep above)
    assert np.max(np.abs(fin.e[early] - ss.e[early])) < 1e-5  # measured 1.4e-6
    assert np.max(np.abs(fin.e[~early] - ss.e[~early])) > 1e-2  # measured 0.038


@pytest.mark.parametrize("name, tf, ratio", [("scalar", 2.0, 0.32), ("scalar", 40.0, 0.98),
                                             ("wing rock", 1.0, 2.02),
                                             ("wing rock", 40.0, 1.02)])
def test_the_cost_of_the_steady_assumption_as_docs_theorems_gives_it(name, tf, ratio):
    from oc_mod import OCM, scalar_loop, wing_rock_loop
    from oc_mod.analysis.finite_law import horizon_cost

    loop = scalar_loop() if name == "scalar" else wing_rock_loop()
    (row,) = horizon_cost(loop, OCM(100.0, 0.5), (tf,), dt=1e-3)
    assert round(row["ratio"], 2) == ratio


def test_the_finite_horizon_law_refuses_what_it_does_not_cover():
    from oc_mod import MRAC, OCM, OcModInputError, gtm_loop, scalar_loop
    from oc_mod.analysis.finite_law import finite_horizon_run

    with pytest.raises(OcModInputError, match=r"^loop"):
        finite_horizon_run(gtm_loop(), OCM(), 1.0)
    with pytest.raises(OcModInputError, match=r"^law"):
        finite_horizon_run(scalar_loop(), MRAC(10.0), 1.0)
    with pytest.raises(OcModInputError, match=r"^dt"):
        finite_horizon_run(scalar_loop(), OCM(10.0, 0.5), 1.0, dt=0.3)
