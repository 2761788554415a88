"""The optimal control modification: :class:`OCM`, law (11)."""

from __future__ import annotations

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

    def update(self, e: Any, Phi: Any, Theta: Any, Gamma: Any, P: Any, B: Any, Am: Any,
               param: Any) -> Any:
        """Law (11) as derived (:func:`oc_mod.symbolic.ocm_rate`).

        Parameters
        ----------
        e, Phi, Theta, Gamma, P, B, Am, param : casadi.SX
            The loop's symbols (``param = nu``).

        Returns
        -------
        casadi.SX
        """
        return ocm_rate(e, Phi, Theta, Gamma, P, B, Am, param)

    def fast_limit(self) -> Law:
        """The OCM as ``Gamma -> inf`` at the same ``nu`` (eq. 41).

        Returns
        -------
        FastLimit
        """
        return FastLimit(self.nu)

    @staticmethod
    def as_printed(e: Any, Phi: Any, Theta: Any, Gamma: Any, P: Any, B: Any, Am: Any,
                   param: Any) -> Any:
        """Table 1's optimal row as printed (:func:`oc_mod.symbolic.paper.law_table1_ocm`).

        Parameters
        ----------
        e, Phi, Theta, Gamma, P, B, Am, param : casadi.DM
            The loop's values.

        Returns
        -------
        casadi.DM
        """
        return paper.law_table1_ocm(e, Phi, Theta, Gamma, P, B, Am, param)
