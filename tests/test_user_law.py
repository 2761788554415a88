"""A user's own law, defined in a file outside the package, through the tools (issue 35,
item 1 in part): kappa -> 0 is MRAC to round-off."""

import importlib.util
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import oc_mod
from oc_mod import MRAC, Numerics
from oc_mod.analysis.gain_limit import gain_limit
from oc_mod.app.campaign import campaign
from oc_mod.sim.sampled import python_controller

_spec = importlib.util.spec_from_file_location(
    "user_nmrac", Path(__file__).with_name("data") / "nmrac.py")
_mod = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_mod)
NormalizedMRAC = _mod.NormalizedMRAC
LOOP = oc_mod.scalar_loop()
COUPLED = Numerics(weight_step="coupled")


@pytest.mark.parametrize("backend", ["vm", "compiled"])
def test_kappa_to_zero_is_mrac_to_round_off(backend):
    if backend == "compiled" and shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    nm = COUPLED.with_(backend=backend)
    user = oc_mod.simulate(LOOP, NormalizedMRAC(10.0, 1e-12), numerics=nm, extended=True)
    ref = oc_mod.simulate(LOOP, MRAC(10.0), numerics=nm, extended=True)
    for sig in ("x", "Theta", "u"):
        scale = max(1.0, float(np.max(np.abs(ref.generic(sig)))))
        assert np.max(np.abs(user.generic(sig) - ref.generic(sig))) <= 1e-11 * scale
    # and at kappa = 1 the normalisation acts
    other = oc_mod.simulate(LOOP, NormalizedMRAC(10.0, 1.0), numerics=nm, extended=True)
    assert np.max(np.abs(other.generic("Theta") - ref.generic("Theta"))) > 1e-3


def test_a_user_law_through_batches_campaigns_margins_and_gain_limits():
    law = NormalizedMRAC(10.0, 0.5)
    lanes = oc_mod.simulate_batch(LOOP, [law, law.with_gamma(20.0)], numerics=COUPLED)
    backend = "compiled" if shutil.which("gcc") else "vm"  # the lanes' own, single
    one = oc_mod.simulate(LOOP, law, numerics=COUPLED.with_(backend=backend))
    np.testing.assert_array_equal(lanes[0].generic("x"), one.generic("x"))
    rows = campaign(LOOP, law, gammas=(10.0,), numerics=COUPLED)
    assert rows[0]["tracking_error_l2"] == pytest.approx(one.metrics()["tracking_error_l2"],
                                                         rel=1e-12)
    m = oc_mod.delay_margin(LOOP, law, numerics=COUPLED, resolution=4e-3).to_dict()
    assert m["status"] == "margin" and m["tdm_s"] > 0 and m["kappa"] == 0.5
    g = gain_limit(LOOP, law, numerics=COUPLED, criterion="oscillation", gamma_cap=1e3)
    assert g.status in ("limit", "none up to the cap")


def test_a_user_law_refuses_the_exact_step_by_name():
    with pytest.raises(oc_mod.OcModInputError, match="weight_step"):
        oc_mod.simulate(LOOP, NormalizedMRAC(10.0, 0.5))


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
def test_a_user_law_in_the_generated_c_matches_the_python_controller(tmp_path):
    law = NormalizedMRAC(10.0, 0.5)
    out = tmp_path / "c"
    oc_mod.write_controller(LOOP, law, out, numerics=COUPLED)
    subprocess.run(["make", "-C", str(out), "CC=gcc"], capture_output=True, check=True)
    n = 40
    rows = np.column_stack([0.2 * np.sin(0.3 * np.arange(n)), np.ones(n)])
    text = "\n".join(" ".join(f"{v:.17g}" for v in row) for row in rows)
    run = subprocess.run([str(out / "controller_demo"), str(n)], input=text,
                         capture_output=True, text=True, check=True)
    got = np.array([[float(v) for v in ln.split()] for ln in run.stdout.split("\n")[:n]])
    step = python_controller(LOOP, law, numerics=COUPLED)
    want = np.array([step(r[:1], r[1:]) for r in rows])
    np.testing.assert_allclose(got[:, 1], want[:, 0], rtol=1e-12, atol=1e-15)
    from oc_mod.codegen.fmu import fmu_variables, write_fmu

    fmu = write_fmu(LOOP, law, tmp_path / "n.fmu", numerics=COUPLED)
    names = [v["name"] for v in fmu_variables(LOOP, law)]
    assert fmu.is_file() and "kappa" in names


