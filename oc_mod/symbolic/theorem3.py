"""Theorem 3 of the paper: the comparison system (66)-(67), its steps (68)-(69), the bounds
(65) and (70).

What is derived, and where the argument needs a square ``B``:

* ``w_tilde_rate``: the exact ``d(Theta~' Phi)/dt = Theta_dot' Phi + Theta~' Phi_dot``
  along law (11), ``= -s B' P e + s nu K (Theta~' Phi + Theta*' Phi) + Theta~' Phi_dot``,
  ``s = Phi' Gamma Phi``, ``K = B' A_m^-T P B``.
* (66) is that rate with ``s -> gamma`` (Lemma 1), ``Theta*' Phi -> -varphi`` and
  ``Theta~' Phi_dot -> -beta``. As an element-wise upper bound the ``beta`` sign is
  reversed (``Theta~' Phi_dot <= +beta``); for ``p = 1`` (``K < 0``) the bound with
  ``+beta`` holds, for ``p > 1`` ``K`` mixes the signs and no element-wise bound follows.
* (67) is (10) with ``-B eps = -A_m A_m^-1 B eps`` replaced by ``-A_m |A_m^-1 B delta_eps|``
  (Lemma 2, which itself holds only where ``e^{A t} - I <= 0`` element-wise).
* (68): CasADi differentiates the comparison system (66)-(67) taken as equalities and
  eliminates ``B Theta~' Phi`` with (67): valid for every ``B``.
* (69): the steady state of (68) is ``gamma B B' [(P + nu A_m^-T P A_m) e - r] = 0``; the
  paper cancels ``gamma B B'``, which is invertible only for square ``B``. The comparison
  system's own steady state (``comparison_steady``) exists for every full-column-rank ``B``
  (``K' + nu K`` has the negative-definite symmetric part ``(1 + nu) B' M B``) and equals
  (69) exactly when ``n = p``.
* (65) bounds the norm of (69)'s solution by sub-multiplicativity; its ``Gamma -> inf``
  form drops the ``beta / gamma`` term. (70) is the paper's companion bound on
  ``Theta~' Phi``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from oc_mod.memo import cached
from oc_mod.symbolic._util import solve_linear, sym
from oc_mod.symbolic.bounds import named_scalars, scalar_function
from oc_mod.symbolic.optimal_control import derive_ocm

__all__ = ["Theorem3", "derive_theorem3"]


@dataclass(frozen=True)
class Theorem3:
    """Functions of Theorem 3.

    Attributes
    ----------
    w_tilde_rate : casadi.Function
        Exact ``d(Theta~' Phi)/dt`` along law (11); inputs ``e, Theta_tilde, Theta_star, Phi,
        Phi_dot, Gamma, P, B, Am, nu``.
    comparison : casadi.Function
        (66)-(67) as equalities: ``(e, w_tilde, d, varphi, beta, gamma, P, B, Am, nu) ->
        (e_dot, w_tilde_dot)``, ``d = |A_m^-1 B delta_eps|``.
    e_ddot_68 : casadi.Function
        ``e_ddot`` of the comparison system, by CasADi (same inputs).
    comparison_steady : casadi.Function
        The comparison system's steady state ``(e, w_tilde)`` for any full-rank ``B``;
        inputs ``d, varphi, beta, gamma, P, B, Am, nu``.
    bound_65, bound_65_limit, bound_70 : casadi.Function
        (65), its ``Gamma -> inf`` form and (70), of the constants.
    """

    w_tilde_rate: ca.Function
    comparison: ca.Function
    e_ddot_68: ca.Function
    comparison_steady: ca.Function
    bound_65: ca.Function
    bound_65_limit: ca.Function
    bound_70: ca.Function


_CMP_NAMES = ["e", "w_tilde", "d", "varphi", "beta", "gamma", "P", "B", "Am", "nu"]


def _scalar_bounds() -> dict[str, ca.Function]:
    c = named_scalars("lambda_max_P", "norm_B", "norm_Am", "sigma_min_AtP_nuPA", "nu", "varphi",
                 "norm_Am_inv", "delta_eps", "norm_inv_K", "beta", "gamma")
    kappa = c["norm_Am"] * c["norm_Am_inv"]  # condition number of A_m
    tail = c["norm_inv_K"] * c["beta"] / c["gamma"]
    # eq. (65): ||e|| <= ||(A_m' P + nu P A_m)^-1|| ||right side of (69)||, term by term.
    b65 = (c["lambda_max_P"] * c["norm_B"] / c["sigma_min_AtP_nuPA"]
           * (c["nu"] * c["varphi"] + c["nu"] * kappa * c["delta_eps"] + tail))
    b70 = (c["lambda_max_P"] * c["norm_Am"] / c["sigma_min_AtP_nuPA"]
           * (c["nu"] * c["varphi"] + kappa * c["delta_eps"] + tail))  # eq. (70)
    lim_in = {k: v for k, v in c.items() if k not in ("beta", "gamma")}
    b65_lim = ca.substitute(b65, c["beta"], 0)  # the beta / gamma term as gamma -> inf
    return {"bound_65": scalar_function("bound_65", b65, c, "bound"),
            "bound_65_limit": scalar_function("bound_65_limit", b65_lim, lim_in, "bound"),
            "bound_70": scalar_function("bound_70", b70, c, "bound")}


@cached
def derive_theorem3(n: int, m: int, p: int) -> Theorem3:
    """Build the Functions of Theorem 3 for dimensions ``n, m, p``.

    Parameters
    ----------
    n, m, p : int
        States, basis functions, inputs.

    Returns
    -------
    Theorem3
    """
    law = derive_ocm(n, m, p).law_11
    e, Theta_t, Theta_star, Phi, Phi_dot = sym("e", n), sym("Theta_tilde", m, p), \
        sym("Theta_star", m, p), sym("Phi", m), sym("Phi_dot", m)
    Gamma, P, B, Am, nu = sym("Gamma", m, m), sym("P", n, n), sym("B", n, p), \
        sym("Am", n, n), sym("nu")
    rate = law(e, Phi, Theta_t + Theta_star, Gamma, P, B, Am, nu).T @ Phi + Theta_t.T @ Phi_dot
    w_tilde_rate = ca.Function(
        "w_tilde_rate_66", [e, Theta_t, Theta_star, Phi, Phi_dot, Gamma, P, B, Am, nu], [rate],
        ["e", "Theta_tilde", "Theta_star", "Phi", "Phi_dot", "Gamma", "P", "B", "Am", "nu"],
        ["w_tilde_dot"])

    # (66): the law's rate with one basis function Phi = 1 and Gamma = gamma (so that
    # Phi' Gamma Phi = gamma), Theta*' Phi = -varphi and Theta~' Phi_dot = -beta.
    law1 = derive_ocm(n, 1, p).law_11
    wt, d, varphi, beta, gamma = sym("w_tilde", p), sym("d", n), sym("varphi", p), \
        sym("beta", p), sym("gamma")
    w_dot66 = law1(e, 1.0, (wt - varphi).T, gamma, P, B, Am, nu).T - beta
    e_dot67 = Am @ (e - d) + B @ wt  # eq. (67) taken as an equality
    cmp_in = [e, wt, d, varphi, beta, gamma, P, B, Am, nu]
    comparison = ca.Function("comparison_66_67", cmp_in, [e_dot67, w_dot66], _CMP_NAMES,
                             ["e_dot", "w_tilde_dot"])
    z = ca.vertcat(e, wt)
    e_ddot = ca.jtimes(e_dot67, z, ca.vertcat(e_dot67, w_dot66))  # eq. (68)
    e_ddot_68 = ca.Function("e_ddot_68", cmp_in, [e_ddot], _CMP_NAMES, ["e_ddot"])

    # The comparison system's steady state: e_dot = 0 and w_tilde_dot = 0, affine in z.
    z_ss = solve_linear(ca.vertcat(e_dot67, w_dot66), z)
    steady = ca.Function("comparison_steady_69", cmp_in[2:], [z_ss[:n], z_ss[n:]],
                         _CMP_NAMES[2:], ["e", "w_tilde"])
    return Theorem3(w_tilde_rate=w_tilde_rate, comparison=comparison, e_ddot_68=e_ddot_68,
                    comparison_steady=steady, **_scalar_bounds())
