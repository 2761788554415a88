"""Small value objects of a loop spec: actuators, named channels, divergence limits and the
robustness scenario."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.validation import check_positive, frozen

__all__ = ["Actuators", "Channel", "Limit", "Robustness"]


@dataclass(frozen=True, eq=False)
class Actuators:
    """Actuators between the controller and the plant (84): a first-order bandwidth, a rate
    limit and position limits, each named as what it is.

    The actuator state follows ``u_act' = clip(bandwidth (sat(u_c) - u_act), -rate_limit,
    rate_limit)``, ``sat`` the position limits (eq. 84 with a rate limit). The explicit
    Runge-Kutta step combines clipped stage derivatives with positive weights, so a sampled
    actuator never moves faster than its rate limit.

    Parameters
    ----------
    bandwidth : sequence of float or None
        First-order bandwidths ``Lambda`` (1/s), one per input; ``None``: no dynamics (the
        plant receives the saturated command).
    lower, upper : sequence of float or None
        Position limits on the model's input ``u`` (its units); ``None``: unlimited.
    ideal : bool
        The plant receives ``sat(u_c)`` even though the actuator state is integrated (it
        then only feeds a basis that reads actuator positions).
    rate_limit : sequence of float or None
        Largest actuator rate, in the input's units per second, one per input (needs
        ``bandwidth``: a rate-limited actuator has a state); ``None``: unlimited.
    """

    bandwidth: tuple[float, ...] | None = None
    lower: tuple[float, ...] | None = None
    upper: tuple[float, ...] | None = None
    ideal: bool = False
    rate_limit: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        for name in ("bandwidth", "lower", "upper", "rate_limit"):
            v = getattr(self, name)
            if v is not None:
                arr = np.ravel(np.asarray(v, dtype=float))
                object.__setattr__(self, name, tuple(float(a) for a in arr))
        for name in ("bandwidth", "rate_limit"):
            for i, r in enumerate(getattr(self, name) or ()):
                check_positive(f"{name}[{i}]", r)
        if self.rate_limit is not None:
            if self.bandwidth is None:
                raise OcModInputError("rate_limit", "a rate-limited actuator has a state: give "
                                      "its bandwidth= too (1/s, one per input)")
            if len(self.rate_limit) != len(self.bandwidth):
                raise OcModInputError("rate_limit", f"needs one entry per input "
                                      f"({len(self.bandwidth)}), got {len(self.rate_limit)}")
        if (self.lower is None) != (self.upper is None):
            raise OcModInputError("actuators", "give both lower and upper limits, or neither")
        if self.lower is not None and self.upper is not None:
            if len(self.lower) != len(self.upper):
                raise OcModInputError("actuators", "lower and upper need one entry per input")
            for i, (lo, hi) in enumerate(zip(self.lower, self.upper, strict=True)):
                if not lo < 0.0 < hi:
                    raise OcModInputError(f"limits[{i}]", f"need lower < 0 < upper (the "
                                          f"model's u is a perturbation), got {lo:g}, {hi:g}")

    def size(self) -> int | None:
        """Inputs described (``None`` if nothing fixes it)."""
        for v in (self.bandwidth, self.lower):
            if v is not None:
                return len(v)
        return None

    @property
    def dynamic(self) -> bool:
        """Whether the actuators have a state."""
        return self.bandwidth is not None

    def state_rate(self, command: ca.SX, state: ca.SX) -> ca.SX:
        """``u_act'``: the bandwidth toward ``command``, clipped at the rate limit.

        Parameters
        ----------
        command : casadi.SX
            The position-limited command ``sat(u_c)``.
        state : casadi.SX
            The actuator positions.

        Returns
        -------
        casadi.SX
        """
        if self.bandwidth is None:
            raise OcModInputError("actuators", "an actuator without bandwidth= has no state")
        rate = ca.DM(np.diag(self.bandwidth)) @ (command - state)  # eq. (84)
        if self.rate_limit is None:
            return rate
        limit = ca.DM(np.asarray(self.rate_limit, dtype=float))
        return ca.fmin(ca.fmax(rate, -limit), limit)

    def bounds(self, p: int) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` as arrays of ``p`` (``-inf``/``inf`` when unlimited).

        Parameters
        ----------
        p : int
            Inputs.

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
        """
        if self.lower is None:
            return np.full(p, -np.inf), np.full(p, np.inf)
        return frozen(self.lower), frozen(self.upper)


