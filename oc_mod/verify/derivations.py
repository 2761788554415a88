"""The derivation documents of ``derivations/``, generated from the symbolic layer.

``oc-mod derive`` writes one Markdown file per part of the paper: each step with its
equation number, the expression CasADi derived (printed for small dimensions, in the
paper's component names), and the measured residual of every check of that step
(:mod:`oc_mod.verify.checks`). ``oc-mod derive --check`` regenerates into a temporary
folder and compares. No printed digit depends on the machine's round-off: an identity that
holds prints the fixed bound of its check (not the measured residual), an eigenvalue part
below the last digit shown prints as 0. The comparison is by number where round-off can
enter: a stated bound must still hold, any other number agree within one unit of its last
printed digit, the text between them exactly; every identity must still pass.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from oc_mod.analysis.fast_adaptation import analyze
from oc_mod.analysis.fast_limit_loop import fast_limit_closed_loop
from oc_mod.models.reference import gtm_rate_loop
from oc_mod.models.theorem_loops import theorem_loops
from oc_mod.symbolic import derive_fast_limit, derive_ocm, derive_theorem1, law_function
from oc_mod.symbolic.bounds import derive_bounds
from oc_mod.symbolic.effectiveness import derive_effectiveness
from oc_mod.symbolic.lemmas import derive_lemmas
from oc_mod.symbolic.theorem3 import derive_theorem3
from oc_mod.verify._markdown import (
    HEADER,
    NOTE,
    Step,
    step_md,
)
from oc_mod.verify.checks import TABLE1, CheckResult, run_checks
from oc_mod.verify.numeric_pages import proposition1_numerically

__all__ = ["render_documents", "write_documents"]

def _proposition1() -> list[Step]:
    d2, d1 = derive_ocm(2, 1, 1), derive_ocm(1, 1, 1)
    b1 = derive_bounds(1, 1, 1)
    return [
        Step("Eq. (13): cost", "`J = 1/2 ∫ (e - Δ)' Q (e - Δ) dt`, subject to the error dynamics "
              "(10) `e_dot = A_m e + B (Θ~' Φ - ε)`. Typed: this is the problem statement.",
              (("n=2", d2.cost, 0),), ()),
        Step("Eq. (14): Hamiltonian", "`H = 1/2 (e - Δ)' Q (e - Δ) + p' (A_m e + B Θ~' Φ - B ε)`, "
              "built from (13) and (10).", (("n=2, m=p=1", d2.hamiltonian, 0),), ()),
        Step("Eq. (15): adjoint equation", "`p_dot = -∇_e H' = -Q (e - Δ) - A_m' p`, obtained by "
              "`casadi.gradient(H, e)`.", (("n=2, m=p=1", d2.adjoint, 0),),
              ("s_adjoint_indep", "eq15")),
        Step("Eq. (16): optimality condition", "`∇_Θ~' H = Φ ∇_{Θ~'Φ} H = Φ p' B`, by "
              "`casadi.gradient` with respect to `Θ~` and to the adaptive signal.",
              (("n=2, m=p=1", d2.optimality, "dH_dTheta"),), ("eq16_theta", "eq16_w")),
        Step("Eq. (17): gradient law", "`Θ_dot = -Γ ∇_Θ' H = -Γ Φ p' B` (`Θ*` constant).",
              (("n=2, m=p=1", d2.gradient_law, 0),), ("eq17",)),
        Step("Eq. (18): sweep", "The ansatz `p = P e + S Θ' Φ` substituted into (15), with "
              "`e_dot` from (10), written as `R = lhs - rhs` in `e`, `w = Θ' Φ`, `w_star = Θ*' Φ`, "
              "`w_dot = d(Θ' Φ)/dt`.", (("n=2, m=p=1", d2.sweep_residual, 0),),
              ("s_sweep_affine", "eq18_split")),
        Step("Eqs. (19)-(21): split of the sweep", "CasADi splits `R = E19 e + E20 w + E21`: "
              "`E19 = ∂R/∂e` gives (19) `P_dot + P A_m + A_m' P + Q = 0`, `E20 = ∂R/∂w` gives (20) "
              "`S_dot + P B + A_m' S = 0`, the remainder gives (21) "
              "`Q Δ - S d(Θ'Φ)/dt + P B (Θ*' Φ + ε) = 0` (the derived remainder is its negative).",
              (("n=2, m=p=1", d2.eq19, 0), ("n=2, m=p=1", d2.eq20, 0),
               ("n=2, m=p=1", d2.eq21, 0)), ("eq19", "eq20", "eq21")),
        Step("Eqs. (23)-(24): steady states", "With `P_dot = 0` and `S_dot = 0`, (19) and (20) "
              "are linear in `P` and `S`; CasADi solves them from their own Jacobians (a Kronecker "
              "system). (23): `P A_m + A_m' P = -Q`; (24): `S = -A_m^-T P B`.",
              (("n=1", d1.steady_P, 0), ("n=1", d1.steady_S, 0)),
              ("eq23_residual", "eq23_scipy", "eq24")),
        Step("Eq. (25): steady adjoint", "`p = P e - ν A_m^-T P B Θ' Φ`: (24) in the sweep, with "
              "the weight `ν` on its second term.", (("n=1", d1.adjoint_25, 0),), ("eq25",)),
        Step("Eq. (11): the optimal control modification", "(17) evaluated at (25) "
              "(`casadi.substitute`): `Θ_dot = -Γ Φ (e' P - ν Φ' Θ B' P A_m^-1) B`. The paper "
              "says it follows 'from Eqs. (75) and (25)'; it is (17) and (25).",
              (("n=1", d1.law_11, 0),), ("s_law_linear_gamma", "eq11")),
        Step("Eqs. (21)-(22): the terminal error and the rate of Θ'Φ", "With the steady `S` of "
              "(24) (and `ν = 1`), the derived remainder (21) is solved for the terminal error: "
              "`Δ = Q^-1 (S d(Θ'Φ)/dt - P B (Θ*' Φ + ε))` (`terminal_error_21`).\n\n"
              "`d(Θ'Φ)/dt = Θ_dot' Φ + Θ' (∂Φ/∂x) x_dot` along (10) and (11) (`w_rate_22`). "
              "Its first term is `-B' p Φ' Γ Φ`, as (22) prints. **Slip found.** With "
              "`e = x_m - x`, `x_dot = x_m_dot - e_dot = x_m_dot - A_m e - B (Θ~' Φ - ε)`: (22) "
              "drops `-A_m e` (row 'as printed'). The bound `σ_t` that follows replaces `∂Φ/∂x` "
              "by `L 𝒥` and `x_m_dot` by `-A_m^-1 B_m r_dot` (its quasi-steady value), which "
              "are estimates, not algebra; the toolkit measures `σ_t = sup |d(Θ'Φ)/dt|` along "
              "the run.", (("n=1", b1.terminal_error_21, 0),),
              ("eq21_delta", "eq22_as_printed", "eq22")),
        Step("Eq. (26): the bound on Δ", "`||Δ|| <= λ_max(P) ||B|| / λ_min(Q) [φ + δ_ε + σ_t / "
              "σ_min(A_m)]` follows from the solved (21) by `||Q^-1|| = 1/λ_min(Q)`, `||P B|| <= "
              "λ_max(P) ||B||` and `||A_m^-T|| = 1/σ_min(A_m)`: checked as an inequality on "
              "random instances with the instantaneous `φ = ||Θ*' Φ||`, `δ_ε = ||ε||`, `σ_t = "
              "||d(Θ'Φ)/dt||` (`bound_26`, a Function of the constants).",
              (("constants", b1.bound_26, 0),), ("eq26",)),
    ]


def _table1() -> list[Step]:
    steps = []
    for law in TABLE1:  # each law's row as its own module states it
        f = law_function(law, 1, 1, 1)
        steps.append(Step(f"Table 1: `{law.name}`", law.equation, (("n=m=p=1", f, 0),),
                           (f"table1_{law.name}",)))
    return steps


def _theorem1() -> list[Step]:
    b1 = derive_bounds(1, 1, 1)
    t1 = derive_theorem1(1, 1, 1)
    t2 = derive_theorem1(2, 1, 1)
    eff = derive_effectiveness(1, 1, 1)
    return [
        Step("Eq. (30): Lyapunov function", "`V = e' P e + trace(Θ~' Γ^-1 Θ~)`.",
              (("n=2, m=p=1", t2.V, 0),), ()),
        Step("Eq. (31)-(37): its derivative", "`V_dot` is CasADi's directional derivative "
              "(`casadi.jtimes`) of `V` along (10) and law (11), with `Θ = Θ~ + Θ*`. It is "
              "compared with each hand-reduced form of the paper, in `P`, `A_m`, `B` and "
              "`Q = -(P A_m + A_m' P)`.\n\n**Slip found.** Eq. (31) prints its first term as "
              "`e' (A_m P + P A_m) e`; the derivative of `e' P e` gives `e' (A_m' P + P A_m) e`. "
              "The printed form differs from the derived `V_dot` on every instance with `n > 1` "
              "(row 'as printed' below); with the transpose restored it agrees, and (32)-(37) "
              "are correct.", (("n=m=p=1", t1.Vdot, 0),),
              ("vdot31_as_printed", "vdot31", "vdot32", "vdot36", "vdot37")),
        Step("Eqs. (33)-(35): decomposition of P A_m^-1", "`M = 1/2 (A_m^-T P + P A_m^-1) = "
              "-1/2 A_m^-T Q A_m^-1 < 0` and `N = 1/2 (P A_m^-1 - A_m^-T P)`; `y' N y = 0`.",
              (("n=2", t2.MN, "M"), ("n=2", t2.MN, "N")),
              ("s_M_symmetric", "s_N_skew", "eq33", "eq34", "M_negative", "yNy")),
        Step("Eqs. (38)-(39): the bound", "(38) bounds (37) term by term with "
              "`δ_ε = ||ε||`, `φ = ||Θ*' Φ||` taken at the instant; (39) completes the squares "
              "with `Δ_1` (28) and `Δ_2` (29). Both are Functions of the norms and the structural "
              "constants (`vdot_bound_38`, `vdot_bound_39`; the constants, eigenvalues and "
              "singular values, come from `oc_mod.symbolic.bounds.structural_constants`).\n\n"
              "**Slip found.** (38) prints `||Θ* Φ||`; the term of (37) is `Φ' Θ* B' P A_m^-1 B "
              "Θ~' Φ`, so the norm is `||Θ*' Φ||`. `Θ* Φ` is not even defined unless `m = p`, "
              "and then it is another number (row 'does not').",
              (("constants", b1.vdot_bound_39, 0),),
              ("eq38", "eq39", "eq38_fn", "eq39_fn", "eq38_transpose")),
        Step("Eqs. (27)-(29): the set W", "`W = {λ_min(Q) [(|e| - Δ_1)^2 - Δ_1^2] + ν c_2 "
              "[(|Θ~'Φ| - Δ_2)^2 - Δ_2^2] <= 0}`, `c_2 = λ_min(B' A_m^-T Q A_m^-1 B)`, so that "
              "(39) reads `V_dot <= -W`. CasADi finds the extreme points: the bracket in `|Θ~'Φ|` "
              "is smallest at `Δ_2` (the root of its derivative), so the largest `|e|` in `W` is "
              "the larger root `e_W = Δ_1 + sqrt(Δ_1^2 + ν c_2 Δ_2^2 / λ_min(Q))` of the "
              "quadratic left (and `w_W` likewise). What the argument proves is exactly: `V` "
              "decreases wherever `|e| > e_W`. `W` constrains only `|e|` and `|Θ~'Φ|`; the "
              "weight error orthogonal to `Φ` is free, so `W` is not compact in `(e, Θ~)` as the "
              "theorem says, and 'trajectories approach W' is not implied.",
              (("constants", b1.radii_W, "e_W"),), ("W_radii", "W_outside")),
        Step("Unknown control effectiveness (toolkit extension, not in the paper)",
              "The plant `x' = A x + B Λ (u + f(x))`, `Λ` diagonal, positive and unknown: the "
              "law keeps the designer's `B`, (10) becomes `e_dot = A_m e + B Λ (Θ~' Φ - ε)` and "
              "(30) `V = e' P e + trace(Θ~' Γ^-1 Θ~ Λ)`. CasADi's `V_dot` along them and (11) "
              "loses its cross term for any such `Λ` (only `sign(Λ) = I` is used): MRAC keeps "
              "`V_dot = -e' Q e - 2 e' P B Λ ε`, and the σ- and ε1-modifications add "
              "`-2 c trace(Θ~' Θ Λ)` (`c = σ` or `μ ||e' P B||`), negative in `Θ~` as without "
              "`Λ`. The OCM term becomes `2 ν w' (B' P A_m^-1 B Λ) "
              "w~`: its sign needs `sym(B' P A_m^-1 B Λ) < 0` where the paper uses `M < 0` "
              "(34). That holds for `Λ = λ I` (the argument with its constants scaled by `λ`) "
              "and is refuted for a general diagonal `Λ` when `p >= 2` (row 'refuted'): there "
              "Theorem 1 does not carry over, and a loop with such a `Λ` is a case for "
              "simulation, not for the bound.", (("n=m=p=1", eff.Vdot_reduced, 0),),
              ("lambda_vdot", "lambda_vdot_mrac", "lambda_vdot_damped", "lambda_scalar_sign",
               "lambda_diagonal_sign")),
    ]


def _fmt_eigs(z: np.ndarray) -> str:
    def part(x: float) -> str:
        return "0" if abs(x) < 5e-5 else f"{x:.4f}"  # below the last digit shown: round-off

    def one(v: complex) -> str:
        if abs(v.imag) < 5e-5:
            return part(v.real)
        return f"{part(v.real)}{v.imag:+.4f}j"
    return ", ".join(one(complex(v)) for v in z)


def _theorem2() -> list[Step]:
    f1, f2 = derive_fast_limit(1, 1), derive_fast_limit(2, 1)
    gtm1, gtm01 = analyze(gtm_rate_loop(), nu=1.0), analyze(gtm_rate_loop(), nu=0.1)
    gtm_text = (
        "For the GTM rate loop (86)-(87) (Section IV frequencies and damping, `Q = 2 I`, "
        "n = 6, p = 3), measured by `oc-mod analyze`:\n\n"
        f"- `ν = 1`: eig(A_f) = {_fmt_eigs(gtm1.theorem2_eigenvalues_nu1)}\n"
        f"- Theorem 2's poles `-λ(P^-1 Q)` = {_fmt_eigs(gtm1.theorem2_poles)}\n"
        f"- `ν = 0.1`: eig(A_f) = {_fmt_eigs(gtm01.fast_limit_eigenvalues)}\n\n"
        f"So on the GTM loop the limit's poles are all real and negative at `ν = 1` "
        f"({'yes' if gtm1.theorem2_real_negative else 'no'}), as Theorem 2 states for the error "
        "dynamics (42), with `Θ*' Φ` as an input (with it in the loop, see the last section), "
        "but they are "
        f"{'' if gtm1.theorem2_holds else 'not '}`-λ(P^-1 Q)`. `H(s) = (sI + P^-1 Q)^-1` is "
        f"{'' if gtm1.spr else 'not '}strictly positive real (smallest eigenvalue of "
        f"`P^-1 Q + Q P^-1`: {gtm1.spr_margin:.4f}); by the KYP lemma that test is exact, and it "
        "can fail for a general `Q` (it always holds for `Q = q I`)."
    )
    loops = _loops_text()
    return [
        Step("Eq. (40): law (11) divided by Φ'ΓΦ", "`Φ' Θ_dot / (Φ' Γ Φ) = -(e' P - ν Φ' Θ B' P "
              "A_m^-1) B`, a p-vector in `e` and `w = Θ' Φ`, taken from law (11).",
              (("n=2, p=1", f2.bracket_40, 0),), ("eq40",)),
        Step("Eq. (41) for a general B", "As `Φ' Γ Φ -> ∞` the bracket of (40) tends to zero: "
              "`B' P e = ν B' A_m^-T P B w`. The paper divides by `B` (square only). For a "
              "full-column-rank `B` the p x p matrix `B' A_m^-T P B` has the negative-definite "
              "symmetric part `B' M B` (34), so `w = (1/ν) (B' A_m^-T P B)^-1 B' P e`; CasADi "
              "solves the derived bracket for `w`. For square `B` this is (41).",
              (("n=1, p=1", f1.w_limit, 0),), ("w_limit", "eq41")),
        Step("Eq. (42): the limiting closed loop", "`A_f = ∂ e_dot / ∂e` of (10) with the "
              "limiting `w`: `A_f = A_m + (1/ν) B (B' A_m^-T P B)^-1 B' P`. For square `B` it "
              "equals (42), `-P^-1 [((1+ν)/(2ν)) Q - ((1-ν)/(2ν)) S]`, `S = A_m' P - P A_m`.",
              (("n=2, p=1", f2.A_f, 0),), ("eq42",)),
        Step("Theorem 2: the poles at ν = 1", "For square `B`, `A_f(1) = -P^-1 Q`, whose "
              "eigenvalues are real and negative. For `n > p` (the GTM loop has n = 6, p = 3) the "
              "identity does not carry over: on every random instance the eigenvalues of "
              "`A_f(1)` differ from `-λ(P^-1 Q)` (row 'does not carry over').\n\n" + gtm_text,
              (), ("thm2_square_B", "thm2_general_B")),
        Step("Theorem 2 with the uncertainty in the loop", "Everything above is the error "
              "dynamics with `Θ*' Φ + ε` as an input: the poles are those of the *error model* "
              "(42), which is what Theorem 2 states. `Θ*' Φ(x) + ε(x)` depends on `x = x_m - e`, "
              "so it feeds back. Linearised as `F x` (`F` its Jacobian), the limit's error matrix "
              "becomes `A_f + B F` (`A_f_with_f`); for the scalar plant it is `a_m (1 + 1/ν) + "
              "b θ*`, which is 0 for `a_m = -1`, `b = 1`, `θ* = 2`, `ν = 1`: the loop does not "
              "settle although (42) is stable. The whole loop (plant with its true `f`, "
              "actuators, controller with the limiting adaptive signal, reference model) is "
              "linearised at its equilibrium under a zero command by "
              "`oc_mod.analysis.fast_limit_loop` (`oc-mod theorems`, rows '2: fast-limit closed "
              "loop ...'):\n\n" + loops, (("n=m=p=1", derive_fast_limit(1, 1).A_f_with_f, 0),),
              ("A_f_with_f", "A_f_with_f_scalar", "W_L")),
    ]


def _loops_text() -> str:

    lines = ["| loop | ν | rightmost eigenvalues of the whole loop as Γ -> ∞ | stable |",
             "|---|---|---|---|"]
    for name, loop in theorem_loops().items():
        for nu in (0.1, 1.0):
            lim = fast_limit_closed_loop(loop, nu)
            lines.append(f"| {name} | {nu:g} | {lim.describe(3)} | "
                         f"{'yes' if lim.stable else '**no**'} |")
    return "\n".join(lines) + (
        "\n\nThe GTM's whole loop is not stable at either weight: at `ν = 1` a real mode at "
        "about +0.019 /s, at `ν = 0.1` a slow oscillatory one (period about 20 min), and at "
        "both two neutral modes (mainly bank angle, and altitude with the aileron that holds "
        "it): the rate loop regulates rates, not attitude or altitude. Without adaptation the "
        "loop has a mode at +0.031 /s. These modes lie outside the error model that Theorem 2 "
        "speaks of.")


def _lemmas() -> list[Step]:
    lm1, lm2 = derive_lemmas(1), derive_lemmas(2)
    return [
        Step("Lemma 1, eqs. (43)-(57)", "`y_dot = -Φ' Γ Φ y` (43), `V = y^2 / 2` (46): CasADi's "
              "`V_dot` along (43) is `-2 Φ' Γ Φ V` (47). Its solution over a window is (48) "
              "`V(t + T0) = V(t) exp(-2 ∫ Φ' Γ Φ)`, checked against SciPy's integration of (43) "
              "with a time-varying `Φ' Γ Φ`, and `<= V(t) e^{-2 γ T0}` (49)-(50) when `γ` is the "
              "window mean (44). (55)-(56): `(dV/dy) / V = 2 / y`. (51)-(53) and the remark that "
              "`Φ = Φ(y)` still satisfies (53) are arguments about signals, not algebra.",
              (("", lm1.Vdot_47, 0),), ("eq47", "eq48", "eq48_bound", "eq56")),
        Step("Lemma 2, eqs. (58)-(64)", "`y_dot = A y + g` (58) against `z_dot = A (z - α "
              "|A^-1 c|)` (59), `c = sup |g|`. (60) and (61) are the variation-of-constants "
              "solutions (checked against SciPy), and (62) rests on `∫_0^t e^{A (t-τ)} A dτ = "
              "e^{A t} - I`.\n\n**The lemma does not hold for n > 1.** Step (63) needs `e^{A t} "
              "- I <= 0` element-wise, and the proof splits on the sign of `A^-1 c` as a whole "
              "(mixed signs are left out). For `n = 1` it holds; for Hurwitz matrices with "
              "`n > 1` the comparison `y <= z` fails on most random instances (`g = c sin`, "
              "`α = 1`, row 'refuted'), and on two fixed ones: with `A^-1 c` of mixed sign no "
              "`α` works, and even with `A^-1 c < 0`, the case the proof covers, `α = 1` does "
              "not (the worst `g` with `|g| <= c` is bang-bang, and reaches "
              "`∫_0^t |e^{A s}| c ds`). Theorem 3 uses it in (67).",
              (("n=2", lm2.z_dot_59, 0),),
              ("eq60", "eq61", "eq62", "eq63_scalar", "eq63_matrix", "lemma2_mixed_sign",
               "lemma2_negative")),
    ]


def _theorem3() -> list[Step]:
    t1 = derive_theorem3(1, 1, 1)
    b1 = derive_bounds(1, 1, 1)
    return [
        Step("Eq. (66): the comparison for Θ~'Φ", "CasADi's rate `d(Θ~'Φ)/dt = Θ_dot' Φ + Θ~' "
              "Φ_dot` along (11) is `-s B' P e + s ν K (Θ~'Φ + Θ*'Φ) + Θ~' Φ_dot`, `s = Φ' Γ Φ`, "
              "`K = B' A_m^-T P B` (`w_tilde_rate_66`). (66) is that rate with `s -> γ` (Lemma 1), "
              "`Θ*'Φ -> -φ` and `Θ~'Φ_dot -> -β`. **As an upper bound the sign of β is wrong**: "
              "`Θ~'Φ_dot <= +β`. For `p = 1` (`K < 0`) the bound with `+β` holds; as printed it "
              "fails wherever `Θ~'Φ_dot > -β` (rows below). For `p > 1`, `K` mixes signs and no "
              "element-wise bound follows. Replacing `s(t)` by its window mean `γ` in a forced "
              "equation is not an inequality either; the toolkit measures `γ`.",
              (("n=m=p=1", t1.comparison, "w_tilde_dot"),),
              ("s_comparison_affine", "eq66", "eq66_printed", "eq66_corrected")),
        Step("Eqs. (67)-(68): the second-order comparison", "(67) is (10) with `-B ε = -A_m "
              "(A_m^-1 B ε)` bounded by `-A_m |A_m^-1 B δ_ε|` (Lemma 2, see its limits). CasADi "
              "differentiates the comparison system (66)-(67) taken as equalities and the "
              "result satisfies (68) for every `B` (`e_ddot_68`).",
              (("n=m=p=1", t1.e_ddot_68, 0),), ("eq67", "eq68")),
        Step("Eq. (69): the steady state, and where B must be square", "The steady state of "
              "(68) is `γ B B' [(P + ν A_m^-T P A_m) e - r] = 0`. The paper cancels `γ B B'`, "
              "invertible only when `B` is square: that is the one step that needs `n = p`. The "
              "comparison system's own steady state (`comparison_steady_69`, solved by CasADi "
              "for any full-rank `B`; `K' + ν K` has the negative-definite symmetric part "
              "`(1 + ν) B' M B`) zeroes (68)'s steady form for every `B`, and satisfies (69) "
              "exactly when `n = p`.\n\n**Printed as an inequality, (69) is reversed.** "
              "(68) is an inequality; its steady form becomes (69) by multiplying with "
              "`X = A_m' (γ B B')^-1`, which is `a_m / (γ b^2) < 0` at `n = 1` and has "
              "negative entries for every square `B` here: the `<=` turns (or, for `n > 1`, "
              "does not carry over element-wise). Read as an equality, (69) holds.",
              (("n=m=p=1", t1.comparison_steady, "e"),),
              ("eq68_steady", "eq69_square", "eq69_general", "eq69_step", "eq69_direction")),
        Step("Eqs. (65) and (70): the bounds", "(65) bounds `||e||` of (69) by "
              "sub-multiplicativity; it holds on every square-`B` instance, and so does (70) "
              "for the comparison's `Θ~'Φ`. The `Γ -> ∞` form drops the `β/γ` term "
              "(`bound_65_limit`). Both are statements about the comparison system's *steady "
              "state*, i.e. about `Θ~'Φ` at DC: in the loop, `Θ~'Φ` is the output of the fast "
              "limit's filter `H = W_L G - I` of `Θ*'Φ + ε`, whose gain rises from `ν/(1+ν)` at "
              "DC to 1 at high frequency. (70) fails in simulation where the command's "
              "frequencies pass that filter (`oc-mod theorems`, the (70) row's note gives the "
              "measured spectrum); what does hold as `Γ -> ∞`, for any `B`, is the peak-to-peak "
              "bound `L1(H) limsup|Θ*'Φ + ε| + limsup|ε|`. For finite `Γ` no bound on "
              "`limsup |Θ~'Φ|` is known to the toolkit.",
              (("constants", t1.bound_65, 0), ("constants", t1.bound_70, 0)),
              ("eq65", "eq65_limit", "eq70")),
        Step("The OCM equilibrium: Θ does not converge to Θ*", "Under a constant `Φ != 0` "
              "(a step command), `Θ_dot = 0` exactly when the bracket of (40) vanishes, "
              "whatever `Γ`; with `e_dot = 0` in (10), CasADi solves for the equilibrium "
              "(`ocm_equilibrium`): `Θ'Φ = (K' + ν K)^-1 K' (Θ*'Φ + ε)`, `e = -A_m^-1 B (Θ'Φ - "
              "Θ*'Φ - ε)`. For `p = 1` this is `Θ'Φ = (Θ*'Φ + ε) / (1 + ν)` and `e = ν/(1 + ν) "
              "A_m^-1 B (Θ*'Φ + ε)`: a bias proportional to `ν/(1 + ν)`, independent of `Γ`. It "
              "is the fast limit's equilibrium too.", (("n=m=p=1", b1.ocm_equilibrium, "w"),),
              ("ocm_equilibrium", "ocm_equilibrium_fast", "ocm_equilibrium_p1",
               "ocm_equilibrium_general")),
    ]


def _rate_loop() -> list[Step]:
    return [Step("Eqs. (88)-(90): closed forms", "For `A_m = [[0, I], [-K_i, -K_p]]`, "
                  "`B = [0; I]`, `Q = 2 I` and diagonal gains, the paper gives `P` (88), "
                  "`A_m^-1` (89) and `B' P A_m^-1 B = -K_i^-2` (90). Checked on random "
                  "rate loops (ω in [0.3, 4], ζ in [0.2, 1.5], p axes); the last row is the "
                  "limit matrix of (42) in closed form, derived for this toolkit.", (),
                  ("eq88", "eq89", "eq90", "rate_loop_A_f"))]


_DOCS: tuple[tuple[str, str, Callable[[], list[Step]]], ...] = (
    ("01_proposition1.md", "Proposition 1: the optimal control modification, eqs. (13)-(26), (11)",
     _proposition1),
    ("02_table1_laws.md", "Table 1: the adaptive laws", _table1),
    ("03_theorem1_lyapunov.md", "Theorem 1: the Lyapunov argument, eqs. (27)-(39)", _theorem1),
    ("04_theorem2_fast_adaptation.md", "Theorem 2: the fast-adaptation limit, eqs. (40)-(42)",
     _theorem2),
    ("05_gtm_rate_loop.md", "The GTM rate loop: eqs. (86)-(90)", _rate_loop),
    ("06_lemmas.md", "Lemmas 1-2: eqs. (43)-(64)", _lemmas),
    ("07_theorem3.md", "Theorem 3 and the OCM equilibrium: eqs. (65)-(70)", _theorem3),
    ("08_proposition1_numerically.md", "Proposition 1 computed: the sweep, the adjoint, the "
     "L2 optimum", proposition1_numerically),
)


def render_documents(checks: Sequence[CheckResult] | None = None) -> dict[str, str]:
    """Render every derivation document.

    Parameters
    ----------
    checks : sequence of CheckResult, optional
        Results of :func:`oc_mod.verify.checks.run_checks`; run here when omitted.

    Returns
    -------
    dict
        File name -> Markdown text, ``README.md`` (the index and summary) included.
    """
    checks = list(run_checks() if checks is None else checks)
    by_key = {c.key: c for c in checks}
    docs: dict[str, str] = {}
    index = [HEADER, "# Derivations", "", "Generated from the `casadi.Function`s of "
             "`oc_mod.symbolic` by `oc-mod derive`; `oc-mod derive --check` regenerates them "
             "and fails if a committed file differs or an identity fails.", "", NOTE, "",
             "| document | checks | passed |", "|---|---|---|"]
    for fname, title, build in _DOCS:
        steps = build()
        body = [HEADER, f"# {title}", "", NOTE, ""] + [step_md(s, by_key) for s in steps]
        docs[fname] = "\n".join(body).rstrip() + "\n"
        keys = [k for s in steps for k in s.checks if k in by_key]
        passed = sum(by_key[k].passed for k in keys)
        index.append(f"| [{title}]({fname}) | {len(keys)} | {passed} |")
    failed = [c for c in checks if not c.passed]
    index += ["", f"All {len(checks)} checks: {len(checks) - len(failed)} as expected, "
              f"{len(failed)} unexpected."]
    docs["README.md"] = "\n".join(index) + "\n"
    return docs


def write_documents(out: str | Path, checks: Sequence[CheckResult] | None = None) -> list[Path]:
    """Write the documents into ``out`` (created if needed); return the paths written.

    Parameters
    ----------
    out : str or pathlib.Path
        Destination folder.
    checks : sequence of CheckResult, optional
        Precomputed check results.

    Returns
    -------
    list of pathlib.Path
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in render_documents(checks).items():
        path = out / name
        path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths
