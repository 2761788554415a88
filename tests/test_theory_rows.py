"""The rest of the paper against simulation (issue 11): Theorem 2 with Theta*' Phi(x) in the
loop, the OCM equilibrium, (65) in its Gamma -> inf form, (70) and its spectrum, and the rule
that no bound is typed outside the symbolic layer."""

import ast
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import oc_mod
from oc_mod import simulate
from oc_mod.analysis.fast_limit_loop import fast_limit_closed_loop, limit_filters, settles
from oc_mod.analysis.theorems import TheoremTask, theorem_rows
from oc_mod.laws import OCM, FastLimit
from oc_mod.models.theorem_loops import theorem_loops
from oc_mod.numerics import Numerics
from oc_mod.symbolic.bounds import CONSTANT_NAMES, derive_bounds
from oc_mod.symbolic.theorem3 import derive_theorem3

# one worker for the module: its fixtures (the rows) are computed once, not on each
# worker that runs one of its tests
pytestmark = pytest.mark.xdist_group("test_theory_rows")

CLOSED_LOOP = "2: fast-limit closed loop with Theta*' Phi(x) stable"
SIMULATED = "2: fast-limit closed loop settles (simulation)"
BIAS = "OCM: Theta' Phi -> Theta*' Phi / (1 + nu)"
SCALE = "OCM: limsup |e| scales with nu / (1 + nu)"
LIMIT65 = "3: limsup |e| (65), Gamma -> inf form"


@pytest.fixture(scope="module")
def cli_rows():
    out = subprocess.run([sys.executable, "-m", "oc_mod", "theorems", "--json",
                          "--problem", "scalar_linear", "--problem", "scalar_tanh",
                          "--gamma", "10,100,1000", "--nu", "0.1,1"],
                         capture_output=True, text=True, check=True, timeout=600)
    return json.loads(out.stdout)


def _one(rows, problem, theorem, gamma, nu):
    return next(r for r in rows if r["problem"] == problem and r["theorem"] == theorem
                and r["gamma"] == gamma and r["nu"] == nu)


def test_json_has_the_new_rows(cli_rows):
    names = {r["theorem"] for r in cli_rows}
    assert {CLOSED_LOOP, SIMULATED, BIAS, SCALE, LIMIT65,
            "3: limsup |Theta~' Phi| as Gamma -> inf (peak-to-peak)"} <= names


def test_scalar_linear_at_nu_1_does_not_settle(cli_rows):
    for g in (10.0, 100.0, 1000.0):
        r = _one(cli_rows, "scalar_linear", CLOSED_LOOP, g, 1.0)
        assert r["holds"] is False
        # the pole a_m (1 + 1/nu) + b theta* = -2 + 2 of the issue, within round-off
        assert abs(r["observed"]) < 1e-12
        assert _one(cli_rows, "scalar_linear", SIMULATED, g, 1.0)["holds"] is False
        assert _one(cli_rows, "scalar_linear", CLOSED_LOOP, g, 0.1)["holds"] is True
        # (65), (26) and the limit no longer said to hold on a loop that does not settle
        for name in ("3: limsup |e| (65)", "P1: |Delta| (26)", "2: limit reached"):
            r = _one(cli_rows, "scalar_linear", name, g, 1.0)
            assert r["holds"] is None and r["note"].startswith("premise fails")


def test_bias_within_two_percent_at_large_gains(cli_rows):
    for problem in ("scalar_linear", "scalar_tanh"):
        for g in (100.0, 1000.0):
            for nu in (0.1, 1.0):
                r = _one(cli_rows, problem, BIAS, g, nu)
                assert r["holds"] and r["observed"] <= 0.02
                assert _one(cli_rows, problem, SCALE, g, nu)["holds"]


def test_bias_is_theta_star_phi_over_one_plus_nu_exactly_on_scalar_linear():
    # independent closed form: e = x_m - x = -nu / (1 + nu) theta* x (a_m = -1, b = 1,
    # theta* = 2), so x = x_m / (1 - 2 nu / (1 + nu)) and Theta' Phi = theta* x / (1 + nu)
    loop = theorem_loops()["scalar_linear"]
    nu = 0.5
    res = simulate(loop, OCM(100.0, nu), tf=40.0, numerics=Numerics(dt=1e-3), extended=True,
                   command=lambda t: np.ones((1, np.size(t))))
    x_m = 1.0  # steady x_m of x_m' = -x_m + r
    x = x_m / (1 - 2 * nu / (1 + nu))
    w = float(res["Theta"][-1, 0] * res["Phi"][-1, 0])
    assert res["x"][-1, 0] == pytest.approx(x, rel=1e-6)
    assert w == pytest.approx(2.0 * x / (1 + nu), rel=1e-6)