LAW_FILE = f"{Path(__file__).with_name('data') / 'nmrac.py'}:NormalizedMRAC"


def _cli(capsys, *args):
    from test_hostile_inputs import _run  # the command line run in this process

    return _run(capsys, *args)


def test_the_command_line_takes_a_law_from_a_file(capsys):
    import json

    base = ["--loop", "scalar", "--law", LAW_FILE, "--gamma", "10", "--weight-step", "coupled"]
    status, out, err = _cli(capsys, "simulate", *base, "--param", "0.5", "--tf", "5", "--json")
    assert status == 0, err
    row = json.loads(out)[0]
    assert row["law"] == "nmrac" and row["kappa"] == 0.5
    want = oc_mod.simulate(LOOP, NormalizedMRAC(10.0, 0.5), tf=5.0, numerics=COUPLED).metrics()
    assert row["tracking_error_l2"] == pytest.approx(want["tracking_error_l2"], rel=1e-12)
    # a margin curve over the law's own parameter, on a process pool (the class by value)
    status, out, err = _cli(capsys, "tdm", *base, "--param", "0.5,1", "--resolution", "4e-3",
                            "--workers", "2", "--json")
    assert status == 0, err
    rows = json.loads(out)
    assert [r["kappa"] for r in rows] == [0.5, 1.0] and all(r["status"] == "margin"
                                                           for r in rows)


@pytest.mark.parametrize("args, says", [
    (["--law", LAW_FILE, "--nu", "1"], "give its parameter as --param"),
    (["--law", "ocm", "--param", "1"], "param: is for a law from a file"),
    (["--law", "nope"], "must be one of"),
    (["--law", "missing.py:X"], "is not a file"),
])
def test_a_law_option_that_does_not_fit_is_one_line(capsys, args, says):
    status, _, err = _cli(capsys, "simulate", "--loop", "scalar", "--tf", "1", *args)
    assert status == 2 and len(err) == 1 and says in err[0], err


def _example():
    spec = importlib.util.spec_from_file_location(
        "alr_example", Path(__file__).resolve().parents[1] / "examples" /
        "adaptive_loop_recovery.py")
    mod = importlib.util.module_from_spec(spec)
    import sys

    sys.modules[spec.name] = mod  # dataclasses read the module's names
    spec.loader.exec_module(mod)
    return mod


def test_adaptive_loop_recovery_asks_for_the_basis_jacobian_and_runs_through_the_tools():
    from oc_mod.analysis.delay_margin import TDMTask
    from oc_mod.analysis.margin_check import check_margin

    ex = _example()
    loop = oc_mod.wing_rock_loop()
    # eta -> 0 is MRAC; the VM and the compiled step (d|x|/dx is CasADi's sign) are one
    alr = oc_mod.simulate(loop, ex.AdaptiveLoopRecovery(100.0, 1e-12), numerics=ex.COUPLED)
    mrac = oc_mod.simulate(loop, MRAC(100.0), numerics=ex.COUPLED)
    assert np.max(np.abs(alr.generic("x") - mrac.generic("x"))) <= 1e-9
    if shutil.which("gcc"):
        law = ex.AdaptiveLoopRecovery(100.0, 0.5)
        vm = oc_mod.simulate(loop, law, numerics=ex.COUPLED)
        cc = oc_mod.simulate(loop, law, numerics=ex.COUPLED.with_(backend="compiled"))
        np.testing.assert_array_equal(vm.generic("x"), cc.generic("x"))
    rows = ex.compare()
    assert [r["law"] for r in rows] == ["mrac", "ocm", "alr", "alr"]
    for r in rows:
        assert r["status"] == "margin", r
    # the page's margins, each end checked against runs three times longer
    for law in (ex.AdaptiveLoopRecovery(100.0, 0.1), MRAC(100.0)):
        task = TDMTask(loop, law, numerics=ex.COUPLED, resolution=2e-3)
        row = oc_mod.analysis.delay_margin.tdm_task(task)
        assert check_margin(task.probe(), row)["agrees"], row
