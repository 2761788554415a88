"""The optimal control modification: :class:`OCM`, law (11)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from oc_mod.laws.base import Law
from oc_mod.laws.fast_limit import FastLimit
from oc_mod.symbolic import ocm_rate, paper

__all__ = ["OCM"]


@dataclass(frozen=True)
class OCM(Law):
    """The optimal control modification, eq. (11).

    Parameters
    ----------
    gamma : float or array_like, optional
        Adaptive gain (Section IV: 2580).
    nu : float, optional
        Modification weight, > 0 (0.1).

    Examples
    --------
    >>> import oc_mod
    >>> law = oc_mod.OCM(2580.0, 0.1)
    >>> law.fast_limit()
    FastLimit(nu=0.1)
    >>> law.with_parameter(0.5).fields()
    {'law': 'ocm', 'gamma': 2580.0, 'nu': 0.5}
    """

    gamma: float | np.ndarray = 2580.0
    nu: float = 0.1
    name: ClassVar[str] = "ocm"
    parameter_name: ClassVar[str | None] = "nu"
    title: ClassVar[str] = "optimal control modification"
    label: ClassVar[str] = "optimal control mod."
    parameter_meaning: ClassVar[str] = "OCM weight nu (eq. 11)"
    parameter_grid: ClassVar[str] = "0.1,0.2,...,1"
    equation: ClassVar[str] = ("`Θ_dot = -Γ (Φ e' P B - ν Φ Φ' Θ B' P A_m^-1 B)`, `ν = param > "
                               "0`: law (11).")
    row: ClassVar[Callable[..., Any] | None] = staticmethod(ocm_rate)
    printed: ClassVar[Callable[..., Any] | None] = staticmethod(paper.law_table1_ocm)

    def fast_limit(self) -> Law:
        """The OCM as ``Gamma -> inf`` at the same ``nu`` (eq. 41).

        Returns
        -------
        FastLimit
        """
        return FastLimit(self.nu)
