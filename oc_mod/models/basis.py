"""The sigma-pi neural-net basis of eqs. (74)-(77), as a CasADi expression."""

from __future__ import annotations

from typing import Literal

import casadi as ca

from oc_mod.models.gtm import FT, Trim

__all__ = ["BASIS_SIZE", "QbarScaling", "sigma_pi_basis"]

#: C1 (9) + C2 (8) + C3 (9) + C4 (9) features.
BASIS_SIZE = 35
QbarScaling = Literal["normalized", "raw", "none"]


def _rho_isa(h_m: ca.SX) -> ca.SX:
    """ISA troposphere density, same law as :func:`oc_mod.models.gtm.standard_atmosphere`."""
    return 1.225 * ((288.15 - 0.0065 * h_m) / 288.15) ** 4.255876


def sigma_pi_basis(x: ca.SX, z: ca.SX, u: ca.SX, trim: Trim,
                   scaling: QbarScaling = "normalized") -> ca.SX:
    """The 35 features ``Phi = [C1 C2 C3 C4]`` of eqs. (74)-(77).

    Angles are absolute (trim plus perturbation, rad); ``V = Vbar (1 + dV/V)`` and
    ``h = hbar (1 + dh/h)`` give the dynamic pressure ``1/2 rho(h) V^2``. ``u`` is the
    actuator position (perturbation from trim), a state, which keeps ``Theta' Phi`` free of
    an algebraic loop (PAPER_NOTES).

    Parameters
    ----------
    x : casadi.SX, shape (3,)
        Rates ``[p q r]``.
    z : casadi.SX, shape (6,)
        ``[dphi dalpha dbeta dV/V dh/h dtheta]``.
    u : casadi.SX, shape (3,)
        Actuator positions.
    trim : Trim
        The trim condition.
    scaling : {"normalized", "raw", "none"}
        Factor on every feature: dynamic pressure over its trim value (default), the raw
        dynamic pressure in Pa, or 1.

    Returns
    -------
    casadi.SX, shape (35,)
    """
    ang = trim.angles
    phi, alpha = ang["phi"] + z[0], ang["alpha"] + z[1]
    beta, theta = ang["beta"] + z[2], ang["theta"] + z[5]
    V = trim.speed * (1 + z[3])
    h = trim.altitude_ft * FT * (1 + z[4])
    qbar = 0.5 * _rho_isa(h) * V**2
    if scaling == "normalized":
        s = qbar / trim.dynamic_pressure
    elif scaling == "raw":
        s = qbar
    elif scaling == "none":
        s = 1.0
    else:
        raise ValueError(f"scaling: must be normalized, raw or none, got {scaling!r}")
    p, q, r = x[0], x[1], x[2]
    C1 = ca.vertcat(x, alpha * x, beta * x)  # eq. (74)
    C2 = ca.vertcat(1, phi, theta, alpha, beta, alpha**2, beta**2, alpha * beta)  # eq. (75)
    C3 = ca.vertcat(u, alpha * u, beta * u)  # eq. (76)
    C4 = ca.vertcat(p * x, q * x, r * x)  # eq. (77)
    return s * ca.vertcat(C1, C2, C3, C4)
