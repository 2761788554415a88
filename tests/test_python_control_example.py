"""examples/python_control_mrac.py against python-control's own simulation of the same
equations (its examples/mrac_siso_lyapunov.py), at tolerances written here."""

import importlib.util
import json
from pathlib import Path

import control as ct
import numpy as np
import pytest

# one worker for the module: its fixtures (python-control's reference runs and the law
# table) are computed once, not on each worker that runs one of its tests
pytestmark = pytest.mark.xdist_group("test_python_control_example")

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("python_control_mrac",
                                              ROOT / "examples" / "python_control_mrac.py")
example = importlib.util.module_from_spec(spec)
spec.loader.exec_module(example)


def _python_control(gamma: float) -> dict[str, float]:
    """python-control's example, verbatim in its equations, solved tightly."""

    def state(_t, xc, uc, params):
        r, xm, x = uc
        e = xm - x
        return [gamma * r * e * 1.0, gamma * x * e * 1.0]  # signB = sign(0.5) = 1

    def output(_t, xc, uc, params):
        return [xc[1] * uc[2] + xc[0] * uc[0]]  # u = kx x + kr r

    plant = ct.ss(-1, 0.5, 1, 0, inputs="u", outputs="x", states="x", name="plant")
    ref = ct.ss(-2, 2, 1, 0, inputs="r", outputs="xm", states="xm", name="ref_model")
    ctrl = ct.nlsys(state, output, inputs=("r", "xm", "x"), outputs="u", states=2,
                    name="control", dt=0)
    closed = ct.interconnect(
        [plant, ref, ctrl], connections=[["plant.u", "control.u"],
                                         ["control.xm", "ref_model.xm"],
                                         ["control.x", "plant.x"]],
        inplist=["control.r", "ref_model.r"], outlist=["plant.x", "control.u"], dt=0)
    out = ct.input_output_response(closed, example.T, np.vstack([example.R, example.R]),
                                   np.zeros(4), return_x=True,
                                   solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})
    x, xm, kr, kx = out.states
    return {"e_rms": float(np.sqrt(np.mean((xm - x) ** 2))), "kx_final": float(kx[-1]),
            "kr_final": float(kr[-1])}


@pytest.fixture(scope="module")
def reference():
    return {str(g): _python_control(g) for g in example.GAMMAS}


@pytest.mark.parametrize("weight_step, tol", [
    # the default exact weight step (closed form with e and Phi held, split with RK4): its
    # splitting error, measured up to 2.4e-5 on the gains
    ("exact", 1e-4),
    # RK4 on the whole loop at dt = 0.01: measured 2e-8
    ("coupled", 1e-6),
])
def test_the_example_reproduces_python_control(reference, weight_step, tol):
    ours = example.run(weight_step=weight_step)
    assert list(ours) == ["0.2", "1.0", "5.0"]
    for g, row in ours.items():
        for key in ("e_rms", "kx_final", "kr_final"):
            assert abs(row[key] - reference[g][key]) <= tol, (g, key, row[key], reference[g])
    # the gains approach the matching gains k_x* = (a_m - a) / b = -2, k_r* = b_m / b = 4
    # faster at the larger gain, as python-control's figure shows
    assert ours["5.0"]["kx_final"] == pytest.approx(-2.0, abs=0.1)
    assert ours["5.0"]["kr_final"] == pytest.approx(4.0, abs=0.1)


def test_the_example_prints_its_figures_as_json(capsys):
    assert example.main(["--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {"0.2", "1.0", "5.0"}
    assert all(set(v) == {"e_rms", "kx_final", "kr_final"} for v in data.values())


def test_the_loop_knows_the_ideal_gains():
    loop = example.example_loop()
    # u = -Theta' [x; r]: Theta* = [-k_x*; -k_r*] = [2; -4]
    np.testing.assert_allclose(loop.theta_star, [[2.0], [-4.0]], rtol=1e-12)
    np.testing.assert_allclose(loop.Lambda, [[0.5]])
    assert loop.basis_inputs == "x,r" and not loop.known_uncertainty


@pytest.fixture(scope="module")
def table():
    return example.law_table()


def test_each_law_at_half_the_effectiveness_beside_the_full(table):
    rows = {(r["Lambda"], r["law"]): r for r in table}
    laws = [law.name for law in example.LAWS]
    assert set(rows) == {(lam, name) for lam in (1.0, 0.5) for name in laws}
    for name in laws:
        full, half = rows[1.0, name], rows[0.5, name]
        assert full["stable"] and half["stable"]
        assert full["status"] == half["status"] == "margin"
        # half the effectiveness, half the loop gain the delay acts on: a larger margin,
        # and a larger tracking error (the adapted gains must double)
        assert half["tdm_s"] > full["tdm_s"], name
        assert half["e_rms"] > full["e_rms"], name
    # projection does not act on the undelayed runs (MRAC's tracking error, to the 2e-6
    # that its coupled weight step differs from MRAC's exact one, measured) and keeps the
    # weights from drifting in the delayed ones (a larger margin)
    for lam in (1.0, 0.5):
        assert rows[lam, "mrac_proj"]["e_rms"] == pytest.approx(rows[lam, "mrac"]["e_rms"],
                                                                rel=1e-5)
        assert rows[lam, "mrac_proj"]["tdm_s"] > rows[lam, "mrac"]["tdm_s"]


@pytest.mark.parametrize("lam", [1.0, 0.5])
def test_the_margins_agree_with_runs_three_times_longer(table, lam):
    from oc_mod.analysis.delay_margin import TDMTask
    from oc_mod.analysis.margin_check import check_margin
    from oc_mod.numerics import Numerics

    loop = example.example_loop(lam)
    for law in example.LAWS:
        row = next(r for r in table if r["Lambda"] == lam and r["law"] == law.name)
        nm = Numerics(weight_step="coupled") if law.name.endswith("_proj") else Numerics()
        c = check_margin(TDMTask(loop, law, numerics=nm).probe(), row["margin"], factor=3.0)
        assert c["agrees"], (law.name, c)
