"""Truth plants with a state of their own: unmodelled dynamics the design model leaves out.

The law is designed on ``x' = A x + B (u + f(x))`` with ``n`` states; the plant the loop
flies may have more: a parasitic lag, a structural mode, a sensor filter, before, after
or inside the modelled part (Rohrs, Valavani, Athans and Stein, 1985). :class:`Truth`
holds such a plant, ``x_t' = f(x_t, u)``, with the design state it shows the controller,
``x = h(x_t)``: every tool integrates ``x_t`` and feeds back ``h(x_t)``.

``truth=`` of a loop takes one of three things (:func:`as_truth`):

* a callable ``F(x, u)`` with the design model's ``n`` states, as before;
* a ``control.StateSpace`` (``D = 0``) whose ``C`` (``n x n_t``, ``n_t >= n``) maps its
  states to the design state;
* a :class:`Truth` (nonlinear, CasADi-traceable ``f(x_t, u)`` and ``h(x_t)``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.loops._inputs import as_sx, call_on_symbols, column

__all__ = ["Truth", "as_truth"]


@dataclass(frozen=True, eq=False)
class Truth:
    """A truth plant with ``n_states`` states of its own: ``x_t' = f(x_t, u)``, ``x = h(x_t)``.

    Parameters
    ----------
    f : callable
        ``f(x_t, u)`` on CasADi SX vectors (``n_states`` and ``p``), returning
        ``n_states x 1``.
    h : callable or array_like
        The design state the controller measures: ``h(x_t)`` (``n x 1``), or a matrix
        ``C`` (``n x n_states``) for ``x = C x_t``.
    n_states : int
        Size of ``x_t`` (at least the design model's ``n``).
    x0 : array_like, optional
        ``x_t(0)``; zero by default.
    names : sequence of str, optional
        Names of the truth's states (``xt1``... by default), for results and plots.

    Examples
    --------
    A first-order design model ``x' = -x + 2 u`` flown on a plant with a second-order
    parasitic factor ``229 / (s^2 + 30 s + 229)`` in series (Rohrs' plant):

    >>> import casadi as ca
    >>> t = Truth(f=lambda z, u: ca.vertcat(-z[0] + 2 * z[1], z[2],
    ...                                     -229 * z[1] - 30 * z[2] + 229 * u[0]),
    ...           h=[[1.0, 0.0, 0.0]], n_states=3)
    >>> t.n_states
    3
    """

    f: Callable
    h: Any
    n_states: int
    x0: Any = None
    names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if not callable(self.f):
            raise OcModInputError("truth.f", "must be a callable f(x_t, u) on CasADi symbols")
        if isinstance(self.n_states, bool) or not isinstance(self.n_states, (int, np.integer)) \
                or self.n_states < 1:
            raise OcModInputError("truth.n_states", f"must be a positive integer, got "
                                  f"{self.n_states!r}")
        object.__setattr__(self, "n_states", int(self.n_states))
        if not callable(self.h):
            C = np.atleast_2d(np.asarray(self.h, dtype=float))
            if C.ndim != 2 or C.shape[1] != self.n_states:
                raise OcModInputError("truth.h", f"as a matrix C must have {self.n_states} "
                                      f"columns (one per truth state), got shape {C.shape}")
            if not np.all(np.isfinite(C)):
                raise OcModInputError("truth.h", "has entries that are not finite")
            C.setflags(write=False)
            object.__setattr__(self, "h", C)
        x0 = np.zeros(self.n_states) if self.x0 is None else self.x0
        object.__setattr__(self, "x0", column("truth.x0", x0, self.n_states))
        names = self.names or tuple(f"xt{i + 1}" for i in range(self.n_states))
        names = tuple(str(s) for s in names)
        if len(names) != self.n_states:
            raise OcModInputError("truth.names", f"needs {self.n_states} names, got "
                                  f"{len(names)}")
        object.__setattr__(self, "names", names)

    @property
    def linear_output(self) -> np.ndarray | None:
        """``C`` when ``h`` is linear (given as a matrix), else ``None``."""
        return None if callable(self.h) else self.h

    def expressions(self, n: int, p: int) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        """``(x_t_dot, x_t, u, x)``: the plant on fresh symbols, checked against the loop.

        Parameters
        ----------
        n, p : int
            The design model's states and inputs.

        Returns
        -------
        tuple of casadi.SX
        """
        if self.n_states < n:
            raise OcModInputError("truth", f"has {self.n_states} states, fewer than the design "
                                  f"model's {n}: it must contain the modelled part")
        xt, u = ca.SX.sym("xt", self.n_states), ca.SX.sym("u", p)
        xdot = as_sx("truth.f", call_on_symbols("truth.f", self.f, xt, u), self.n_states)
        if callable(self.h):
            x = as_sx("truth.h", call_on_symbols("truth.h", self.h, xt), n)
        else:
            if self.h.shape[0] != n:
                raise OcModInputError("truth.h", f"has {self.h.shape[0]} rows; the design model "
                                      f"has {n} states (x = C x_t)")
            x = ca.DM(self.h) @ xt
        if ca.depends_on(x, u):
            raise OcModInputError("truth.h", "depends on u: the measured state must not "
                                  "feed the input through (an algebraic loop)")
        return xdot, xt, u, x

    def measure(self, xt: np.ndarray, n: int, p: int) -> np.ndarray:
        """``h(x_t)``: the design state the controller sees at the truth state ``x_t``.

        Parameters
        ----------
        xt : numpy.ndarray
            A truth state.
        n, p : int
            The design model's sizes.

        Returns
        -------
        numpy.ndarray
        """
        if self.linear_output is not None:
            return self.linear_output @ np.asarray(xt, dtype=float)
        _, xs, _, x = self.expressions(n, p)
        return np.asarray(ca.Function("h", [xs], [x])(xt), dtype=float).ravel()

    def initial_state(self, x0: np.ndarray | None, n: int, p: int) -> np.ndarray:
        """``x_t(0)``: this truth's own, checked against the design state ``x0``.

        When the loop gives ``x0`` and the truth none and ``h`` is linear, ``x_t(0)`` is the
        least-norm solution of ``C x_t = x0``.

        Parameters
        ----------
        x0 : numpy.ndarray or None
            The design state the loop was given (``None``: none given).
        n, p : int
            The design model's sizes.

        Returns
        -------
        numpy.ndarray
        """
        xt0 = self.x0
        C = self.linear_output
        if x0 is not None and C is not None and not np.any(xt0):
            xt0 = np.linalg.lstsq(C, x0, rcond=None)[0]
        if x0 is not None:
            seen = self.measure(xt0, n, p)
            if not np.allclose(seen, x0, rtol=1e-12, atol=1e-12):
                raise OcModInputError("x0", f"is {x0.tolist()}, but the truth's initial state "
                                      f"shows the controller {seen.tolist()}: give the "
                                      "truth's x0 (Truth(x0=...)) that measures as x0")
        return np.asarray(xt0, dtype=float)


def as_truth(truth: Any, n: int, p: int) -> Truth | Callable | None:
    """``truth=`` of a loop as it is kept: ``None``, a design-sized callable, or a
    :class:`Truth`.

    Parameters
    ----------
    truth : None, callable, control.StateSpace or Truth
        What the user gave.
    n, p : int
        The design model's states and inputs.

    Returns
    -------
    Truth, callable or None
    """
    if truth is None or isinstance(truth, Truth):
        return truth
    if all(hasattr(truth, k) for k in ("A", "B", "C", "D")):
        return _from_state_space(truth, n, p)
    if callable(truth):
        return truth
    raise OcModInputError("truth", f"must be a callable F(x, u), a control.StateSpace or an "
                          f"oc_mod.Truth, got {type(truth).__name__}")


def _from_state_space(sys: Any, n: int, p: int) -> Truth:
    dt = getattr(sys, "dt", 0)
    if dt not in (0, None) and dt is not False:
        raise OcModInputError("truth", f"is discrete-time (dt = {dt}); give the continuous "
                              "plant (dt = 0)")
    A, B, C, D = (np.atleast_2d(np.asarray(getattr(sys, k), dtype=float)) for k in "ABCD")
    nt = A.shape[0]
    if B.shape != (nt, p):
        raise OcModInputError("truth", f"has B of shape {B.shape[0]}x{B.shape[1]}; the loop "
                              f"has {p} input{'s' * (p != 1)} (B must be {nt}x{p})")
    if C.shape != (n, nt):
        raise OcModInputError("truth", f"has C of shape {C.shape[0]}x{C.shape[1]}; its outputs "
                              f"must be the design model's {n} states (C of shape {n}x{nt})")
    if D.size and np.any(D != 0):
        raise OcModInputError("truth", "has a feedthrough D != 0; the measured state must lag "
                              "the input (strictly proper)")
    if nt < n:
        raise OcModInputError("truth", f"has {nt} states, fewer than the design model's {n}")
    Ad, Bd = ca.DM(A), ca.DM(B)
    labels = getattr(sys, "state_labels", None)
    names = tuple(str(s) for s in labels) if labels and not all(
        s == f"x[{i}]" for i, s in enumerate(labels)) else None
    return Truth(f=lambda x, u: Ad @ x + Bd @ u, h=C, n_states=nt, names=names)
