"""Conversion at the public boundary: CasADi results become numpy arrays once, here."""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["to_np"]


def to_np(x: ca.DM | float) -> np.ndarray:
    """A CasADi ``DM`` (or number) as a dense float numpy array, 2-D as CasADi shapes it."""
    return np.array(ca.DM(x).full(), dtype=float) + 0.0  # + 0.0 turns -0.0 into 0.0
