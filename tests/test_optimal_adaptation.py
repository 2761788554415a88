"""Proposition 1 as an optimal control problem (issue 24, item 3, and item 4's checks that
need no closed form): the penalised L2 optimum by IPOPT, and MRAC and the OCM beside it."""

import itertools
import math

import pytest

from oc_mod import OCM, OcModInputError, scalar_loop, wing_rock_loop
from oc_mod.analysis.optimal_adaptation import optimal_adaptation

# one worker for the module: its fixtures (the solved fronts) are computed once, not on each
# worker that runs one of its tests
pytestmark = pytest.mark.xdist_group("test_optimal_adaptation")

RHO = (1e-3, 1e-2, 1e-1, 1.0)


@pytest.fixture(scope="module", params=["scalar", "wing-rock"])
def solved(request):
    loop = scalar_loop() if request.param == "scalar" else wing_rock_loop()
    return optimal_adaptation(loop, rho=RHO, tf=10.0)


def test_every_solve_succeeds_and_says_so(solved):
    assert [p.rho for p in solved.front] == list(RHO)
    for p in solved.front:
        assert p.success and p.status == "Solve_Succeeded" and p.iterations > 0


def test_the_solutions_satisfy_the_minimum_principle(solved):
    # the costate integrated backward along each solution, independent of the solver: the
    # Hamiltonian is stationary in Theta_dot (measured 9e-5 to 2.3e-3), and IPOPT's
    # multipliers are that costate (0.7 % to 5.7 %: the shooting grid's error)
    for p in solved.front:
        assert p.stationarity < 5e-3, p
        assert p.multipliers < 0.1, p


def test_the_front_trades_tracking_for_effort(solved):
    # an optimum at a larger rho tracks worse and adapts less: a wrong solve would not
    Je = [p.J_e for p in solved.front]
    eff = [p.effort for p in solved.front]
    assert Je == sorted(Je) and eff == sorted(eff, reverse=True)


def test_no_law_beats_the_optimum_at_its_own_price(solved):
    # every law's run is a feasible weight trajectory: its cost at any rho is no lower than
    # the optimum's (up to the 25 ms shooting grid against the law's 1 ms run: 3 %)
    assert len(solved.laws) >= 6
    for p in solved.front:
        best = 0.5 * p.J_e + 0.5 * p.rho * p.effort
        for law in solved.laws:
            assert best <= 1.03 * (0.5 * law.J_e + 0.5 * p.rho * law.effort), (p, law)


def test_the_optimum_converges_with_the_grid():
    coarse = optimal_adaptation(scalar_loop(), rho=(1e-2,), tf=10.0, intervals=400,
                                mrac_gammas=(), ocm_gammas=())
    fine = optimal_adaptation(scalar_loop(), rho=(1e-2,), tf=10.0, intervals=800,
                              mrac_gammas=(), ocm_gammas=())
    assert fine.front[0].J_e == pytest.approx(coarse.front[0].J_e, rel=0.01)
    assert fine.front[0].effort == pytest.approx(coarse.front[0].effort, rel=0.01)


def test_a_failed_solve_is_reported_not_placed():
    r = optimal_adaptation(wing_rock_loop(), rho=(1e-3,), tf=10.0, max_iter=1,
                           mrac_gammas=(), ocm_gammas=())
    p = r.front[0]
    assert not p.success and p.status != "Solve_Succeeded"
    assert math.isnan(p.J_e) and math.isnan(p.effort)
    assert r.to_dict()["front"][0]["success"] is False


def test_the_laws_own_front_is_not_dominated():
    r = optimal_adaptation(scalar_loop(), rho=(1e-1,), tf=10.0)
    front = r.law_front(OCM)
    assert front and all(a.effort <= b.effort and a.J_e > b.J_e
                         for a, b in itertools.pairwise(front))


@pytest.mark.parametrize("kw, name", [({"rho": (0.0,)}, "rho"), ({"rho": ()}, "rho"),
                                      ({"tf": -1.0}, "tf"), ({"intervals": 5}, "intervals")])