def test_gamma_inf_form_of_65_fails_at_small_gain_and_holds_at_large():
    small = next(r for r in theorem_rows(TheoremTask("scalar_linear", 10.0, 0.1))
                 if r.theorem == LIMIT65)
    # the issue's figures: 0.235 observed against 0.184
    assert small.holds is False
    assert small.observed == pytest.approx(0.235, abs=1e-3)
    assert small.bound == pytest.approx(0.184, abs=1e-3)
    large = next(r for r in theorem_rows(TheoremTask("scalar_linear", 1000.0, 0.1))
                 if r.theorem == LIMIT65)
    assert large.holds is True


def test_70_note_shows_the_spectrum_against_the_filter():
    rows = theorem_rows(TheoremTask("scalar_linear", 1000.0, 0.1))
    r = next(r for r in rows if r.theorem == "3: limsup |Theta~' Phi| (70)")
    assert r.holds is False and "spectrum" in r.note and "low-pass" in r.note


def test_filters_against_the_scalar_closed_form():
    # w~ = -(s - a_m) / (s - A_f) (Theta*' Phi) in the limit, A_f = a_m (1 + 1/nu)
    loop = theorem_loops()["scalar_linear"]
    am, nu = -1.0, 0.1
    Af = am * (1 + 1 / nu)
    f = limit_filters(loop, nu)
    for w in (0.0, 1.0, 2.7, 30.0):
        assert f.gain_w(w) == pytest.approx(abs(1j * w - am) / abs(1j * w - Af), rel=1e-12)
    # L1 norms: e^{A_f t} b integrates to 1/|A_f|; H = -1 - (A_f - a_m) / (s - A_f), so
    # 1 + |A_f - a_m| / |A_f| = 1 + 1 / (1 + nu)
    assert f.l1_e.item() == pytest.approx(1 / abs(Af), rel=1e-4)
    assert f.l1_w.item() == pytest.approx(1 + 1 / (1 + nu), rel=1e-4)


@pytest.mark.parametrize("name", ["scalar_linear", "two_state_tanh"])
def test_linearisation_against_python_control(name):
    import control

    # python-control's finite-difference linearisation of the same loop (nu = 0.1: simple
    # eigenvalues, so a perturbation of the Jacobian moves them by as much)
    loop = theorem_loops()[name]
    nu = 0.1
    lim = fast_limit_closed_loop(loop, nu)
    sys_ = loop.to_nlsys(FastLimit(nu))
    k = lim.equilibrium.size  # x, u_act, xc come first; the weights and the cost after
    x0 = np.zeros(sys_.nstates)
    x0[:k] = lim.equilibrium
    lin = control.linearize(sys_, x0, np.zeros(loop.n_command))
    ev = np.sort_complex(np.linalg.eigvals(lin.A[:k, :k]))
    np.testing.assert_allclose(ev, np.sort_complex(lim.eigenvalues), atol=1e-4)


def test_gtm_fast_limit_mode_of_the_issue():
    from oc_mod.models.gtm_loop import gtm_loop

    lim = fast_limit_closed_loop(gtm_loop(), 1.0)
    assert lim.max_real == pytest.approx(0.0194, abs=5e-4)
    assert not lim.stable
    assert not settles(gtm_loop(), 1.0).settles


def test_sine_command_drift_of_the_issue():
    # the fast-limit loop of scalar_linear under its sine command: x drifts at nu = 1
    loop = theorem_loops()["scalar_linear"]
    means = {}
    for nu in (0.1, 1.0):
        res = simulate(loop, FastLimit(nu), tf=40.0, numerics=Numerics(dt=1e-3))
        means[nu] = float(np.mean(res["x"][res.t >= 20.0, 0]))
    assert means[1.0] == pytest.approx(2.2, abs=0.2)
    assert abs(means[0.1]) < 0.05


