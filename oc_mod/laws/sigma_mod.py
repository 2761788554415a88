"""The sigma-modification: :class:`SigmaMod` (Table 1)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from oc_mod.laws.base import Law
from oc_mod.symbolic import sigma_rate

__all__ = ["SigmaMod"]


def _as_printed(e: Any, Phi: Any, Theta: Any, Gamma: Any, P: Any, B: Any, Am: Any,
                param: Any) -> Any:
    # Table 1's row as printed, typed apart from the derivation (the checks compare them)
    return -Gamma @ Phi @ e.T @ P @ B - param * Gamma @ Theta


@dataclass(frozen=True)
class SigmaMod(Law):
    """The sigma-modification (Table 1): ``-Gamma (Phi e'PB + sigma Theta)``.

    Parameters
    ----------
    gamma : float or array_like, optional
        Adaptive gain (60, as MRAC).
    sigma : float, optional
        Damping, > 0 (0.1).

    Examples
    --------
    >>> import oc_mod
    >>> oc_mod.SigmaMod(60.0, 0.5).parameter
    0.5
    """

    gamma: float | np.ndarray = 60.0
    sigma: float = 0.1
    name: ClassVar[str] = "sigma"
    parameter_name: ClassVar[str | None] = "sigma"
    title: ClassVar[str] = "sigma-modification"
    label: ClassVar[str] = "sigma-mod."
    parameter_meaning: ClassVar[str] = "sigma-modification sigma"
    equation: ClassVar[str] = "`Θ_dot = -Γ (Φ e' P B + σ Θ)`, `σ = param > 0`."
    row: ClassVar[Callable[..., Any] | None] = staticmethod(sigma_rate)
    printed: ClassVar[Callable[..., Any] | None] = staticmethod(_as_printed)
