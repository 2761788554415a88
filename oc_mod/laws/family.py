"""The adaptive laws as one family of frozen objects.

Each law is a frozen object that names its own parameter and holds Section IV's defaults:
:class:`MRAC` ``(gamma)``, :class:`SigmaMod` ``(gamma, sigma)``, :class:`EpsMod`
``(gamma, mu)`` (the eps1-modification), :class:`OCM` ``(gamma, nu)`` (eq. 11),
:class:`FastLimit` ``(nu)`` (the OCM as ``Gamma -> inf``, eq. 41) and :class:`Baseline`
``()`` (no adaptation). A law evaluates its Table 1 Function and its exact weight step from
:mod:`oc_mod.symbolic`; the update is never re-typed here. Every tool takes a law object;
names are for the command line and saved files only (:mod:`oc_mod.laws.registry`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from oc_mod._np import to_np
from oc_mod.errors import OcModInputError
from oc_mod.symbolic.laws import law_function
from oc_mod.symbolic.types import Expr
from oc_mod.symbolic.weight_step import weight_step_function
from oc_mod.validation import as_matrix, check_positive, check_spd

__all__ = [
    "MRAC",
    "OCM",
    "PARAMETER_MEANING",
    "PARAMETER_RANGE",
    "Baseline",
    "EpsMod",
    "FastLimit",
    "Law",
    "SigmaMod",
]

#: What each gain and law parameter is, as the command line's help and the FMU's
#: variables describe it.
PARAMETER_MEANING: dict[str, str] = {"gamma": "adaptive gain Gamma", "nu": "OCM weight nu (eq. 11)",
                                     "mu": "eps1-modification mu",
                                     "sigma": "sigma-modification sigma"}

#: Gains and law parameters are refused outside [1e-12, 1e15]: beyond, products such as
#: ``Gamma dt |Phi|^2`` or ``nu B' P A_m^-1 B`` leave the range where double precision
#: computes the law (the gains studied go to 1e7).
PARAMETER_RANGE = (1e-12, 1e15)


def _in_range(name: str, value: float) -> float:
    lo, hi = PARAMETER_RANGE
    if not lo <= value <= hi:
        raise OcModInputError(name, f"{value:g} is outside [{lo:g}, {hi:g}], where the law can "
                              "be computed in double precision")
    return value


class Law:
    """What every adaptive law has: its name, its parameter's name, ``Gamma``, its Functions.

    Subclasses are frozen dataclasses whose fields are the law's own gains; the class
    attributes below say which they are.

    Attributes
    ----------
    name : str
        The law's name on the command line and in saved files.
    parameter_name : str or None
        The name of its own scalar (``"nu"``, ``"mu"``, ``"sigma"``; None: it has none).
    adapts : bool
        Whether it updates weights (False for :class:`Baseline` and :class:`FastLimit`).
    title : str
        What it is, in words.
    """

    name: ClassVar[str]
    parameter_name: ClassVar[str | None] = None
    adapts: ClassVar[bool] = True
    title: ClassVar[str]
    #: Whether the weights have a closed-form step with ``e`` and ``Phi`` held.
    exact_step: ClassVar[bool] = True

    @property
    def key(self) -> tuple:
        """What the law's Functions depend on (not its gains): the memo's key (a matrix
        ``Gamma``'s shape is in them)."""
        G = self.gamma_shape
        return (self.name,) if G is None else (self.name, "Gamma", G.tobytes())

    @property
    def gamma_shape(self) -> np.ndarray | None:
        """``G`` of a matrix gain ``Gamma = gamma G`` (``G``'s largest eigenvalue 1, so that
        ``gamma`` bounds every direction's rate); None for a scalar gain (``G = I``)."""
        g = getattr(self, "gamma", 0.0)
        if np.ndim(g) == 0:
            return None
        G = np.asarray(g, dtype=float)
        return G / float(np.max(np.linalg.eigvalsh(G)))

    @property
    def base_name(self) -> str:
        """The Table 1 row the law's weight flow follows (its own name here)."""
        return self.name

    def _check(self) -> None:
        if "gamma" in self.__dataclass_fields__:  # type: ignore[attr-defined]
            g = self.__dict__["gamma"]
            if np.ndim(g) == 0:
                object.__setattr__(self, "gamma", _in_range("Gamma", check_positive("Gamma", g)))
            else:
                G = check_spd("Gamma", g)
                G.flags.writeable = False
                object.__setattr__(self, "gamma", G)
        if self.parameter_name is not None:
            v = self.__dict__[self.parameter_name]
            object.__setattr__(self, self.parameter_name,
                               _in_range(self.parameter_name,
                                         check_positive(self.parameter_name, v)))

    def __post_init__(self) -> None:
        self._check()

    @property
    def parameter(self) -> float:
        """The law's own scalar (``nu``, ``mu`` or ``sigma``); 0.0 for a law without one."""
        return 0.0 if self.parameter_name is None else float(getattr(self, self.parameter_name))

    @property
    def gain(self) -> float:
        """The scalar ``gamma`` every tool varies at run time (0.0 for a law without
        weights): the gain, or for a matrix ``Gamma = gamma G`` its largest eigenvalue (``G``
        is then fixed in the law's Functions, :attr:`gamma_shape`)."""
        g = getattr(self, "gamma", 0.0)
        if np.ndim(g) != 0:
            return float(np.max(np.linalg.eigvalsh(np.asarray(g, dtype=float))))
        return float(g)

    def __reduce_ex__(self, protocol: Any) -> str | tuple[Any, ...]:
        # a law whose class cannot be imported by name (a user's, loaded from a file by
        # the command line) reaches process-pool and Dask workers by value
        import sys

        cls = type(self)
        mod = sys.modules.get(cls.__module__)
        if mod is not None and getattr(mod, cls.__qualname__, None) is cls:
            return object.__reduce_ex__(self, protocol)
        import cloudpickle

        state = {f: getattr(self, f) for f in self.__dataclass_fields__}  # type: ignore[attr-defined]
        return (_law_by_value, (cloudpickle.dumps((cls, state)),))

    def fields(self) -> dict[str, Any]:
        """The law's part of an output row: ``law``, ``gamma`` and its parameter by name.

        Returns
        -------
        dict
        """
        g = getattr(self, "gamma", 0.0)
        row: dict[str, Any] = {"law": self.name, "gamma": self.gain}
        if np.ndim(g) != 0:  # the whole matrix beside its scale
            row["gamma_matrix"] = np.asarray(g).tolist()
        if self.parameter_name is not None:
            row[self.parameter_name] = self.parameter
        return row

    def with_gamma(self, gamma: float | np.ndarray) -> Law:
        """The same law at another adaptive gain.

        Parameters
        ----------
        gamma : float
            The new ``Gamma`` (> 0); for a matrix gain, the new scale of its shape
            (``Gamma = gamma G``).

        Returns
        -------
        Law
        """
        if "gamma" not in self.__dataclass_fields__:  # type: ignore[attr-defined]
            raise OcModInputError("gamma", f"{self.name} has no adaptive gain")
        G = self.gamma_shape
        new = gamma if G is None or np.ndim(gamma) != 0 else float(gamma) * G
        return replace(self, gamma=new)  # type: ignore[type-var]

    def with_parameter(self, value: float) -> Law:
        """The same law with another value of its own parameter.

        Parameters
        ----------
        value : float
            The new ``nu``, ``mu`` or ``sigma`` (> 0).

        Returns
        -------
        Law
        """
        if self.parameter_name is None:
            raise OcModInputError("parameter", f"{self.name} has no modification parameter")
        return replace(self, **{self.parameter_name: value})  # type: ignore[type-var]

    def gamma_matrix(self, m: int) -> np.ndarray:
        """``Gamma`` as an m x m matrix (checked against ``m`` when given as a matrix).

        Parameters
        ----------
        m : int
            Basis functions.

        Returns
        -------
        numpy.ndarray
        """
        g = getattr(self, "gamma", 0.0)
        if np.ndim(g) == 0:
            return float(g) * np.eye(m)
        G = np.asarray(g)
        if G.shape != (m, m):
            raise OcModInputError("Gamma", f"has shape {G.shape[0]}x{G.shape[1]}, but the basis "
                                  f"has {m} functions")
        return G

    def function(self, n: int, m: int, p: int) -> ca.Function:
        """The law's row of Table 1 (:func:`oc_mod.symbolic.law_function`).

        Parameters
        ----------
        n, m, p : int
            States, basis functions, inputs.

        Returns
        -------
        casadi.Function
        """
        if not self.adapts:
            raise OcModInputError("law", f"{self.name} has no weight update")
        return law_function(self.name, n, m, p)

    def update(self, e: ca.SX, Phi: ca.SX, Theta: ca.SX, Gamma: ca.SX, P: Expr, B: Expr,
               Am: Expr, param: ca.SX) -> ca.SX:
        """``Theta_dot`` as an expression of the loop's symbols (:meth:`function`'s inputs).

        Parameters
        ----------
        e, Phi, Theta, Gamma, P, B, Am, param : casadi.SX
            As :func:`oc_mod.symbolic.law_function` takes them.

        Returns
        -------
        casadi.SX
        """
        n, m, p = e.numel(), Phi.numel(), Theta.size2()
        return self.function(n, m, p)(e, Phi, Theta, Gamma, P, B, Am, param)

    def weight_step(self, n: int, m: int, p: int) -> ca.Function:
        """The law's exact weight step with ``e`` and ``Phi`` held
        (:func:`oc_mod.symbolic.weight_step.weight_step_function`).

        Parameters
        ----------
        n, m, p : int
            States, basis functions, inputs.

        Returns
        -------
        casadi.Function
        """
        if not self.adapts:
            raise OcModInputError("law", f"{self.name} has no weight update")
        if not self.exact_step:
            raise OcModInputError("weight_step", f"{self.name} has no closed-form weight step: "
                                  "use Numerics(weight_step='coupled')")
        G = self.gamma_shape
        return weight_step_function(self.name, n, m, p,
                                    None if G is None else tuple(map(tuple, G.tolist())))

    def theta_dot(self, e: object, Phi: object, Theta: object, P: object, B: object,
                  Am: object) -> np.ndarray:
        """Weight derivative ``Theta_dot`` of this law at one instant.

        Parameters
        ----------
        e : array_like, shape (n,)
            Tracking error.
        Phi : array_like, shape (m,)
            Basis vector.
        Theta : array_like, shape (m, p)
            Current weights.
        P, B, Am : array_like
            ``P`` (n x n), ``B`` (n x p), ``A_m`` (n x n) of the error model.

        Returns
        -------
        numpy.ndarray, shape (m, p)
        """
        Am_ = as_matrix("Am", Am)
        n = Am_.shape[0]
        e_ = as_matrix("e", np.reshape(np.asarray(e, float), (-1, 1)), (n, 1))
        Phi_ = np.reshape(np.asarray(Phi, float), (-1, 1))
        m = Phi_.shape[0]
        B_ = as_matrix("B", B, (n, None))
        p = B_.shape[1]
        Theta_ = as_matrix("Theta", Theta, (m, p))
        P_ = as_matrix("P", P, (n, n))
        f = self.function(n, m, p)
        return to_np(f(e_, Phi_, Theta_, self.gamma_matrix(m), P_, B_, Am_, self.parameter))


@dataclass(frozen=True)
class Baseline(Law):
    """No adaptation: the baseline controller alone."""

    name: ClassVar[str] = "baseline"
    adapts: ClassVar[bool] = False
    title: ClassVar[str] = "baseline (no adaptation)"


@dataclass(frozen=True)
class MRAC(Law):
    """Model-reference adaptive control, the gradient law (17) with ``p = P e``.

    Parameters
    ----------
    gamma : float or array_like, optional
        Adaptive gain: a positive scalar (``Gamma = gamma I``) or an m x m symmetric
        positive-definite matrix (Section IV: 60).
    """

    gamma: float | np.ndarray = 60.0
    name: ClassVar[str] = "mrac"
    title: ClassVar[str] = "MRAC"


@dataclass(frozen=True)
class SigmaMod(Law):
    """The sigma-modification (Table 1): ``-Gamma (Phi e'PB + sigma Theta)``.

    Parameters
    ----------
    gamma : float or array_like, optional
        Adaptive gain (60, as MRAC).
    sigma : float, optional
        Damping, > 0 (0.1).
    """

    gamma: float | np.ndarray = 60.0
    sigma: float = 0.1
    name: ClassVar[str] = "sigma"
    parameter_name: ClassVar[str | None] = "sigma"
    title: ClassVar[str] = "sigma-modification"


@dataclass(frozen=True)
class EpsMod(Law):
    """The eps1-modification (Table 1): ``-Gamma (Phi e'PB + mu ||e'PB|| Theta)``.

    Parameters
    ----------
    gamma : float or array_like, optional
        Adaptive gain (Section IV: 800).
    mu : float, optional
        Damping, > 0 (0.1).
    """

    gamma: float | np.ndarray = 800.0
    mu: float = 0.1
    name: ClassVar[str] = "eps1"
    parameter_name: ClassVar[str | None] = "mu"
    title: ClassVar[str] = "eps1-modification"


@dataclass(frozen=True)
class OCM(Law):
    """The optimal control modification, eq. (11).

    Parameters
    ----------
    gamma : float or array_like, optional
        Adaptive gain (Section IV: 2580).
    nu : float, optional
        Modification weight, > 0 (0.1).
    """

    gamma: float | np.ndarray = 2580.0
    nu: float = 0.1
    name: ClassVar[str] = "ocm"
    parameter_name: ClassVar[str | None] = "nu"
    title: ClassVar[str] = "optimal control modification"


@dataclass(frozen=True)
class FastLimit(Law):
    """The optimal control modification as ``Gamma -> inf``: ``Theta' Phi`` at its limit (41).

    Parameters
    ----------
    nu : float, optional
        Modification weight, > 0 (0.1).
    """

    nu: float = 0.1
    name: ClassVar[str] = "fast_limit"
    parameter_name: ClassVar[str | None] = "nu"
    adapts: ClassVar[bool] = False
    title: ClassVar[str] = "fast-adaptation limit of the OCM"


def _law_by_value(blob: bytes) -> Law:
    import cloudpickle

    cls, state = cloudpickle.loads(blob)
    return cls(**state)