def test_each_bound_is_a_derived_function():
    # every bound is importable as a casadi.Function with named inputs, and matches the
    # scalar closed forms (lambda_max(P) = p, |B| = b, ...)
    b, t3 = derive_bounds(1, 1, 1), derive_theorem3(1, 1, 1)
    for f in (b.bound_26, b.Delta_1_28, b.Delta_2_29, b.W_27, b.radii_W, b.vdot_bound_38,
              b.vdot_bound_39, t3.bound_65, t3.bound_65_limit, t3.bound_70):
        assert f.n_in() >= 3 and all(f.name_in(i) for i in range(f.n_in()))
    # scalar, a_m = -1, b = 1, P = 1/2, Q = 1: (65) = nu varphi / (1 + nu) + beta / (gamma...)
    p, nu, varphi, beta, gamma = 0.5, 0.1, 2.0, 3.0, 50.0
    K = -p  # B' A_m^-T P B
    b65 = float(t3.bound_65(p, 1.0, 1.0, (1 + nu) * p, nu, varphi, 1.0, 0.0, 1 / abs(K), beta,
                            gamma))
    assert b65 == pytest.approx((nu * varphi + beta / (gamma * abs(K))) / (1 + nu), rel=1e-14)
    lim = float(t3.bound_65_limit(p, 1.0, 1.0, (1 + nu) * p, nu, varphi, 1.0, 0.0, 2.0))
    assert lim == pytest.approx(nu * varphi / (1 + nu), rel=1e-14)


def test_rows_evaluate_the_functions():
    rows = theorem_rows(TheoremTask("scalar_tanh", 100.0, 1.0))
    c = rows[0].constants
    r = next(r for r in rows if r.theorem == "P1: |Delta| (26)")
    b = derive_bounds(1, 2, 1).bound_26(c["lambda_max_P"], c["norm_B"], c["lambda_min_Q"],
                                        c["varphi"], c["delta_eps"], c["sigma_t"],
                                        c["sigma_min_Am"])
    assert r.bound == float(b)


def _arithmetic_on_constants(tree: ast.AST) -> list[int]:
    """Lines where a structural constant (c["lambda_max_P"] ...) enters arithmetic."""
    hits = []
    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp):
            for side in (node.left, node.right):
                if (isinstance(side, ast.Subscript) and isinstance(side.slice, ast.Constant)
                        and side.slice.value in CONSTANT_NAMES):
                    hits.append(node.lineno)
    return hits


def test_no_bound_is_retyped_outside_the_symbolic_layer():
    root = Path(oc_mod.__file__).parent
    offenders = {}
    for path in root.rglob("*.py"):
        if "symbolic" in path.parts:
            continue
        hits = _arithmetic_on_constants(ast.parse(path.read_text()))
        if hits:
            offenders[str(path.relative_to(root))] = hits
    assert not offenders, offenders


def test_the_retyping_detector_can_fail():
    assert _arithmetic_on_constants(ast.parse('b = c["lambda_max_P"] * 2')) == [1]


def test_docs_theorems_lists_every_row(root):
    # docs/theorems.md names every row the theorem checks produce
    text = (root / "docs" / "theorems.md").read_text(encoding="utf-8").replace("\\|", "|")
    names = {r.theorem for r in theorem_rows(TheoremTask("scalar_linear", 10.0, 1.0,
                                                            tf=10.0))}
    names |= {r.theorem for r in theorem_rows(TheoremTask("two_state_tanh", 10.0, 1.0,
                                                             tf=10.0))}
    missing = [n for n in names if f"`{n}`" not in text]
    assert not missing, missing


def test_cli_problem_choices_are_the_benchmarks():
    import argparse

    from oc_mod.app.cli import _parser

    sub = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction))
    parser = sub.choices["theorems"]
    problem = next(a for a in parser._actions if a.dest == "problem")
    assert set(problem.choices) == set(theorem_loops())


def test_a_theorem_row_is_the_grid_row_it_came_from():
    from oc_mod.analysis.theorems import TheoremRow, theorem_grid

    grid = theorem_grid(["scalar_linear"], (10.0,), (0.5,), executor="serial", progress=False,
                        tf=10.0)
    rows = theorem_rows(TheoremTask("scalar_linear", 10.0, 0.5, tf=10.0))
    assert [r.to_dict() for r in rows] == grid  # same keys, same order, same values
    assert all(TheoremRow.from_dict(d) == r for d, r in zip(grid, rows, strict=True))
