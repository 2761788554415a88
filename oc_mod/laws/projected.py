"""Projection as a modifier of any adapting law: :class:`Projected`."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.laws.family import Law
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

    @property
    def base_name(self) -> str:
        """The projected law's Table 1 row."""
        return self.law.base_name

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

    def function(self, n: int, m: int, p: int) -> ca.Function:
        """``Proj(Theta, law(...))`` as a Function of the Table 1 shape.

        Parameters
        ----------
        n, m, p : int
            States, basis functions, inputs.

        Returns
        -------
        casadi.Function
        """
        inner = self.law.function(n, m, p)
        args = inner.sx_in()
        out = projection_function(m, p)(args[2], inner(*args), self.bound, self.band)
        return ca.Function(f"law_{self.name}", args, [out], inner.name_in(), ["Theta_dot"])
