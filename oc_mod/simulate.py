"""``simulate``: one entry point for the GTM loop, one result type.

One call of the whole-horizon Function from :func:`oc_mod.loop.build_loop` runs the
simulation; its output reaches numpy in one conversion. A run that diverges is cut at the
first sample that leaves the model's range and reports when, never a NaN.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.integrate import run_horizon
from oc_mod.laws import AdaptiveLaw
from oc_mod.loop import N_STATE, OUTPUT_SLICES, STATE_SLICES, GTMLoop, build_loop
from oc_mod.validation import check_positive

__all__ = ["SIGNAL_UNITS", "DivergenceLimits", "SimulationResult", "simulate"]

DEG = 180.0 / math.pi

#: Every signal of a result and its unit. Angles and surfaces are absolute (trim added).
SIGNAL_UNITS: dict[str, str] = {
    "p": "deg/s", "q": "deg/s", "r": "deg/s",
    "p_m": "deg/s", "q_m": "deg/s", "r_m": "deg/s",
    "phi": "deg", "theta": "deg", "alpha": "deg", "beta": "deg",
    "phi_m": "deg", "theta_m": "deg", "psi_m": "deg",
    "V": "m/s", "h": "m",
    "delta_a": "deg", "delta_e": "deg", "delta_r": "deg",
    "delta_a_cmd": "deg", "delta_e_cmd": "deg", "delta_r_cmd": "deg",
    "theta_norm": "-", "tracking_error_l2": "deg/s s^0.5",
}


@dataclass(frozen=True)
class DivergenceLimits:
    """Where the linear model stops meaning anything: past these a run has diverged.

    Parameters
    ----------
    rate_deg_s : float
        Largest ``|p|, |q|, |r|`` (573 deg/s = 10 rad/s).
    angle_deg : float
        Largest ``|dalpha|, |dbeta|`` perturbation.
    weight_norm : float
        Largest ``||Theta||_F``.
    """

    rate_deg_s: float = 573.0
    angle_deg: float = 57.3
    weight_norm: float = 1e6


@dataclass(frozen=True)
class SimulationResult:
    """The result of :func:`simulate`.

    Attributes
    ----------
    t : numpy.ndarray
        Times, s (cut at divergence).
    signals : dict of str to numpy.ndarray
        Every signal of :data:`SIGNAL_UNITS`, sampled at ``t``.
    law : str
        ``"baseline"``, ``"mrac"``, ``"sigma"``, ``"emod"`` or ``"ocm"``.
    gamma, k : float
        Adaptive gain and the law's own parameter (0 where unused).
    delay, dt, tf : float
        Input delay, step and requested horizon, s.
    method : str
        Integrator.
    stable : bool
        False when the run diverged.
    diverged_at : float or None
        Time of the first sample out of range.
    divergence_reason : str or None
        Which limit was crossed.
    build_s, run_s : float
        Wall time to build (0 when cached) and to run the whole-horizon Function.
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]
    law: str
    gamma: float
    k: float
    delay: float
    dt: float
    tf: float
    method: str
    stable: bool
    diverged_at: float | None = None
    divergence_reason: str | None = None
    build_s: float = 0.0
    run_s: float = 0.0
    meta: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        """Signal ``name`` (see :data:`SIGNAL_UNITS`)."""
        return self.signals[name]

    def metrics(self, loop: GTMLoop | None = None) -> dict[str, object]:
        """Summary figures (the JSON of ``oc-mod simulate`` and ``compare``).

        Parameters
        ----------
        loop : GTMLoop, optional
            For the aileron limits; the default loop when omitted.

        Returns
        -------
        dict
        """
        loop = GTMLoop() if loop is None else loop
        s = self.signals
        lo, hi = (np.degrees(v) + loop.trim.delta_a_deg
                  for v in (x[0] for x in loop.actuators.perturbation_limits(loop.trim)))
        da_cmd = s["delta_a_cmd"]
        sat = (da_cmd <= lo + 1e-9) | (da_cmd >= hi - 1e-9)
        return {
            "law": self.law, "gamma": self.gamma, "k": self.k, "delay_s": self.delay,
            "dt": self.dt, "method": self.method, "tf": self.tf, "stable": self.stable,
            "diverged_at": self.diverged_at,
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
            "weight_norm_final": float(s["theta_norm"][-1]),
            "build_s": self.build_s, "run_s": self.run_s,
        }

    def save(self, path: str | Path, *, overwrite: bool = False) -> Path:
        """Write the result as ``.npz`` (signals as arrays, settings as JSON).

        Parameters
        ----------
        path : str or pathlib.Path
            Destination; ``.npz`` is appended if missing.
        overwrite : bool, optional
            Replace an existing file.

        Returns
        -------
        pathlib.Path
        """
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(path.suffix + ".npz")
        if path.exists() and not overwrite:
            raise OcModInputError("out", f"{path} exists; choose another name or overwrite it "
                                  "explicitly")
        meta = {k: getattr(self, k) for k in ("law", "gamma", "k", "delay", "dt", "tf", "method",
                                               "stable", "diverged_at", "divergence_reason",
                                               "build_s", "run_s")}
        meta["meta"] = self.meta
        np.savez(path, t=self.t, __meta__=np.array(json.dumps(meta)),
                 **{f"sig_{k}": v for k, v in self.signals.items()})
        return path

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a result written by :meth:`save`.

        Parameters
        ----------
        path : str or pathlib.Path
            The ``.npz`` file.

        Returns
        -------
        SimulationResult
        """
        with np.load(Path(path), allow_pickle=False) as data:
            meta = json.loads(str(data["__meta__"]))
            signals = {k[4:]: np.array(data[k]) for k in data.files if k.startswith("sig_")}
            t = np.array(data["t"])
        return cls(t=t, signals=signals, **meta)


def _law_of(law: AdaptiveLaw | str | None) -> tuple[str, float, float]:
    if law is None or law == "baseline":
        return "baseline", 0.0, 0.0
    if isinstance(law, str):
        raise OcModInputError("law", f"pass an AdaptiveLaw with its gains for {law!r} (or None "
                              "for the baseline)")
    if np.ndim(law.gamma) != 0:
        raise OcModInputError("Gamma", "the GTM loop takes a scalar adaptive gain (Gamma = "
                              "gamma I)")
    return law.kind, float(law.gamma), float(law.k)


def _signals(out: np.ndarray, t: np.ndarray, loop: GTMLoop) -> dict[str, np.ndarray]:
    o = {k: out[sl] for k, sl in OUTPUT_SLICES.items()}
    ang = loop.trim.angles
    trim_u = np.degrees(loop.trim.surfaces)[:, None]
    u, uc = o["u"] * DEG + trim_u, o["uc"] * DEG + trim_u
    z = o["z"]
    return {
        "p": o["x"][0] * DEG, "q": o["x"][1] * DEG, "r": o["x"][2] * DEG,
        "p_m": o["xm"][0] * DEG, "q_m": o["xm"][1] * DEG, "r_m": o["xm"][2] * DEG,
        "phi": (ang["phi"] + z[0]) * DEG, "theta": (ang["theta"] + z[5]) * DEG,
        "alpha": (ang["alpha"] + z[1]) * DEG, "beta": (ang["beta"] + z[2]) * DEG,
        "phi_m": (ang["phi"] + o["ixm"][0]) * DEG, "theta_m": (ang["theta"] + o["ixm"][1]) * DEG,
        "psi_m": o["ixm"][2] * DEG,
        "V": loop.trim.speed * (1 + z[3]), "h": loop.trim.altitude_m * (1 + z[4]),
        "delta_a": u[0], "delta_e": u[1], "delta_r": u[2],
        "delta_a_cmd": uc[0], "delta_e_cmd": uc[1], "delta_r_cmd": uc[2],
        "theta_norm": o["theta_norm"][0],
        "tracking_error_l2": np.sqrt(np.maximum(o["J"][0], 0.0)) * DEG,
    }


def _first_divergence(out: np.ndarray, limits: DivergenceLimits) -> tuple[int | None, str | None]:
    o = {k: out[sl] for k, sl in OUTPUT_SLICES.items()}
    checks = [
        ("non-finite value", ~np.all(np.isfinite(out), axis=0)),
        (f"rate beyond {limits.rate_deg_s:g} deg/s",
         np.max(np.abs(o["x"]), axis=0) * DEG > limits.rate_deg_s),
        (f"alpha or beta perturbation beyond {limits.angle_deg:g} deg",
         np.max(np.abs(o["z"][1:3]), axis=0) * DEG > limits.angle_deg),
        (f"weight norm beyond {limits.weight_norm:g}", o["theta_norm"][0] > limits.weight_norm),
    ]
    first, reason = None, None
    for why, bad in checks:
        with np.errstate(invalid="ignore"):
            idx = np.flatnonzero(bad)
        if idx.size and (first is None or idx[0] < first):
            first, reason = int(idx[0]), why
    return first, reason


def simulate(
    law: AdaptiveLaw | str | None = None,
    *,
    loop: GTMLoop | None = None,
    tf: float = 40.0,
    dt: float = 0.005,
    delay: float = 0.0,
    method: str = "rk4",
    limits: DivergenceLimits | None = None,
    x0: object = None,
    z0: object = None,
    backend: str = "vm",
    delay_max: float | None = None,
) -> SimulationResult:
    """Simulate the damaged-GTM loop under one adaptive law.

    Parameters
    ----------
    law : AdaptiveLaw or None
        The law and its gains (scalar ``Gamma``); ``None`` or ``"baseline"`` for no
        adaptation.
    loop : GTMLoop, optional
        Models, trim, actuators, reference model, command; Section IV defaults.
    tf : float, optional
        Horizon, s.
    dt : float, optional
        Fixed step, s.
    delay : float, optional
        Input delay between actuators and plant, s (``>= 0``, any value).
    method : {"rk4", "heun", "euler"}, optional
        Integrator.
    limits : DivergenceLimits, optional
        When a run counts as diverged.
    x0 : array_like, shape (3,), optional
        Initial rates ``[p q r]`` (rad/s); trim (zero) by default.
    z0 : array_like, shape (6,), optional
        Initial ``[dphi dalpha dbeta dV/V dh/h dtheta]``; trim by default.
    backend : {"vm", "compiled", "auto"}, optional
        CasADi's virtual machine, the whole-horizon Function compiled to C and cached
        (:mod:`oc_mod.codegen.compiled`), or compiled when a compiler is present.
    delay_max : float, optional
        Build with run-time delay weights serving any delay up to this (one Function, and
        one compiled library, for a whole delay-margin bisection).

    Returns
    -------
    SimulationResult
    """
    loop = GTMLoop() if loop is None else loop
    limits = DivergenceLimits() if limits is None else limits
    kind, gamma, k = _law_of(law)
    tf = check_positive("tf", tf)
    dt = check_positive("dt", dt)
    delay = check_positive("delay", delay, allow_zero=True)
    n_steps = max(1, math.ceil(tf / dt - 1e-9))
    t0 = time.perf_counter()
    from oc_mod.codegen.compiled import resolve_backend

    backend = resolve_backend(backend)
    if delay_max is not None and delay > delay_max:
        raise OcModInputError("delay", f"{delay:g} s exceeds delay_max {delay_max:g} s")
    fns = build_loop(loop, kind, dt, n_steps, delay=0.0 if delay_max is not None else delay,
                     method=method, delay_max=delay_max)
    if backend == "compiled":  # compiling or loading the library counts as building
        from oc_mod.codegen.compiled import compiled_cached

        compiled_cached(fns.horizon)
    build_s = time.perf_counter() - t0
    y0 = np.zeros(N_STATE)
    for name, v in (("x0", x0), ("z0", z0)):
        if v is not None:
            sl = STATE_SLICES[name[0]]
            arr = np.asarray(v, dtype=float)
            if np.shape(arr) not in ((sl.stop - sl.start,), (sl.stop - sl.start, 1)) or \
                    not np.all(np.isfinite(arr)):
                raise OcModInputError(name, f"must be {sl.stop - sl.start} finite numbers, got "
                                      f"shape {np.shape(v)}")
            y0[sl] = arr.ravel()
    tk = dt * np.arange(fns.n_padded)
    R = np.concatenate([loop.command(tk + c * dt) for c in fns.stages], axis=0)
    t1 = time.perf_counter()
    out = run_horizon(fns.h, y0, R, gamma, k, delay=delay, dt=dt, backend=backend)
    run_s = time.perf_counter() - t1
    t = dt * np.arange(n_steps + 1)
    first, reason = _first_divergence(out, limits)
    if first is not None:
        out, t = out[:, :first], t[:first]
    return SimulationResult(
        t=t, signals=_signals(out, t, loop), law=kind, gamma=gamma, k=k, delay=delay, dt=dt,
        tf=tf, method=method, stable=first is None,
        diverged_at=None if first is None else float(dt * first), divergence_reason=reason,
        build_s=build_s, run_s=run_s, meta={"backend": backend},
    )
