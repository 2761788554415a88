"""The one result type of a simulation, for every loop.

A result holds the recorded signals of the run as one array (signals x samples) and
serves them by name, converted on first access:

* generic, in the model's units, for every loop: ``x``, ``x_m``, ``u``, ``u_c``, ``r``
  (alias ``command``) as ``(samples, size)`` arrays, ``theta_norm``,
  ``tracking_error_l2`` (``sqrt(int |x_m - x|^2)``) and ``tracking_error`` (``x_m - x`` of
  the tracked states); with extended recording ``e``, ``Phi``, ``Theta``, ``f``, ``eps``,
  ``w_tilde``;
* the loop's named channels (:class:`oc_mod.loops.Channel`), 1-D, in their units: the
  GTM's ``p, q, r, phi, ...`` in degrees, a user's ``phi``, ``p``... A channel name wins
  over a generic one (the GTM's yaw rate ``r``, a user's state ``x`` or input ``u``); the
  generic signal is then :meth:`SimulationResult.generic` (the toolkit reads every generic
  signal so).
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.laws import Law, law_from_fields
from oc_mod.outputs import atomic_write_bytes
from oc_mod.sim.signals import GENERIC_PREFIX, Signals
from oc_mod.sim.stiffness import NEAR, weight_step_order

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop
    from oc_mod.sim.run import Resume

__all__ = ["BLOWUP_FRACTION", "Signals", "SimulationResult", "blowup_onset",
           "first_divergence"]

#: What :meth:`SimulationResult.save` writes beside the law and the signals.
_SAVED = ("delay", "dt", "tf", "method", "stable", "diverged_at", "divergence_reason",
          "build_s", "run_s", "weight_step", "stiffness", "stiffness_bound", "decay_ratio")


@dataclass(frozen=True)
class SimulationResult:
    """The result of :func:`oc_mod.simulate` for any loop.

    Attributes
    ----------
    t : numpy.ndarray
        Times, s (cut at divergence).
    signals : Mapping of str to numpy.ndarray
        Every signal by name (see the module text).
    law : Law
        The law and its gains (:class:`oc_mod.laws.Baseline` for no adaptation).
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
    meta : dict
        Backend and other run facts.
    loop : AdaptiveLoop or None
        The loop simulated (not saved by :meth:`save`).
    weight_step : str
        ``"exact"``, ``"coupled"`` or ``"none"`` (a law without weights).
    stiffness : float
        The run's largest stiffness ratio (:mod:`oc_mod.sim.stiffness`): how close the
        step came to its stability bound.
    stiffness_bound : float
        The ratio at which the step stops being stable.
    stiffness_before : float or None
        For a run that diverged: the largest stiffness ratio before the blow-up, up to the
        first sample at which a watched signal reached :data:`BLOWUP_FRACTION` of its
        limit (the ratio at the blow-up itself is set by the blow-up, whatever its cause).
        ``None`` for a run in range.
    decay_ratio : float
        ``dt`` times the weight flow's fastest own decay rate along the run (the rate the
        exact weight step absorbs): the split step is second order in ``dt`` below
        :data:`oc_mod.sim.stiffness.STIFF_DECAY`, first order beyond (the stiff limit;
        :meth:`numerics`).
    resume : object or None
        Where the run stopped, for :func:`oc_mod.sim.run.extend` (None for a loaded, a cut
        or a buffer-sharing batch result; not saved).

    Examples
    --------
    >>> import oc_mod
    >>> res = oc_mod.simulate(oc_mod.scalar_loop(), oc_mod.MRAC(10.0), tf=2.0)
    >>> res.tf, res["x"].shape, "tracking_error_l2" in res.metrics()
    (2.0, (2001, 1), True)
    """

    t: np.ndarray
    signals: Mapping
    law: Law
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
    loop: AdaptiveLoop | None = field(default=None, repr=False, compare=False)
    weight_step: str = "exact"
    stiffness: float = 0.0
    stiffness_bound: float = 0.0
    stiffness_before: float | None = None
    decay_ratio: float = 0.0
    resume: Resume | None = field(default=None, repr=False, compare=False)

    def __getitem__(self, name: str) -> np.ndarray:
        """Signal ``name``."""
        return self.signals[name]

    def generic(self, name: str) -> np.ndarray:
        """The generic signal ``name`` (``x``, ``x_m``, ``u``, ``u_c``, ``e``, ``Theta``...),
        even where a channel of the loop has the same name.

        Parameters
        ----------
        name : str
            A generic signal's name (see the module text).

        Returns
        -------
        numpy.ndarray
        """
        sig = self.signals
        if isinstance(sig, Signals):
            return sig.generic(name)
        return sig.get(GENERIC_PREFIX + name, sig[name])  # a loaded result: saved apart if hidden

    def tracking_channels(self) -> tuple[np.ndarray, np.ndarray]:
        """``(error, reference)``: tracked-channel errors and references, ``(k, samples)``.

        In the channels' units (the GTM's deg/s): what the gain limit, the delay margin's
        criterion and the plots read.

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
        """
        pairs = self.loop.tracking if self.loop is not None else ()
        if not pairs:
            raise OcModInputError("loop", "the result has no loop: its tracking pairs are "
                                  "unknown")
        ref = np.vstack([self[a] for a, _ in pairs])
        err = np.vstack([self[a] - self[b] for a, b in pairs])
        return err, ref

    def metrics(self, loop: AdaptiveLoop | None = None) -> dict[str, Any]:
        """Summary figures (the JSON of ``oc-mod simulate`` and ``compare``).

        Parameters
        ----------
        loop : AdaptiveLoop, optional
            The loop (the one simulated by default); its ``metrics`` hook when it has one.

        Returns
        -------
        dict
            The loop's figures, then :meth:`numerics`.
        """
        loop = self.loop if loop is None else loop
        if loop is not None and loop.metrics is not None:
            return {**loop.metrics(self), **self.numerics()}
        return {**generic_metrics(self, loop), **self.numerics()}

    def numerics(self) -> dict[str, Any]:
        """How the run was integrated, how accurate its step is, and whether the integrator
        limited it.

        Returns
        -------
        dict
            ``weight_step``, ``stiffness_ratio`` (largest along the run),
            ``stiffness_bound``, ``stiffness_ratio_before_blowup`` (a diverged run's),
            ``limited_by`` (``"integrator"`` for a run that diverged within a factor two of
            its step's stability bound before the blow-up, or whose ratio went past the
            bound in range, else ``"loop"``), and ``order``: the step's order of accuracy
            in ``dt`` in this run's regime (:data:`oc_mod.sim.stiffness.ORDERS`, measured
            there), with ``decay_ratio``.
        """
        # a divergence is the integrator's by the ratio before the blow-up, not at it
        ratio = self.stiffness if self.stiffness_before is None else self.stiffness_before
        near = self.stiffness_bound > 0 and ratio >= NEAR * self.stiffness_bound
        past = self.stiffness_bound > 0 and ratio > self.stiffness_bound
        return {"weight_step": self.weight_step, "stiffness_ratio": self.stiffness,
                "stiffness_bound": self.stiffness_bound,
                "stiffness_ratio_before_blowup": self.stiffness_before,
                "limited_by": "integrator" if (near and not self.stable) or past else "loop",
                "decay_ratio": self.decay_ratio,
                "order": weight_step_order(self.weight_step, self.method, self.decay_ratio)}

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
        meta = {k: getattr(self, k) for k in _SAVED}
        meta["law"] = self.law.fields()
        meta["meta"] = self.meta
        buf = io.BytesIO()
        hidden = self.signals.shadowed() if isinstance(self.signals, Signals) else []
        arrays: dict[str, Any] = {f"sig_{k}": v for k, v in self.signals.items()}
        arrays.update({f"sig_{GENERIC_PREFIX}{k}": self.generic(k) for k in hidden})
        np.savez(buf, t=self.t, __meta__=np.array(json.dumps(meta)), **arrays)

        atomic_write_bytes(path, buf.getvalue())  # an interrupted save leaves no half file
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
        try:
            with np.load(Path(path), allow_pickle=False) as data:
                meta = json.loads(str(data["__meta__"]))
                signals = {k[4:]: np.array(data[k]) for k in data.files if k.startswith("sig_")}
                t = np.array(data["t"])
        except (OSError, KeyError, ValueError) as exc:
            raise OcModInputError("path", f"{path} is not a result saved by oc-mod "
                                  f"({type(exc).__name__})") from None
        try:
            law = law_from_fields(meta.pop("law") if isinstance(meta.get("law"), dict) else
                                  {k: meta.pop(k, None) for k in ("law", "gamma", "k")})
            return cls(t=t, signals=signals, law=law,
                       **{k: meta[k] for k in (*_SAVED, "meta") if k in meta})
        except (TypeError, OcModInputError) as exc:
            raise OcModInputError("path", f"{path} is not a result saved by oc-mod ({exc})"
                                  ) from None


def generic_metrics(res: SimulationResult, loop: AdaptiveLoop | None = None) -> dict[str, Any]:
    """Figures of any run: peaks of the state channels, tracking RMS errors, saturation.

    Parameters
    ----------
    res : SimulationResult
        The run.
    loop : AdaptiveLoop, optional
        Its loop (names and limits).

    Returns
    -------
    dict
    """
    m: dict[str, Any] = {**res.law.fields(),
                            "delay": res.delay, "dt": res.dt, "method": res.method,
                            "tf": res.tf, "stable": res.stable, "diverged_at": res.diverged_at}
    if loop is not None:
        x = res.generic("x")
        for i, name in enumerate(loop.state_names):
            m[f"peak_{name}"] = float(np.max(np.abs(x[:, i]))) if x.size else float("nan")
        for a, b in loop.tracking:
            d = res[a] - res[b]
            m[f"rms_error_{b}"] = float(np.sqrt(np.mean(d**2))) if d.size else float("nan")
        act = loop.actuators
        if act is not None and act.dynamic and not act.ideal and res.t.size > 1:
            # the actuators' rate between samples (never above a rate limit: the RK step
            # combines clipped stage rates with positive weights)
            du = np.abs(np.diff(res.generic("u"), axis=0)) / res.dt
            for j, name in enumerate(loop.input_names):
                m[f"peak_rate_{name}"] = float(np.max(du[:, j]))
        lo, hi = loop.bounds
        uc = res.generic("u_c")
        for j, name in enumerate(loop.input_names):
            if np.isfinite(lo[j]) or np.isfinite(hi[j]):
                sat = (uc[:, j] <= lo[j] + 1e-12) | (uc[:, j] >= hi[j] - 1e-12)
                m[f"saturated_fraction_{name}"] = float(np.mean(sat)) if sat.size else 0.0
    te = res["tracking_error_l2"]
    m["tracking_error_l2"] = float(te[-1]) if te.size else float("nan")
    tn = res.generic("theta_norm")
    m["weight_norm_final"] = float(tn[-1]) if tn.size else float("nan")
    m.update(build_s=res.build_s, run_s=res.run_s)
    return m


#: Where a blow-up starts: the first sample at which a watched signal (a limit's source,
#: the weight norm) reaches this fraction of its limit.
BLOWUP_FRACTION = 1e-3


def blowup_onset(out: np.ndarray, layout: dict[str, slice], limits: tuple,
                 weight_limit: float) -> int:
    """The first sample of a diverged run's blow-up (see :data:`BLOWUP_FRACTION`).

    Parameters
    ----------
    out : numpy.ndarray, shape (n_signals, n_samples)
        The run's rows, up to its divergence.
    layout, limits, weight_limit
        As for :func:`first_divergence`.

    Returns
    -------
    int
        At least 1 (the first sample is never the blow-up's).
    """
    scaled = tuple(replace(c, bound=c.bound * BLOWUP_FRACTION) for c in limits)
    first, _ = first_divergence(out, layout, scaled, weight_limit * BLOWUP_FRACTION)
    return max(1, out.shape[1] if first is None else first)


def first_divergence(out: np.ndarray, layout: dict[str, slice], limits: tuple,
                     weight_limit: float, peak: np.ndarray | None = None,
                     total: np.ndarray | None = None) -> tuple[int | None, str | None]:
    """First sample out of range and why.

    Parameters
    ----------
    out : numpy.ndarray, shape (n_signals, n_samples)
        Recorded rows.
    layout : dict of str to slice
        Where ``x`` and ``theta_norm`` sit.
    limits : tuple of Limit
        The loop's limits.
    weight_limit : float
        Largest ``||Theta||_F``.
    peak, total : numpy.ndarray, optional
        Each row's largest ``|value|`` and sum (a batch gathers them while writing): a run
        in range is then recognised without reading ``out``.

    Returns
    -------
    (int or None, str or None)
    """
    # the basic rows only: extended ones are NaN where a quantity is unknown (f of a general
    # truth, eps without Theta*)
    out = out[: layout["J"].stop]
    checks = [(c.reason, np.asarray(c.indices) + layout[c.source].start, c.scale, c.bound)
              for c in limits]
    tn = layout["theta_norm"].start
    checks.append((f"weight norm beyond {weight_limit:g}", np.array([tn]), 1.0, weight_limit))
    # A NaN or inf anywhere makes a sum non-finite. Without one each limit is first tested
    # on its largest value only (scaling is monotone): a few reductions for a run in range.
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
