"""A loop written here (not a built-in) through every tool of the toolkit: three states, two
inputs, a basis with cross terms, a non-zero x0; its simulation against a numpy RK4 of the
same equations typed in this file."""

import json
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest
import scipy.linalg as sla

import oc_mod
from oc_mod import MRAC, OCM, AdaptiveLoop, Robustness
from oc_mod.analysis.delay_margin import LoopProbe, TDMTask, tdm_task
from oc_mod.analysis.gain_limit import GainCriterion
from oc_mod.analysis.sweep import run_sweep
from oc_mod.app.campaign import campaign
from oc_mod.loops.discrete import controller_step
from oc_mod.loops.functions import controller_params
from oc_mod.numerics import Numerics

needs_cc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")

A = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.5], [0.0, 0.3, -0.5]])
B = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
Am = np.array([[0.0, 1.0, 0.0], [-4.0, -3.0, 0.0], [0.0, -1.0, -2.0]])
Bm = np.array([[0.0, 0.0], [4.0, 0.0], [0.0, 2.0]])
W = np.array([[0.2, -0.1], [0.5, 0.0], [0.0, 0.4], [-0.3, 0.2], [0.1, 0.3]])
X0 = np.array([0.3, -0.2, 0.1])


def basis(x):
    return ca.vertcat(1, x[0], x[1] * x[2], x[0] * x[1], ca.tanh(x[2]))


def basis_np(x):
    return np.array([1.0, x[0], x[1] * x[2], x[0] * x[1], np.tanh(x[2])])


def command(t):
    t = np.asarray(t, dtype=float)
    return np.array([0.5 * np.sin(0.7 * t), 0.3 * np.cos(0.4 * t)])


def burst(t):
    t = np.asarray(t, dtype=float)
    return np.where(t < 8.0, command(t), 0.0)


LOOP = AdaptiveLoop.matched(A, B, Am, Bm, np.eye(3), basis=basis, theta_star=W, x0=X0,
                            command=command, tf=10.0, dt=2e-3, name="contract",
                            robustness=Robustness(command=burst, tf=25.0, tail=12.0, detrend=0))
LAW = OCM(50.0, 0.3)


def _numpy_rk4(law, tf, dt, split=False):
    """Eqs. (1), (6), (7), (9) and (11) typed again, stepped by classic RK4; with ``split``
    the weights are instead stepped by ``scipy.linalg.expm`` of their frozen-``e`` linear
    ODE (the whole ``mp x mp`` generator, not the toolkit's rank-one form), half a step
    before and after an RK4 step of the rest (Strang)."""
    P = sla.solve_continuous_lyapunov(Am.T, -np.eye(3))  # P Am + Am' P = -Q
    Kx = np.linalg.lstsq(B, Am - A, rcond=None)[0]
    Kr = np.linalg.lstsq(B, Bm, rcond=None)[0]
    G, nu = law.gamma, law.parameter
    K = B.T @ P @ np.linalg.inv(Am) @ B

    def f(t, s):
        x, xm, Th = s[:3], s[3:6], s[6:].reshape(5, 2, order="F")
        Phi, r = basis_np(x), command(t)
        u = Kx @ x + Kr @ r - Th.T @ Phi
        e = xm - x
        Th_dot = -G * np.outer(Phi, e @ P @ B - nu * Phi @ Th @ K)  # eq. (11)
        return np.concatenate([A @ x + B @ (u + W.T @ Phi), Am @ xm + Bm @ r,
                               Th_dot.ravel(order="F")])

    def weights(s, h):  # Theta' = M vec(Theta) + c with x, x_m held: exactly, by expm
        x, xm = s[:3], s[3:6]
        Phi, e = basis_np(x), xm - x
        M = G * nu * np.kron(K.T, np.outer(Phi, Phi))  # vec(Phi Phi' Th K) = (K' (x) Phi Phi') vec
        c = -G * np.outer(Phi, e @ P @ B).ravel(order="F")
        Z = np.zeros((11, 11))
        Z[:10, :10], Z[:10, 10] = M, c
        return np.concatenate([s[:6], (sla.expm(h * Z) @ np.append(s[6:], 1.0))[:10]])

    def g(t, s):
        d = f(t, s)
        return np.concatenate([d[:6], np.zeros(10)]) if split else d

    s = np.concatenate([X0, X0, np.zeros(10)])
    out = [s]
    for k in range(round(tf / dt)):
        t = k * dt
        s0 = weights(s, dt / 2) if split else s
        k1 = g(t, s0)
        k2 = g(t + dt / 2, s0 + dt / 2 * k1)
        k3 = g(t + dt / 2, s0 + dt / 2 * k2)
        k4 = g(t + dt, s0 + dt * k3)
        s = s0 + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        s = weights(s, dt / 2) if split else s
        out.append(s)
    return np.array(out)


