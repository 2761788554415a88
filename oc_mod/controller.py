"""The GTM flight controller as one parametric CasADi Function, used by the simulation
and by the generated C alike.

Controller state ``xc = [x_m; int(x_m); int(x); vec(Theta)]`` (3 + 3 + 3 + 105); sensor
inputs ``x`` (rates), ``z``, ``u`` (actuator positions, for the basis), the pilot command
``r``; every gain and model in one parameter vector ``p`` (:data:`PARAMS`). It computes

* the command (83), ``u_c = B1^-1 [-(K_p + K_i/s) x + G r - A11 x - A12 z - Theta' Phi]``,
  and its saturation at the position limits,
* the controller's dynamics: reference model (82), the two integrals, and the weight
  update from the Table 1 Function (eq. 91 for OCM) on ``e = [int(x_m - x); x_m - x]``
  with ``A_m``, ``B`` of (86)-(87) built from ``K_p``, ``K_i``.

:func:`controller_step` integrates ``xc`` over one sample with the sensor inputs held
(zero-order hold): the discrete controller a flight computer runs.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from oc_mod.integrate import METHODS
from oc_mod.models.basis import BASIS_SIZE, basis_trim_values, sigma_pi_basis_values
from oc_mod.symbolic import derive_fast_limit, law_function

__all__ = ["CONTROLLER_LAWS", "N_XC", "PARAMS", "controller_function", "controller_params",
           "controller_step", "param_slices"]

M, P_IN = BASIS_SIZE, 3
N_XC = 9 + M * P_IN
CONTROLLER_LAWS = ("baseline", "mrac", "sigma", "emod", "ocm", "fast_limit")

#: Parameter vector layout: name -> (rows, cols); matrices column-major.
PARAMS: dict[str, tuple[int, int]] = {
    "A11": (3, 3), "A12": (3, 6), "B1": (3, 3),  # design model of the dynamic inversion
    "Kp": (3, 1), "Ki": (3, 1), "G": (3, 1),  # diagonals of (82)
    "P": (6, 6),  # eq. (23) for the rate loop
    "trim": (8, 1),  # phi0 alpha0 beta0 theta0 V0 h0 qbar_ref qbar_on (basis, 74-77)
    "lo": (3, 1), "hi": (3, 1),  # position limits of u (perturbation from trim)
    "gamma": (1, 1), "k": (1, 1),  # adaptive gain and the law's parameter
}


def param_slices() -> dict[str, slice]:
    """Where each entry of :data:`PARAMS` sits in the flat vector ``p``."""
    out, i = {}, 0
    for name, (r, c) in PARAMS.items():
        out[name] = slice(i, i + r * c)
        i += r * c
    return out


N_P = sum(r * c for r, c in PARAMS.values())


def controller_params(loop: object, gamma: float, k: float) -> np.ndarray:
    """The parameter vector of ``loop`` (a :class:`~oc_mod.loop.GTMLoop`).

    Parameters
    ----------
    loop : GTMLoop
        Design model, gains, trim, limits.
    gamma, k : float
        Adaptive gain and the law's parameter.

    Returns
    -------
    numpy.ndarray, shape (N_P,)
    """
    rm = loop.reference_model
    Kp, Ki = -rm.Am[3:, 3:], -rm.Am[3:, :3]
    if loop.saturation:
        lo, hi = loop.actuators.perturbation_limits(loop.trim)
    else:
        lo, hi = np.full(3, -np.inf), np.full(3, np.inf)
    d = loop.design
    parts = {"A11": d.A11, "A12": d.A12, "B1": d.B1, "Kp": np.diag(Kp), "Ki": np.diag(Ki),
             "G": np.diag(Ki), "P": loop.P,
             "trim": basis_trim_values(loop.trim, loop.qbar_scaling), "lo": lo, "hi": hi,
             "gamma": gamma, "k": k}
    return np.concatenate([np.ravel(np.asarray(parts[n], float), order="F") for n in PARAMS])


def _unpack(p: ca.SX) -> dict[str, ca.SX]:
    return {n: ca.reshape(p[sl], *PARAMS[n]) for n, sl in param_slices().items()}


@lru_cache(maxsize=16)
def controller_function(law: str) -> ca.Function:
    """The continuous controller ``(xc, x, z, u, r, p) -> (uc, uc_sat, xc_dot)``.

    Parameters
    ----------
    law : {"baseline", "mrac", "sigma", "emod", "ocm", "fast_limit"}
        The adaptive law (``fast_limit``: OCM as ``Gamma -> inf``, ``nu = k``).

    Returns
    -------
    casadi.Function
    """
    if law not in CONTROLLER_LAWS:
        raise ValueError(f"law: must be one of {', '.join(CONTROLLER_LAWS)}, got {law!r}")
    xc, x, z, u, r = (ca.SX.sym(n, s) for n, s in (("xc", N_XC), ("x", 3), ("z", 6), ("u", 3),
                                                   ("r", 3)))
    p = ca.SX.sym("p", N_P)
    q = _unpack(p)
    xm, ixm, ix = xc[0:3], xc[3:6], xc[6:9]
    Theta = ca.reshape(xc[9:], M, P_IN)
    Kp, Ki, G = ca.diag(q["Kp"]), ca.diag(q["Ki"]), ca.diag(q["G"])
    Am = ca.vertcat(ca.horzcat(ca.SX.zeros(3, 3), ca.SX.eye(3)), ca.horzcat(-Ki, -Kp))  # (86)
    B = ca.DM(np.vstack([np.zeros((3, 3)), np.eye(3)]))  # eq. (87)
    Phi = sigma_pi_basis_values(x, z, u, q["trim"])  # eqs. (74)-(77)
    e = ca.vertcat(ixm - ix, xm - x)  # e = [int(x_m - x); x_m - x]
    if law == "baseline":
        u_ad = ca.SX.zeros(3)
    elif law == "fast_limit":
        u_ad = derive_fast_limit(6, P_IN).w_limit(e, q["P"], B, Am, q["k"])
    else:
        u_ad = Theta.T @ Phi  # eq. (9)
    uc = ca.solve(q["B1"], -Kp @ x - Ki @ ix + G @ r - q["A11"] @ x - q["A12"] @ z - u_ad)  # (83)
    uc_sat = ca.fmin(ca.fmax(uc, q["lo"]), q["hi"])
    if law in ("baseline", "fast_limit"):
        Theta_dot = ca.SX.zeros(M, P_IN)
    else:  # Table 1 (eq. 91 for OCM), Gamma = gamma I
        Theta_dot = law_function(law, 6, M, P_IN)(e, Phi, Theta, q["gamma"] * ca.SX.eye(M),
                                                  q["P"], B, Am, q["k"])
    xm_dot = -Kp @ xm - Ki @ ixm + G @ r  # eq. (82)
    xc_dot = ca.vertcat(xm_dot, xm, x, ca.vec(Theta_dot))
    return ca.Function("gtm_controller", [xc, x, z, u, r, p], [uc, uc_sat, xc_dot],
                       ["xc", "x", "z", "u", "r", "p"], ["uc", "uc_sat", "xc_dot"])


@lru_cache(maxsize=16)
def controller_step(law: str, dt: float, method: str = "rk4") -> ca.Function:
    """One sample of the discrete controller: ``(xc, x, z, u, r, p) -> (uc, uc_sat, xc_next)``.

    The command is computed from the state at the start of the sample; ``xc`` is then
    integrated over ``dt`` by ``method`` with ``x, z, u, r`` held.

    Parameters
    ----------
    law : str
        The adaptive law.
    dt : float
        Sample time, s.
    method : {"rk4", "heun", "euler"}, optional
        Integrator of the controller state.

    Returns
    -------
    casadi.Function
        Named ``oc_mod_ctrl_step``.
    """
    f = controller_function(law)
    c, A, b = METHODS[method]
    xc, x, z, u, r, p = f.sx_in()
    ks = []
    for i in range(len(c)):
        xi = xc + dt * sum((A[i][j] * ks[j] for j in range(i)), ca.SX.zeros(N_XC))
        ks.append(f(xi, x, z, u, r, p)[2])
    xc_next = xc + dt * sum((bi * ki for bi, ki in zip(b, ks, strict=True)), ca.SX.zeros(N_XC))
    uc, uc_sat, _ = f(xc, x, z, u, r, p)
    return ca.Function("oc_mod_ctrl_step", [xc, x, z, u, r, p], [uc, uc_sat, xc_next],
                       ["xc", "x", "z", "u", "r", "p"], ["uc", "uc_sat", "xc_next"])
