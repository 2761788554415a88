"""The eps1-modification: :class:`EpsMod` (Table 1)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from oc_mod.laws.base import Law
from oc_mod.symbolic import eps1_rate

__all__ = ["EpsMod"]


def _as_printed(e: Any, Phi: Any, Theta: Any, Gamma: Any, P: Any, B: Any, Am: Any,
                param: Any) -> Any:
    # Table 1's row as printed, typed apart from the derivation (the checks compare them)
    return -Gamma @ Phi @ e.T @ P @ B - param * ca.norm_2(e.T @ P @ B) * Gamma @ Theta


@dataclass(frozen=True)
class EpsMod(Law):
    """The eps1-modification (Table 1): ``-Gamma (Phi e'PB + mu ||e'PB|| Theta)``.

    Parameters
    ----------
    gamma : float or array_like, optional
        Adaptive gain (Section IV: 800).
    mu : float, optional
        Damping, > 0 (0.1).

    Examples
    --------
    >>> import oc_mod
    >>> oc_mod.EpsMod().fields()
    {'law': 'eps1', 'gamma': 800.0, 'mu': 0.1}
    """

    gamma: float | np.ndarray = 800.0
    mu: float = 0.1
    name: ClassVar[str] = "eps1"
    parameter_name: ClassVar[str | None] = "mu"
    title: ClassVar[str] = "eps1-modification"
    label: ClassVar[str] = "eps1-mod."
    parameter_meaning: ClassVar[str] = "eps1-modification mu"
    equation: ClassVar[str] = ("`Θ_dot = -Γ (Φ e' P B + μ ||e' P B|| Θ)`, `μ = param > 0` (the "
                               "ε1-modification; the norm is as PAPER_NOTES reads Table 1).")
    row: ClassVar[Callable[..., Any] | None] = staticmethod(eps1_rate)
    printed: ClassVar[Callable[..., Any] | None] = staticmethod(_as_printed)
