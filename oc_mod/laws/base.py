"""What every adaptive law is: :class:`Law`.

A law is a frozen dataclass whose fields are its gains. It names its parameter, gives its
``Theta_dot`` as :meth:`Law.update` (an expression of the loop's symbols) and says what it
can do by class attributes: whether it adapts, whether its weights have a closed-form step,
whether it is an analysis limit rather than a controller, what its adaptive signal is
(:meth:`Law.command`) and which law is its fast-adaptation limit (:meth:`Law.fast_limit`).
Every tool reads those; none tells laws apart by name. The Functions, the exact weight step
and the generated C are built from :meth:`Law.update` (:func:`oc_mod.symbolic.law_function`).
Each built-in law is one module of this package; names are for the command line and saved
files only (:mod:`oc_mod.laws.registry`).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import replace
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from oc_mod._np import to_np
from oc_mod.errors import OcModInputError
from oc_mod.symbolic.laws import law_function
from oc_mod.symbolic.types import Expr
from oc_mod.symbolic.weight_step import weight_step_function
from oc_mod.validation import as_matrix, check_positive, check_spd

__all__ = ["PARAMETER_RANGE", "Law"]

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
    label : str
        Its name in figure legends (the title by default).
    exact_step : bool
        Whether its weights have a closed-form step with ``e`` and ``Phi`` held (its
        ``update`` is then affine in ``Theta``, :func:`oc_mod.symbolic.weight_step
        .derive_weight_flow`); False: runs take ``Numerics(weight_step="coupled")``.
    is_limit : bool
        Whether it is a limit the analysis reads (the OCM at ``Gamma -> inf``) rather than a
        controller: it is simulated, but not embedded, swept or searched by simulation.
    parameter_meaning : str
        What its parameter is, for the command line's help and the FMU's variables.
    parameter_grid : str
        The command line's default grid of its parameter (``tdm``).
    equation : str
        Its row as the derivation documents print it (Markdown; empty: not printed).

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> import casadi as ca, oc_mod
    >>> @dataclass(frozen=True)
    ... class Leaky(oc_mod.Law):
    ...     gamma: float = 10.0
    ...     k: float = 0.1
    ...     name = "leaky"; parameter_name = "k"; title = "leaky MRAC"
    ...     def update(self, e, Phi, Theta, Gamma, P, B, Am, param):
    ...         return -ca.mtimes(Gamma, ca.mtimes(Phi, ca.mtimes(ca.mtimes(e.T, P), B))
    ...                           + param * Theta)
    >>> oc_mod.simulate(oc_mod.scalar_loop(), Leaky(10.0, 0.1), tf=2.0).stable
    True
    """

    name: ClassVar[str]
    parameter_name: ClassVar[str | None] = None
    adapts: ClassVar[bool] = True
    title: ClassVar[str]
    exact_step: ClassVar[bool] = True
    is_limit: ClassVar[bool] = False
    parameter_meaning: ClassVar[str] = ""
    parameter_grid: ClassVar[str] = "0.1"
    equation: ClassVar[str] = ""
    #: The law's row, an expression of the eight symbols of :meth:`update` (which returns
    #: it); None: the law defines :meth:`update` itself.
    row: ClassVar[Callable[..., Any] | None] = None
    #: Its row as the paper prints it, typed independently of :attr:`row` (the derivation
    #: checks compare the two); None where the paper has none.
    printed: ClassVar[Callable[..., Any] | None] = None

    label: ClassVar[str]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "label" not in cls.__dict__ and "title" in cls.__dict__:
            cls.label = cls.title  # legends say what the law is unless it says otherwise

    @property
    def key(self) -> tuple:
        """What the law's Functions depend on (not its gains): its class, a matrix
        ``Gamma``'s shape, and any field that is neither the gain nor the parameter."""
        G = self.gamma_shape
        own = tuple((f, _hashable(getattr(self, f)))
                    for f in self.__dataclass_fields__  # type: ignore[attr-defined]
                    if f not in ("gamma", self.parameter_name))
        shape = () if G is None else ("Gamma", G.tobytes())
        return (type(self).__module__, type(self).__qualname__, self.name, *shape, *own)

    def command(self, Theta: ca.SX, Phi: ca.SX, e: ca.SX, P: Expr, B: Expr, Am: Expr,
                param: ca.SX) -> ca.SX:
        """The adaptive signal ``u_ad`` the law adds to the baseline command.

        ``e`` is the tracking error with ``u_ad = 0`` (it does not depend on ``u_ad``).

        Parameters
        ----------
        Theta, Phi, e : casadi.SX
            Weights, basis, tracking error.
        P, B, Am : casadi.SX
            The error model's matrices.
        param : casadi.SX
            The law's own scalar.

        Returns
        -------
        casadi.SX, shape (p, 1)
            ``Theta' Phi`` (eq. 9) unless the law says otherwise.
        """
        return Theta.T @ Phi

    def fast_limit(self) -> Law | None:
        """The law this one tends to as ``Gamma -> inf`` where the analysis knows it (the
        OCM's, eq. 41); None otherwise.

        Returns
        -------
        Law or None
        """
        return None

    @property
    def weight_flow_law(self) -> Law | None:
        """The law whose affine weight flow bounds this one's rates (itself where its
        weights have a closed-form step; the wrapped law for a modifier; None otherwise)."""
        return self if self.adapts and self.exact_step else None

    @property
    def gamma_shape(self) -> np.ndarray | None:
        """``G`` of a matrix gain ``Gamma = gamma G`` (``G``'s largest eigenvalue 1, so that
        ``gamma`` bounds every direction's rate); None for a scalar gain (``G = I``)."""
        g = getattr(self, "gamma", 0.0)
        if np.ndim(g) == 0:
            return None
        G = np.asarray(g, dtype=float)
        return G / float(np.max(np.linalg.eigvalsh(G)))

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
        extra = [k for k, v in inspect.signature(self.update).parameters.items()
                 if v.kind is inspect.Parameter.KEYWORD_ONLY and v.default is v.empty]
        if extra:
            raise OcModInputError("law", f"{self.name}'s update needs {', '.join(extra)} from a "
                                  "loop: it has no Function of Table 1's eight inputs alone")
        return law_function(self, n, m, p)

    def takes(self, name: str) -> bool:
        """Whether :meth:`update` takes the keyword ``name`` beyond Table 1's eight inputs
        (``x``, ``Phi_x``), by name or through ``**kwargs``.

        Parameters
        ----------
        name : str
            The keyword.

        Returns
        -------
        bool
        """
        params = inspect.signature(self.update).parameters
        return name in params or any(v.kind is inspect.Parameter.VAR_KEYWORD
                                     for v in params.values())

    def update(self, e: ca.SX, Phi: ca.SX, Theta: ca.SX, Gamma: ca.SX, P: Expr, B: Expr,
               Am: Expr, param: ca.SX) -> ca.SX:
        """``Theta_dot`` as an expression of the loop's symbols: the law's one source.

        A law of the user's may also take, by keyword, ``x`` (the design state) and
        ``Phi_x`` (``d Phi / d x``, by CasADi).

        Parameters
        ----------
        e, Phi, Theta, Gamma, P, B, Am, param : casadi.SX
            As :func:`oc_mod.symbolic.law_function` takes them.

        Returns
        -------
        casadi.SX, shape (m, p)
        """
        if self.row is not None:
            return self.row(e, Phi, Theta, Gamma, P, B, Am, param)
        raise OcModInputError("law", f"{type(self).__name__} gives no update: a law with "
                              "weights defines update(e, Phi, Theta, Gamma, P, B, Am, param)")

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
        return weight_step_function(self, n, m, p,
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


def _hashable(v: Any) -> Any:
    return (np.asarray(v).tobytes(), np.shape(v)) if isinstance(v, np.ndarray) else v


def _law_by_value(blob: bytes) -> Law:
    import cloudpickle

    cls, state = cloudpickle.loads(blob)
    return cls(**state)
