"""Small value objects of a loop spec: actuators, named channels, divergence limits and the
robustness scenario."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.loops.actuators import ActuatorModel, Actuators
from oc_mod.validation import check_positive

__all__ = ["ActuatorModel", "Actuators", "Channel", "Limit", "Robustness"]  # re-exported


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

    Examples
    --------
    >>> import oc_mod
    >>> c = oc_mod.Channel("q", "deg/s", "x", index=1, scale=57.29577951308232)
    >>> c.name, c.unit
    ('q', 'deg/s')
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

    Examples
    --------
    >>> import oc_mod
    >>> oc_mod.Limit("elevator travel", "u", (1,), 0.5).bound
    0.5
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
    tf : float or None
        Horizon of the margin runs (``None``: the loop's). Their step is the tool's
        ``Numerics(dt=...)`` or the loop's ``dt``: the scenario has none of its own (``dt=``
        is refused).
    tail, floor, detrend, settle_ratio, settle_fraction : float, float, int, float, float
        The instability criterion (tail length s, round-off floor in the tracking
        channels' unit, detrending degree, saturated-settling ratio, the fall before an
        early decay counts): these are the defaults of
        :class:`oc_mod.analysis.stability.OscillationCriterion` too, one set for both.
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

    Examples
    --------
    >>> import oc_mod
    >>> rb = oc_mod.Robustness(tf=30.0, tail=10.0)
    >>> loop = oc_mod.scalar_loop().replace(robustness=rb)
    >>> loop.robustness.tail
    10.0
    """

    command: Callable | None = None
    tf: float | None = None
    dt: None = None  # refused: one step, Numerics(dt=...), for every run of every tool
    tail: float = 15.0
    floor: float = 1e-9
    detrend: int = -1
    settle_ratio: float = 0.05
    omega_min: float = 0.0
    change: float = 0.05
    cap: float = 3.0
    hf_factor: float = 5.0
    hf_ratio: float = 0.25
    settle_fraction: float = 0.1

    def __post_init__(self) -> None:
        if self.dt is not None:
            raise OcModInputError("robustness.dt", "the margin runs' step is the one every "
                                  "run takes: give Numerics(dt=...) to the tool (or the "
                                  "loop's dt=)")
        check_positive("settle_fraction", self.settle_fraction)
        check_positive("tail", self.tail)
        check_positive("floor", self.floor)
        check_positive("change", self.change)
        if not (isinstance(self.cap, (int, float)) and math.isfinite(self.cap)
                and self.cap >= 1.0):
            raise OcModInputError("cap", f"must be a number >= 1, got {self.cap!r}")
        if self.tf is not None:
            check_positive("tf", self.tf)
        if not math.isfinite(self.omega_min) or self.omega_min < 0:
            raise OcModInputError("omega_min", f"must be >= 0, got {self.omega_min}")
