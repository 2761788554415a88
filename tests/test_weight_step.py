"""The exact weight step: against scipy's expm of the frozen linear weight ODE, its
fast-adaptation limit, its order, and its error at large gains against tiny-step runs."""

import casadi as ca
import numpy as np
import pytest
import scipy.linalg as sla

import oc_mod
from oc_mod import OCM, simulate
from oc_mod.numerics import Numerics
from oc_mod.symbolic import derive_fast_limit, law_function
from oc_mod.symbolic.weight_step import (
    derive_weight_flow,
    phi1,
    spectral_data,
    weight_step_function,
)


def _law(name):
    return oc_mod.laws.LAWS[name]()


SIZES = [(1, 1, 1), (2, 3, 1), (3, 4, 2), (4, 6, 3), (5, 3, 2)]


def _instance(rng, n, p):
    while True:
        Am = -2 * np.eye(n) + 0.6 * rng.normal(size=(n, n))
        if np.max(np.linalg.eigvals(Am).real) < -0.1:
            break
    P = sla.solve_continuous_lyapunov(Am.T, -np.eye(n))
    return Am, P, rng.normal(size=(n, p))


def _expm_step(law, e, Phi, Th, h, gamma, P, B, Am, k):
    """Theta(h) of the law's linear ODE in vec(Theta), e and Phi held: scipy's expm of the
    whole (mp + 1) augmented generator, its entries from the Table 1 Function."""
    m, p = Th.shape
    th = ca.SX.sym("th", m * p)
    rhs = ca.vec(law_function(_law(law), e.size, m, p)(e, Phi, ca.reshape(th, m, p),
                                                 gamma * np.eye(m), P, B, Am, k))
    J = np.array(ca.Function("J", [th], [ca.jacobian(rhs, th)])(np.zeros(m * p)))
    c = np.array(ca.Function("c", [th], [rhs])(np.zeros(m * p))).ravel()
    Z = np.zeros((m * p + 1, m * p + 1))
    Z[:-1, :-1], Z[:-1, -1] = J, c
    return (sla.expm(h * Z) @ np.append(Th.ravel(order="F"), 1.0))[:-1].reshape(
        (m, p), order="F")


@pytest.mark.parametrize("law", ["mrac", "sigma", "eps1", "ocm"])
@pytest.mark.parametrize(("n", "m", "p"), SIZES)
def test_exact_step_equals_expm_of_the_frozen_weight_ode(law, n, m, p):
    rng = np.random.default_rng(100 * n + 10 * m + p)
    f = weight_step_function(_law(law), n, m, p)
    for trial in range(4):
        Am, P, B = _instance(rng, n, p)
        e, Phi, Th = rng.normal(size=n), rng.normal(size=m), rng.normal(size=(m, p))
        gamma, k, h = 10.0 ** rng.uniform(0, 3), rng.uniform(0.05, 2.0), 10.0 ** rng.uniform(-4, -1)
        lam, R = spectral_data(np.asarray(derive_weight_flow(_law(law), n, p).terms(
            e, P, B, Am, 1.0)[2], float)) if law == "ocm" else (np.zeros((p, 2)),
                                                                np.zeros((p, 2 * p * p)))
        got = np.asarray(f(e, Phi, Th, h, gamma, P, B, Am, k, lam, R))
        want = _expm_step(law, e, Phi, Th, h, gamma, P, B, Am, k)
        # tolerance: 1e-12 relative (measured <= 3e-16)
        assert np.max(np.abs(got - want)) <= 1e-12 * max(1.0, np.max(np.abs(want))), trial


@pytest.mark.parametrize(("n", "p"), [(1, 1), (3, 1), (3, 2), (4, 3), (3, 3)])
def test_infinite_gain_step_reaches_the_fast_adaptation_limit(n, p):
    """As h Phi' Gamma Phi -> inf, Theta' Phi -> w of eq. (41) for a general B (the symbolic
    layer's w_limit), from any Theta."""
    rng = np.random.default_rng(7 * n + p)
    m = 4
    Am, P, B = _instance(rng, n, p)
    e, Phi, Th = rng.normal(size=n), rng.normal(size=m), rng.normal(size=(m, p))
    nu = 0.3
    lam, R = spectral_data(np.asarray(derive_weight_flow(OCM(), n, p).terms(
        e, P, B, Am, 1.0)[2], float))
    f = weight_step_function(OCM(), n, m, p)
    w = np.asarray(derive_fast_limit(n, p).w_limit(e, P, B, Am, nu)).ravel()
    for gamma in (1e8, 1e12):
        nxt = np.asarray(f(e, Phi, Th, 0.01, gamma, P, B, Am, nu, lam, R))
        assert np.all(np.isfinite(nxt))
        np.testing.assert_allclose(nxt.T @ Phi, w, rtol=1e-6, atol=1e-9)


