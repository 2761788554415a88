"""Theorems 1-3 against simulation: constants, the proven statement, the reported rows."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from oc_mod import simulate
from oc_mod.analysis.theorem_constants import loop_constants, measured_constants, moving_average
from oc_mod.analysis.theorems import TheoremTask, theorem_grid, theorem_rows
from oc_mod.laws import OCM
from oc_mod.models.theorem_loops import theorem_loops
from oc_mod.numerics import Numerics

# one worker for the module: its fixtures (the theorem rows) are computed once, not on each
# worker that runs one of its tests
pytestmark = pytest.mark.xdist_group("test_theorems")


@pytest.fixture(scope="module")
def grid():
    return theorem_grid(["scalar_linear", "scalar_tanh", "two_state_tanh", "gtm"],
                        (10.0, 1000.0), (0.5, 1.0), executor="serial", progress=False)


def test_every_row_has_the_reported_keys(grid):
    for r in grid:
        for key in ("problem", "theorem", "gamma", "nu", "bound", "observed", "holds"):
            assert key in r


def test_the_proven_statement_of_theorem1_holds_everywhere(grid):
    rows = [r for r in grid if r["theorem"].startswith("1: V decreases")]
    assert len(rows) == 12  # 3 benchmarks x 2 gains x 2 weights
    assert all(r["holds"] for r in rows)


def test_theorem3_only_where_derived(grid):
    square_b = ("3: limsup |e| (65)", "3: limsup |Theta~' Phi| (70)",
                "3: limsup |e| (65), Gamma -> inf form")
    for r in grid:
        if r["theorem"] in square_b and r["problem"].startswith("two_state"):
            assert r["bound"] is None and r["holds"] is None and "n > p" in r["note"]
        if r["theorem"].startswith("3: limsup |e|") and r["problem"].startswith("scalar"):
            assert r["bound"] is not None
            # no verdict exactly where the premise (a stable fast-limit loop) fails
            assert (r["holds"] is None) == r["note"].startswith("premise fails")


def test_the_peak_to_peak_limit_bound_needs_no_square_b(grid):
    rows = [r for r in grid if r["theorem"].endswith("(peak-to-peak)")
            and r["problem"] == "two_state_tanh"]
    assert rows and all(r["bound"] is not None and r["holds"] for r in rows)


def test_gtm_rows_give_no_bound_but_put_the_uncertainty_in_the_loop(grid):
    rows = [r for r in grid if r["problem"] == "gtm"]
    structural = [r for r in rows if not r["theorem"].startswith("2: fast-limit")]
    assert structural and all(r["bound"] is None and r["holds"] is None for r in structural)
    assert all("unknown" in r["note"] for r in structural)
    assert rows[0]["constants"]["lambda_min_Q"] == pytest.approx(2.0)
    assert {r["theorem"] for r in rows} >= {
        "2: fast-limit closed loop with Theta*' Phi(x) stable",
        "2: fast-limit closed loop settles (simulation)"}


def test_fast_limit_reached_at_large_gain(grid):
    r = next(r for r in grid if r["problem"] == "scalar_tanh" and r["gamma"] == 1000.0
             and r["nu"] == 1.0 and r["theorem"].startswith("2:"))
    assert r["holds"] and r["observed"] < 0.01


def test_scalar_constants_against_closed_forms():
    # scalar: Q = 1, P = -1/(2 am) = 0.5; c2 = b^2 q / am^2; B'PA^-1B = b^2 p / am
    prob = theorem_loops()["scalar_linear"]
    c = loop_constants(prob, 0.5)
    am, b = prob.reference.Am.item(), prob.B.item()
    p = -1 / (2 * am)
    assert c["lambda_max_P"] == pytest.approx(p, rel=1e-12)
    assert c["c2"] == pytest.approx(b**2 / am**2, rel=1e-12)
    assert c["sigma_BPAinvB"] == pytest.approx(abs(b**2 * p / am), rel=1e-12)
    # A_m' P + nu P A_m = (1 + nu) am p
    assert c["sigma_min_AtP_nuPA"] == pytest.approx(abs(1.5 * am * p), rel=1e-12)


def test_measured_constants_against_the_run():
    prob = theorem_loops()["scalar_linear"]
    gamma, nu, T0 = 10.0, 0.5, 2 * math.pi
    res = simulate(prob, OCM(gamma, nu), tf=20.0, numerics=Numerics(dt=0.001), extended=True)
    c = measured_constants(prob, res, gamma, nu, T0)
    x = res["x"][:, 0]
    # varphi = sup |theta* x|, gamma = inf of the T0-window mean of Gamma x^2
    assert c["varphi"] == pytest.approx(np.max(np.abs(prob.theta_star.item() * x)), rel=1e-12)
    n = round(T0 / res.dt)
    means = [np.mean(gamma * x[i:i + n] ** 2) for i in range(0, x.size - n, 97)]
    assert min(means) >= c["gamma"] - 1e-9
    assert c["delta_eps"] == 0.0 and c["Delta_1"] == 0.0
    assert c["Delta_2"] == pytest.approx(c["sigma_BPAinvB"] * c["varphi"] / c["c2"], rel=1e-12)
    # e_W = sqrt(nu c2 / lambda_min(Q)) Delta_2 when Delta_1 = 0
    assert c["e_W"] == pytest.approx(math.sqrt(nu * c["c2"]) * c["Delta_2"], rel=1e-12)


def test_a_numerically_diverging_run_is_reported():
    # RK4 on the weights at Gamma dt = 1000 diverges; the exact weight step does not
    rows = theorem_rows(TheoremTask("scalar_linear", 1e5, 1.0, tf=5.0,
                                    numerics=Numerics(dt=0.01, weight_step="coupled")))
    assert rows[0].holds is False and "numerical" in rows[0].note
    exact = theorem_rows(TheoremTask("scalar_linear", 1e5, 1.0, tf=5.0, numerics=Numerics(dt=0.01)))
    assert "diverged" not in exact[0].note


@given(st.lists(st.floats(0.0, 1e6), min_size=1, max_size=400), st.integers(1, 400))
@settings(max_examples=60, deadline=None)
def test_moving_average_equals_the_convolution(x, n):
    x = np.asarray(x)
    n = min(n, x.size)
    ref = np.convolve(x, np.ones(n) / n, mode="valid")
    np.testing.assert_allclose(moving_average(x, n), ref, rtol=1e-9,
                               atol=1e-12 * max(1.0, float(np.max(x))))


@pytest.mark.parametrize("nu", [0.1, 0.5])
def test_the_ocm_bias_on_a_state_basis_is_not_nu_over_one_plus_nu(nu):
    # scalar_linear: x' = x + (u + 2 x), x_m' = -x_m + r, Phi = x. At the OCM equilibrium
    # Theta' Phi = Theta*' Phi / (1 + nu) with Theta*' Phi = 2 x taken at the equilibrium
    # state, so e = x_m - x = -2 nu x / (1 + nu) and x = r (1 + nu) / (1 - nu):
    # |e| = 2 nu r / (1 - nu), a closed form written here
    loop, r = theorem_loops()["scalar_linear"], 1.5
    res = simulate(loop, OCM(100.0, nu), tf=40.0, numerics=Numerics(dt=1e-3),
                   command=lambda t: np.full((1, np.size(t)), r))
    e_late = float(np.max(np.abs(res.generic("tracking_error")[res.t >= 20.0])))
    assert e_late == pytest.approx(2 * nu * r / (1 - nu), rel=1e-3)
    assert e_late != pytest.approx(nu / (1 + nu) * 2 * r, rel=0.05)  # the printed scaling


def test_the_command_line_takes_the_equilibrium_step(capsys):
    import json

    from oc_mod.app.cli import main

    base = ["theorems", "--problem", "scalar_linear", "--gamma", "100", "--nu", "0.5",
            "--workers", "1", "--json"]
    notes = {}
    for extra in ([], ["--step-command", "1"]):
        assert main([*base, *extra]) == 0
        rows = json.loads(capsys.readouterr().out)
        (row,) = [r for r in rows if r["theorem"] == "OCM: Theta' Phi -> Theta*' Phi / (1 + nu)"]
        notes[bool(extra)] = row["note"]
    assert notes[False].startswith("step command [1.4987]")  # the loop's command peak
    assert notes[True].startswith("step command [1]")
    assert main([*base, "--step-command", "0"]) == 2  # refused by name
    assert "step-command" in capsys.readouterr().err
