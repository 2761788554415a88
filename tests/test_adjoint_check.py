"""Proposition 1's adjoint along a run (issue 24, item 2): the true p(t) of (15) against an
independent backward integration, and the sweep's error split into the terms of (21)."""

import numpy as np
import pytest
import scipy.integrate as si

from oc_mod import MRAC, OCM, OcModInputError, scalar_loop, simulate, wing_rock_loop
from oc_mod.analysis.adjoint_check import adjoint_along_run
from oc_mod.numerics import Numerics


@pytest.fixture(scope="module", params=["scalar", "wing-rock"])
def run(request):
    loop = scalar_loop() if request.param == "scalar" else wing_rock_loop()
    res = simulate(loop, OCM(100.0, 0.5), extended=True, tf=15.0, numerics=Numerics(dt=0.005))
    return res, adjoint_along_run(res)


def test_the_adjoint_against_an_independent_backward_integration(run):
    res, chk = run
    rm = res.loop.reference
    Am, Q = np.asarray(rm.Am), np.asarray(rm.Q)
    t, e = res.t, np.asarray(res["e"]).reshape(res.t.size, -1)
    delta = e[-1]

    def rhs(tau, p):  # (15) typed here: p_dot = -(Q (e - Delta) + A_m' p), in the time to go
        e_at = np.array([np.interp(t[-1] - tau, t, col) for col in e.T])
        return Q @ (e_at - delta) + Am.T @ p

    sol = si.solve_ivp(rhs, (0.0, t[-1]), np.zeros(rm.n), t_eval=(t[-1] - t)[::-1],
                       method="DOP853", rtol=1e-10, atol=1e-12, max_step=t[1] - t[0])
    p_ind = sol.y[:, ::-1].T
    scale = float(np.max(np.abs(p_ind)))
    assert float(np.max(np.abs(chk.p - p_ind))) / scale < 1e-6


def test_the_sweeps_error_is_its_remainder_filtered_backward(run):
    _, chk = run
    # the terms of (21) and the terminal mismatch account for it, up to the discretisation of
    # w_dot (measured 3e-6 to 4e-4 at dt = 1 ms, 2.5e-3 at the 5 ms here)
    assert chk.closure < 1e-2
    assert set(chk.contributions) == {"S w_dot", "P B (Theta*' Phi + eps)", "Q Delta",
                                      "terminal"}
    # not the adjoint along a run: an error of the order of the adjoint itself, to which the
    # uncertainty the law cannot know contributes a large share
    assert chk.error_sweep > 0.5
    assert chk.contributions["P B (Theta*' Phi + eps)"] > 0.3


def test_mrac_is_compared_with_p_equal_P_e():
    res = simulate(scalar_loop(), MRAC(100.0), extended=True, tf=12.0, numerics=Numerics(dt=0.005))
    chk = adjoint_along_run(res)
    e = np.asarray(res["e"]).reshape(res.t.size, -1)
    np.testing.assert_allclose(chk.p_25, e @ np.asarray(res.loop.reference.P).T, rtol=1e-12)


def test_runs_without_what_the_check_needs_are_refused():
    loop = scalar_loop()
    with pytest.raises(OcModInputError, match="extended recording"):
        adjoint_along_run(simulate(loop, OCM(10.0, 0.5), tf=12.0))
    with pytest.raises(OcModInputError, match="no weights"):
        adjoint_along_run(simulate(loop, None, extended=True, tf=12.0))
    with pytest.raises(OcModInputError, match="shorter than the sweep"):
        adjoint_along_run(simulate(loop, OCM(10.0, 0.5), extended=True, tf=5.0))
