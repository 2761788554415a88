"""The compiled step emitted with its structure: the right-hand side once per stage, the
stage sums, ``Theta' Phi``, the weights' norm and their outer products as loops over arrays
(``oc_mod.sim.step_parts``, ``oc_mod.loops.weight_form``); the same runs as the step
Function the virtual machine folds."""

import shutil

import numpy as np
import pytest

from oc_mod import (
    MRAC,
    OCM,
    EpsMod,
    OcModInputError,
    Projected,
    SigmaMod,
    gtm_loop,
    scalar_loop,
    simulate,
    simulate_batch,
    two_state_loop,
)
from oc_mod.loops.weight_form import weight_form
from oc_mod.numerics import Numerics
from oc_mod.sim.backends.emit import batch_source
from oc_mod.sim.build import build_loop
from oc_mod.symbolic.weight_step import weight_step_function, weight_step_terms

needs_cc = pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("clang") is None,
                              reason="no C compiler")

GTM = gtm_loop()
G2 = np.array([[50.0, 12.0], [12.0, 20.0]])
LAWS = [MRAC(60.0), SigmaMod(60.0, 0.1), EpsMod(800.0, 0.1), OCM(2580.0, 0.1)]


def _close(a, b, rtol):
    """Every signal of two results within ``rtol`` of its scale."""
    assert a.t.shape == b.t.shape and a.stable == b.stable
    for name, v in a.signals.items():
        scale = max(1.0, float(np.max(np.abs(v)))) if v.size else 1.0
        assert np.max(np.abs(b[name] - v), initial=0.0) <= rtol * scale, name


@pytest.mark.parametrize("ws", ["coupled", "exact"])
def test_the_gtm_step_is_emitted_with_its_weights_structure(ws):
    h = build_loop(GTM, OCM(), 0.005, 10, weight_step=ws)
    parts = h.stepper.parts
    assert parts.basis is not None and parts.weights == (21, 35, 3)
    src = batch_source(h.step, 1, parts)
    assert "uad(" in src and ("flow(" in src if ws == "coupled" else "wstep(" in src)
    # the stage's right-hand side is a function of its own, called once per stage (the
    # first stage of the coupled step shares its work with the signals, in `first`)
    assert src.count("  stage(") == (3 if ws == "coupled" else 4)
    # the straight-line step emits every weight's update as a statement of its own; the
    # structured one as a loop: less C than the whole step's
    assert len(src) < 0.6 * len(batch_source(h.step, 1))
    # the parts are one run's C; lock-step libraries come from the straight-line mirror
    with pytest.raises(OcModInputError, match="parts"):
        batch_source(h.step, 4, parts)
    assert h.stepper.lockstep_step.n_instructions() <= h.step.n_instructions()


@needs_cc
@pytest.mark.parametrize("law", LAWS, ids=lambda x: x.name)
@pytest.mark.parametrize("ws", ["coupled", "exact"])
def test_the_structured_gtm_run_is_the_composed_steps_run(law, ws):
    # the VM folds the composed step Function; the library runs the parts. Measured: within
    # 1e-13 of each signal's scale over these 4 s, 1e-11 over 40 s (the flow as g c' and
    # the four partial sums of Theta' Phi and |Theta|^2 add in another order)
    num = {"dt": 0.005, "weight_step": ws}
    vm = simulate(GTM, law, tf=4.0, delay=0.02, numerics=Numerics(**num))
    cc = simulate(GTM, law, tf=4.0, delay=0.02, numerics=Numerics(backend="compiled", **num))
    _close(vm, cc, 1e-10)


@needs_cc
@pytest.mark.parametrize("law", [MRAC(G2), OCM(G2, 0.3), SigmaMod(G2, 0.1)],
                         ids=["mrac", "ocm", "sigma"])
def test_a_matrix_gain_runs_structured_where_it_can(law):
    loop = two_state_loop()
    form = weight_form(loop, law)
    # a damped law's decay is a matrix with a matrix gain: not an outer product
    assert (form is None) == isinstance(law, SigmaMod)
    for ws in ("coupled", "exact"):
        num = {"dt": 1e-3, "weight_step": ws}
        vm = simulate(loop, law, tf=5.0, numerics=Numerics(**num))
        cc = simulate(loop, law, tf=5.0, numerics=Numerics(backend="compiled", **num))
        _close(vm, cc, 1e-10)


