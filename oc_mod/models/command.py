"""The pilot command of Section IV: ramp longitudinal-stick doublets."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.validation import check_positive

__all__ = ["PitchDoublets"]


@dataclass(frozen=True)
class PitchDoublets:
    """A series of ramp longitudinal-stick doublets (Section IV).

    With ``G = K_i`` in the reference model (82) a stick input is the steady reference
    pitch attitude, so the stick goes ``+amplitude``, ``-amplitude``, back to 0: one
    doublet is ``ramp`` up, ``hold``, ``2 ramp`` down through zero, ``hold``, ``ramp`` back,
    then ``rest``. The paper gives only the amplitude (+-3.81 deg from trim); the timing
    defaults are this toolkit's.

    Parameters
    ----------
    amplitude_deg : float
        Reference pitch excursion, degrees (3.81).
    start : float
        Time of the first ramp, s.
    ramp : float
        Duration of a ramp from 0 to the amplitude, s.
    hold : float
        Time held at each extreme, s.
    rest : float
        Time at zero between doublets, s.
    count : int
        Number of doublets.
    """

    amplitude_deg: float = 3.81
    start: float = 1.0
    ramp: float = 1.0
    hold: float = 4.0
    rest: float = 1.0
    count: int = 3

    def __post_init__(self) -> None:
        check_positive("amplitude_deg", abs(self.amplitude_deg), allow_zero=True)
        check_positive("start", self.start, allow_zero=True)
        check_positive("ramp", self.ramp)
        check_positive("hold", self.hold, allow_zero=True)
        check_positive("rest", self.rest, allow_zero=True)
        if not isinstance(self.count, int) or self.count < 0:
            raise OcModInputError("count", f"must be a non-negative integer, got {self.count!r}")

    @property
    def period(self) -> float:
        """Duration of one doublet including its rest, s."""
        return 4 * self.ramp + 2 * self.hold + self.rest

    def breakpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """Piecewise-linear stick ``(t, delta_lon)``, delta_lon in rad.

        Returns
        -------
        (t, value) : tuple of numpy.ndarray
        """
        a = math.radians(self.amplitude_deg)
        t, v = [0.0, self.start], [0.0, 0.0]
        t0 = self.start
        for _ in range(self.count):
            for dt, val in ((self.ramp, a), (self.hold, a), (2 * self.ramp, -a), (self.hold, -a),
                            (self.ramp, 0.0), (self.rest, 0.0)):
                t0 += dt
                t.append(t0)
                v.append(val)
        return np.array(t), np.array(v)

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        """Command ``r = [delta_lat, delta_lon, delta_rud]`` (rad) at times ``t``.

        Parameters
        ----------
        t : float or numpy.ndarray
            Time(s), s.

        Returns
        -------
        numpy.ndarray, shape (3,) or (3, len(t))
        """
        tb, vb = self.breakpoints()
        t_arr = np.asarray(t, dtype=float)
        lon = np.interp(t_arr, tb, vb)
        zero = np.zeros_like(lon)
        return np.stack([zero, lon, zero])