@dataclass(frozen=True)
class Channel:
    """A named scalar signal of a result: ``(source[index] + offset) * scale + bias``.

    Parameters
    ----------
    name : str
        Name in results and plots.
    unit : str
        Unit after conversion.
    source : str
        Generic signal: ``x``, ``x_m``, ``u``, ``u_c``, ``r``, ``x_m_int``, ``theta_norm``,
        ``tracking_error_l2``.
    index : int
        Row of the source.
    scale, offset, bias : float
        The conversion.
    label : str
        Axis label (the name by default).
    """

    name: str
    unit: str
    source: str
    index: int = 0
    scale: float = 1.0
    offset: float = 0.0
    bias: float = 0.0
    label: str = ""

    def convert(self, row: np.ndarray) -> np.ndarray:
        """The channel from its source row.

        Parameters
        ----------
        row : numpy.ndarray
            ``source[index]`` over time.

        Returns
        -------
        numpy.ndarray
        """
        v = row * self.scale if self.offset == 0.0 else (row + self.offset) * self.scale
        return v + self.bias if self.bias != 0.0 else v


@dataclass(frozen=True)
class Limit:
    """Where the model stops meaning anything: ``|source[indices]| * scale > bound``.

    Parameters
    ----------
    reason : str
        Reported when crossed.
    source : str
        ``x`` (plant state) or ``theta_norm``.
    indices : tuple of int
        Rows of the source.
    bound : float
        The bound, after ``scale``.
    scale : float
        Conversion before the comparison.
    """

    reason: str
    source: str
    indices: tuple[int, ...]
    bound: float
    scale: float = 1.0


@dataclass(frozen=True, eq=False)
class Robustness:
    """The scenario of delay margins and gain limits by simulation.

    The delay margin judges the quiet tail of a run whose command has ended, in two
    windows, extending the run while the evidence cannot decide
    (:class:`oc_mod.analysis.stability.OscillationCriterion`).

    Parameters
    ----------
    command : callable or None
        Command of the margin runs; it must be constant from ``tf - tail`` on (``None``:
        the loop's, cut at ``tf - tail`` when it does not end there).
    tf, dt : float or None
        Horizon and step of the margin runs (``None``: the loop's).
    tail, floor, detrend, settle_ratio : float, float, int, float
        The instability criterion (tail length s, round-off floor in the tracking
        channels' unit, detrending degree, saturated-settling ratio).
    omega_min : float
        Linear-theory margins count modes at least this fast (rad/s).
    change : float
        Relative change of the error's RMS from one window to the next below which no
        trend is read (5 %).
    cap : float
        The longest horizon a margin run whose verdict is not yet decided is extended to,
        as a multiple of ``tf`` (3: a failure must last to three times the horizon).
    hf_factor, hf_ratio : float
        The gain limit's high-frequency test: corner as a multiple of the reference
        model's fastest mode, and the largest admitted RMS ratio.
    """

    command: Callable | None = None
    tf: float | None = None
    dt: float | None = None
    tail: float = 15.0
    floor: float = 1e-9
    detrend: int = -1
    settle_ratio: float = 0.05
    omega_min: float = 0.0
    change: float = 0.05
    cap: float = 3.0
    hf_factor: float = 5.0
    hf_ratio: float = 0.25

    def __post_init__(self) -> None:
        check_positive("tail", self.tail)
        check_positive("floor", self.floor)
        check_positive("change", self.change)
        if not (isinstance(self.cap, (int, float)) and math.isfinite(self.cap)
                and self.cap >= 1.0):
            raise OcModInputError("cap", f"must be a number >= 1, got {self.cap!r}")
        for name in ("tf", "dt"):
            if getattr(self, name) is not None:
                check_positive(name, getattr(self, name))
        if not math.isfinite(self.omega_min) or self.omega_min < 0:
            raise OcModInputError("omega_min", f"must be >= 0, got {self.omega_min}")
