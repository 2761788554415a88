"""Calise and Yucelen's adaptive loop recovery, a law oc_mod does not define, written as a
user would and run through the tools on the wing-rock loop beside MRAC and the OCM.

    Theta_dot = -Gamma (Phi e' P B + eta Phi_x Phi_x' Theta),  Phi_x = d Phi / d x

The law asks for ``Phi_x`` by keyword: oc_mod passes the basis's Jacobian, computed by
CasADi on the loop's own basis. Run it with ``python examples/adaptive_loop_recovery.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

import oc_mod
from oc_mod import MRAC, OCM, Numerics


@dataclass(frozen=True)
class AdaptiveLoopRecovery(oc_mod.Law):
    """``Theta_dot = -Gamma (Phi e'PB + eta Phi_x Phi_x' Theta)`` (eta: the recovery weight)."""

    gamma: float = 10.0
    eta: float = 0.1
    name = "alr"
    parameter_name = "eta"
    title = "adaptive loop recovery"
    exact_step = False  # no closed-form weight step: the weights are integrated with the plant

    def update(self, e, Phi, Theta, Gamma, P, B, Am, param, *, Phi_x):
        drive = ca.mtimes(Phi, ca.mtimes(ca.mtimes(e.T, P), B))
        recovery = param * ca.mtimes(ca.mtimes(Phi_x, Phi_x.T), Theta)
        return -ca.mtimes(Gamma, drive + recovery)


COUPLED = Numerics(weight_step="coupled")


def compare(gamma: float = 100.0) -> list[dict]:
    """Each law on the wing-rock loop at ``gamma``: tracking error, peak weights, delay margin.

    Parameters
    ----------
    gamma : float, optional
        The adaptive gain of every law.

    Returns
    -------
    list of dict
    """
    loop = oc_mod.wing_rock_loop()
    rows = []
    for law in (MRAC(gamma), OCM(gamma, 0.5), AdaptiveLoopRecovery(gamma, 0.1),
                AdaptiveLoopRecovery(gamma, 1.0)):
        res = oc_mod.simulate(loop, law, numerics=COUPLED)
        margin = oc_mod.delay_margin(loop, law, numerics=COUPLED, resolution=2e-3).to_dict()
        rows.append({**law.fields(), "tracking_error_l2": res.metrics()["tracking_error_l2"],
                     "peak_weight_norm": float(res.generic("theta_norm").max()),
                     "tdm_s": margin["tdm_s"], "status": margin["status"]})
    return rows


if __name__ == "__main__":
    print(f"{'law':6} {'parameter':>10} {'||e||_L2':>10} {'max |Theta|':>12} {'margin, s':>10}")
    for r in compare():
        par = r.get("nu", r.get("eta", "-"))
        tdm = "-" if r["tdm_s"] is None else f"{r['tdm_s']:.4f}"
        print(f"{r['law']:6} {par!s:>10} {r['tracking_error_l2']:10.4g} "
              f"{r['peak_weight_norm']:12.4g} {tdm:>10}")
