"""``simulate``: one entry point for the GTM loop, one result type.

One call of the whole-horizon Function from :func:`oc_mod.loop.build_loop` runs the
simulation; its output reaches numpy in one conversion. A run that diverges is cut at the
first sample that leaves the model's range and reports when, never a NaN.
"""

from __future__ import annotations

import json
import math
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.integrate import run_horizon
from oc_mod.laws import AdaptiveLaw
from oc_mod.loop import N_STATE, OUTPUT_SLICES, STATE_SLICES, GTMLoop, build_loop
from oc_mod.validation import check_positive

__all__ = ["SIGNAL_UNITS", "DivergenceLimits", "SimulationResult", "simulate", "simulate_batch"]

DEG = 180.0 / math.pi
T = TypeVar("T")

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


def _signals(out: np.ndarray, loop: GTMLoop) -> dict[str, np.ndarray]:
    """The signals of a result: ``out``'s rows converted *in place* and returned as views.

    ``out`` belongs to the result from here on. Converting in place allocates nothing,
    which matters for batches of thousands of runs; each formula performs the operations
    a fresh-array version would, in the same order.
    """
    o = {k: out[sl] for k, sl in OUTPUT_SLICES.items()}
    ang = loop.trim.angles
    trim_u = np.degrees(loop.trim.surfaces)[:, None]
    for name in ("x", "xm", "u", "uc"):
        o[name] *= DEG
    o["u"] += trim_u
    o["uc"] += trim_u
    z, ixm = o["z"], o["ixm"]
    for row, angle in ((z[0], "phi"), (z[5], "theta"), (z[1], "alpha"), (z[2], "beta")):
        row += ang[angle]
        row *= DEG
    ixm[0] += ang["phi"]
    ixm[1] += ang["theta"]
    ixm *= DEG
    z[3] += 1.0
    z[3] *= loop.trim.speed
    z[4] += 1.0
    z[4] *= loop.trim.altitude_m
    J = o["J"][0]
    np.maximum(J, 0.0, out=J)
    np.sqrt(J, out=J)
    J *= DEG
    u, uc, x, xm = o["u"], o["uc"], o["x"], o["xm"]
    return {
        "p": x[0], "q": x[1], "r": x[2], "p_m": xm[0], "q_m": xm[1], "r_m": xm[2],
        "phi": z[0], "theta": z[5], "alpha": z[1], "beta": z[2],
        "phi_m": ixm[0], "theta_m": ixm[1], "psi_m": ixm[2],
        "V": z[3], "h": z[4],
        "delta_a": u[0], "delta_e": u[1], "delta_r": u[2],
        "delta_a_cmd": uc[0], "delta_e_cmd": uc[1], "delta_r_cmd": uc[2],
        "theta_norm": o["theta_norm"][0], "tracking_error_l2": J,
    }


def _first_divergence(out: np.ndarray, limits: DivergenceLimits,
                      peak: np.ndarray | None = None, total: np.ndarray | None = None
                      ) -> tuple[int | None, str | None]:
    """First sample out of range and why; ``peak`` and ``total`` (each signal's largest
    ``|value|`` and sum, from a batch run) spare reading ``out`` for a run in range."""
    sl = dict(OUTPUT_SLICES)
    z = sl["z"]
    checks = [  # (why, rows, scale to the limit's unit, limit)
        (f"rate beyond {limits.rate_deg_s:g} deg/s", sl["x"], DEG, limits.rate_deg_s),
        (f"alpha or beta perturbation beyond {limits.angle_deg:g} deg",
         slice(z.start + 1, z.start + 3), DEG, limits.angle_deg),
        (f"weight norm beyond {limits.weight_norm:g}", sl["theta_norm"], 1.0,
         limits.weight_norm),
    ]
    # A NaN or inf anywhere makes a sum non-finite. Without one, each limit is first
    # tested on the largest value only (scaling is monotone): a few reductions for a run
    # that stays in range, most runs of a sweep.
    if peak is None or total is None:
        with np.errstate(invalid="ignore", over="ignore"):  # inf - inf: not finite, as meant
            finite = bool(np.isfinite(out.sum()))
        peaks = [np.max(np.abs(out[rows])) for _, rows, _, _ in checks] if finite else None
    else:
        finite = bool(np.all(np.isfinite(total)))
        peaks = [np.max(peak[rows]) for _, rows, _, _ in checks]
    first, reason = None, None
    if not finite:
        idx = np.flatnonzero(~np.all(np.isfinite(out), axis=0))
        first, reason = int(idx[0]), "non-finite value"
    for c, (why, rows, scale, lim) in enumerate(checks):
        if finite and not peaks[c] * scale > lim:  # type: ignore[index]
            continue
        with np.errstate(invalid="ignore"):
            idx = np.flatnonzero(np.max(np.abs(out[rows]), axis=0) * scale > lim)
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
    y0 = _initial_state(x0, z0)
    R = _stage_command(loop, fns, dt)
    t1 = time.perf_counter()
    out = run_horizon(fns.h, y0, R, gamma, k, delay=delay, dt=dt, backend=backend)
    run_s = time.perf_counter() - t1
    return _result(out, loop, limits, law=kind, gamma=gamma, k=k, delay=delay, dt=dt, tf=tf,
                   method=method, build_s=build_s, run_s=run_s, meta={"backend": backend})


