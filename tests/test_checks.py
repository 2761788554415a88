"""Every identity of the derivation, one test each (structural and numeric)."""

import pytest

from oc_mod.symbolic.checks import NUMERIC, _structural, run_checks

KEYS = [s[0] for s in _structural(1, 1, 1)] + [c.key for c in NUMERIC]


@pytest.fixture(scope="module")
def results():
    return {c.key: c for c in run_checks()}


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
    for key in ("vdot31_as_printed", "thm2_general_B"):
        assert results[key].residual > 1e-6


def test_checks_can_fail():
    # A corrupted instance (P not solving eq. 12) must make the Vdot identities fail:
    # the check machinery is not vacuous.
    import numpy as np

    from oc_mod.symbolic import checks
    from oc_mod.symbolic.instances import random_instance

    rng = np.random.default_rng(1)
    inst = random_instance(rng, 3, 2, 2)
    bad = type(inst)(**{**inst.__dict__, "P": inst.P + 0.1 * np.eye(3)})
    ev = next(c for c in checks.NUMERIC if c.key == "eq23_scipy").evaluate
    assert checks._rel(*ev(bad)) > 1e-3
    ev37 = next(c for c in checks.NUMERIC if c.key == "vdot37").evaluate
    assert checks._rel(*ev37(inst)) < 1e-9
