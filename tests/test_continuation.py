"""Runs continued to a longer horizon (issue 20: an undecided verdict extends its run
without simulating the past again), and the step libraries' compiler."""

import shutil

import numpy as np
import pytest

from oc_mod import MRAC, OCM, EpsMod, OcModInputError, SigmaMod, simulate, simulate_batch
from oc_mod.models.benchmarks import scalar_loop, wing_rock_loop
from oc_mod.numerics import Numerics
from oc_mod.sim.backends import batch as cb
from oc_mod.sim.batch import extend_batch
from oc_mod.sim.build import build_loop
from oc_mod.sim.result import SimulationResult
from oc_mod.sim.run import extend

has_cc = shutil.which("gcc") is not None or shutil.which("clang") is not None
needs_cc = pytest.mark.skipif(not has_cc, reason="no C compiler")

LAWS = [OCM(50.0, 0.3), MRAC(30.0), SigmaMod(20.0, 0.1),
        EpsMod(40.0, 0.2)]
DELAYS = [0.0, 0.011, 0.037, 0.02]  # none, below one step, several steps


def _rows(res: SimulationResult) -> np.ndarray:
    return np.vstack([np.atleast_2d(res[name].T) for name in ("x", "x_m", "u", "J")])


@pytest.mark.parametrize("backend", ["vm", pytest.param("compiled", marks=needs_cc)])
@pytest.mark.parametrize("law,delay", list(zip(LAWS, DELAYS, strict=True)))
def test_a_continued_run_is_the_longer_run_bit_for_bit(backend, law, delay):
    loop = wing_rock_loop()
    short = simulate(loop, law, tf=3.0, numerics=Numerics(dt=0.01, backend=backend), delay=delay)
    once = extend(short, 5.0)
    twice = extend(once, 8.5)
    whole = simulate(loop, law, tf=8.5, numerics=Numerics(dt=0.01, backend=backend), delay=delay)
    assert twice.tf == whole.tf == 8.5 and twice.t.shape == whole.t.shape
    np.testing.assert_array_equal(twice.t, whole.t)
    np.testing.assert_array_equal(_rows(twice), _rows(whole))  # exactly, not to a tolerance
    assert twice.stiffness == whole.stiffness and twice.decay_ratio == whole.decay_ratio
    # the shorter run is untouched by continuing it
    np.testing.assert_array_equal(_rows(short), _rows(whole)[:, :short.t.size])


@needs_cc
def test_lock_step_continuation_equals_fresh_runs_whatever_the_widths():
    loop = wing_rock_loop()
    first = simulate_batch(loop, LAWS, tf=3.0, numerics=Numerics(dt=0.01), delay=DELAYS, width=2)
    # continued at another width: each lane's delay history is carried in its own order
    more = extend_batch(first, 6.0, width=4)
    fresh = simulate_batch(loop, LAWS, tf=6.0, numerics=Numerics(dt=0.01), delay=DELAYS, width=8)
    for a, b in zip(more, fresh, strict=True):
        np.testing.assert_array_equal(_rows(a), _rows(b))
        assert a.stiffness == b.stiffness
    # and as the serial path continues it
    serial = extend(simulate(loop, LAWS[2], tf=3.0, numerics=Numerics(dt=0.01, backend="compiled"),
                             delay=DELAYS[2]), 6.0)
    np.testing.assert_array_equal(_rows(serial), _rows(more[2]))
    last = extend_batch(more, 7.0, width=2, summarize=lambda r: float(r["J"][-1]))
    assert last == [float(r["J"][-1]) for r in
                    simulate_batch(loop, LAWS, tf=7.0, numerics=Numerics(dt=0.01), delay=DELAYS)]


def test_what_cannot_be_continued_is_refused_by_name(tmp_path):
    loop = scalar_loop()
    res = simulate(loop, OCM(10.0, 0.5), tf=2.0, numerics=Numerics(dt=0.01))
    with pytest.raises(OcModInputError, match="tf: must be past the run's horizon 2"):
        extend(res, 1.0)
    with pytest.raises(OcModInputError, match="tf: must be past"):
        extend(res, 2.0)
    loaded = SimulationResult.load(res.save(tmp_path / "r.npz"))
    with pytest.raises(OcModInputError, match="res: cannot be continued: it keeps no checkpoint"):
        extend(loaded, 3.0)
    # unadapted: diverges
    wild = simulate(scalar_loop(theta_star=50.0), None, tf=5.0, numerics=Numerics(dt=0.01))
    assert not wild.stable
    with pytest.raises(OcModInputError, match="res: cannot be continued: it diverged at"):
        extend(wild, 6.0)
    with pytest.raises(OcModInputError, match="results: must all be runs of one loop"):
        extend_batch([res, simulate(scalar_loop(), None, tf=2.0, numerics=Numerics(dt=0.01))], 3.0)


def test_step_flags_drop_gccs_own_passes_for_clang(tmp_path):
    assert cb.step_flags("/usr/bin/gcc") == cb.BATCH_FLAGS
    clang = cb.step_flags("clang-17")
    assert "-fno-gcse" not in clang and "-fno-tree-pre" not in clang
    assert "-ffp-contract=off" in clang and "-march=native" in clang
    # a link named cc that points at clang is clang
    target = tmp_path / "clang"
    target.write_text("#!/bin/sh\n")
    (tmp_path / "cc").symlink_to(target)
    assert cb.step_flags(str(tmp_path / "cc")) != cb.BATCH_FLAGS


@pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("clang") is None,
                    reason="needs both gcc and clang")
def test_gcc_and_clang_step_libraries_compute_the_same_bits(tmp_path, monkeypatch):
    # contraction off and no fast-math: the compiler does not change a single result
    monkeypatch.setenv("OC_MOD_CACHE", str(tmp_path))
    loop = wing_rock_loop()
    h = build_loop(loop, OCM(), 0.01, 400, delay=0.023)
    outs = []
    for cc in ("gcc", "clang"):
        st = cb.batch_stepper(h.step, 1, compiler=shutil.which(cc))
        S = np.linspace(-0.5, 0.5, h.stepper.n_carried)[:, None]
        S[h.n_state:h.n_state + 3, 0] = (50.0, 0.3, 0.01)
        R = np.sin(np.arange(401 * h.step.size1_in(1))).reshape(401, -1)
        outs.append(st.run(S, R, taps=[h.taps[1:]]).out)
    np.testing.assert_array_equal(outs[0], outs[1])
