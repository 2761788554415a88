"""The optimal control modification as ``Gamma -> inf``: :class:`FastLimit` (eq. 41)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import casadi as ca

from oc_mod.laws.base import Law
from oc_mod.symbolic import derive_fast_limit
from oc_mod.symbolic.types import Expr

__all__ = ["FastLimit"]


@dataclass(frozen=True)
class FastLimit(Law):
    """The optimal control modification as ``Gamma -> inf``: ``Theta' Phi`` at its limit (41).

    An analysis limit, not a controller: it is simulated, but not embedded, swept or
    searched by simulation (its margin is the linear theory's,
    :func:`oc_mod.fast_limit_margin`).

    Parameters
    ----------
    nu : float, optional
        Modification weight, > 0 (0.1).

    Examples
    --------
    >>> import oc_mod
    >>> oc_mod.FastLimit(0.5).is_limit
    True
    """

    nu: float = 0.1
    name: ClassVar[str] = "fast_limit"
    parameter_name: ClassVar[str | None] = "nu"
    adapts: ClassVar[bool] = False
    is_limit: ClassVar[bool] = True
    title: ClassVar[str] = "fast-adaptation limit of the OCM"
    parameter_meaning: ClassVar[str] = "OCM weight nu (eq. 11)"

    def command(self, Theta: ca.SX, Phi: ca.SX, e: ca.SX, P: Expr, B: Expr, Am: Expr,
                param: ca.SX) -> ca.SX:
        """``u_ad`` at its ``Gamma -> inf`` limit (41), a function of ``e`` alone.

        Parameters
        ----------
        Theta, Phi : casadi.SX
            Weights and basis (unused).
        e : casadi.SX
            Tracking error.
        P, B, Am : casadi.SX
            The error model's matrices.
        param : casadi.SX
            ``nu``.

        Returns
        -------
        casadi.SX, shape (p, 1)
        """
        return derive_fast_limit(e.numel(), B.shape[1]).w_limit(e, P, B, Am, param)
