"""The controller as an FMI 2.0 co-simulation FMU: FMPy validates it, simulates it against the
Python controller (1e-12 over 300 steps), and steps it in closed loop with the plant."""

from __future__ import annotations

import shutil
import zipfile

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")  # in the [dev] extras: CI always has it
from fmpy.fmi1 import FMICallException  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

from oc_mod import gtm_loop, simulate  # noqa: E402
from oc_mod.app.cli import main  # noqa: E402
from oc_mod.app.loopspec import load_loop  # noqa: E402
from oc_mod.codegen.fmu import fmu_variables, write_fmu  # noqa: E402
from oc_mod.laws import OCM, law_from_name  # noqa: E402
from oc_mod.numerics import Numerics  # noqa: E402
from oc_mod.sim.sampled import python_controller, simulate_sampled  # noqa: E402

needs_cc = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                              reason="no C compiler")

CASES = [("gtm", "ocm", None), ("scalar", "mrac", None), ("wing-rock", "eps1", 0.2),
         ("two-state", "sigma", 0.3), ("two-state", "ocm-matrix", 0.3)]


def _inputs(loop, n, dt, seed=3):
    """Smooth sensor and command signals with some noise, the FMU's input table."""
    rng = np.random.default_rng(seed)
    t = dt * np.arange(n + 1)
    ns = loop.n + loop.n_actuator_states
    freq = rng.uniform(0.2, 2.0, ns + loop.n_command)
    amp = 0.05 * rng.uniform(0.5, 1.0, ns + loop.n_command)
    v = amp * np.sin(np.outer(t, freq)) + 0.002 * rng.normal(size=(t.size, freq.size))
    return t, v[:, :ns], v[:, ns:]


@needs_cc
@pytest.mark.parametrize(("name", "law", "k"), CASES, ids=[f"{a}-{b}" for a, b, _ in CASES])
def test_fmu_validates_and_matches_the_python_controller(tmp_path, name, law, k):
    loop = load_loop(name)
    if law == "ocm-matrix":  # a matrix Gamma = gamma G: gamma the FMU's parameter, G fixed
        law = OCM(np.array([[50.0, 12.0], [12.0, 20.0]]), k)
    else:
        law = law_from_name(law, None, k)
    path = write_fmu(loop, law, tmp_path / "c.fmu")
    assert validate_fmu(str(path)) == []
    with zipfile.ZipFile(path) as zf:
        names = set(zf.namelist())
    assert {"modelDescription.xml", "binaries/linux64/oc_mod_controller.so",
            "sources/fmi2_controller.c", "sources/oc_mod_ctrl.c"} <= names
    md = fmpy.read_model_description(str(path))
    assert md.coSimulation.modelIdentifier == "oc_mod_controller"
    assert md.defaultExperiment.stepSize == str(loop.dt) or \
        float(md.defaultExperiment.stepSize) == loop.dt
    variables = fmu_variables(loop, law)
    ins = [v["name"] for v in variables if v["causality"] == "input"]
    outs = [v["name"] for v in variables if v["name"].startswith("actuator_command.")]
    params = {v.name: float(v.start) for v in md.modelVariables if v.causality == "parameter"}
    pname = law.parameter_name
    assert set(params) == {"gamma", *([pname] if pname else [])}
    n, dt = 300, loop.dt
    t, s, r = _inputs(loop, n, dt)
    table = np.zeros(t.size, dtype=[("time", float), *((x, float) for x in ins)])
    table["time"] = t
    for j, x in enumerate(ins):
        table[x] = np.hstack([s, r])[:, j]
    res = fmpy.simulate_fmu(str(path), fmi_type="CoSimulation", start_time=0.0,
                            stop_time=n * dt, step_size=dt, output_interval=dt, input=table,
                            output=[*outs, "status"])
    got = np.column_stack([res[x] for x in outs])
    step = python_controller(loop, law)
    want = np.array([step(s[i], r[i]) for i in range(n)])
    # after doStep(t_k) the outputs hold the command computed from the inputs at t_k
    assert got.shape == (n + 1, loop.p)
    np.testing.assert_array_equal(got[0], 0.0)
    scale = max(1.0, float(np.max(np.abs(want))))
    assert np.max(np.abs(got[1:] - want)) <= 1e-12 * scale
    assert np.all(res["status"] == 0)
    if law.adapts:
        assert np.max(np.abs(np.diff(want, axis=0))) > 0  # the commands moved


