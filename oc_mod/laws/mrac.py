"""Model-reference adaptive control: :class:`MRAC`, the gradient law (17)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from oc_mod.laws.base import Law
from oc_mod.symbolic import mrac_rate

__all__ = ["MRAC"]


def _as_printed(e: Any, Phi: Any, Theta: Any, Gamma: Any, P: Any, B: Any, Am: Any,
                param: Any) -> Any:
    # Table 1's row as printed, typed apart from the derivation (the checks compare them)
    return -Gamma @ Phi @ e.T @ P @ B


@dataclass(frozen=True)
class MRAC(Law):
    """Model-reference adaptive control, the gradient law (17) with ``p = P e``.

    Parameters
    ----------
    gamma : float or array_like, optional
        Adaptive gain: a positive scalar (``Gamma = gamma I``) or an m x m symmetric
        positive-definite matrix (Section IV: 60).

    Examples
    --------
    >>> import oc_mod
    >>> oc_mod.MRAC(100.0).fields()
    {'law': 'mrac', 'gamma': 100.0}
    """

    gamma: float | np.ndarray = 60.0
    name: ClassVar[str] = "mrac"
    title: ClassVar[str] = "MRAC"
    equation: ClassVar[str] = ("`Θ_dot = -Γ Φ e' P B`: the gradient law (17) with `p = P e` "
                               "((11) at `ν = 0`).")
    row: ClassVar[Callable[..., Any] | None] = staticmethod(mrac_rate)
    printed: ClassVar[Callable[..., Any] | None] = staticmethod(_as_printed)
