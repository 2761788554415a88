"""Projection as a modifier of any adapting law: :class:`Projected`."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.laws.base import Law
from oc_mod.symbolic.projection import projection_function
from oc_mod.validation import check_positive

__all__ = ["Projected"]


@dataclass(frozen=True)
class Projected(Law):
    """``law`` with its weights projected onto ``|Theta_j| <= bound`` (each column ``j``),
    through a transition band (:mod:`oc_mod.symbolic.projection`).

    The law's update ``Y`` becomes ``Proj(Theta, Y)``: unchanged where ``|Theta_j|^2 (1 +
    band) <= bound^2`` or where it points in, its outward part removed in proportion
    across the band. No closed-form weight step exists: runs take
    ``Numerics(weight_step="coupled")``.

    Parameters
    ----------
    law : Law
        An adapting law (MRAC, SigmaMod, EpsMod, OCM).
    bound : float
        Largest norm of a column of ``Theta``, > 0.
    band : float, optional
        Width of the transition band, > 0 (0.1: projection starts at ``bound / sqrt(1.1)``).

    Examples
    --------
    >>> import oc_mod
    >>> law = oc_mod.Projected(oc_mod.MRAC(100.0), bound=0.6)
    >>> res = oc_mod.simulate(oc_mod.scalar_loop(), law, tf=5.0,
    ...                       numerics=oc_mod.Numerics(weight_step="coupled"))
    >>> bool(res.generic("theta_norm").max() <= 0.6)
    True
    """

    law: Law
    bound: float = 1.0
    band: float = 0.1
    exact_step: ClassVar[bool] = False
    title: ClassVar[str] = "projection"

    def _check(self) -> None:
        if not isinstance(self.law, Law) or not self.law.adapts or isinstance(self.law,
                                                                               Projected):
            raise OcModInputError("law", f"projection modifies an adapting law (MRAC, "
                                  f"SigmaMod, EpsMod, OCM), got {self.law!r}")
        object.__setattr__(self, "bound", check_positive("bound", self.bound))
        object.__setattr__(self, "band", check_positive("band", self.band))

    @property
    def name(self) -> str:  # type: ignore[override]
        """``<law>_proj``."""
        return f"{self.law.name}_proj"

    @property
    def label(self) -> str:  # type: ignore[override]
        """The projected law's legend, projected."""
        return f"{self.law.label}, projected"

    @property
    def parameter_name(self) -> str | None:  # type: ignore[override]
        """The projected law's parameter name."""
        return self.law.parameter_name

    @property
    def parameter(self) -> float:
        """The projected law's parameter."""
        return self.law.parameter

    @property
    def gamma(self) -> float | np.ndarray:
        """The projected law's adaptive gain."""
        return getattr(self.law, "gamma")  # noqa: B009 - every adapting law has one

    @property
    def key(self) -> tuple:
        """The projected law's key with the bound and band (they are in the Functions)."""
        return ("proj", *self.law.key, float(self.bound), float(self.band))

    def fields(self) -> dict[str, Any]:
        """The projected law's row with ``projection_bound`` and ``projection_band``.

        Returns
        -------
        dict
        """
        return {**self.law.fields(), "projection_bound": float(self.bound),
                "projection_band": float(self.band)}

    def with_gamma(self, gamma: float | np.ndarray) -> Law:
        """The same projection of the law at another gain.

        Parameters
        ----------
        gamma : float
            The new ``Gamma``.

        Returns
        -------
        Law
        """
        return replace(self, law=self.law.with_gamma(gamma))

    def with_parameter(self, value: float) -> Law:
        """The same projection of the law with another parameter value.

        Parameters
        ----------
        value : float
            The new ``nu``, ``mu`` or ``sigma``.

        Returns
        -------
        Law
        """
        return replace(self, law=self.law.with_parameter(value))

    def update(self, e: ca.SX, Phi: ca.SX, Theta: ca.SX, Gamma: ca.SX, P: Any, B: Any,
               Am: Any, param: ca.SX, **extra: ca.SX) -> ca.SX:
        """``Proj(Theta, Y)`` of the projected law's update ``Y``.

        Parameters
        ----------
        e, Phi, Theta, Gamma, P, B, Am, param : casadi.SX
            The loop's symbols.
        **extra : casadi.SX
            What the projected law's update asks for beyond them (``x``, ``Phi_x``).

        Returns
        -------
        casadi.SX
        """
        kw = {k: v for k, v in extra.items() if self.law.takes(k)}
        inner = self.law.update(e, Phi, Theta, Gamma, P, B, Am, param, **kw)
        m, p = Theta.shape
        return projection_function(m, p)(Theta, inner, self.bound, self.band)

    def takes(self, name: str) -> bool:
        """Whether the projected law's update takes the keyword ``name``.

        Parameters
        ----------
        name : str
            The keyword.

        Returns
        -------
        bool
        """
        return self.law.takes(name)

    def fast_limit(self) -> Law | None:
        """The projected law's fast-adaptation limit (what bounds its stiffness).

        Returns
        -------
        Law or None
        """
        return self.law.fast_limit()

    @property
    def weight_flow_law(self) -> Law | None:
        """The projected law's (its affine flow bounds the projected rates)."""
        return self.law.weight_flow_law
