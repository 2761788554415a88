"""The sigma-pi neural-net basis of eqs. (74)-(77), as a CasADi expression."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import casadi as ca

from oc_mod.models.gtm import FT, Trim
from oc_mod.symbolic.types import Expr

__all__ = ["BASIS_SIZE", "QbarScaling", "SigmaPiBasis", "basis_trim_values", "sigma_pi_basis",
           "sigma_pi_basis_values"]

#: C1 (9) + C2 (8) + C3 (9) + C4 (9) features.
BASIS_SIZE = 35
QbarScaling = Literal["normalized", "raw", "none"]


def _rho_isa(h_m: ca.SX) -> ca.SX:
    """ISA troposphere density, same law as :func:`oc_mod.models.gtm.standard_atmosphere`."""
    return 1.225 * ((288.15 - 0.0065 * h_m) / 288.15) ** 4.255876


def basis_trim_values(trim: Trim, scaling: QbarScaling = "normalized") -> list[float]:
    """The numbers :func:`sigma_pi_basis_values` takes for ``trim`` and ``scaling``.

    Parameters
    ----------
    trim : Trim
        Trim condition.
    scaling : {"normalized", "raw", "none"}
        Dynamic-pressure factor.

    Returns
    -------
    list of float
        ``[phi0, alpha0, beta0, theta0, V0, h0, qbar_ref, qbar_on]``.
    """
    if scaling not in ("normalized", "raw", "none"):
        raise ValueError(f"scaling: must be normalized, raw or none, got {scaling!r}")
    ang = trim.angles
    qref = trim.dynamic_pressure if scaling == "normalized" else 1.0
    return [ang["phi"], ang["alpha"], ang["beta"], ang["theta"], trim.speed,
            trim.altitude_ft * FT, qref, 0.0 if scaling == "none" else 1.0]


def sigma_pi_basis_values(x: ca.SX, z: ca.SX, u: ca.SX, values: Expr) -> ca.SX:
    """Eqs. (74)-(77) with the trim as symbols or numbers (for generated code).

    Parameters
    ----------
    x, z, u : casadi.SX
        Rates, ``z`` perturbations, actuator positions.
    values : casadi.SX, shape (8,)
        ``[phi0, alpha0, beta0, theta0, V0, h0, qbar_ref, qbar_on]``
        (:func:`basis_trim_values`): every feature is multiplied by
        ``1 + qbar_on (qbar / qbar_ref - 1)``.

    Returns
    -------
    casadi.SX, shape (35,)
    """
    phi0, alpha0, beta0, theta0, V0, h0, qref, qon = (values[i] for i in range(8))
    phi, alpha = phi0 + z[0], alpha0 + z[1]
    beta, theta = beta0 + z[2], theta0 + z[5]
    V = V0 * (1 + z[3])
    h = h0 * (1 + z[4])
    qbar = 0.5 * _rho_isa(h) * V**2
    s = 1 + qon * (qbar / qref - 1)
    p, q, r = x[0], x[1], x[2]
    C1 = ca.vertcat(x, alpha * x, beta * x)  # eq. (74)
    C2 = ca.vertcat(1, phi, theta, alpha, beta, alpha**2, beta**2, alpha * beta)  # eq. (75)
    C3 = ca.vertcat(u, alpha * u, beta * u)  # eq. (76)
    C4 = ca.vertcat(p * x, q * x, r * x)  # eq. (77)
    return s * ca.vertcat(C1, C2, C3, C4)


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
    return sigma_pi_basis_values(x, z, u, ca.DM(basis_trim_values(trim, scaling)))


@dataclass(frozen=True)
class SigmaPiBasis:
    """The GTM's basis as a loop takes it: ``Phi(x, u)`` of the plant state ``[x; z]``
    and the actuator positions (eqs. 74-77).

    Parameters
    ----------
    trim : Trim
        The trim condition.
    scaling : {"normalized", "raw", "none"}
        Dynamic-pressure factor (:func:`sigma_pi_basis`).
    """

    trim: Trim
    scaling: QbarScaling = "normalized"

    def __call__(self, x: ca.SX, u: ca.SX) -> ca.SX:
        """The 35 features at plant state ``x`` (9) and actuator positions ``u`` (3)."""
        return sigma_pi_basis(x[:3], x[3:], u, self.trim, self.scaling)
