"""The pass/fail tests of an adaptive-gain limit (:mod:`oc_mod.analysis.gain_limit`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from oc_mod.errors import OcModInputError

if TYPE_CHECKING:  # the result type, for signatures only
    from oc_mod.sim.result import SimulationResult

__all__ = ["CRITERIA", "GainCriterion", "hf_oscillation_ratio"]

#: The gain limit's criteria (see :mod:`oc_mod.analysis.gain_limit`).
CRITERIA = ("stability", "oscillation")


def hf_oscillation_ratio(res: SimulationResult, cutoff: float) -> float:
    """RMS of the tracking error above ``cutoff`` (rad/s) over the references' RMS.

    Parameters
    ----------
    res : SimulationResult
        A run (its loop's tracking channels are read).
    cutoff : float
        High-pass corner, rad/s (below the Nyquist frequency of the step).

    Returns
    -------
    float
    """
    nyq = math.pi / res.dt
    from scipy.signal import butter, sosfiltfilt  # 1 s to import: only where a share is judged

    sos = butter(4, min(cutoff / nyq, 0.99), btype="high", output="sos")
    e, ref = res.tracking_channels()
    if e.shape[1] < 30:
        return math.inf
    return float(np.sqrt(np.mean(sosfiltfilt(sos, e, axis=1) ** 2))
                 / max(np.sqrt(np.mean(ref**2)), 1e-12))


@dataclass(frozen=True)
class GainCriterion:
    """Pass/fail test of one run at a gain (see the module text).

    Parameters
    ----------
    hf_factor : float
        High-pass corner as a multiple of the fastest reference-model mode
        (``"oscillation"``).
    hf_ratio : float
        Largest admissible high-frequency RMS ratio (``"oscillation"``).
    kind : {"stability", "oscillation"}, optional
        Which test (``"stability"`` by default).
    """

    hf_factor: float = 5.0
    hf_ratio: float = 0.25
    kind: str = "stability"

    def __post_init__(self) -> None:
        if self.kind not in CRITERIA:
            raise OcModInputError("criterion", f"must be one of {', '.join(CRITERIA)}, got "
                                  f"{self.kind!r}")

    def describe(self) -> str:
        """What a pass means, in words."""
        if self.kind == "stability":
            return ("stable without delay: the margin scenario's quiet tail decays "
                    "(no divergence, growth or sustained oscillation)")
        return (f"high-frequency share of the tracking error (above {self.hf_factor:g} x the "
                f"fastest reference mode) at most {self.hf_ratio:g}, no divergence")