def test_bad_settings_are_named(kw, name):
    with pytest.raises(OcModInputError, match=rf"^{name}:"):
        optimal_adaptation(scalar_loop(), **kw)


def test_the_command_line_gives_the_front_and_the_laws(tmp_path):
    import json
    import subprocess
    import sys

    png = tmp_path / "front.png"
    proc = subprocess.run([sys.executable, "-m", "oc_mod", "optimal", "--loop", "scalar",
                           "--rho", "0.01,1", "--json", "--plot", str(png)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    d = json.loads(proc.stdout)
    assert [r["rho"] for r in d["front"]] == [0.01, 1.0]
    assert set(d["front"][0]) == {"rho", "J_e", "effort", "status", "iterations",
                                  "stationarity", "multipliers"}
    ocm = [r for r in d["laws"] if r["law"] == "ocm"]
    mrac = [r for r in d["laws"] if r["law"] == "mrac"]
    assert ocm and mrac and "nu" in ocm[0] and "nu" not in mrac[0]
    assert png.stat().st_size > 10_000
    again = subprocess.run([sys.executable, "-m", "oc_mod", "optimal", "--loop", "scalar",
                            "--plot", str(png)], capture_output=True, text=True, timeout=300)
    assert again.returncode == 2 and "pass --force" in again.stderr  # nothing overwritten


def test_the_linear_quadratic_case_matches_its_riccati_solution():
    # a constant basis makes the problem linear-quadratic: z = [x, x_m, Theta, 1],
    # z_dot = F z + G Theta_dot, cost 1/2 int q (x_m - x)^2 + rho Theta_dot^2; its optimum is
    # 1/2 z0' P(0) z0 with P from the Riccati equation backward from P(t_f) = 0 (SciPy)
    import numpy as np
    import scipy.integrate as si

    from oc_mod import AdaptiveLoop

    a, b, am, ts, rho, T = 1.0, 2.0, -1.5, 0.8, 0.1, 5.0
    loop = AdaptiveLoop.matched([[a]], [[b]], [[am]], [[-am]],
                                basis=lambda x: [1.0 + 0 * x[0]], theta_star=[[ts]],
                                command=lambda t: 0.0, x0=[1.0], tf=T, dt=0.001)
    p = optimal_adaptation(loop, rho=(rho,), tf=T, mrac_gammas=(), ocm_gammas=()).front[0]
    F = np.array([[am, 0, -b, b * ts], [0, am, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0.0]])
    G = np.array([[0.0], [0.0], [1.0], [0.0]])
    C = np.array([[-1.0, 1.0, 0.0, 0.0]])
    q = float(loop.reference.Q[0, 0])

    def riccati(t, pv):
        P = pv.reshape(4, 4)
        return (-(F.T @ P + P @ F + q * C.T @ C - P @ G @ G.T @ P / rho)).ravel()

    P0 = si.solve_ivp(riccati, (T, 0.0), np.zeros(16), rtol=1e-10, atol=1e-12).y[:, -1]
    z0 = np.array([1.0, float(loop.xm0[0]), 0.0, 1.0])
    exact = 0.5 * z0 @ P0.reshape(4, 4) @ z0
    assert 0.5 * p.J_e + 0.5 * rho * p.effort == pytest.approx(exact, rel=1e-3)  # 3e-5 seen


def test_the_adjoint_recovered_from_the_multipliers_is_15_integrated_backward():
    # the linear-quadratic case above: with a constant basis the paper's adjoint (15),
    # p_dot = -A_m' p - Q e with p(t_f) = 0, is exact, and p = -lambda_x (e = x_m - x, and
    # only x is steered); IPOPT's multipliers give lambda at the nodes, a discrete adjoint
    import numpy as np
    import scipy.integrate as si

    from oc_mod import AdaptiveLoop

    a, b, am, ts, rho, T = 1.0, 2.0, -1.5, 0.8, 0.1, 5.0
    loop = AdaptiveLoop.matched([[a]], [[b]], [[am]], [[-am]],
                                basis=lambda x: [1.0 + 0 * x[0]], theta_star=[[ts]],
                                command=lambda t: 0.0, x0=[1.0], tf=T, dt=0.001)
    q = float(loop.reference.Q[0, 0])
    errors = []
    for intervals in (400, 800):
        pt = optimal_adaptation(loop, rho=(rho,), tf=T, intervals=intervals, mrac_gammas=(),
                                ocm_gammas=()).front[0]
        t = np.linspace(0.0, T, intervals + 1)
        e = pt.nodes[1] - pt.nodes[0]  # x_m - x (states [x, x_m, Theta, J])
        sol = si.solve_ivp(lambda tt, p, t=t, e=e: [-am * p[0] - q * np.interp(tt, t, e)],
                           (T, 0.0),
                           [0.0], dense_output=True, rtol=1e-10, atol=1e-12,
                           max_step=T / intervals)
        p15 = sol.sol(t[1:])[0]
        errors.append(float(np.max(np.abs(-pt.adjoint[0] - p15)) / np.max(np.abs(p15))))
    # measured 1.4 % and 0.7 %: the multipliers converge to (15) at first order in the grid
    assert errors[0] < 0.03
    assert errors[1] < 0.6 * errors[0]


@pytest.fixture(scope="module")
def wide():
    """The fronts over the default rho (1e-6 ... 1): every effort the optimum takes."""
    return {name: optimal_adaptation(loop, tf=10.0)
            for name, loop in (("scalar", scalar_loop()), ("wing-rock", wing_rock_loop()))}


def test_each_law_is_compared_at_its_own_effort_beside_mrac(wide):
    import numpy as np
    from scipy.interpolate import interp1d

    from oc_mod import MRAC

    for name, r in wide.items():
        front = sorted((p for p in r.front if p.success), key=lambda p: p.effort)
        lo, hi = front[0].effort, front[-1].effort
        opt = interp1d(np.log([p.effort for p in front]), np.log([p.J_e for p in front]))
        mrac = sorted((p for p in r.laws if isinstance(p.law, MRAC)), key=lambda p: p.effort)
        base = interp1d(np.log([p.effort for p in mrac]), np.log([p.J_e for p in mrac]))
        rows = r.comparison()
        assert len(rows) == len(r.laws)
        for row in rows:
            e = row["effort"]
            if not lo <= e <= hi:  # never set against the front's end
                assert row["ratio_to_optimum"] is None and row["optimum_J_e"] is None
                continue
            want = row["J_e"] / float(np.exp(opt(np.log(e))))
            assert row["ratio_to_optimum"] == pytest.approx(want, rel=1e-9)
            if mrac[0].effort <= e <= mrac[-1].effort:
                b = float(np.exp(base(np.log(e)))) / float(np.exp(opt(np.log(e))))
                assert row["mrac_ratio_to_optimum"] == pytest.approx(b, rel=1e-9)
            if row["law"] == "mrac":  # MRAC's own points: its ratio is its baseline
                assert row["mrac_ratio_to_optimum"] == pytest.approx(row["ratio_to_optimum"])
        # the evidence that (11) does not minimise ||e||_L2: J_e grows with nu at every gain
        for gamma in {row["gamma"] for row in rows if row["law"] == "ocm"}:
            je = [row["J_e"] for row in sorted((x for x in rows if x["law"] == "ocm"
                                                and x["gamma"] == gamma),
                                               key=lambda x: x["nu"])]
            assert je == sorted(je), (name, gamma)
    # the optimum's effort is bounded as rho -> 0 on the scalar loop (it tracks to J_e ~ 1e-7
    # with less than the Gamma = 100 laws' effort): those points have no optimum beside them
    sc = wide["scalar"]
    assert max(p.effort for p in sc.front) < 1.0 and min(p.J_e for p in sc.front) < 1e-6
    assert all(row["ratio_to_optimum"] is None for row in sc.comparison()
               if row["gamma"] == 100.0)
    # on wing rock the front covers every law's effort
    assert all(row["ratio_to_optimum"] is not None for row in wide["wing-rock"].comparison())