def _initial_state(x0: object, z0: object, index: int | None = None) -> np.ndarray:
    """The loop's state at t = 0 from ``x0`` and ``z0`` (trim where omitted)."""
    y0 = np.zeros(N_STATE)
    for name, v in (("x0", x0), ("z0", z0)):
        if v is not None:
            sl = STATE_SLICES[name[0]]
            arr = np.asarray(v, dtype=float)
            where = name if index is None else f"{name}[{index}]"
            if np.shape(arr) not in ((sl.stop - sl.start,), (sl.stop - sl.start, 1)) or \
                    not np.all(np.isfinite(arr)):
                raise OcModInputError(where, f"must be {sl.stop - sl.start} finite numbers, "
                                      f"got shape {np.shape(v)}")
            y0[sl] = arr.ravel()
    return y0


def _stage_command(loop: GTMLoop, fns: object, dt: float) -> np.ndarray:
    """The command at every stage time of every step, stages stacked (rows)."""
    tk = dt * np.arange(fns.n_padded)
    return np.concatenate([loop.command(tk + c * dt) for c in fns.stages], axis=0)


def _result(out: np.ndarray, loop: GTMLoop, limits: DivergenceLimits, *, law: str,
            gamma: float, k: float, delay: float, dt: float, tf: float, method: str,
            build_s: float, run_s: float, meta: dict, peak: np.ndarray | None = None,
            total: np.ndarray | None = None, t: np.ndarray | None = None
            ) -> SimulationResult:
    """Cut ``out`` (signals x samples t_0..t_N) at its first divergence; wrap it up.
    ``t``: the sample times, shared read-only by the runs of a batch."""
    t = dt * np.arange(out.shape[1]) if t is None else t
    first, reason = _first_divergence(out, limits, peak, total)
    if first is not None:
        out, t = out[:, :first], t[:first]
    return SimulationResult(
        t=t, signals=_signals(out, loop), law=law, gamma=gamma, k=k, delay=delay, dt=dt,
        tf=tf, method=method, stable=first is None,
        diverged_at=None if first is None else float(dt * first), divergence_reason=reason,
        build_s=build_s, run_s=run_s, meta=meta,
    )


def _per_run(name: str, value: object, n_runs: int, size: int | None) -> list[object]:
    """``value`` shared by every run, or one per run (a sequence of ``n_runs``)."""
    if value is None:
        return [None] * n_runs
    arr = np.asarray(value, dtype=float)
    shared_ndim = 0 if size is None else 1
    if arr.ndim == shared_ndim:
        return [value] * n_runs
    if arr.shape[0] != n_runs:
        raise OcModInputError(name, f"give one value for every run or one per run ({n_runs}), "
                              f"got {arr.shape[0]}")
    return list(arr)


