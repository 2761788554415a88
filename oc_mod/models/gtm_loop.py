"""The damaged-GTM flight-control loop of Sections III-IV as an :class:`AdaptiveLoop`.

* truth plant: the damaged GTM (92)-(93); design model of the inversion: its symmetric
  part (PAPER_NOTES default);
* reference model (82) with Section IV's frequencies, ``G = K_i``; PI + dynamic inversion
  (83); error model (86)-(87) with ``Q = 2 I``;
* first-order actuators (84), 50 /s, position limits on the absolute deflections;
* the sigma-pi basis (74)-(77) of the state and the actuator positions;
* Section IV's pilot command; named signals in degrees with the trim added.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.loops._inputs import CommandLike
from oc_mod.loops.loop import AdaptiveLoop
from oc_mod.loops.parts import Actuators, Channel, Limit, Robustness
from oc_mod.models.basis import QbarScaling, SigmaPiBasis
from oc_mod.models.command import PitchDoublets
from oc_mod.models.gtm import AircraftModel, SurfaceActuators, Trim, damaged_gtm, symmetric_part
from oc_mod.models.reference import GTM_OMEGA, GTM_ZETA

__all__ = ["GTM_SIGNAL_UNITS", "GTMMetrics", "gtm_loop"]

DEG = 180.0 / math.pi

#: The GTM's named signals and their units. Angles and surfaces are absolute (trim added).
GTM_SIGNAL_UNITS: dict[str, str] = {
    "p": "deg/s", "q": "deg/s", "r": "deg/s",
    "p_m": "deg/s", "q_m": "deg/s", "r_m": "deg/s",
    "phi": "deg", "theta": "deg", "alpha": "deg", "beta": "deg",
    "phi_m": "deg", "theta_m": "deg", "psi_m": "deg",
    "V": "m/s", "h": "m",
    "delta_a": "deg", "delta_e": "deg", "delta_r": "deg",
    "delta_a_cmd": "deg", "delta_e_cmd": "deg", "delta_r_cmd": "deg",
    "tracking_error_l2": "deg/s s^0.5",
}


def _channels(trim: Trim) -> tuple[Channel, ...]:
    ang, su = trim.angles, np.degrees(trim.surfaces)
    u = GTM_SIGNAL_UNITS
    ch = [Channel(a, u[a], "x", i, DEG) for i, a in enumerate("pqr")]
    ch += [Channel(f"{a}_m", u[a], "x_m", i, DEG) for i, a in enumerate("pqr")]
    ch += [Channel(name, "deg", "x", i, DEG, ang[name]) for i, name in
           ((3, "phi"), (8, "theta"), (4, "alpha"), (5, "beta"))]
    ch += [Channel("phi_m", "deg", "x_m_int", 0, DEG, ang["phi"]),
           Channel("theta_m", "deg", "x_m_int", 1, DEG, ang["theta"]),
           Channel("psi_m", "deg", "x_m_int", 2, DEG)]
    ch += [Channel("V", "m/s", "x", 6, trim.speed, 1.0),
           Channel("h", "m", "x", 7, trim.altitude_m, 1.0)]
    for j, s in enumerate("aer"):
        ch += [Channel(f"delta_{s}", "deg", "u", j, DEG, 0.0, float(su[j])),
               Channel(f"delta_{s}_cmd", "deg", "u_c", j, DEG, 0.0, float(su[j]))]
    ch.append(Channel("tracking_error_l2", u["tracking_error_l2"], "tracking_error_l2", 0, DEG))
    return tuple(ch)


@dataclass(frozen=True)
class GTMMetrics:
    """The summary figures of a GTM run (the table of ``oc-mod compare``).

    Parameters
    ----------
    trim : Trim
        For the absolute aileron limits.
    actuators : SurfaceActuators
        The surfaces' limits.
    """

    trim: Trim
    actuators: SurfaceActuators

    def __call__(self, res: Any) -> dict[str, Any]:
        """The figures of ``res`` (a GTM :class:`~oc_mod.sim.result.SimulationResult`).

        ``res`` is typed ``Any``: the result type lives in ``sim/``, a layer above this one.
        """
        s = res.signals
        lo, hi = (np.degrees(v) + self.trim.delta_a_deg
                  for v in (x[0] for x in self.actuators.perturbation_limits(self.trim)))
        da_cmd = s["delta_a_cmd"]
        sat = (da_cmd <= lo + 1e-9) | (da_cmd >= hi - 1e-9)
        return {
            **res.law.fields(), "delay": res.delay,
            "dt": res.dt, "method": res.method, "tf": res.tf, "stable": res.stable,
            "diverged_at": res.diverged_at,
            "peak_roll_rate_deg_s": float(np.max(np.abs(s["p"]))),
            "peak_pitch_rate_deg_s": float(np.max(np.abs(s["q"]))),
            "peak_yaw_rate_deg_s": float(np.max(np.abs(s["r"]))),
            "pitch_rate_rms_error_deg_s": float(np.sqrt(np.mean((s["q_m"] - s["q"]) ** 2))),
            "tracking_error_l2": float(s["tracking_error_l2"][-1]),
            "bank_angle_min_deg": float(np.min(s["phi"])),
            "bank_angle_max_deg": float(np.max(s["phi"])),
            "peak_sideslip_deg": float(np.max(np.abs(s["beta"]))),
            "aileron_saturated_fraction": float(np.mean(sat)),
            "rudder_range_deg": [float(np.min(s["delta_r"])), float(np.max(s["delta_r"]))],
            "weight_norm_final": float(res.generic("theta_norm")[-1]),
            "build_s": res.build_s, "run_s": res.run_s,
        }


def gtm_loop(*, truth: AircraftModel | None = None, design: AircraftModel | None = None,
             trim: Trim | None = None, actuators: SurfaceActuators | None = None,
             omega: tuple[float, float, float] = GTM_OMEGA,
             zeta: tuple[float, float, float] = GTM_ZETA, q: float = 2.0,
             qbar_scaling: QbarScaling = "normalized", command: CommandLike = None,
             saturation: bool = True, x0: object = None, tf: float = 40.0,
             dt: float = 0.005) -> AdaptiveLoop:
    """The damaged-GTM loop (Section IV's defaults throughout).

    Parameters
    ----------
    truth : AircraftModel, optional
        Plant simulated: the damaged GTM (92)-(93).
    design : AircraftModel, optional
        Model of the dynamic inversion (83); the symmetric part of ``truth`` by default.
    trim : Trim, optional
        Trim condition.
    actuators : SurfaceActuators, optional
        Rates and absolute position limits.
    omega : tuple of float
        Reference-model natural frequencies, rad/s, roll/pitch/yaw.
    zeta : tuple of float
        Reference-model damping ratios, roll/pitch/yaw.
    q : float
        ``Q = q I`` in eq. (12).
    qbar_scaling : {"normalized", "raw", "none"}
        Dynamic-pressure factor of the basis.
    command : callable, optional
        Pilot command ``[delta_lat, delta_lon, delta_rud](t)``; Section IV's doublets.
    saturation : bool
        Apply the actuator position limits.
    x0 : array_like, shape (9,), optional
        Initial ``[p q r dphi dalpha dbeta dV/V dh/h dtheta]``; trim by default.
    tf : float
        Default horizon, s.
    dt : float
        Default step, s.

    Returns
    -------
    AdaptiveLoop

    Examples
    --------
    >>> import oc_mod
    >>> gtm = oc_mod.gtm_loop()
    >>> gtm.n, gtm.m, gtm.p
    (9, 35, 3)
    """
    truth = damaged_gtm() if truth is None else truth
    design = symmetric_part(truth) if design is None else design
    trim = Trim() if trim is None else trim
    act = SurfaceActuators() if actuators is None else actuators
    if qbar_scaling not in ("normalized", "raw", "none"):
        raise OcModInputError("qbar_scaling", "must be normalized, raw or none, got "
                              f"{qbar_scaling!r}")
    lo, hi = act.perturbation_limits(trim)
    spec_act = Actuators(bandwidth=act.rate, lower=tuple(lo) if saturation else None,
                         upper=tuple(hi) if saturation else None, ideal=act.ideal)
    rate_lim, ang_lim = 573.0, 57.3
    return AdaptiveLoop.dynamic_inversion(
        truth.A, truth.B, design=(design.A, design.B), rates=3, omega=omega, zeta=zeta, q=q,
        basis=SigmaPiBasis(trim, qbar_scaling), basis_inputs="x,u", truth=truth.rhs,
        actuators=spec_act, command=PitchDoublets() if command is None else command, x0=x0,
        tf=tf, dt=dt, name="gtm",
        state_names=("p", "q", "r", "dphi", "dalpha", "dbeta", "dV_V", "dh_h", "dtheta"),
        state_units=("rad/s",) * 3 + ("rad",) * 3 + ("-", "-", "rad"),
        input_names=("da", "de", "dr"), input_units=("rad",) * 3,
        command_names=("lat", "lon", "rud"), command_units=("rad",) * 3,
        channels=_channels(trim), tracking=(("p_m", "p"), ("q_m", "q"), ("r_m", "r")),
        limits=(Limit(f"rate beyond {rate_lim:g} deg/s", "x", (0, 1, 2), rate_lim, DEG),
                Limit(f"alpha or beta perturbation beyond {ang_lim:g} deg", "x", (4, 5),
                      ang_lim, DEG)),
        # the margin scenario: one doublet (over by 14 s), 30 s, the last 10 s judged; the
        # tail detrended (the GTM's slow real modes, see oc_mod.analysis.stability)
        robustness=Robustness(command=PitchDoublets(count=1), tf=30.0, tail=10.0, floor=1e-6,
                              detrend=2, omega_min=0.1),
        metrics=GTMMetrics(trim, act))