def test_affine_form_of_table_1():
    """a, c0 and L read off the laws: c0 = B'Pe for every law, L = -nu (B'PA_m^-1 B)' for
    the OCM only, a = sigma and mu ||B'Pe|| for the two dampings (Table 1)."""
    rng = np.random.default_rng(3)
    n, p = 3, 2
    Am, P, B = _instance(rng, n, p)
    e, k = rng.normal(size=n), 0.7
    g = B.T @ P @ e
    K = B.T @ P @ np.linalg.inv(Am) @ B
    want_a = {"mrac": 0.0, "sigma": k, "eps1": k * np.linalg.norm(g), "ocm": 0.0}
    for law in ("mrac", "sigma", "eps1", "ocm"):
        flow = derive_weight_flow(_law(law), n, p)
        a, c0, L = (np.asarray(v, float) for v in flow.terms(e, P, B, Am, k))
        np.testing.assert_allclose(a.ravel()[0], want_a[law], atol=1e-14)
        np.testing.assert_allclose(c0.ravel(), g, atol=1e-14)
        np.testing.assert_allclose(L, -k * K.T if law == "ocm" else 0 * K, atol=1e-14)
        assert flow.has_damping == (law in ("sigma", "eps1"))
        assert flow.has_coupling == (law == "ocm")


@pytest.mark.parametrize("z", [0.0, 1e-9, -3e-7, 1e-3, -2.0, 40.0, -700.0, 1e-7 + 2e-7j,
                               0.5 - 3.0j, -50 + 10j])
def test_phi1_against_complex_arithmetic(z):
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    f = ca.Function("phi1", [x, y], list(phi1(x, y)))
    re, im = (float(v) for v in f(z.real if isinstance(z, complex) else z,
                                  z.imag if isinstance(z, complex) else 0.0))
    zc = complex(z)
    want = 1 + zc / 2 + zc**2 / 6 + zc**3 / 24 if abs(zc) < 1e-3 else np.expm1(zc) / zc \
        if zc.imag == 0 else (np.exp(zc) - 1) / zc
    assert abs(complex(re, im) - want) <= 1e-14 * max(1.0, abs(want))


def test_defective_coupling_is_refused_with_the_remedy():
    with pytest.raises(ValueError, match="coupled weight step"):
        spectral_data(np.array([[1.0, 1.0], [0.0, 1.0]]))


SCALAR = oc_mod.scalar_loop(a=1.0, b=1.0, theta_star=2.0, am=-1.0)


def _x(law, dt, ws, tf=5.0, backend="compiled"):
    nm = Numerics(dt=dt, weight_step=ws, backend=backend)
    return simulate(SCALAR, law, tf=tf, numerics=nm)["x"][:, 0]


def test_exact_step_is_second_order_at_moderate_gain():
    """Log-log slope of the error at the final time against RK4 on the weights at a tiny
    step (fourth order there: a second method), OCM Gamma = 100."""
    law = OCM(100.0, 0.5)
    ref = _x(law, 1e-5, "coupled")[-1]
    dts = (0.01, 0.005, 0.0025, 0.00125)
    errs = [abs(_x(law, dt, "exact")[-1] - ref) for dt in dts]
    slope = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert abs(slope - 2.0) < 0.25, (slope, errs)


@pytest.mark.parametrize("gamma", [1e4, 1e6])
def test_exact_step_at_large_gain_against_a_tiny_step(gamma):
    """At Gamma = 1e4 and 1e6 and dt = 1 ms (Gamma dt up to 1000, far past RK4's 2.785)
    the exact step stays within 1e-3 of RK4 on the weights at a step small enough for RK4
    (measured 1.0e-4 / 2.0e-4); RK4 at 1 ms diverges at 1e6."""
    law = OCM(gamma, 0.5)
    fine = 2e-6 if gamma > 1e5 else 2e-5
    ref = _x(law, fine, "coupled", tf=2.0)[:: round(1e-3 / fine)]
    got = _x(law, 1e-3, "exact", tf=2.0)
    assert np.max(np.abs(got - ref)) < 1e-3
    if gamma > 1e5:
        nm = Numerics(dt=1e-3, weight_step="coupled", backend="compiled")
        assert not simulate(SCALAR, law, tf=2.0, numerics=nm).stable