def simulate_batch(
    laws: Sequence[AdaptiveLaw | None],
    *,
    loop: GTMLoop | None = None,
    tf: float = 40.0,
    dt: float = 0.005,
    delay: float | Sequence[float] = 0.0,
    method: str = "rk4",
    limits: DivergenceLimits | None = None,
    x0: object = None,
    z0: object = None,
    delay_max: float | None = None,
    width: int = 8,
    threads: int | None = None,
    summarize: Callable[[SimulationResult], T] | None = None,
    backend: str = "auto",
    progress: bool = False,
) -> list[SimulationResult] | list[T]:
    """Simulate many runs of the GTM loop in lock-step groups of compiled C.

    Runs of one law kind share one step Function; :mod:`oc_mod.codegen.batch` compiles it
    once per hash into a library advancing ``width`` runs per vector operation, and
    ``threads`` groups run at once (the library releases the GIL). Each run's result is
    what :func:`simulate` with ``backend="compiled"`` (and the same ``delay_max``) returns.

    Parameters
    ----------
    laws : sequence of AdaptiveLaw or None
        One law per run (kinds may be mixed; ``None`` is the baseline).
    loop : GTMLoop, optional
        Shared by every run, with its command.
    tf, dt : float, optional
        Horizon and step, s.
    delay : float or sequence of float, optional
        Input delay of every run, or one per run, s.
    method : {"rk4", "heun", "euler"}, optional
        Integrator.
    limits : DivergenceLimits, optional
        When a run counts as diverged.
    x0, z0 : array_like, optional
        Initial rates (3,) and ``z`` (6,), shared, or one row per run ``(n_runs, 3)``.
    delay_max : float, optional
        Run-time delay weights up to this. Default: a delay built in when every run has
        the same delay, else the largest delay.
    width : int, optional
        Runs per lock-step group (a power of two; 8 fills an AVX-512 register).
    threads : int, optional
        Groups run concurrently; the number of CPUs by default.
    summarize : callable, optional
        ``summarize(result)`` is returned instead of each result, computed in the worker
        thread as soon as its group is done; the signal buffers are then reused from group
        to group, so a campaign of thousands of runs holds only their summaries. What it
        returns must not keep views of the result's signals.
    backend : {"auto", "batch", "vm"}, optional
        ``batch``: lock-step compiled C (a compiler is required). ``vm``: one
        :func:`simulate` on CasADi's virtual machine per run. ``auto``: ``batch`` when a
        C compiler is present, else ``vm`` with one warning.
    progress : bool, optional
        A progress bar over the runs (tqdm).

    Returns
    -------
    list of SimulationResult, or of what ``summarize`` returns
        In the order of ``laws``; ``meta["backend"]`` is ``"batch"``, ``run_s`` the
        group's wall time shared out over its runs.

    Raises
    ------
    oc_mod.codegen.compiled.CompilerNotFoundError
        ``backend="batch"`` and no C compiler.
    """
    loop = GTMLoop() if loop is None else loop
    limits = DivergenceLimits() if limits is None else limits
    runs = [_law_of(law) for law in laws]
    n = len(runs)
    if n == 0:
        raise OcModInputError("laws", "give at least one run")
    tf = check_positive("tf", tf)
    dt = check_positive("dt", dt)
    delays = [check_positive(f"delay[{i}]", d, allow_zero=True)
              for i, d in enumerate(_per_run("delay", delay, n, None))]
    x0s, z0s = _per_run("x0", x0, n, 3), _per_run("z0", z0, n, 6)
    if delay_max is None and len(set(delays)) > 1:
        delay_max = max(delays)
    if delay_max is not None:
        delay_max = check_positive("delay_max", delay_max)
        if max(delays) > delay_max:
            raise OcModInputError("delay", f"{max(delays):g} s exceeds delay_max "
                                  f"{delay_max:g} s")
    threads = (os.cpu_count() or 1) if threads is None else int(threads)
    if threads < 1:
        raise OcModInputError("threads", f"must be at least 1, got {threads}")
    if backend not in ("auto", "batch", "vm"):
        raise OcModInputError("backend", f"must be auto, batch or vm, got {backend!r}")
    if backend != "vm":
        from oc_mod.codegen.compiled import resolve_backend

        backend = "batch" if resolve_backend(
            "compiled" if backend == "batch" else "auto") == "compiled" else "vm"
    from tqdm.auto import tqdm

    bar = tqdm(total=n, desc="runs", disable=not progress, leave=False)
    try:
        if backend == "vm":
            out_vm = []
            for i, law in enumerate(laws):
                res = simulate(law, loop=loop, tf=tf, dt=dt, delay=delays[i], method=method,
                               limits=limits, x0=x0s[i], z0=z0s[i], delay_max=delay_max)
                out_vm.append(res if summarize is None else summarize(res))
                bar.update()
            return out_vm
        return _run_batches(runs, delays, x0s, z0s, loop, limits, tf, dt, method, delay_max,
                            width, threads, summarize, bar)
    finally:
        bar.close()


