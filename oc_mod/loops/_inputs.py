"""Checks and conversions of a loop's inputs: arrays, callables on CasADi symbols,
python-control systems and commands, each refused with an error naming the parameter."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, TypeAlias

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.validation import as_matrix, frozen

__all__ = ["CommandLike", "TableCommand", "as_command", "as_sx", "call_on_symbols",
           "check_theta_star", "column", "evaluate_command", "finite_somewhere", "ss_labels",
           "ss_matrices", "ss_names"]


def column(name: str, value: object, size: int | None = None) -> np.ndarray:
    """``value`` as a finite, read-only vector (of ``size`` entries), or an error naming it."""
    try:
        arr = np.ravel(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise OcModInputError(name, f"must be numbers, got {value!r}") from None
    if size is not None and arr.size != size:
        raise OcModInputError(name, f"must have {size} entries, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise OcModInputError(name, "contains NaN or infinite entries")
    return frozen(arr)


def as_sx(name: str, value: Any, rows: int) -> ca.SX:
    """A callable's result as an SX column of ``rows``, or a clear error."""
    if isinstance(value, (list, tuple)) or (isinstance(value, np.ndarray)
                                            and value.dtype == object):
        try:
            value = ca.vertcat(*[ca.SX(v) if not isinstance(v, ca.SX) else v
                                 for v in np.ravel(np.asarray(value, dtype=object))])
        except Exception as exc:
            raise OcModInputError(name, f"returned something that is not a CasADi expression "
                                  f"({exc})") from None
    try:
        sx = ca.SX(value)
    except Exception:
        raise OcModInputError(name, f"must return a CasADi expression, got "
                              f"{type(value).__name__}") from None
    if sx.size2() != 1 or (rows and sx.size1() != rows):
        want = f"{rows} x 1" if rows else "a column (m x 1)"
        raise OcModInputError(name, f"must return {want}, got {sx.size1()} x {sx.size2()}")
    return sx


def call_on_symbols(name: str, fn: Callable, *args: ca.SX) -> object:
    """``fn(*args)`` on CasADi symbols; a failure is an error naming the parameter."""
    try:
        return fn(*args)
    except OcModInputError:
        raise
    except Exception as exc:
        raise OcModInputError(name, f"cannot take a CasADi symbol ({type(exc).__name__}: "
                              f"{exc}); write it with casadi functions (ca.fabs, ca.tanh, ...)"
                              ) from None


