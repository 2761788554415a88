"""Every identity of the derivation, one test each (structural and numeric)."""

import numpy as np
import pytest

from oc_mod.verify.checks import NUMERIC, _structural
from oc_mod.verify.checks_theory import THEORY_CHECKS, theory_structural

# structural rows of every dimension (the fixed Lemma 2 counterexamples come at n = 2)
KEYS = list(dict.fromkeys(
    [s[0] for d in ((1, 1, 1), (2, 2, 2)) for s in _structural(*d) + theory_structural(*d)]
    + [c.key for c in NUMERIC + THEORY_CHECKS]))

# the tests that read the derivation checks share one worker: they are computed once
pytestmark = pytest.mark.xdist_group("derivation_checks")


@pytest.fixture(scope="module")
def results(checks):
    return checks


def test_every_numeric_identity_ran(results):
    assert set(KEYS) == set(results)


@pytest.mark.parametrize("key", KEYS)
def test_identity(results, key):
    c = results[key]
    assert c.passed, f"{c.key} {c.equation}: {c.statement}: residual {c.residual:.3g} (tol {c.tol})"
    if c.kind == "numeric":
        assert c.instances >= 8


def test_expected_failures_are_large(results):
    # The paper's slips must fail by far more than round-off, not marginally.
    for key in ("vdot31_as_printed", "thm2_general_B", "eq22_as_printed", "eq38_transpose",
                "eq66_printed", "eq69_general", "ocm_equilibrium_general", "eq63_matrix"):
        assert results[key].residual > 1e-6


def test_lemma2_counterexample_is_a_real_one():
    # Independent of the check machinery (numpy and SciPy only): a Hurwitz A (eigenvalues
    # -2 +- 3j) on which Lemma 2's y <= z fails, g = c sin([1, 2] t), c = 1, alpha = 1.
    import numpy as np
    import scipy.integrate as si

    A = np.array([[-2.0, 3.0], [-3.0, -2.0]])
    c = np.ones(2)
    k = -A @ np.abs(np.linalg.solve(A, c))  # (59): z_dot = A z - alpha A |A^-1 c|

    def rhs(t, yz):
        return np.concatenate([A @ yz[:2] + c * np.sin([t, 2 * t]), A @ yz[2:] + k])

    sol = si.solve_ivp(rhs, (0, 8), np.zeros(4), t_eval=np.linspace(0, 8, 161), rtol=1e-10,
                       atol=1e-12)
    assert np.max(sol.y[:2] - sol.y[2:]) > 0.2  # measured 0.28


def test_checks_can_fail():
    # A corrupted instance (P not solving eq. 12) must make the Vdot identities fail:
    # the check machinery is not vacuous.
    import numpy as np

    from oc_mod.symbolic.instances import random_instance
    from oc_mod.verify import checks

    rng = np.random.default_rng(1)
    inst = random_instance(rng, 3, 2, 2)
    bad = type(inst)(**{**inst.__dict__, "P": inst.P + 0.1 * np.eye(3)})
    ev = next(c for c in checks.NUMERIC if c.key == "eq23_scipy").evaluate
    assert checks.rel(*ev(bad)) > 1e-3
    ev37 = next(c for c in checks.NUMERIC if c.key == "vdot37").evaluate
    assert checks.rel(*ev37(inst)) < 1e-9


def test_the_fixed_counterexamples_to_lemma_2_by_simulation():
    # independent of the checks' grid and quadrature: a bang-bang g integrated by SciPy
    import scipy.integrate as si
    import scipy.linalg as sla

    from oc_mod.verify.checks_lemmas import LEMMA2_A, lemma2_counterexamples

    A = np.array(LEMMA2_A)
    rows = {r[0]: r for r in lemma2_counterexamples()}
    assert rows["lemma2_mixed_sign"][4] and rows["lemma2_negative"][4]
    # c = [1, 0]: the first component of (I - e^{At}) |A^-1 c| dips below zero
    v = np.abs(np.linalg.solve(A, [1.0, 0.0]))
    low = min(((np.eye(2) - sla.expm(A * t)) @ v)[0] for t in np.linspace(0, 3, 3001))
    assert low == pytest.approx(-0.0235, abs=5e-4)
    # c = [0.1, 1] (A^-1 c < 0): g_j = c_j sign([e^{A (T - t)}]_ij) maximises y_i(T)
    c = np.array([0.1, 1.0])
    assert np.all(np.linalg.solve(A, c) < 0)
    lift = np.abs(np.linalg.solve(A, c))
    def expm_A(t):  # e^{A t} of this A in closed form: a decaying rotation
        return np.exp(-2 * t) * np.array([[np.cos(3 * t), np.sin(3 * t)],
                                          [-np.sin(3 * t), np.cos(3 * t)]])

    np.testing.assert_allclose(expm_A(0.7), sla.expm(A * 0.7), rtol=1e-12, atol=1e-14)
    worst = 0.0
    for T in np.linspace(0.2, 4.0, 39):
        for i in range(2):
            def rhs(t, y, T=T, i=i):
                return A @ y + c * np.sign(expm_A(T - t)[i])
            y = si.solve_ivp(rhs, (0, T), np.zeros(2), rtol=1e-9, atol=1e-11,
                             max_step=0.01).y[:, -1]
            z = (np.eye(2) - sla.expm(A * T)) @ lift  # (61) at alpha = 1, z0 = 0
            worst = max(worst, y[i] - z[i])
    assert worst == pytest.approx(0.237, abs=0.01)  # y above z: the lemma fails at alpha = 1