def test_spec_sizes_and_gains():
    assert (LOOP.n, LOOP.p, LOOP.m, LOOP.n_command) == (3, 2, 5, 2)
    np.testing.assert_allclose(A + B @ LOOP.controller.Kx, Am, atol=1e-12)
    np.testing.assert_allclose(B @ LOOP.controller.Kr, Bm, atol=1e-12)
    assert hash(LOOP) == hash(LOOP.replace(name="contract"))  # same expressions
    assert LOOP.digest() != LOOP.replace(theta_star=2 * W).digest()


@pytest.mark.parametrize("weight_step", ["exact", "coupled"])
def test_simulation_equals_an_independent_numpy_rk4(weight_step):
    res = oc_mod.simulate(LOOP, LAW, tf=4.0, numerics=Numerics(weight_step=weight_step))
    ref = _numpy_rk4(LAW, 4.0, 2e-3, split=weight_step == "exact")
    assert res["x"].shape == (2001, 3) and res["x_m"].shape == (2001, 3)
    assert res["u"].shape == (2001, 2) and res["r"].shape == (2001, 2)
    np.testing.assert_allclose(res["x"], ref[:, :3], rtol=0, atol=1e-10)
    np.testing.assert_allclose(res["x_m"], ref[:, 3:6], rtol=0, atol=1e-10)
    np.testing.assert_allclose(res["x"][0], X0)
    np.testing.assert_allclose(res["r"], command(res.t).T)


@needs_cc
def test_every_backend_and_the_batch_agree():
    vm = oc_mod.simulate(LOOP, LAW, tf=4.0)
    comp = oc_mod.simulate(LOOP, LAW, tf=4.0, numerics=Numerics(backend="compiled"))
    laws = [LAW, MRAC(20.0), None]
    batch = oc_mod.simulate_batch(LOOP, laws, tf=4.0)
    assert batch[0].meta["backend"] == "batch"
    for a, b in ((vm, comp), (comp, batch[0])):
        np.testing.assert_allclose(b["x"], a["x"], rtol=0, atol=1e-12)
    ref = oc_mod.simulate(LOOP, laws[1], tf=4.0, numerics=Numerics(backend="compiled"))
    np.testing.assert_allclose(batch[1]["x"], ref["x"], rtol=0, atol=1e-12)
    rows = campaign(LOOP, OCM(), gammas=[50.0, 100.0], parameters=[0.3], delays=[0.0, 0.01],
                    tf=2.0)
    assert len(rows) == 4 and all(r["stable"] for r in rows)
    one = oc_mod.simulate(LOOP, OCM(100.0, 0.3), tf=2.0, delay=0.01,
                          numerics=Numerics(backend="compiled")).metrics()
    assert rows[3]["tracking_error_l2"] == pytest.approx(one["tracking_error_l2"], rel=1e-12)


def test_delay_margin_serial_pool_dask_and_lockstep(executors):
    tasks = [TDMTask(LOOP, OCM(50.0, nu), resolution=4e-3) for nu in (0.2, 1.0)]
    serial = run_sweep(tdm_task, tasks, executor="serial", progress=False)
    pool = run_sweep(tdm_task, tasks, executor=executors["process"], progress=False)
    dask = run_sweep(tdm_task, tasks, executor=executors["dask"], progress=False)
    assert serial == pool == dask
    assert all(0 < r["tdm_s"] < 2.0 for r in serial)
    if shutil.which("gcc"):
        lock = oc_mod.tdm_curve(LOOP, OCM(50.0), [0.2, 1.0], executor="lockstep",
                                resolution=4e-3, progress=False)
        assert [r["tdm_s"] for r in lock] == [r["tdm_s"] for r in serial]
    # the one-point form takes the curve's arguments and gives the curve's row
    one = oc_mod.delay_margin(LOOP, OCM(50.0, 1.0), resolution=4e-3,
                              numerics=Numerics(backend="vm"))
    assert isinstance(one, oc_mod.analysis.delay_margin.Margin) and one.status == "margin"
    row = oc_mod.tdm_curve(LOOP, OCM(50.0), [1.0], resolution=4e-3,
                           numerics=Numerics(backend="vm"), executor="serial", progress=False)[0]
    assert one.to_dict() == row and one.tdm_s == serial[1]["tdm_s"]


def test_linear_theory_margin_and_the_fast_limit_analysis():
    lin = oc_mod.fast_limit_margin(LOOP, 0.5)
    assert 0 < lin.tau < 10 and lin.omega > 0
    a = oc_mod.analyze(LOOP, nu=0.5)
    np.testing.assert_allclose(a.P @ Am + Am.T @ a.P + np.eye(3), 0, atol=1e-12)
    assert a.fast_limit_matrix.shape == (3, 3)