def ss_matrices(name: str, sys: object, rows: int | None = None, *, full_state: bool = True
                ) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of a continuous-time python-control ``StateSpace``: a discrete-time
    system, a feedthrough, or (``full_state``: the plant, whose state the law feeds back) an
    output matrix ``C != I`` is refused, never silently read as something else."""
    if not all(hasattr(sys, k) for k in ("A", "B", "C", "D")):
        raise OcModInputError(name, f"must be a control.StateSpace, got {type(sys).__name__}")
    dt = getattr(sys, "dt", 0)
    if dt not in (0, None) and dt is not False:  # python-control: 0 continuous, True/> 0 discrete
        raise OcModInputError(name, f"is discrete-time (dt = {dt}); the loop's plant and "
                              "reference are continuous-time: give the continuous system "
                              "(dt = 0)")
    A, B, C, D = (np.atleast_2d(np.asarray(getattr(sys, k), dtype=float)) for k in "ABCD")
    if D.size and np.any(D != 0):
        raise OcModInputError(name, "has a feedthrough D != 0; the loop's plant and reference "
                              "are strictly proper")
    if full_state and (C.shape != (A.shape[0], A.shape[0]) or np.any(C != np.eye(A.shape[0]))):
        raise OcModInputError(name, f"has an output matrix C that is not the identity (shape "
                              f"{C.shape[0]}x{C.shape[1]}): the law feeds back the full state; "
                              "give the system with C = I (its outputs are its states)")
    if rows is not None and A.shape[0] != rows:
        raise OcModInputError(name, f"has {A.shape[0]} states, expected {rows}")
    return A, B


def ss_names(sys: object, kind: str) -> tuple[str, ...] | None:
    """The state or input labels a ``StateSpace`` was given, or None for python-control's
    defaults (``x[0]``, ``u[0]``...): the loop's own defaults stand then.

    Parameters
    ----------
    sys : control.StateSpace
        The system.
    kind : {"state", "input"}
        Which labels.

    Returns
    -------
    tuple of str or None
    """
    labels = getattr(sys, f"{kind}_labels", None)
    if not labels:
        return None
    default = {"state": "x", "input": "u"}[kind]
    if all(lab == f"{default}[{i}]" for i, lab in enumerate(labels)):
        return None
    return tuple(str(lab) for lab in labels)


def finite_somewhere(name: str, expr: ca.SX, args: ca.SX,
                     at: Sequence[np.ndarray] = ()) -> None:
    """Refuse an expression that is NaN or infinite at every one of a few points: what a
    callable gives when it converts a CasADi symbol with float() or math (NaN, silently).
    The points are ``at`` (the loop's own states, where known), zero and three random
    ones."""
    f = ca.Function("probe", [args], [expr])
    rng = np.random.default_rng(0)
    points = [np.asarray(p, dtype=float) for p in at]
    points += [np.zeros(args.numel())] + [0.3 * rng.normal(size=args.numel())
                                          for _ in range(3)]
    if not any(np.all(np.isfinite(np.asarray(f(pt), dtype=float))) for pt in points):
        raise OcModInputError(name, "is NaN or infinite at every point tried (the loop's x0, zero "
                              "and three random points; float() or math "
                              "on a CasADi symbol gives NaN: use casadi functions such as "
                              "ca.sin, ca.fabs)")


class TableCommand:
    """A command given as a table ``(T, U)``, interpolated as python-control does.

    Between the table's times the command is interpolated linearly; before the first and
    after the last it is extrapolated linearly from the first or last two points (as
    ``control.input_output_response`` does, ``interp1d(T, U, fill_value="extrapolate")``).

    Parameters
    ----------
    T : array_like, shape (N,)
        Increasing times, s (at least two).
    U : array_like, shape (q, N) or (N,)
        The command at those times, one row per command channel.
    """

    def __init__(self, T: object, U: object) -> None:
        T_ = np.asarray(T, dtype=float)
        if T_.ndim != 1 or T_.size < 2:
            raise OcModInputError("command", f"a table's times T must be a vector of at least "
                                  f"two, got shape {T_.shape}")
        if not np.all(np.isfinite(T_)) or np.any(np.diff(T_) <= 0):
            raise OcModInputError("command", "a table's times T must be finite and increasing")
        U_ = np.atleast_2d(np.asarray(U, dtype=float))
        if U_.shape[-1] != T_.size:
            raise OcModInputError("command", f"a table's values U must have one column per "
                                  f"time ({T_.size}), got shape {U_.shape}")
        if not np.all(np.isfinite(U_)):
            raise OcModInputError("command", "a table's values U must be finite")
        self.T, self.U = T_, U_
        self.T.flags.writeable = self.U.flags.writeable = False

    def __call__(self, t: object) -> np.ndarray:
        """The command at ``t`` (an array of times): ``(q, len(t))``."""
        t_ = np.atleast_1d(np.asarray(t, dtype=float))
        idx = np.clip(np.searchsorted(self.T, t_, side="left"), 1, self.T.size - 1)
        w = (t_ - self.T[idx - 1]) / (self.T[idx] - self.T[idx - 1])
        return self.U[:, idx - 1] * (1.0 - w) + self.U[:, idx] * w

    def __eq__(self, other: object) -> bool:
        return isinstance(other, TableCommand) and np.array_equal(self.T, other.T) and \
            np.array_equal(self.U, other.U)

    def __hash__(self) -> int:
        return hash((self.T.tobytes(), self.U.tobytes()))


CommandLike: TypeAlias = Callable[..., Any] | tuple[Any, Any] | None
"""A command: ``r(t)`` (callable), a ``(T, U)`` table (python-control's form), or None."""


def as_command(command: CommandLike) -> Callable[..., Any] | None:
    """``command`` as a callable: a ``(T, U)`` table becomes a :class:`TableCommand`.

    Parameters
    ----------
    command : callable, tuple (T, U) or None
        The command.

    Returns
    -------
    callable or None
    """
    if isinstance(command, tuple):
        if len(command) == 2 and not callable(command[0]):
            return TableCommand(*command)
        raise OcModInputError("command", f"a tuple must be a (T, U) table, got "
                              f"{len(command)} item(s)")
    return command


def evaluate_command(command: CommandLike, t: np.ndarray, q: int, name: str) -> np.ndarray:
    """``command(t)`` as a finite ``(q, len(t))`` array, vectorised when it can be (a
    ``(T, U)`` table is interpolated as python-control does, :class:`TableCommand`)."""
    command = as_command(command)
    N = t.size
    if command is None:
        return np.zeros((q, N))
    arr = None
    try:
        arr = _shape(np.asarray(command(t), dtype=float), q, N)
    except Exception:
        arr = None
    if arr is None:
        try:
            cols = [np.ravel(np.asarray(command(float(tk)), dtype=float)) for tk in t]
        except Exception as exc:
            raise OcModInputError(name, f"r(t) failed at a time ({type(exc).__name__}: {exc})"
                                  ) from None
        if any(c.size != q for c in cols):
            raise OcModInputError(name, f"must give {q} value(s) per time, got "
                                  f"{next(c.size for c in cols if c.size != q)}")
        arr = np.stack(cols, axis=1)
    if not np.all(np.isfinite(arr)):
        raise OcModInputError(name, "r(t) is NaN or infinite somewhere")
    return arr


def _shape(arr: np.ndarray, q: int, N: int) -> np.ndarray | None:
    if arr.shape == (q, N):
        return arr
    if arr.shape == (N, q):
        return arr.T
    if arr.ndim == 1 and q == 1 and arr.size == N:
        return arr[None, :]
    if arr.size == q:  # a constant command
        return np.repeat(arr.reshape(q, 1), N, axis=1)
    if arr.ndim >= 1 and arr.shape[0] != q and (arr.ndim == 1 or arr.shape[-1] == N):
        raise OcModInputError("command", f"must give {q} value(s) per time, got shape "
                              f"{arr.shape} for {N} times")
    return None


def check_theta_star(theta_star: Any, m: int, p: int, basis_inputs: str,
                     uncertainty: Callable | None) -> np.ndarray | None:
    """``Theta*`` as an ``m x p`` matrix (a vector of ``m * p`` entries is one column per
    input), or ``None`` when it is unknown.

    Parameters
    ----------
    theta_star : array_like or None
        The ideal weights.
    m, p : int
        Basis functions and inputs.
    basis_inputs : str
        What the basis reads (``f = Theta*' Phi`` needs a basis of ``x`` alone).
    uncertainty : callable or None
        The loop's own ``f(x)``.

    Returns
    -------
    numpy.ndarray or None
    """
    if theta_star is None:
        return None
    if np.size(theta_star) != m * p:
        raise OcModInputError("theta_star", f"must have {m * p} entries ({m} basis functions "
                              f"x {p} inputs, shape ({m}, {p})), got {np.size(theta_star)} "
                              f"of shape {np.shape(theta_star)}")
    ts = as_matrix("theta_star", np.reshape(np.asarray(theta_star, dtype=float), (m, -1))
                   if np.ndim(theta_star) < 2 else theta_star, (m, p))
    if basis_inputs != "x" and uncertainty is None:
        raise OcModInputError("theta_star", "f = Theta*' Phi needs a basis of x only; give "
                              "uncertainty=")
    return frozen(ts)


def check_theta0(theta0: Any, m: int, p: int) -> np.ndarray:
    """The initial weights as a finite ``m x p`` matrix (zero when omitted).

    Parameters
    ----------
    theta0 : array_like or None
        ``Theta(0)``; a vector of ``m * p`` entries is one column per input.
    m, p : int
        Regressor entries and inputs.

    Returns
    -------
    numpy.ndarray
    """
    if theta0 is None:
        return frozen(np.zeros((m, p)))
    try:
        arr = np.asarray(theta0, dtype=float)
    except (TypeError, ValueError):
        raise OcModInputError("theta0", f"must be numbers, shape ({m}, {p}), got "
                              f"{type(theta0).__name__}") from None
    if arr.size != m * p or (arr.ndim == 2 and arr.shape != (m, p)):
        raise OcModInputError("theta0", f"must have shape ({m}, {p}) ({m} regressor entries x "
                              f"{p} inputs), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise OcModInputError("theta0", f"must be finite, got {arr.ravel().tolist()}")
    return frozen(np.reshape(arr, (m, p), order="F") if arr.ndim < 2 else arr)


def ss_labels(plant: Any, reference: Any) -> dict[str, tuple[str, ...]]:
    """The state, input and command names python-control systems carry (those it made up
    itself, ``x[0]``..., are left out), as :class:`~oc_mod.AdaptiveLoop` fields.

    Parameters
    ----------
    plant, reference : control.StateSpace or None
        The systems given to :meth:`~oc_mod.AdaptiveLoop.matched`.

    Returns
    -------
    dict
    """
    out: dict[str, tuple[str, ...]] = {}
    for key, sys, kind in (("state_names", plant, "state"), ("input_names", plant, "input"),
                           ("command_names", reference, "input")):
        names = None if sys is None else ss_names(sys, kind)
        if names is not None:
            out[key] = names
    return out
