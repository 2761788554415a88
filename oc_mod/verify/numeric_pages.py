"""The derivation document of Proposition 1 computed numerically
(``derivations/08_proposition1_numerically.md``): the finite-horizon sweep, the true adjoint
along a run, and the penalised L2 optimum beside the laws. Numbers print to three
significant digits, which no machine's round-off moves."""

from __future__ import annotations

from oc_mod.analysis.adjoint_check import adjoint_along_run
from oc_mod.analysis.finite_sweep import finite_horizon_sweep
from oc_mod.analysis.optimal_adaptation import optimal_adaptation
from oc_mod.laws import OCM
from oc_mod.models import gtm_loop, scalar_loop, wing_rock_loop
from oc_mod.numerics import Numerics
from oc_mod.sim.run import simulate
from oc_mod.symbolic import derive_ocm
from oc_mod.verify._markdown import Step

__all__ = ["proposition1_numerically"]


def _g(x: float | None) -> str:
    return "-" if x is None else f"{x:.3g}"


def proposition1_numerically() -> list[Step]:
    """The steps of the document (text with the measured figures, and the Function shown).

    Returns
    -------
    list of Step
    """
    rows = []
    for name, loop in (("scalar", scalar_loop()), ("wing rock", wing_rock_loop()),
                       ("GTM rate loop", gtm_loop())):
        s = finite_horizon_sweep(loop)
        rows.append(f"| {name} | {_g(s.slowest)} | {_g(s.time_to_go_P)} | {_g(s.predicted_P)} "
                    f"| {_g(s.time_to_go_S)} | {_g(s.predicted_S)} |")
    sweep = ("(19)-(20) solved for `P_dot`, `S_dot` (`sweep_rates_19_20`) and integrated "
             "backward from `P(t_f) = S(t_f) = 0` by CVODES (`oc_mod.finite_horizon_sweep`): "
             "the time to go after which each is within 0.1 % of (23)-(24), against "
             "`ln(0.001) / (2 λ)` and `ln(0.001) / λ`, `λ = max Re eig(A_m)`.\n\n"
             "| loop | λ, 1/s | `P`, s | predicted | `S`, s | predicted |\n|---|---:|---:|---:|"
             "---:|---:|\n" + "\n".join(rows))
    adj = []
    for name, loop in (("scalar", scalar_loop()),):  # wing rock's: docs/theorems.md
        for law in (OCM(100.0, 0.5),):  # MRAC's: docs/theorems.md
            # the VM: the derivation's process compiles nothing (a signal finds no compiler)
            c = adjoint_along_run(simulate(loop, law, extended=True, tf=40.0,
                                           numerics=Numerics(dt=0.002)))
            label = f"OCM, ν = {law.nu:g}"
            adj.append(f"| {name} | {label} | {_g(c.error_sweep)} | {_g(c.error_25)} |")
    adjoint = ("(15) integrated backward from `p(t_f) = 0`, `Δ = e(t_f)`, along 40 s runs at "
               "2 ms (the same figures to three digits as at 1 ms; `Γ = 100`), against the "
               "sweep (18) at (23)-(24) and its ν-weighted form (25): `max |p - q| / max |p|` "
               "before the sweep's settling time (`oc_mod.adjoint_along_run`; the wing-rock "
               "loop's and the split into the terms of (21) are in `docs/theorems.md`). The "
               "sweep is not the adjoint along a run.\n\n"
               "| loop | law | sweep (18) | (25) |\n|---|---|---:|---:|\n" + "\n".join(adj))
    # this document's own rho grid (the front beyond it, to rho = 1e-6, is docs/theorems.md's:
    # its smallest J_e, 1e-7, would print the round-off's digits)
    r = optimal_adaptation(scalar_loop(), rho=(1e-3, 1e-2, 1e-1, 1.0), tf=10.0)
    front = [f"| {_g(p.rho)} | {_g(p.J_e)} | {_g(p.effort)} | {p.status} |" for p in r.front]
    laws = [f"| {p.law.name.upper()} | {_g(p.law.gain)} | "
            f"{_g(p.law.parameter) if p.law.parameter_name else '-'} | "
            f"{_g(p.J_e)} | {_g(p.effort)} |" for p in r.laws]
    optimum = ("`1/2 ∫ e'Qe dt + ρ/2 ∫ Θ_dot'Θ_dot dt` minimised over the weight trajectory "
               "subject to the scalar benchmark's dynamics, command and initial state over 10 s "
               "(400 RK4 shooting intervals, IPOPT through `casadi.Opti`: "
               "`oc_mod.optimal_adaptation`). The optimum knows the command and the truth in "
               "advance: a bound no causal law reaches.\n\n| ρ | `J_e` | effort | IPOPT |\n"
               "|---:|---:|---:|---|\n" + "\n".join(front) + "\n\nThe laws over the same "
               "horizon, each with its own two integrals:\n\n| law | Γ | ν | `J_e` | effort |\n"
               "|---|---:|---:|---:|---:|\n" + "\n".join(laws) + "\n\nAt every `Γ` the OCM's "
               "`J_e` grows with ν: (11) does not minimise `||e||_L2`, and ν = 1 tracks worst.")
    d = derive_ocm(1, 1, 1)
    return [
        Step("The finite-horizon sweep, (19)-(20)", sweep, (("n=p=1", d.sweep_rates, 0),), ()),
        Step("The true adjoint along a run, (15) against (18) and (25)", adjoint, (), ()),
        Step("The L2 optimum with a penalty on the adaptation rate", optimum, (), ()),
    ]
