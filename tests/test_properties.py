"""Property tests (hypothesis) of the derivation against independent routes.

Finite differences of the derived Hamiltonian for the adjoint (15) and the gradient (16),
the Lyapunov identities of Theorem 1, and Theorem 2 on random square-B systems.
"""

import numpy as np
import scipy.linalg as sla
from hypothesis import given, settings
from hypothesis import strategies as st

from oc_mod._np import to_np
from oc_mod.symbolic import derive_fast_limit, derive_ocm, derive_theorem1, paper
from oc_mod.symbolic.instances import random_instance

dims = st.tuples(st.integers(1, 5), st.integers(1, 4), st.integers(1, 5)).filter(
    lambda d: d[2] <= d[0])
seeds = st.integers(0, 2**32 - 1)
SETTINGS = settings(max_examples=40, deadline=None)


def _inst(d, seed):
    return random_instance(np.random.default_rng(seed), *d)


def _H(d, i, e=None, Theta_t=None):
    f = derive_ocm(*d).hamiltonian
    return float(to_np(f(i.e if e is None else e, i.Theta_tilde if Theta_t is None else Theta_t,
                          i.Phi, i.adj, i.Am, i.B, i.Q, i.Delta, i.eps)).item())


@SETTINGS
@given(dims, seeds)
def test_adjoint_is_minus_dH_de_by_central_differences(d, seed):
    i = _inst(d, seed)
    h = 1e-6
    fd = np.array([(_H(d, i, e=i.e + h * E) - _H(d, i, e=i.e - h * E)) / (2 * h)
                   for E in np.eye(d[0])[:, :, None]]).reshape(-1, 1)
    p_dot = to_np(derive_ocm(*d).adjoint(i.e, i.Theta_tilde, i.Phi, i.adj, i.Am, i.B, i.Q,
                                         i.Delta, i.eps))
    # H is quadratic in e: central differences are exact up to round-off ~ eps * |H| / h.
    np.testing.assert_allclose(p_dot, -fd, rtol=1e-6, atol=1e-7)


@SETTINGS
@given(dims, seeds)
def test_gradient_16_by_central_differences(d, seed):
    i = _inst(d, seed)
    _, m, p = d
    h = 1e-6
    fd = np.zeros((m, p))
    for a in range(m):
        for b in range(p):
            E = np.zeros((m, p))
            E[a, b] = h
            fd[a, b] = (_H(d, i, Theta_t=i.Theta_tilde + E) - _H(d, i, Theta_t=i.Theta_tilde - E)
                        ) / (2 * h)
    got = to_np(derive_ocm(*d).optimality(i.e, i.Theta_tilde, i.Phi, i.adj, i.Am, i.B, i.Q,
                                          i.Delta, i.eps)[0])
    np.testing.assert_allclose(got, fd, rtol=1e-6, atol=1e-7)
    # and the gradient law (17) is -Gamma times it
    law = to_np(derive_ocm(*d).gradient_law(i.e, i.Theta_tilde, i.Phi, i.adj, i.Am, i.B, i.Q,
                                            i.Delta, i.eps, i.Gamma))
    np.testing.assert_allclose(law, -i.Gamma @ fd, rtol=1e-5, atol=1e-6)


@SETTINGS
@given(dims, seeds)
def test_M_negative_definite_and_yNy_zero(d, seed):
    i = _inst(d, seed)
    M, N = (to_np(x) for x in derive_theorem1(*d).MN(i.P, i.Am))
    assert np.linalg.eigvalsh(M)[-1] < 0
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    np.testing.assert_allclose(N, -N.T, atol=1e-12)
    y = i.B @ i.Theta_tilde.T @ i.Phi
    assert abs((y.T @ N @ y).item()) <= 1e-10 * max(1.0, float((y.T @ y).item()))


@SETTINGS
@given(dims, seeds)
def test_vdot_identity_and_bound(d, seed):
    i = _inst(d, seed)
    args = (i.e, i.Theta_tilde, i.Theta_star, i.Phi, i.eps, i.Am, i.B, i.P, i.nu)
    vdot = float(to_np(derive_theorem1(*d).Vdot(*args, i.Gamma)).item())
    v37 = float(to_np(paper.vdot_37(*[np.asarray(a) if not np.isscalar(a) else a for a in args])
                      ).item())
    assert abs(vdot - v37) <= 1e-9 * max(1.0, abs(v37))
    assert vdot <= paper.bound_38(*args) + 1e-9 * max(1.0, abs(vdot))
    # Vdot against a finite difference of V along one explicit Euler step of (10)-(11)
    t1, d_ = derive_theorem1(*d), derive_ocm(*d)
    h = 1e-7
    e_dot = i.Am @ i.e + i.B @ (i.Theta_tilde.T @ i.Phi - i.eps)
    Th_dot = to_np(d_.law_11(i.e, i.Phi, i.Theta, i.Gamma, i.P, i.B, i.Am, i.nu))

    def V(e, Tt):
        return float(to_np(t1.V(e, Tt, i.P, i.Gamma)).item())

    fd = (V(i.e + h * e_dot, i.Theta_tilde + h * Th_dot)
          - V(i.e - h * e_dot, i.Theta_tilde - h * Th_dot)) / (2 * h)
    assert abs(fd - vdot) <= 1e-5 * max(1.0, abs(vdot))


@SETTINGS
@given(st.integers(1, 5), seeds, st.floats(0.05, 3.0))
def test_theorem2_square_B(n, seed, nu):
    i = random_instance(np.random.default_rng(seed), n, 1, n)
    fl = derive_fast_limit(n, n)
    A1 = to_np(fl.A_f(i.P, i.B, i.Am, 1.0))
    got = np.sort(np.linalg.eigvals(A1).real)
    assert np.max(np.abs(np.linalg.eigvals(A1).imag)) < 1e-8
    want = np.sort(-np.linalg.eigvals(np.linalg.solve(i.P, i.Q)).real)
    np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-9)
    # any nu: the square-B limit (42) is Hurwitz, by its Lyapunov function e'Pe
    Af = to_np(fl.A_f(i.P, i.B, i.Am, nu))
    assert np.max(np.linalg.eigvals(Af).real) < 0
    # P A_f + A_f' P = -(1 + 1/nu) Q: the derived limit, independently
    np.testing.assert_allclose(i.P @ Af + Af.T @ i.P, -(1 + 1 / nu) * i.Q, rtol=1e-7, atol=1e-8)


@SETTINGS
@given(st.integers(2, 6), seeds)
def test_steady_P_against_python_control_and_scipy(n, seed):
    import control

    i = random_instance(np.random.default_rng(seed), n, 1, 1)
    P = to_np(derive_ocm(n, 1, 1).steady_P(i.Am, i.Q))
    # control.lyap(A, Q) solves A X + X A' + Q = 0: pass A = A_m'.
    Pc = control.lyap(i.Am.T, i.Q)
    Ps = sla.solve_continuous_lyapunov(i.Am.T, -i.Q)
    scale = np.max(np.abs(Pc))
    assert np.max(np.abs(P - Pc)) <= 1e-10 * scale
    assert np.max(np.abs(P - Ps)) <= 1e-10 * scale
