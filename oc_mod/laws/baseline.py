"""The baseline controller alone: :class:`Baseline` (no adaptation)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import casadi as ca

from oc_mod.laws.base import Law
from oc_mod.symbolic.types import Expr

__all__ = ["Baseline"]


@dataclass(frozen=True)
class Baseline(Law):
    """No adaptation: the baseline controller alone.

    Examples
    --------
    >>> import oc_mod
    >>> oc_mod.Baseline().fields()
    {'law': 'baseline', 'gamma': 0.0}
    """

    name: ClassVar[str] = "baseline"
    adapts: ClassVar[bool] = False
    title: ClassVar[str] = "baseline (no adaptation)"

    def command(self, Theta: ca.SX, Phi: ca.SX, e: ca.SX, P: Expr, B: Expr, Am: Expr,
                param: ca.SX) -> ca.SX:
        """No adaptive signal: ``u_ad = 0``.

        Parameters
        ----------
        Theta, Phi, e : casadi.SX
            Weights, basis, tracking error (unused).
        P, B, Am : casadi.SX
            The error model's matrices (``B`` gives the size).
        param : casadi.SX
            Unused.

        Returns
        -------
        casadi.SX, shape (p, 1)
        """
        return ca.SX.zeros(B.shape[1])
