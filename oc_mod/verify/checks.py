"""Every identity the paper asserts, checked on the derived Functions.

Two kinds of check:

* **structural** - proved by CasADi on the symbolic expressions (a Jacobian that does not
  depend on a variable, an expression that does not depend on a symbol);
* **numeric** - derived Function against the paper's printed form
  (:mod:`oc_mod.symbolic.paper`) or an independent route (SciPy, the closed forms) on many
  random instances of several dimensions, as a relative residual
  ``max|a - b| / max(1, max|b|)`` against a stated tolerance.

A check with ``expect=False`` records a place where the paper is wrong or does not carry
over (e.g. eq. (31) as printed, Theorem 2's poles for non-square ``B``): it passes when
the claimed identity fails on *every* instance, and reports the smallest residual seen;
with ``any_fails`` it records a universal claim refuted by counterexample (it passes when
some instance fails, and reports the largest residual and how many failed).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import casadi as ca
import numpy as np

from oc_mod._np import to_np
from oc_mod.laws import LAWS, Law
from oc_mod.memo import cached
from oc_mod.models.reference import ReferenceModel, gtm_rate_loop
from oc_mod.symbolic import paper
from oc_mod.symbolic.fast_adaptation import derive_fast_limit
from oc_mod.symbolic.instances import Instance, nudged, random_instance
from oc_mod.symbolic.laws import law_function
from oc_mod.symbolic.lyapunov import derive_theorem1
from oc_mod.symbolic.optimal_control import OCMDerivation, derive_ocm
from oc_mod.verify._checktypes import CheckResult, Numeric, Pair, dm, rel
from oc_mod.verify.checks_theory import THEORY_CHECKS, theory_structural

__all__ = ["DEFAULT_DIMS", "TABLE1", "CheckResult", "run_checks"]

#: Dimensions (n, m, p) every numeric identity is checked on; square-B ones among them.
DEFAULT_DIMS: tuple[tuple[int, int, int], ...] = (
    (1, 1, 1), (2, 3, 1), (2, 2, 2), (3, 2, 2), (3, 4, 3), (4, 5, 2), (6, 4, 3), (6, 35, 3),
)
# --- numeric identities --------------------------------------------------------------------

def _h_args(i: Instance) -> list:
    return [i.e, i.Theta_tilde, i.Phi, i.adj, i.Am, i.B, i.Q, i.Delta, i.eps]


def _d(i: Instance) -> OCMDerivation:
    return derive_ocm(i.n, i.m, i.p)


def _adjoint(i: Instance) -> Pair:
    return _d(i).adjoint(*_h_args(i)), paper.adjoint_15(*map(dm, (i.e, i.adj, i.Am, i.Q,
                                                                   i.Delta)))


def _opt_theta(i: Instance) -> Pair:
    return _d(i).optimality(*_h_args(i))[0], paper.optimality_16(*map(dm, (i.Phi, i.adj,
                                                                            i.B)))[0]


def _opt_w(i: Instance) -> Pair:
    return _d(i).optimality(*_h_args(i))[1], paper.optimality_16(*map(dm, (i.Phi, i.adj,
                                                                            i.B)))[1]


def _grad17(i: Instance) -> Pair:
    return (_d(i).gradient_law(*_h_args(i), i.Gamma),
            -dm(i.Gamma) @ paper.optimality_16(*map(dm, (i.Phi, i.adj, i.B)))[0])


def _sweep_args(i: Instance) -> list:
    w = i.Theta.T @ i.Phi
    w_star = i.Theta_star.T @ i.Phi
    return [i.e, w, w_star, i.eps, i.w_dot, i.P, i.S, i.Pdot, i.Sdot, i.Am, i.B, i.Q, i.Delta]


def _sweep_split(i: Instance) -> Pair:
    d = _d(i)
    R = d.sweep_residual(*_sweep_args(i))
    w = i.Theta.T @ i.Phi
    E19 = d.eq19(i.P, i.Pdot, i.Am, i.Q)
    E20 = d.eq20(i.P, i.S, i.Sdot, i.Am, i.B)
    E21 = d.eq21(i.Theta_star.T @ i.Phi, i.eps, i.w_dot, i.P, i.S, i.B, i.Q, i.Delta)
    return R, E19 @ dm(i.e) + E20 @ dm(w) + E21


def _eq19(i: Instance) -> Pair:
    return _d(i).eq19(i.P, i.Pdot, i.Am, i.Q), paper.eq19(*map(dm, (i.P, i.Pdot, i.Am, i.Q)))


def _eq20(i: Instance) -> Pair:
    return (_d(i).eq20(i.P, i.S, i.Sdot, i.Am, i.B),
            paper.eq20(*map(dm, (i.P, i.S, i.Sdot, i.Am, i.B))))


def _eq21(i: Instance) -> Pair:
    args = (i.Theta_star.T @ i.Phi, i.eps, i.w_dot, i.P, i.S, i.B, i.Q, i.Delta)
    # The derived remainder is lhs - rhs of (18); the paper prints rhs - lhs.
    return _d(i).eq21(*args), -paper.eq21(*map(dm, args))


def _steady_P_residual(i: Instance) -> Pair:
    P = to_np(_d(i).steady_P(i.Am, i.Q))
    return P @ i.Am + i.Am.T @ P + i.Q, np.zeros((i.n, i.n))


def _steady_P_scipy(i: Instance) -> Pair:
    return _d(i).steady_P(i.Am, i.Q), i.P


def _steady_S(i: Instance) -> Pair:
    return _d(i).steady_S(i.Am, i.B, i.P), paper.steady_S_24(*map(dm, (i.Am, i.B, i.P)))


def _adjoint25(i: Instance) -> Pair:
    w = i.Theta.T @ i.Phi
    args = (i.e, w, i.P, i.Am, i.B, i.nu)
    return _d(i).adjoint_25(*args), paper.adjoint_25(*map(dm, args))


def _law_args(i: Instance) -> tuple:
    return (i.e, i.Phi, i.Theta, i.Gamma, i.P, i.B, i.Am, i.nu)


def _law11(i: Instance) -> Pair:
    return _d(i).law_11(*_law_args(i)), paper.law_11(*map(dm, _law_args(i)))


#: The laws the paper prints a row of Table 1 for, each checked against its printed form.
TABLE1 = tuple(c() for c in LAWS.values() if c.adapts and c.printed is not None)


def _table1(law: Law) -> Callable[[Instance], Pair]:
    def ev(i: Instance) -> Pair:
        return law_function(law, i.n, i.m, i.p)(*_law_args(i)), \
            law.printed(*map(dm, _law_args(i)))  # type: ignore[misc]
    return ev


def _vdot_args(i: Instance) -> tuple:
    return (i.e, i.Theta_tilde, i.Theta_star, i.Phi, i.eps, i.Am, i.B, i.P, i.nu)


def _vdot(form: Callable) -> Callable[[Instance], Pair]:
    def ev(i: Instance) -> Pair:
        t1 = derive_theorem1(i.n, i.m, i.p)
        return t1.Vdot(*_vdot_args(i), i.Gamma), form(*map(dm, _vdot_args(i)))
    return ev


def _m34(i: Instance) -> Pair:
    return derive_theorem1(i.n, i.m, i.p).MN(i.P, i.Am)[0], paper.m_34(dm(i.P), dm(i.Am))


def _m_negative(i: Instance) -> Pair:
    M = to_np(derive_theorem1(i.n, i.m, i.p).MN(i.P, i.Am)[0])
    return max(float(np.linalg.eigvalsh(M)[-1]), 0.0), 0.0


def _yny(i: Instance) -> Pair:
    N = to_np(derive_theorem1(i.n, i.m, i.p).MN(i.P, i.Am)[1])
    y = i.B @ i.Theta_tilde.T @ i.Phi
    return float((y.T @ N @ y).item()), 0.0


def _mn_sum(i: Instance) -> Pair:
    M, N = derive_theorem1(i.n, i.m, i.p).MN(i.P, i.Am)
    return M + N, i.P @ np.linalg.inv(i.Am)


def _bound38(i: Instance) -> Pair:
    vdot = float(to_np(derive_theorem1(i.n, i.m, i.p).Vdot(*_vdot_args(i), i.Gamma)).item())
    b = paper.bound_38(*_vdot_args(i))
    return max(vdot - b, 0.0), 0.0


def _bound39(i: Instance) -> Pair:
    return paper.bound_38(*_vdot_args(i)), paper.bound_39(*_vdot_args(i))


def _bracket40(i: Instance) -> Pair:
    Theta_dot = to_np(_d(i).law_11(*_law_args(i)))
    lhs = (i.Phi.T @ Theta_dot).T / float((i.Phi.T @ i.Gamma @ i.Phi).item())
    fl = derive_fast_limit(i.n, i.p)
    return lhs, fl.bracket_40(i.e, i.Theta.T @ i.Phi, i.P, i.B, i.Am, i.nu)


def _w_limit_zero(i: Instance) -> Pair:
    fl = derive_fast_limit(i.n, i.p)
    w = fl.w_limit(i.e, i.P, i.B, i.Am, i.nu)
    return fl.bracket_40(i.e, w, i.P, i.B, i.Am, i.nu), np.zeros((i.p, 1))


def _eq41(i: Instance) -> Pair:
    fl = derive_fast_limit(i.n, i.p)
    return (dm(i.B) @ fl.w_limit(i.e, i.P, i.B, i.Am, i.nu),
            paper.fast_limit_41(dm(i.e), dm(i.P), dm(i.Am), i.nu))


def _eq42(i: Instance) -> Pair:
    fl = derive_fast_limit(i.n, i.p)
    return fl.A_f(i.P, i.B, i.Am, i.nu), paper.fast_limit_42(dm(i.P), dm(i.Am), i.nu)


def _thm2_poles(i: Instance) -> Pair:
    A_f = to_np(derive_fast_limit(i.n, i.p).A_f(i.P, i.B, i.Am, 1.0))
    got = np.sort_complex(np.linalg.eigvals(A_f).astype(complex))
    want = np.sort_complex(-np.linalg.eigvals(np.linalg.solve(i.P, i.Q)).astype(complex))
    return np.concatenate([got.real, got.imag]), np.concatenate([want.real, want.imag])


def _rate_loop(i: Instance) -> ReferenceModel:
    return gtm_rate_loop(omega=i.omega, zeta=i.zeta, q=2.0)


def _gains(i: Instance) -> tuple[np.ndarray, np.ndarray]:
    return np.diag(2 * i.zeta * i.omega), np.diag(i.omega**2)


def _eq88(i: Instance) -> Pair:
    rl = _rate_loop(i)
    return derive_ocm(rl.n, 1, rl.p).steady_P(rl.Am, rl.Q), paper.p_88(*_gains(i))


def _eq89(i: Instance) -> Pair:
    return np.linalg.inv(_rate_loop(i).Am), paper.am_inv_89(*_gains(i))


def _eq90(i: Instance) -> Pair:
    rl = _rate_loop(i)
    P = to_np(derive_ocm(rl.n, 1, rl.p).steady_P(rl.Am, rl.Q))
    return rl.B.T @ P @ np.linalg.inv(rl.Am) @ rl.B, paper.btpainvb_90(_gains(i)[1])


def _rate_loop_fast_limit(i: Instance) -> Pair:
    rl = _rate_loop(i)
    P = to_np(derive_ocm(rl.n, 1, rl.p).steady_P(rl.Am, rl.Q))
    A_f = derive_fast_limit(rl.n, rl.p).A_f(P, rl.B, rl.Am, i.nu)
    Kp, Ki = _gains(i)
    k, nu = i.p, i.nu
    closed = np.block([[np.zeros((k, k)), np.eye(k)],
                       [-Ki * (1 + 1 / nu), -Kp - np.linalg.inv(Kp) @ (Ki @ Ki + Ki) / nu]])
    return A_f, closed


def _square(n: int, m: int, p: int) -> bool:
    return n == p


def _non_square(n: int, m: int, p: int) -> bool:
    return n > p


_P1, _T1, _T2, _RL = "proposition1", "theorem1", "theorem2", "rate_loop"
_T1_FORMS = [("vdot31", "(31)", paper.vdot_31, "derived Vdot equals (31) with its first term "
              "corrected to e'(A_m'P + P A_m)e"),
             ("vdot32", "(32)", paper.vdot_32, "derived Vdot equals (32)"),
             ("vdot36", "(36)", paper.vdot_36, "derived Vdot equals (36)"),
             ("vdot37", "(37)", paper.vdot_37, "derived Vdot equals (37)")]

NUMERIC: tuple[Numeric, ...] = (
    Numeric("eq15", _P1, "(15)", "p_dot = -dH/de equals -Q(e - Delta) - A_m' p", _adjoint),
    Numeric("eq16_theta", _P1, "(16)", "dH/dTheta~ equals Phi p' B", _opt_theta),
    Numeric("eq16_w", _P1, "(16)", "dH/d(Theta~' Phi) equals B' p", _opt_w),
    Numeric("eq17", _P1, "(17)", "Theta_dot = -Gamma dH/dTheta equals -Gamma Phi p' B",
             _grad17),
    Numeric("eq18_split", _P1, "(18)", "sweep residual R = E19 e + E20 w + E21 exactly",
             _sweep_split),
    Numeric("eq19", _P1, "(19)", "coefficient of e equals P_dot + P A_m + A_m' P + Q", _eq19),
    Numeric("eq20", _P1, "(20)", "coefficient of Theta' Phi equals S_dot + P B + A_m' S",
             _eq20),
    Numeric("eq21", _P1, "(21)", "remainder equals -(Q Delta - S d(Theta'Phi)/dt + P B "
             "(Theta*' Phi + eps))", _eq21),
    Numeric("eq23_residual", _P1, "(23)", "derived steady P solves P A_m + A_m' P + Q = 0",
             _steady_P_residual),
    Numeric("eq23_scipy", _P1, "(23)", "derived steady P equals SciPy's Lyapunov solution",
             _steady_P_scipy),
    Numeric("eq24", _P1, "(24)", "derived steady S equals -A_m^-T P B", _steady_S),
    Numeric("eq25", _P1, "(25)", "steady adjoint equals P e - nu A_m^-T P B Theta' Phi",
             _adjoint25),
    Numeric("eq11", _P1, "(11)", "(17) with (25) substituted equals law (11) as printed",
             _law11),
    *(Numeric(f"table1_{law.name}", "table1", "Table 1",
              f"{law.name} Function equals its Table 1 row", _table1(law)) for law in TABLE1),
    Numeric("vdot31_as_printed", _T1, "(31)", "derived Vdot equals (31) as printed, "
             "e'(A_m P + P A_m)e", _vdot(paper.vdot_31_as_printed), expect=False,
             when=lambda n, m, p: n > 1),
    *(Numeric(k, _T1, eq, s, _vdot(f)) for k, eq, f, s in _T1_FORMS),
    Numeric("eq33", _T1, "(33)", "M + N equals P A_m^-1", _mn_sum),
    Numeric("eq34", _T1, "(34)", "sym(P A_m^-1) equals -1/2 A_m^-T Q A_m^-1", _m34),
    Numeric("M_negative", _T1, "(34)", "M is negative definite (largest eigenvalue < 0)",
             _m_negative, tol=0.0),
    Numeric("yNy", _T1, "(36)-(37)", "y' N y = 0 for y = B Theta~' Phi", _yny),
    Numeric("eq38", _T1, "(38)", "Vdot <= the bound (38) (instantaneous delta_eps, varphi)",
             _bound38, tol=1e-12),
    Numeric("eq39", _T1, "(39)", "(39) equals (38): completing the squares with (28)-(29)",
             _bound39),
    Numeric("eq40", _T2, "(40)", "Phi' Theta_dot / (Phi' Gamma Phi) of law (11) equals the "
             "bracket of (40)", _bracket40),
    Numeric("w_limit", _T2, "(41)", "the limiting Theta' Phi zeroes the bracket of (40)",
             _w_limit_zero),
    Numeric("eq41", _T2, "(41)", "square B: B Theta' Phi equals (1/nu) P^-1 A_m' P e", _eq41,
             when=_square),
    Numeric("eq42", _T2, "(42)", "square B: A_f equals -P^-1[(1+nu)/(2nu) Q - (1-nu)/(2nu) S]",
             _eq42, when=_square),
    Numeric("thm2_square_B", _T2, "Theorem 2", "square B, nu = 1: eig(A_f) = -lambda(P^-1 Q)",
             _thm2_poles, tol=1e-7, when=_square),
    Numeric("thm2_general_B", _T2, "Theorem 2", "n > p, nu = 1: eig(A_f) = -lambda(P^-1 Q) "
             "(does not carry over)", _thm2_poles, tol=1e-7, expect=False, when=_non_square),
    Numeric("eq88", _RL, "(88)", "rate loop: derived P equals the closed form (88)", _eq88),
    Numeric("eq89", _RL, "(89)", "rate loop: A_m^-1 equals the closed form (89)", _eq89),
    Numeric("eq90", _RL, "(90)", "rate loop: B' P A_m^-1 B equals -K_i^-2", _eq90),
    Numeric("rate_loop_A_f", _RL, "(42)", "rate loop: A_f equals [[0, I], [-(1 + 1/nu) K_i, "
             "-K_p - K_p^-1 (K_i^2 + K_i)/nu]] (this toolkit's closed form)",
             _rate_loop_fast_limit),
)


# --- structural facts ----------------------------------------------------------------------

def _structural(n: int, m: int, p: int) -> list[tuple[str, str, str, str, bool]]:
    d = derive_ocm(n, m, p)
    H_in = d.hamiltonian.sx_in()
    _, Theta_t, Phi, _, _, B, _, _, eps = H_in
    p_dot = d.adjoint(*H_in)
    R_in = d.sweep_residual.sx_in()
    R = d.sweep_residual(*R_in)
    ew = ca.vertcat(R_in[0], R_in[1])
    J = ca.jacobian(R, ew)
    law_in = d.law_11.sx_in()
    law = d.law_11(*law_in)
    t1 = derive_theorem1(n, m, p)
    MN_in = t1.MN.sx_in()
    M, N = t1.MN(*MN_in)
    return [
        ("s_adjoint_indep", _P1, "(15)", "p_dot does not depend on Theta~, Phi, B or eps",
         not ca.depends_on(p_dot, ca.vertcat(ca.vec(Theta_t), Phi, ca.vec(B), eps))),
        ("s_sweep_affine", _P1, "(18)", "the sweep residual is affine in (e, Theta' Phi): its "
         "Jacobian does not depend on them", not ca.depends_on(J, ew)),
        ("s_law_linear_gamma", _P1, "(11)", "law (11) is linear in Gamma (its Jacobian in "
         "Gamma does not depend on Gamma)",
         not ca.depends_on(ca.jacobian(law, law_in[3]), law_in[3])),
        ("s_M_symmetric", _T1, "(34)", "M - M' is structurally zero",
         bool(ca.simplify(M - M.T).is_zero())),
        ("s_N_skew", _T1, "(35)", "N + N' is structurally zero",
         bool(ca.simplify(N + N.T).is_zero())),
    ]


def run_checks(
    dims: Iterable[tuple[int, int, int]] = DEFAULT_DIMS, instances: int = 8, seed: int = 20100802,
    perturb_ulps: int = 0,
) -> list[CheckResult]:
    """Run every structural and numeric check.

    Parameters
    ----------
    dims : iterable of (n, m, p)
        Dimensions to check on.
    instances : int
        Random instances per dimension.
    seed : int
        Seed of the random instances (fixed: the derivation documents are reproducible).
    perturb_ulps : int
        Move every entry of every instance this many units in the last place
        (:func:`oc_mod.symbolic.instances.nudged`): round-off as another machine's, to show
        that the documents do not depend on it.

    Returns
    -------
    list of CheckResult
        Structural checks first, then numeric ones, in document order.

    Notes
    -----
    The checks are a pure function of the arguments, so the results are kept per process
    (``derive --check`` and ``reproduce`` in one test session compute them once).
    """
    shapes = tuple((int(n), int(m), int(p)) for n, m, p in dims)
    return list(_run_checks(shapes, instances, seed, perturb_ulps))


@cached
def _run_checks(dims: tuple[tuple[int, int, int], ...], instances: int, seed: int,
                perturb_ulps: int) -> tuple[CheckResult, ...]:
    rng = np.random.default_rng(seed)
    by_dims = {d: [nudged(random_instance(rng, *d), perturb_ulps) for _ in range(instances)]
               for d in dims}
    results: list[CheckResult] = []
    structural: dict[str, list] = {}
    for d in dims:
        for key, group, eq, statement, ok in _structural(*d) + theory_structural(*d):
            structural.setdefault(key, [group, eq, statement, True, []])
            structural[key][3] = structural[key][3] and ok
            structural[key][4].append(d)
    for key, (group, eq, statement, ok, ds) in structural.items():
        results.append(CheckResult(key, group, eq, statement, "structural", 0.0 if ok else 1.0,
                                   0.0, True, 0, tuple(ds)))

    for chk in NUMERIC + THEORY_CHECKS:
        used = [d for d in dims if chk.when(*d)]
        residuals = [rel(*chk.evaluate(inst)) for d in used for inst in by_dims[d]]
        if not residuals:
            continue
        agg = max(residuals) if chk.expect or chk.any_fails else min(residuals)
        failing = sum(r > chk.tol for r in residuals) if chk.any_fails else None
        results.append(CheckResult(chk.key, chk.group, chk.equation, chk.statement, "numeric",
                                   agg, chk.tol, chk.expect, len(residuals), tuple(used),
                                   failing, chk.shown))
    return tuple(results)
