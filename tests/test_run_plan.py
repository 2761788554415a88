"""One run plan: simulate and simulate_batch read their settings through sim.plan, so they
refuse the same inputs with the same words, and the default backend has one rule."""

import pytest

import oc_mod
from oc_mod import MRAC, Numerics, scalar_loop
from oc_mod.sim.plan import default_backend, plan_runs
from oc_mod.sim.sampled import simulate_sampled

LOOP = scalar_loop()


@pytest.mark.parametrize(("kw", "parameter"), [
    ({"tf": -1.0}, "tf"),
    ({"tf": 1.0, "delay": 2.0}, "delay"),
    ({"tf": 1.0, "delay": -0.1}, "delay"),
    ({"tf": 1.0, "numerics": Numerics(dt=0.3)}, "dt"),
])
def test_single_runs_and_batches_refuse_alike(kw, parameter):
    with pytest.raises(oc_mod.OcModInputError) as one:
        oc_mod.simulate(LOOP, MRAC(10.0), **kw)
    with pytest.raises(oc_mod.OcModInputError) as many:
        oc_mod.simulate_batch(LOOP, [MRAC(10.0), MRAC(20.0)], **kw)
    with pytest.raises(oc_mod.OcModInputError) as sampled:
        simulate_sampled(LOOP, law=MRAC(10.0), **kw)
    assert one.value.parameter == many.value.parameter == sampled.value.parameter == parameter
    assert str(one.value) == str(many.value) == str(sampled.value)


def test_the_plan_resolves_what_a_run_reads():
    plan = plan_runs(LOOP, [MRAC(10.0), None], tf=2.0, delay=[0.0, 0.1],
                     numerics=Numerics(dt=0.01))
    assert plan.laws == (MRAC(10.0), oc_mod.Baseline())
    assert plan.delays == (0.0, 0.1) and plan.n_steps == 200 and plan.dt == 0.01
    assert plan.numerics.backend == "vm"  # one run's rule unless a batch says otherwise
    assert plan_runs(LOOP, [None], batch=True).numerics.backend == "auto"
    assert default_backend(batch=False) == "vm" and default_backend(batch=True) == "auto"
    with pytest.raises(oc_mod.OcModInputError, match=r"delay\[1\]"):
        plan_runs(LOOP, [None, None], delay=[0.0, -1.0])
    with pytest.raises(oc_mod.OcModInputError, match="laws"):
        plan_runs(LOOP, [])


def test_the_analyses_take_the_batch_rule():
    task = oc_mod.analysis.delay_margin.TDMTask(LOOP, MRAC(10.0))
    assert task.numerics.backend == default_backend(batch=True)
    assert oc_mod.simulate(LOOP, MRAC(10.0), tf=1.0).meta["backend"] == "vm"
