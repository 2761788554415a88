"""The damaged Generic Transport Model of Section IV, its trim, atmosphere and actuators.

States ``x = [p q r]`` (rad/s) and ``z = [dphi dalpha dbeta dV/V dh/h dtheta]`` (rad, and
the two normalised perturbations), controls ``u = [da de dr]`` (rad, perturbations from
trim), as in eqs. (71)-(72) and (92)-(93). Defaults not published in the paper follow
PAPER_NOTES and are parameters, never hidden constants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.symbolic.types import Expr
from oc_mod.validation import as_matrix, check_positive, frozen

__all__ = [
    "AircraftModel",
    "SurfaceActuators",
    "Trim",
    "damaged_gtm",
    "standard_atmosphere",
    "symmetric_part",
]

FT = 0.3048  # m per ft


def standard_atmosphere(h_m: float) -> tuple[float, float]:
    """ISA troposphere: density (kg/m^3) and speed of sound (m/s) at altitude ``h_m`` (m).

    Parameters
    ----------
    h_m : float
        Geopotential altitude in metres, 0 to 11 000.

    Returns
    -------
    (rho, a) : tuple of float
    """
    if not 0.0 <= h_m <= 11000.0:
        raise OcModInputError("altitude", f"{h_m:g} m is outside the troposphere model "
                              "(0 to 11 000 m)")
    T = 288.15 - 0.0065 * h_m
    rho = 1.225 * (T / 288.15) ** 4.255876
    return rho, math.sqrt(1.4 * 287.05287 * T)


def _frozen(name: str, a: object, shape: tuple[int, int]) -> np.ndarray:
    return frozen(as_matrix(name, a, shape))


@dataclass(frozen=True)
class Trim:
    """Trim condition of Section IV (the damaged aircraft re-trimmed).

    Parameters
    ----------
    mach : float
        Mach number (0.6).
    altitude_ft : float
        Altitude in feet (15 000).
    alpha_deg, phi_deg : float
        Trim angle of attack (5.86) and bank angle (-3.16), degrees.
    beta_deg : float
        Trim sideslip (not given by the paper: 0).
    theta_deg : float or None
        Trim pitch attitude (not given: ``None`` takes ``alpha``, level flight to first
        order).
    delta_a_deg, delta_e_deg, delta_r_deg : float
        Trim aileron (27.32), elevator (-0.53) and rudder (-1.26) deflections, degrees.
    thrust_lb : float
        Trim thrust (13 951 lb); informative only, the linear model holds thrust fixed.
    """

    mach: float = 0.6
    altitude_ft: float = 15000.0
    alpha_deg: float = 5.86
    phi_deg: float = -3.16
    beta_deg: float = 0.0
    theta_deg: float | None = None
    delta_a_deg: float = 27.32
    delta_e_deg: float = -0.53
    delta_r_deg: float = -1.26
    thrust_lb: float = 13951.0

    def __post_init__(self) -> None:
        check_positive("mach", self.mach)
        check_positive("altitude_ft", self.altitude_ft, allow_zero=True)
        standard_atmosphere(self.altitude_ft * FT)

    @property
    def theta(self) -> float:
        """Trim pitch attitude, rad."""
        return math.radians(self.alpha_deg if self.theta_deg is None else self.theta_deg)

    @property
    def angles(self) -> dict[str, float]:
        """Trim ``phi, alpha, beta, theta`` in rad."""
        return {"phi": math.radians(self.phi_deg), "alpha": math.radians(self.alpha_deg),
                "beta": math.radians(self.beta_deg), "theta": self.theta}

    @property
    def surfaces(self) -> np.ndarray:
        """Trim ``[da, de, dr]`` in rad."""
        return np.radians([self.delta_a_deg, self.delta_e_deg, self.delta_r_deg])

    @property
    def altitude_m(self) -> float:
        """Altitude, m."""
        return self.altitude_ft * FT

    @property
    def speed(self) -> float:
        """True airspeed, m/s (Mach times the ISA speed of sound)."""
        return self.mach * standard_atmosphere(self.altitude_m)[1]

    @property
    def density(self) -> float:
        """ISA density at trim altitude, kg/m^3."""
        return standard_atmosphere(self.altitude_m)[0]

    @property
    def dynamic_pressure(self) -> float:
        """Trim dynamic pressure ``1/2 rho V^2``, Pa."""
        return 0.5 * self.density * self.speed**2


@dataclass(frozen=True)
class AircraftModel:
    """Linear aircraft model (71)-(72).

    ``x_dot = A11 x + A12 z + B1 u``, ``z_dot = A21 x + A22 z + B2 u``.

    Parameters
    ----------
    A11, A12, B1 : array_like
        Rate dynamics, 3x3, 3x6, 3x3.
    A21, A22, B2 : array_like
        Dynamics of ``z``, 6x3, 6x6, 6x3.
    name : str
        Label.
    """

    A11: np.ndarray
    A12: np.ndarray
    B1: np.ndarray
    A21: np.ndarray
    A22: np.ndarray
    B2: np.ndarray
    name: str = "custom"

    def __post_init__(self) -> None:
        for key, shape in (("A11", (3, 3)), ("A12", (3, 6)), ("B1", (3, 3)), ("A21", (6, 3)),
                           ("A22", (6, 6)), ("B2", (6, 3))):
            object.__setattr__(self, key, _frozen(key, getattr(self, key), shape))
        if np.linalg.matrix_rank(self.B1) < 3:
            raise OcModInputError("B1", "must be invertible: dynamic inversion (83) divides by it")

    def rhs(self, x: Expr, u: Expr) -> Expr:
        """Eqs. (92)-(93) on CasADi expressions: ``[x_dot; z_dot]`` of ``[x; z]`` and ``u``.

        Parameters
        ----------
        x : casadi.SX, shape (9,)
            ``[p q r; dphi dalpha dbeta dV/V dh/h dtheta]``.
        u : casadi.SX, shape (3,)
            Surface deflections reaching the plant.

        Returns
        -------
        casadi.SX, shape (9,)
        """
        import casadi as ca

        w, z = x[:3], x[3:]
        return ca.vertcat(self.A11 @ w + self.A12 @ z + self.B1 @ u,  # eq. (92)
                          self.A21 @ w + self.A22 @ z + self.B2 @ u)  # eq. (93)

    @property
    def A(self) -> np.ndarray:
        """Full 9x9 state matrix in ``[x; z]``."""
        return np.block([[self.A11, self.A12], [self.A21, self.A22]])

    @property
    def B(self) -> np.ndarray:
        """Full 9x3 input matrix."""
        return np.vstack([self.B1, self.B2])

    @classmethod
    def from_full(cls, A: object, B: object, name: str = "custom") -> AircraftModel:
        """Build from the full 9x9 ``A`` and 9x3 ``B`` in the state order ``[x; z]``.

        Parameters
        ----------
        A : array_like, shape (9, 9)
            State matrix.
        B : array_like, shape (9, 3)
            Input matrix.
        name : str, optional
            Label.

        Returns
        -------
        AircraftModel
        """
        A = as_matrix("A", A, (9, 9))
        B = as_matrix("B", B, (9, 3))
        return cls(A[:3, :3], A[:3, 3:], B[:3], A[3:, :3], A[3:, 3:], B[3:], name=name)


def damaged_gtm() -> AircraftModel:
    """The damaged GTM of eqs. (92)-(93) (28 % loss of the left wing), the truth model."""
    a = np.array
    return AircraftModel(
        A11=a([[-1.3623, -0.2649, 0.5470], [-0.0659, -0.8949, 0.0151],
               [0.0835, -0.00417, -0.5130]]),
        A12=a([[0, -10.9768, -9.2449, -0.6380, 0.0004, 0],
               [-0.0007, -2.7042, -0.0120, -0.1409, -0.0004, 0],
               [0, 0.1845, 2.8755, -0.0149, 0, 0]]),
        B1=a([[3.2225, -0.0449, 1.4887], [0.3393, -3.4650, 0.0258],
              [-0.0123, 0.0007, -2.2949]]),
        A21=a([[1, 0, 0.1024], [-0.0059, 0.9722, 0.0004], [0.0978, -0.0001, -0.9849],
               [0.0001, -0.0014, -0.0006], [0, 0, 0], [0, 1, 0.0551]]),
        A22=a([[0, 0, 0, 0, 0, 0], [0.0028, -0.4802, 0.0238, -0.0648, 0.0304, 0],
               [0.0507, 0.0016, -0.1751, -0.1850, 0.0028, -0.0017],
               [0, -0.0453, 0.0044, -0.0082, 0, -0.0507], [0, -0.0423, 0, 0, 0, 0.0423],
               [0, 0, 0, 0, 0, 0]]),
        B2=a([[0, 0, 0], [0.0241, -0.0704, -0.0012], [0.0053, 0, 0.0604],
              [0.0018, -0.0048, -0.0028], [0, 0, 0], [0, 0, 0]]),
        name="damaged_gtm",
    )


#: Longitudinal members of the state ``[p q r phi alpha beta V h theta]`` and of ``u``.
LONGITUDINAL_STATES = (1, 4, 6, 7, 8)
LONGITUDINAL_INPUTS = (1,)


def symmetric_part(model: AircraftModel) -> AircraftModel:
    """The model with longitudinal/lateral-directional coupling removed (PAPER_NOTES default).

    Longitudinal: ``q, alpha, V, h, theta, delta_e``; lateral-directional: ``p, r, phi,
    beta, delta_a, delta_r``. Every entry of ``A`` and ``B`` linking the two is zeroed: a
    symmetric aircraft, so that the damage-induced coupling is the uncertainty ``f1``.

    Parameters
    ----------
    model : AircraftModel
        Usually :func:`damaged_gtm`.

    Returns
    -------
    AircraftModel
    """
    lon_x = np.isin(np.arange(9), LONGITUDINAL_STATES)
    lon_u = np.isin(np.arange(3), LONGITUDINAL_INPUTS)
    A = np.where(lon_x[:, None] == lon_x[None, :], model.A, 0.0)
    B = np.where(lon_x[:, None] == lon_u[None, :], model.B, 0.0)
    return AircraftModel.from_full(A, B, name=f"{model.name}_symmetric")


@dataclass(frozen=True)
class SurfaceActuators:
    """First-order actuators (84) with absolute position limits (Section IV).

    Parameters
    ----------
    rate : tuple of float
        ``lambda_a, lambda_e, lambda_r`` in 1/s (50 each).
    limits_deg : tuple of (float, float)
        Absolute position limits per surface, degrees: +-35 aileron and elevator, +-10
        rudder. The model's ``u`` is the perturbation from trim, so its limits are these
        minus the trim deflection (the aileron has 7.68 deg left upward).
    ideal : bool
        Ideal actuators, ``u = sat(u_c)`` (the paper's ``u ~ u_c`` when the actuators are
        fast). The actuator state is still integrated at ``rate`` and feeds the basis C3,
        which keeps ``Theta' Phi`` free of an algebraic loop.
    """

    rate: tuple[float, float, float] = (50.0, 50.0, 50.0)
    limits_deg: tuple[tuple[float, float], ...] = field(
        default=((-35.0, 35.0), (-35.0, 35.0), (-10.0, 10.0)))
    ideal: bool = False

    def __post_init__(self) -> None:
        if len(self.rate) != 3 or len(self.limits_deg) != 3:
            raise OcModInputError("actuators", "need three rates and three (low, high) limits")
        for i, r in enumerate(self.rate):
            check_positive(f"rate[{i}]", r)
        for i, (lo, hi) in enumerate(self.limits_deg):
            if not lo < hi:
                raise OcModInputError(f"limits_deg[{i}]", f"low {lo} must be below high {hi}")

    def perturbation_limits(self, trim: Trim) -> tuple[np.ndarray, np.ndarray]:
        """Limits on the perturbation ``u`` (rad): absolute limits minus trim.

        Parameters
        ----------
        trim : Trim
            The trim deflections.

        Returns
        -------
        (lo, hi) : tuple of numpy.ndarray
        """
        lim = np.radians(np.array(self.limits_deg, dtype=float))
        lo, hi = lim[:, 0] - trim.surfaces, lim[:, 1] - trim.surfaces
        for i in range(3):
            if not lo[i] < 0.0 < hi[i]:
                raise OcModInputError(f"limits_deg[{i}]", "trim deflection is not inside the "
                                      "position limits")
        return lo, hi
