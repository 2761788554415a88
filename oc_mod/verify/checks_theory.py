"""Checks of the rest of Section II: (21)-(22), (26)-(29), (38), Lemmas 1-2, Theorem 3 and
the OCM equilibrium, on the Functions of :mod:`oc_mod.symbolic.bounds`,
:mod:`oc_mod.symbolic.theorem3` and :mod:`oc_mod.symbolic.lemmas`.

Each instance of :mod:`oc_mod.symbolic.instances` is extended here by a few more random
quantities (``dPhi/dx``, ``x_m_dot``, ``Phi_dot``, ``gamma``, positive ``varphi``, ``beta``,
``delta_eps``), drawn from a generator seeded by the instance itself so that the existing
instances, and the residuals of the other documents, do not change.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from oc_mod._np import to_np
from oc_mod.symbolic import paper
from oc_mod.symbolic.bounds import derive_bounds
from oc_mod.symbolic.fast_adaptation import derive_fast_limit
from oc_mod.symbolic.instances import Instance
from oc_mod.symbolic.theorem3 import derive_theorem3
from oc_mod.verify._checktypes import Numeric, Pair, dm
from oc_mod.verify._theory_extra import constant, excess, norm, state_of, w_star
from oc_mod.verify.checks_effectiveness import EFFECTIVENESS_CHECKS
from oc_mod.verify.checks_lemmas import (
    eq47,
    eq48,
    eq48_bound,
    eq56,
    eq60,
    eq61,
    eq62,
    eq63,
    eq65,
    eq65_limit,
    eq66,
    eq66_corrected,
    eq66_printed,
    eq67,
    eq68,
    eq68_steady,
    eq69,
    eq69_direction,
    eq69_step,
    eq70,
    eq_closed,
    eq_fast_limit,
    eq_zeroes,
    lemma2_counterexamples,
)

__all__ = ["THEORY_CHECKS", "theory_structural"]

_P1, _T1, _T2, _L, _T3 = "proposition1", "theorem1", "theorem2", "lemmas", "theorem3"


def _eq21_delta(i: Instance) -> Pair:
    args = (w_star(i), i.eps, i.w_dot, i.P, i.B, i.Am, i.Q)
    return derive_bounds(i.n, i.m, i.p).terminal_error_21(*args), \
        paper.terminal_error_21(*map(dm, args))


def _eq26(i: Instance) -> Pair:
    b = derive_bounds(i.n, i.m, i.p)
    Delta = b.terminal_error_21(w_star(i), i.eps, i.w_dot, i.P, i.B, i.Am, i.Q)
    c = constant(i, 1.0)
    bound = float(b.bound_26(c["lambda_max_P"], c["norm_B"], c["lambda_min_Q"],
                             norm(w_star(i)), norm(i.eps), norm(i.w_dot),
                             c["sigma_min_Am"]))
    return excess(norm(Delta), bound)


def _rate_args(i: Instance) -> tuple:
    x = state_of(i)
    return (i.e, i.Theta, i.Theta_star, i.Phi, x.J, x.xm_dot, i.eps, i.Gamma, i.P, i.B, i.Am,
            i.nu)


def _eq22(form: Callable[..., Any]) -> Callable[[Instance], Pair]:
    def ev(i: Instance) -> Pair:
        args = _rate_args(i)
        return derive_bounds(i.n, i.m, i.p).w_rate_22(*args), form(*map(dm, args))
    return ev


# --- Theorem 1: (27)-(29), (38)-(39) ---------------------------------------------------------

def _v_args(i: Instance) -> tuple:
    c = constant(i)
    return (norm(i.e), norm(i.Theta_tilde.T @ i.Phi), norm(i.eps), norm(w_star(i)),
            c["lambda_min_Q"], c["lambda_max_P"], c["norm_B"], c["c2"], c["sigma_BPAinvB"], i.nu)


def _eq38_fn(i: Instance) -> Pair:
    args = (i.e, i.Theta_tilde, i.Theta_star, i.Phi, i.eps, i.Am, i.B, i.P, i.nu)
    return derive_bounds(i.n, i.m, i.p).vdot_bound_38(*_v_args(i)), paper.bound_38(*args)


def _eq39_fn(i: Instance) -> Pair:
    b = derive_bounds(i.n, i.m, i.p)
    return b.vdot_bound_39(*_v_args(i)), b.vdot_bound_38(*_v_args(i))


def _W_parts(i: Instance) -> tuple:
    b = derive_bounds(i.n, i.m, i.p)
    c = constant(i)
    d1 = float(b.Delta_1_28(c["lambda_max_P"], c["norm_B"], norm(i.eps), c["lambda_min_Q"]))
    d2 = float(b.Delta_2_29(c["sigma_BPAinvB"], norm(w_star(i)), c["c2"]))
    e_W, w_W = (float(v) for v in b.radii_W(c["lambda_min_Q"], c["c2"], i.nu, d1, d2))
    return b, c, d1, d2, e_W, w_W


def _radii(i: Instance) -> Pair:
    b, c, d1, d2, e_W, w_W = _W_parts(i)
    lq, k2, nu = c["lambda_min_Q"], c["c2"], i.nu
    # W = 0 on the boundary, relative to the size of its terms
    scale = [lq * e_W**2 + nu * k2 * d2**2, lq * d1**2 + nu * k2 * w_W**2]
    W = [float(b.W_27(e_W, d2, lq, k2, nu, d1, d2)), float(b.W_27(d1, w_W, lq, k2, nu, d1, d2))]
    return np.add(W, scale), scale


def _outside_eW(i: Instance) -> Pair:
    b, c, _, d2, e_W, _ = _W_parts(i)
    rng = np.random.default_rng((i.key, 1))
    ne = e_W * (1.0 + 1e-9 + rng.uniform(0, 2, 32))
    nw = rng.uniform(0, 4, 32) * (d2 + 1.0)
    v = [float(b.vdot_bound_39(a, w, norm(i.eps), norm(w_star(i)), c["lambda_min_Q"],
                               c["lambda_max_P"], c["norm_B"], c["c2"], c["sigma_BPAinvB"], i.nu))
         for a, w in zip(ne, nw, strict=True)]
    return excess(max(v), 0.0)


def _eq38_transpose(i: Instance) -> Pair:
    return norm(paper.theta_star_phi_38_as_printed(i.Theta_star, i.Phi)), norm(w_star(i))


# --- Theorem 2 with the uncertainty in the loop --------------------------------------------

def _A_f_with_f(i: Instance) -> Pair:
    fl = derive_fast_limit(i.n, i.p)
    F = state_of(i).F
    return fl.A_f_with_f(i.P, i.B, i.Am, i.nu, F), to_np(fl.A_f(i.P, i.B, i.Am, i.nu)) + i.B @ F


def _A_f_scalar(i: Instance) -> Pair:
    F = state_of(i).F
    got = derive_fast_limit(1, 1).A_f_with_f(i.P, i.B, i.Am, i.nu, F)
    return got, i.Am * (1 + 1 / i.nu) + i.B * F


def _W_L(i: Instance) -> Pair:
    fl = derive_fast_limit(i.n, i.p)
    return fl.w_limit(i.e, i.P, i.B, i.Am, i.nu), to_np(fl.W_L(i.P, i.B, i.Am, i.nu)) @ i.e


# --- Lemmas 1-2 ------------------------------------------------------------------------------

def _p1(n: int, m: int, p: int) -> bool:
    return p == 1


THEORY_CHECKS: tuple[Numeric, ...] = (
    Numeric("eq21_delta", _P1, "(21)", "Delta solved from the derived (21) with S of (24) "
            "equals Q^-1 (S w_dot - P B (Theta*' Phi + eps))", _eq21_delta),
    Numeric("eq26", _P1, "(26)", "||Delta|| <= (26) (instantaneous varphi, delta_eps, sigma_t)",
            _eq26, tol=1e-12),
    Numeric("eq22_as_printed", _P1, "(22)", "d(Theta' Phi)/dt along (10), (11) equals (22) as "
            "printed, x_dot = x_m_dot - B (Theta~' Phi - eps)", _eq22(paper.w_rate_22_as_printed),
            expect=False),
    Numeric("eq22", _P1, "(22)", "d(Theta' Phi)/dt equals (22) with x_dot = x_m_dot - A_m e - "
            "B (Theta~' Phi - eps)", _eq22(paper.w_rate_22)),
    Numeric("eq38_fn", _T1, "(38)", "the bound Function (38) equals the printed (38) with the "
            "transpose", _eq38_fn),
    Numeric("eq39_fn", _T1, "(39)", "the bound Function (39) (= -W of (27)) equals (38)",
            _eq39_fn),
    Numeric("eq38_transpose", _T1, "(38)", "m = p: ||Theta* Phi|| as printed equals "
            "||Theta*' Phi|| (does not)", _eq38_transpose, expect=False,
            when=lambda n, m, p: m == p > 1),
    Numeric("W_radii", _T1, "(27)", "e_W and w_W lie on the boundary of W: W(e_W, Delta_2) = "
            "W(Delta_1, w_W) = 0", _radii),
    Numeric("W_outside", _T1, "(39)", "the bound (39) on V_dot is <= 0 wherever |e| > e_W",
            _outside_eW, tol=0.0),
    Numeric("A_f_with_f", _T2, "(42)", "with Theta*' Phi(x) + eps(x) ~ F x in the loop, the "
            "limit's error matrix equals A_f + B F", _A_f_with_f),
    Numeric("A_f_with_f_scalar", _T2, "(42)", "n = p = 1: it equals a_m (1 + 1/nu) + b F",
            _A_f_scalar, when=lambda n, m, p: n == 1),
    Numeric("W_L", _T2, "(41)", "the limiting Theta' Phi is W_L e", _W_L),
    Numeric("eq47", _L, "(47)", "V_dot along (43) equals -2 Phi' Gamma Phi V", eq47),
    Numeric("eq56", _L, "(56)", "(dV/dy) / V equals 2 / y", eq56),
    Numeric("eq48", _L, "(48)", "V(T0) of (43), integrated (SciPy), equals V(0) exp(-2 int "
            "Phi' Gamma Phi)", eq48, tol=1e-8),
    Numeric("eq48_bound", _L, "(48)-(50)", "V(T0) <= V(0) e^{-2 gamma T0}, gamma the window "
            "mean (44)", eq48_bound, tol=1e-12),
    Numeric("eq60", _L, "(60)", "y of (58), integrated, equals (60) (constant g)", eq60,
            tol=1e-8),
    Numeric("eq61", _L, "(61)", "z of (59), integrated, equals e^{At} y0 - alpha (e^{At} - I) "
            "|A^-1 c| (61)", eq61, tol=1e-8),
    Numeric("eq62", _L, "(62)", "int_0^t e^{A (t - tau)} A d tau = e^{A t} - I", eq62,
            tol=1e-8),
    Numeric("eq63_scalar", _L, "(63)", "n = 1: y <= z (alpha = 1, g = c sin t)", eq63, tol=1e-8,
            when=lambda n, m, p: n == 1),
    Numeric("eq63_matrix", _L, "(63)", "n > 1: y <= z element-wise (refuted by a "
            "counterexample)", eq63, tol=1e-8, expect=False, any_fails=True,
            when=lambda n, m, p: n > 1),
    Numeric("eq66", _T3, "(66)", "the law's rate with Phi' Gamma Phi = gamma, Theta*' Phi = "
            "-varphi, Theta~' Phi_dot = -beta equals (66)", eq66),
    Numeric("eq66_printed", _T3, "(66)", "p = 1: the law's rate <= (66) as printed (-beta) at "
            "Theta*' Phi = 0 (does not)", eq66_printed, tol=0.0, expect=False, when=_p1),
    Numeric("eq66_corrected", _T3, "(66)", "p = 1: the law's rate <= (66) with +beta, "
            "varphi = |Theta*' Phi|, beta = |Theta~' Phi_dot|, gamma = Phi' Gamma Phi",
            eq66_corrected, tol=1e-12, when=_p1, shown_bound=5e-13),
    Numeric("eq67", _T3, "(67)", "(10) equals A_m (e - A_m^-1 B eps) + B Theta~' Phi", eq67),
    Numeric("eq68", _T3, "(68)", "e_ddot of the comparison system (CasADi) satisfies (68)",
            eq68),
    Numeric("eq68_steady", _T3, "(68)", "the comparison system's steady state zeroes (68)'s "
            "steady form (every B)", eq68_steady, tol=1e-7,  # K' + nu K can be ill-conditioned
            shown_bound=3e-8),
    Numeric("eq69_square", _T3, "(69)", "n = p: the comparison's steady state satisfies (69)",
            eq69, tol=1e-7, when=lambda n, m, p: n == p, shown_bound=3e-8),
    Numeric("eq69_step", _T3, "(68)-(69)", "n = p: (69)'s left side is (68)'s steady one "
            "times X = A_m' (gamma B B')^-1 (a_m / (gamma b^2) at n = 1)", eq69_step,
            when=lambda n, m, p: n == p),
    Numeric("eq69_direction", _T3, "(68)-(69)", "n = p: X has no negative entry, so (68)'s "
            "<= carries over to (69) (it does not: a_m / (gamma b^2) < 0 reverses it; (69) "
            "holds read as an equality)", eq69_direction, expect=False,
            when=lambda n, m, p: n == p),
    Numeric("eq69_general", _T3, "(69)", "n > p: the comparison's steady state satisfies (69) "
            "(does not: cancelling B B')", eq69, expect=False, when=lambda n, m, p: n > p),
    Numeric("eq65", _T3, "(65)", "n = p: ||e|| of (69) <= (65)", eq65, tol=1e-12,
            when=lambda n, m, p: n == p),
    Numeric("eq65_limit", _T3, "(65)", "the Gamma -> inf form equals (65) at gamma = 1e12 x",
            eq65_limit, tol=1e-9, shown_bound=3e-10),  # truncation at 1e12, not round-off
    Numeric("eq70", _T3, "(70)", "n = p: ||Theta~' Phi|| of the comparison's steady state <= "
            "(70)", eq70, tol=1e-12, when=lambda n, m, p: n == p),
    Numeric("ocm_equilibrium", _T3, "(10), (11)", "the OCM equilibrium zeroes law (11) and (10)",
            eq_zeroes, shown_bound=1e-10),
    Numeric("ocm_equilibrium_p1", _T3, "(10), (11)", "p = 1: Theta' Phi = (Theta*' Phi + eps) / "
            "(1 + nu), e = nu / (1 + nu) A_m^-1 B (Theta*' Phi + eps)", eq_closed, when=_p1),
    Numeric("ocm_equilibrium_general", _T3, "(10), (11)", "p > 1: the same closed form (does "
            "not carry over: K = B' A_m^-T P B is not symmetric)", eq_closed, expect=False,
            when=lambda n, m, p: p > 1),
    Numeric("ocm_equilibrium_fast", _T3, "(41)", "the OCM equilibrium is the fast limit's: "
            "(e, Theta' Phi) zeroes the bracket of (40), whose root is w_limit(e)",
            eq_fast_limit),
    *EFFECTIVENESS_CHECKS,
)


def theory_structural(n: int, m: int, p: int) -> list[tuple[str, str, str, str, bool]]:
    """Structural facts of Theorem 3 (CasADi), and at ``n = 2`` the fixed counterexamples
    to Lemma 2, as ``(key, group, eq., statement, ok)``.

    Parameters
    ----------
    n, m, p : int
        Dimensions.

    Returns
    -------
    list of tuple
    """
    t3 = derive_theorem3(n, m, p)
    a = t3.comparison.sx_in()
    f = ca.vertcat(*t3.comparison(*a))
    z = ca.vertcat(a[0], a[1])
    return [
        ("s_comparison_affine", _T3, "(66)-(67)", "the comparison system is affine in (e, "
         "Theta~' Phi): its Jacobian does not depend on them",
         not ca.depends_on(ca.jacobian(f, z), z)),
        *(lemma2_counterexamples() if n == 2 else ()),  # fixed instances, not dimensions
    ]
