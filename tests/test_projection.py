"""The projection operator as a modifier of any law: the weights stay in the bound, and
the Lyapunov argument's sign condition holds (oc_mod.symbolic.projection)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import oc_mod
from oc_mod import MRAC, OCM, EpsMod, Numerics, OcModInputError, SigmaMod
from oc_mod.laws import Projected, law_from_fields
from oc_mod.symbolic.projection import projection_function

PROJ = projection_function(3, 1)


def _f(theta, bound, band):
    return ((1 + band) * float(theta @ theta) - bound**2) / (band * bound**2)


@given(st.integers(0, 2**32 - 1), st.floats(0.1, 10.0), st.floats(0.01, 1.0))
@settings(max_examples=300, deadline=None)
def test_the_sign_condition_and_the_invariance_on_random_points(seed, bound, band):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    theta = d * bound * rng.uniform(0.0, 1.0)  # f(theta) <= 1: where a solution lives
    star = rng.normal(size=3)
    star *= bound / np.sqrt(1 + band) * rng.uniform(0.0, 1.0) / np.linalg.norm(star)
    y = rng.normal(size=3) * 10 ** rng.uniform(-3, 3)
    proj = np.asarray(PROJ(theta, y, bound, band)).ravel()
    scale = np.linalg.norm(y) * bound
    # (theta - theta*)' (Proj(theta, y) - y) <= 0 for f(theta*) <= 0 (L&W, lemma 11.3)
    assert (theta - star) @ (proj - y) <= 1e-12 * scale
    if _f(theta, bound, band) <= 0:
        np.testing.assert_array_equal(proj, y)  # inside the inner set: the law unchanged
    on_edge = d * bound  # f = 1: the projected update never points out
    assert on_edge @ np.asarray(PROJ(on_edge, y, bound, band)).ravel() <= 1e-9 * scale


@pytest.mark.parametrize("backend", ["vm", "compiled"])
@pytest.mark.parametrize("law", [MRAC(100.0), SigmaMod(100.0, 0.1), EpsMod(100.0, 0.1),
                                 OCM(100.0, 0.2)], ids=["mrac", "sigma", "eps1", "ocm"])
def test_the_weights_stay_in_the_bound_on_a_run(law, backend):
    loop = oc_mod.scalar_loop()
    nm = Numerics(dt=1e-3, weight_step="coupled", backend=backend)
    free = oc_mod.simulate(loop, law, tf=10.0, numerics=nm)
    held = oc_mod.simulate(loop, Projected(law, bound=0.2), tf=10.0, numerics=nm)
    assert np.max(free["theta_norm"]) > 0.3  # the bound binds (0.40 to 0.83 free)
    assert held.stable and np.max(held["theta_norm"]) <= 0.2 * (1 + 1e-6)
    assert np.max(held["theta_norm"]) >= 0.2 * (1 - 1e-3)


def test_projection_is_stated_in_results_and_refuses_what_it_cannot_do(tmp_path):
    law = Projected(OCM(100.0, 0.2), bound=0.3, band=0.2)
    assert law.fields() == {"law": "ocm", "gamma": 100.0, "nu": 0.2, "projection_bound": 0.3,
                            "projection_band": 0.2}
    assert law_from_fields(law.fields()) == law
    res = oc_mod.simulate(oc_mod.scalar_loop(), law, tf=1.0,
                          numerics=Numerics(weight_step="coupled"))
    back = oc_mod.SimulationResult.load(res.save(tmp_path / "run.npz"))
    assert back.law == law
    with pytest.raises(OcModInputError, match=r"^weight_step: .*closed-form"):
        oc_mod.simulate(oc_mod.scalar_loop(), law, tf=1.0)  # the exact step has no Proj
    for bad, name in ((lambda: Projected(law, 1.0), "law"), (lambda: Projected(None, 1.0), "law"),
                      (lambda: Projected(MRAC(), 0.0), "bound"),
                      (lambda: Projected(MRAC(), 1.0, -0.1), "band")):
        with pytest.raises(OcModInputError) as info:
            bad()
        assert info.value.parameter == name