def _fmu_stepper(path, loop, law, dt):
    """The FMU as ``step(sensors, r) -> command``, through FMPy's step-by-step API."""
    md = fmpy.read_model_description(str(path))
    unzipped = fmpy.extract(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ctrl")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    variables = fmu_variables(loop, law)
    vin = [vr[v["name"]] for v in variables if v["causality"] == "input"]
    vout = [vr[v["name"]] for v in variables if v["name"].startswith("actuator_command.")]
    clock = {"t": 0.0, "k": 0}

    def step(sensors, r):
        fmu.setReal(vin, [float(x) for x in (*sensors, *r)])
        fmu.doStep(currentCommunicationPoint=clock["t"], communicationStepSize=dt)
        clock["k"] += 1
        clock["t"] = clock["k"] * dt
        return np.array(fmu.getReal(vout))

    return step, fmu, unzipped


@needs_cc
def test_fmu_in_closed_loop_with_the_gtm_equals_the_python_sampled_loop(tmp_path):
    loop = gtm_loop()
    dt, tf = loop.dt, 10.0
    path = write_fmu(loop, OCM(), tmp_path / "gtm.fmu")
    step, fmu, unzipped = _fmu_stepper(path, loop, OCM(), dt)
    try:
        co = simulate_sampled(loop, step, tf=tf)
    finally:
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)
    py = simulate_sampled(loop, python_controller(loop, OCM()), tf=tf)
    scale = float(np.max(np.abs(py.z)))
    assert np.max(np.abs(co.z - py.z)) <= 1e-9 * scale
    assert np.max(np.abs(co.u - py.u)) <= 1e-9 * max(1.0, float(np.max(np.abs(py.u))))
    # The gap to simulate(): it integrates the controller with the plant (the command moves
    # inside each RK4 step), the sampled-data loop holds it over the sample. The gap is a
    # real difference, and it vanishes with the step (first order or faster).
    cont = simulate(loop, OCM(), tf=tf)["x"][:, :loop.n]
    gap = np.max(np.abs(py.z[:, :loop.n] - cont))
    fine_dt = dt / 5
    fine = simulate_sampled(loop, python_controller(loop, OCM(), numerics=Numerics(dt=fine_dt)),
                            tf=tf, numerics=Numerics(dt=fine_dt))
    cont_fine = simulate(loop, OCM(), tf=tf, numerics=Numerics(dt=fine_dt))["x"][:, :loop.n]
    gap_fine = np.max(np.abs(fine.z[:, :loop.n] - cont_fine))
    assert gap > 1e-4
    assert gap_fine < gap / 4


@needs_cc
def test_fmu_refuses_a_wrong_step_and_a_bad_gain(tmp_path):
    loop = load_loop("scalar")
    path = write_fmu(loop, OCM(), tmp_path / "s.fmu")
    step, fmu, unzipped = _fmu_stepper(path, loop, OCM(), loop.dt)
    try:
        md = fmpy.read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        with pytest.raises(FMICallException):
            fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=2 * loop.dt)
        with pytest.raises(FMICallException):
            fmu.setReal([vr["nu"]], [-1.0])
        fmu.setReal([vr["nu"]], [0.5])
        assert fmu.getReal([vr["nu"]]) == [0.5]
        # a NaN sensor: the sample is not taken, the status says why, the command is held
        u1 = step(np.array([0.1]), np.array([1.0]))
        fmu.setReal([vr["sensor.x1"]], [float("nan")])
        fmu.doStep(currentCommunicationPoint=loop.dt, communicationStepSize=loop.dt)
        assert fmu.getInteger([0]) == [1]
        assert fmu.getReal([vr["actuator_command.u1"]])[0] == u1[0]
    finally:
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)


@needs_cc
def test_fmu_command_line(tmp_path, capsys):
    out = tmp_path / "controller.fmu"
    assert main(["fmu", "--out", str(out), "--loop", "scalar", "--law", "eps1", "--mu",
                 "0.3"]) == 0
    assert validate_fmu(str(out)) == []
    md = fmpy.read_model_description(str(out))
    assert {v.name: v.start for v in md.modelVariables}["mu"] == "0.3"
    assert main(["fmu", "--out", str(out), "--loop", "scalar"]) == 2  # exists
    assert main(["fmu", "--out", str(tmp_path / "c.zip")]) == 2
    assert main(["fmu", "--out", str(out), "--law", "mrac", "--nu", "0.1"]) == 2
    assert "nu" in capsys.readouterr().err


@needs_cc
def test_fmu_refuses_calls_out_of_order_and_says_why(tmp_path):
    from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

    loop = load_loop("scalar")
    path = write_fmu(loop, OCM(), tmp_path / "s.fmu")
    md = fmpy.read_model_description(str(path))
    unzipped = fmpy.extract(str(path))
    said = []

    def logger(env, name, status, category, message):
        said.append((status, message.decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = defaultCallbacks.allocateMemory
    callbacks.freeMemory = defaultCallbacks.freeMemory
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ctrl")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    dt = loop.dt

    def refused(call, words):
        said.clear()
        with pytest.raises(FMICallException):
            call()
        assert said and said[-1][0] == 3 and words in said[-1][1], said  # fmi2Error

    try:
        fmu.instantiate(callbacks=callbacks)
        fmu.setupExperiment(startTime=0.0)
        refused(lambda: fmu.doStep(0.0, dt), "before fmi2ExitInitializationMode")
        refused(lambda: fmu.exitInitializationMode(), "not in initialisation mode")
        fmu.enterInitializationMode()
        refused(lambda: fmu.enterInitializationMode(), "only once")
        fmu.exitInitializationMode()
        refused(lambda: fmu.setReal([vr["nu"]], [1e300]), "a gain must lie in [1e-12, 1e+15]")
        refused(lambda: fmu.doStep(0.0, float("nan")), "must be finite, the step > 0")
        refused(lambda: fmu.doStep(0.0, -dt), "must be finite, the step > 0")
        refused(lambda: fmu.doStep(float("nan"), dt), "must be finite")
        fmu.doStep(0.0, dt)
        fmu.doStep(dt, dt)
        refused(lambda: fmu.doStep(0.0, dt), "time does not go backwards or jump")
        refused(lambda: fmu.doStep(5 * dt, dt), "time does not go backwards or jump")
        fmu.doStep(2 * dt, dt)  # the right point still works after the refusals
        fmu.terminate()
        refused(lambda: fmu.doStep(3 * dt, dt), "after fmi2Terminate")
        refused(lambda: fmu.setReal([0], [0.0]), "fmi2SetReal: after fmi2Terminate")
        refused(lambda: fmu.terminate(), "not initialised, or terminated")
    finally:
        fmu.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)