def _run_batches(runs: list[tuple[str, float, float]], delays: list[float], x0s: list,
                 z0s: list, loop: GTMLoop, limits: DivergenceLimits, tf: float, dt: float,
                 method: str, delay_max: float | None, width: int, threads: int,
                 summarize: Callable | None, bar: object) -> list:
    """The lock-step part of :func:`simulate_batch` (inputs checked there)."""
    from concurrent.futures import ThreadPoolExecutor

    from oc_mod.codegen.batch import batch_stepper
    from oc_mod.integrate import carried_state

    n = len(runs)
    n_steps = max(1, math.ceil(tf / dt - 1e-9))
    by_kind: dict[str, list[int]] = {}
    for i, (kind, _, _) in enumerate(runs):
        by_kind.setdefault(kind, []).append(i)
    results: list = [None] * n
    local = threading.local()  # each worker thread's reused signal buffer (summarize)
    t_all = dt * np.arange(n_steps + 1)
    t_all.setflags(write=False)  # shared by every result of the batch
    lock = threading.Lock()
    jobs = []  # (runs of one group, their carried states, command, stepper, build time)
    for kind, idx in by_kind.items():
        t0 = time.perf_counter()
        fns = build_loop(loop, kind, dt, n_steps,
                         delay=0.0 if delay_max is not None else delays[0], method=method,
                         delay_max=delay_max)
        stepper = batch_stepper(fns.step, width)
        build_s = time.perf_counter() - t0
        R = np.ascontiguousarray(_stage_command(loop, fns, dt)[:, : n_steps + 1].T)
        S = np.stack([carried_state(fns.h, _initial_state(x0s[i], z0s[i], i), runs[i][1],
                                    runs[i][2], delay=delays[i], dt=dt) for i in idx], axis=1)
        jobs += [(idx[j:j + width], S[:, j:j + width], R, stepper, build_s)
                 for j in range(0, len(idx), width)]

    def advance(job: tuple) -> None:
        members, cols, R, stepper, build_s = job
        pad = np.repeat(cols[:, :1], width - cols.shape[1], axis=1)  # discarded lanes
        buf = None
        if summarize is not None:
            buf = getattr(local, "out", None)
            if buf is None or buf.shape != (width, stepper.n_out, R.shape[0]):
                buf = local.out = np.empty((width, stepper.n_out, R.shape[0]))
        t1 = time.perf_counter()
        _, out, peak, total = stepper.run(np.hstack([cols, pad]), R, out=buf)
        wall = time.perf_counter() - t1
        for lane, i in enumerate(members):
            kind_i, gamma, k = runs[i]
            res = _result(
                out[lane], loop, limits, law=kind_i, gamma=gamma, k=k, delay=delays[i],
                dt=dt, tf=tf, method=method, build_s=build_s, run_s=wall / len(members),
                meta={"backend": "batch", "width": width, "delay_max": delay_max},
                peak=peak[lane], total=total[lane], t=t_all)
            results[i] = res if summarize is None else summarize(res)
        with lock:
            bar.update(len(members))  # type: ignore[attr-defined]

    if threads == 1 or len(jobs) == 1:
        for job in jobs:
            advance(job)
    else:
        with ThreadPoolExecutor(max_workers=min(threads, len(jobs))) as pool:
            list(pool.map(advance, jobs))  # list(): re-raises a worker's exception
    return results