def test_gain_limit_uses_the_loops_tracking_error():
    g = oc_mod.gain_limit(LOOP, MRAC(), tf=4.0, gamma_start=4.0, rel_resolution=0.2,
                          criterion="oscillation")
    # over 4 s MRAC passes at every gain up to the cap: the run at 1e7 diverges at 2 ms
    # (stiffness ratio 4.0, measured) and passes once confirmed at smaller steps
    assert g.gamma_max is None and g.searched_up_to == 1e7 and g.evaluations > 24
    assert g.limited_by == "loop" and 1.0 < g.stiffness < 2.0
    short = oc_mod.gain_limit(LOOP, MRAC(), tf=4.0, gamma_start=4.0, gamma_cap=1e3,
                              rel_resolution=0.2,
                              criterion=GainCriterion(hf_factor=0.5, hf_ratio=0.01,
                                                      kind="oscillation"))
    # a stricter test fails already at the lowest gain tried: no limit (it was "0.0")
    assert short.status == "unstable at every gain tried" and short.gamma_max is None
    assert short.gamma_fail == 4.0 and "oscillation" in short.reason


def test_theorem_checks_take_the_loop():
    rows = oc_mod.theorem_rows(oc_mod.analysis.theorems.TheoremTask(LOOP, 100.0, 1.0, tf=8.0))
    names = {r.theorem for r in rows}
    assert "1: V decreases outside |e| > e_W" in names
    v = next(r for r in rows if r.theorem.startswith("1: V decreases"))
    assert v.holds is True and v.problem == "contract"
    # n > p: (65) and (70) are not derived; the limit's peak-to-peak bound needs no square B
    assert all(r.bound is None for r in rows if r.theorem.startswith("3:")
               and "peak-to-peak" not in r.theorem)
    p2p = next(r for r in rows if "peak-to-peak" in r.theorem)
    assert p2p.bound is not None
    assert {"2: fast-limit closed loop with Theta*' Phi(x) stable",
            "OCM: Theta' Phi -> Theta*' Phi / (1 + nu)"} <= names


@needs_cc
def test_generated_c_has_the_loops_sizes_and_matches_python(tmp_path):
    out = tmp_path / "c"
    oc_mod.write_controller(LOOP, OCM(50.0, 0.3), out)
    head = (out / "oc_mod_controller.h").read_text()
    assert "#define OC_MOD_NSENSOR 3" in head and "#define OC_MOD_NU 2" in head
    assert "#define OC_MOD_NXC 13" in head  # x_m (3) + Theta (5 x 2)
    subprocess.run(["make", "-C", str(out), "CC=gcc"], check=True, capture_output=True)
    n = 50
    rng = np.random.default_rng(1)
    samples = np.hstack([0.1 * rng.normal(size=(n, 3)), 0.2 * rng.normal(size=(n, 2))])
    text = "\n".join(" ".join(f"{v:.17g}" for v in row) for row in samples)
    lines = subprocess.run([str(out / "controller_demo"), str(n)], input=text, check=True,
                           capture_output=True, text=True).stdout.strip().splitlines()
    got = np.array([[float(v) for v in ln.split()] for ln in lines[:-1]])
    f = controller_step(LOOP, OCM(), LOOP.dt)
    p = controller_params(LOOP, OCM(), 50.0, 0.3)
    xc = np.concatenate([X0, np.zeros(10)])
    want = []
    for s in samples:
        uc, ucs, xc = (np.asarray(v).ravel() for v in f(xc, s[:3], s[3:], p))
        want.append(np.concatenate([uc, ucs]))
    np.testing.assert_allclose(got, np.array(want), rtol=1e-12, atol=1e-14)


def test_plots_name_the_loops_signals(tmp_path):
    from oc_mod.app.plotting import save_figures

    res = oc_mod.simulate(LOOP, LAW, tf=2.0)
    paths = save_figures([res], tmp_path)
    assert {p.name for p in paths} >= {"x1.png", "input_u1.png", "tracking_error_norm.png"}
    assert all(p.stat().st_size > 1000 for p in paths)


def test_probe_and_cli_take_the_loop_from_a_file(tmp_path, capsys):
    from oc_mod.app.cli import main

    assert LoopProbe(LOOP, LAW)(0.0).stable
    f = tmp_path / "my_loop.py"
    f.write_text("import numpy as np, casadi as ca, oc_mod\n"
                 "def make():\n"
                 "    return oc_mod.AdaptiveLoop.matched([[1.0]], [[1.0]], [[-2.0]], [[2.0]],\n"
                 "        basis=lambda x: ca.vertcat(x, 1), theta_star=[[0.5], [0.1]],\n"
                 "        x0=[0.5], command=lambda t: np.sin(t), name='mine')\n")
    assert main(["simulate", "--loop", f"{f}:make", "--law", "ocm", "--gamma", "10", "--tf",
                 "2", "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)
    assert row["law"] == "ocm" and "peak_x1" in row
    for spec, word in ((f"{f}:nothing", "defines no"), (f"{tmp_path}/no.py:make", "not a file"),
                       ("moon", "one of")):
        assert main(["simulate", "--loop", spec, "--tf", "1"]) == 2
        err = capsys.readouterr().err
        assert word in err and len(err.strip().splitlines()) == 1