@needs_cc
@pytest.mark.parametrize("ws", ["coupled", "exact"])
def test_lock_step_lanes_equal_their_single_structured_runs_bit_for_bit(ws):
    laws = [OCM(float(g), 0.1 + 0.1 * i) for i, g in enumerate(np.linspace(300.0, 2580.0, 5))]
    num = {"weight_step": ws}
    batch = simulate_batch(GTM, laws, tf=3.0, delay=0.01, width=4, numerics=Numerics(**num))
    for law, res in zip(laws, batch, strict=True):
        one = simulate(GTM, law, tf=3.0, delay=0.01,
                       numerics=Numerics(backend="compiled", **num))
        for name, v in one.signals.items():
            np.testing.assert_array_equal(res[name], v, err_msg=name)


@needs_cc
def test_a_loop_without_the_structure_runs_its_parts_as_the_composed_step_bit_for_bit():
    # a projection is not affine in Theta: the plain parts, the composed step's operations
    # in its order (bit for bit here, where the virtual machine and the library call one libm)
    law = Projected(MRAC(100.0), bound=0.6)
    loop = scalar_loop()
    assert weight_form(loop, law) is None
    h = build_loop(loop, law, 1e-3, 10, weight_step="coupled")
    assert h.stepper.parts.basis is None
    num = {"weight_step": "coupled"}
    vm = simulate(loop, law, tf=5.0, numerics=Numerics(**num))
    cc = simulate(loop, law, tf=5.0, numerics=Numerics(backend="compiled", **num))
    for name, v in vm.signals.items():
        np.testing.assert_array_equal(cc[name], v, err_msg=name)


class _Scaled(MRAC):
    """MRAC's row times ``1 + |Phi|^2``: affine in ``Theta``, and so at the derivation's
    probe ``Phi = [1; 0]`` twice MRAC's, but not MRAC's flow anywhere else."""

    def update(self, e, Phi, Theta, Gamma, P, B, Am, param):
        return super().update(e, Phi, Theta, Gamma, P, B, Am, param) * (1 + Phi.T @ Phi)


@needs_cc
def test_pieces_that_do_not_reproduce_the_loop_are_not_used():
    # the structure's pieces are checked against the loop's Functions before use: this
    # law's derived flow is wrong off the probe, so the check refuses it, and the run is
    # the composed step's
    law = _Scaled(50.0)
    assert weight_form(GTM, law) is None
    num = {"dt": 0.005, "weight_step": "coupled"}
    vm = simulate(GTM, law, tf=2.0, numerics=Numerics(**num))
    cc = simulate(GTM, law, tf=2.0, numerics=Numerics(backend="compiled", **num))
    for name, v in vm.signals.items():
        np.testing.assert_array_equal(cc[name], v, err_msg=name)


@pytest.mark.parametrize("law", [*LAWS, MRAC(G2), OCM(G2, 0.3)], ids=lambda x: x.name)
def test_the_weight_step_as_an_outer_product_is_the_weight_step(law):
    # Theta_next = alpha Theta - g w' (w through v = Theta' Phi) against the closed form
    n, p = 2, 2
    m = 2 if law.gamma_shape is not None else 5
    shape = None if law.gamma_shape is None else tuple(map(tuple, law.gamma_shape.tolist()))
    terms = weight_step_terms(law, n, m, p, shape)
    full = weight_step_function(law, n, m, p, shape)
    rng = np.random.default_rng(3)
    e, Phi, Theta = rng.normal(size=n), rng.normal(size=m), rng.normal(size=(m, p))
    P = np.array([[2.0, 0.3], [0.3, 1.0]])
    B, Am = np.array([[0.0, 1.0], [1.0, 0.5]]), np.array([[-1.0, 1.0], [0.0, -2.0]])
    L1 = -(B.T @ P @ np.linalg.inv(Am) @ B).T
    lam, V = np.linalg.eig(L1)
    U = np.linalg.inv(V)
    R = np.stack([np.concatenate([np.outer(V[:, i], U[i]).real.ravel(order="F"),
                                  np.outer(V[:, i], U[i]).imag.ravel(order="F")])
                  for i in range(p)])
    lam2 = np.stack([lam.real, lam.imag], axis=1)
    args = (0.01, 7.0, P, B, Am, 0.3, lam2, R)
    alpha, g, w = (np.asarray(x, dtype=float) for x in terms(e, Phi, Theta.T @ Phi, *args))
    ref = np.asarray(full(e, Phi, Theta, *args), dtype=float)
    np.testing.assert_allclose(alpha.item() * Theta - g @ w.T, ref, rtol=1e-13, atol=1e-15)
