"""Analysis of the GTM rate loop and of random reference models."""

import numpy as np
import pytest

from oc_mod import ReferenceModel, analyze, gtm_rate_loop, is_spr, rate_loop_gains
from oc_mod.symbolic import paper
from oc_mod.symbolic.instances import random_instance


@pytest.fixture(scope="module")
def gtm():
    return analyze(gtm_rate_loop(), nu=1.0)


def test_gtm_closed_forms_88_89_90(gtm):
    Kp, Ki = rate_loop_gains()
    np.testing.assert_allclose(gtm.P, paper.p_88(Kp, Ki), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(gtm.Am_inv, paper.am_inv_89(Kp, Ki), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(gtm.BtPAinvB, paper.btpainvb_90(Ki), rtol=1e-12, atol=1e-14)
    # eq. (90) in numbers: -K_i^-2 = -diag(1/16, 1/5.0625, 1)
    np.testing.assert_allclose(np.diag(gtm.BtPAinvB), [-1 / 16, -1 / 5.0625, -1.0], rtol=1e-12)
    assert gtm.lyapunov_residual < 1e-13


def test_gtm_P_against_python_control(gtm):
    import control

    m = gtm_rate_loop()
    np.testing.assert_allclose(gtm.P, control.lyap(m.Am.T, m.Q), rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("nu", [0.1, 0.5, 1.0, 3.0])
def test_gtm_fast_limit_per_axis_characteristic_polynomial(nu):
    # Each axis of the limit is s^2 + (kp + (ki^2 + ki)/(nu kp)) s + (1 + 1/nu) ki
    r = analyze(gtm_rate_loop(), nu=nu)
    Kp, Ki = rate_loop_gains()
    roots = []
    for kp, ki in zip(np.diag(Kp), np.diag(Ki), strict=True):
        roots += list(np.roots([1.0, kp + (ki**2 + ki) / (nu * kp), (1 + 1 / nu) * ki]))
    want = np.sort_complex(np.array(roots, complex))
    np.testing.assert_allclose(np.sort_complex(r.fast_limit_eigenvalues), want, atol=1e-6)
    assert r.fast_limit_stable


def test_gtm_theorem2_finding(gtm):
    # n = 6 > p = 3: poles real and negative, but not -lambda(P^-1 Q).
    assert gtm.theorem2_real_negative
    assert not gtm.theorem2_holds
    assert np.max(np.abs(gtm.theorem2_eigenvalues_nu1 - gtm.theorem2_poles)) > 0.1
    assert gtm.spr


def test_theorem2_holds_on_square_B():
    rng = np.random.default_rng(7)
    for n in (1, 2, 4):
        i = random_instance(rng, n, 1, n)
        r = analyze(ReferenceModel(i.Am, i.B, i.Q), nu=0.3)
        assert r.theorem2_holds and r.theorem2_real_negative


def _spr_by_frequency(P, Q):
    """SPR by a frequency sweep: H(jw) + H(jw)^H > 0 on a grid and w^2 (H + H^H) > 0 at w->inf."""
    import control

    A = -np.linalg.solve(P, Q)
    n = A.shape[0]
    sys = control.ss(A, np.eye(n), np.eye(n), np.zeros((n, n)))
    w = np.logspace(-3, 4, 400)
    H = sys(1j * w)  # (n, n, len(w))
    worst = min(np.linalg.eigvalsh(H[:, :, k] + H[:, :, k].conj().T)[0] * (1 + w[k] ** 2)
                for k in range(len(w)))
    return worst > 0


def test_spr_test_against_frequency_sweep():
    rng = np.random.default_rng(3)
    verdicts = []
    for _ in range(30):
        n = int(rng.integers(2, 5))
        i = random_instance(rng, n, 1, 1)
        # widely spread Q so that some cases are not SPR
        D = np.diag(10 ** rng.uniform(-2, 2, n))
        R = np.linalg.qr(rng.normal(size=(n, n)))[0]
        Q = R @ D @ R.T
        import scipy.linalg as sla

        P = sla.solve_continuous_lyapunov(i.Am.T, -Q)
        spr, _ = is_spr(P, Q)
        assert spr == _spr_by_frequency(P, Q)
        verdicts.append(spr)
    assert any(verdicts) and not all(verdicts)  # both outcomes exercised


def test_analysis_dict_keys(gtm):
    d = gtm.to_dict()
    for key in ("P", "S", "Am_inv", "BtPAinvB", "nu", "fast_limit_matrix",
                "fast_limit_eigenvalues", "theorem2_poles", "theorem2_holds"):
        assert key in d
    assert all(len(z) == 2 for z in d["fast_limit_eigenvalues"])
    assert isinstance(d["theorem2_holds"], bool)
