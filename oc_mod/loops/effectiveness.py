"""Unknown control effectiveness: the plant ``x' = A x + B Lambda (u + f(x))``.

Damage and actuator failures scale the control effectiveness: the plant's input matrix is
``B Lambda`` with ``Lambda`` diagonal, positive and unknown to the law, which uses the
designer's ``B`` (Lavretsky and Wise, *Robust and Adaptive Control*, ch. 9-10). With
``Lambda > 0`` the sign of each column is the designer's, so the laws keep their Table 1
form; the loop then needs adaptive state and feedforward gains, which this module builds as
a regressor ``[x; r; Phi(x)]`` (the basis reads the command, ``basis_inputs="x,r"``). The
ideal weights of that regressor, where the plant is known, follow from the matching
conditions (:func:`ideal_gain_weights`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.loops.controller import MatchedController
from oc_mod.validation import frozen

__all__ = ["GainRegressor", "KnownUncertainty", "check_effectiveness", "ideal_gain_weights",
           "regressor_parts"]


def check_effectiveness(Lambda: Any, p: int, truth: Callable | None) -> np.ndarray | None:
    """``Lambda`` as a ``p x p`` diagonal matrix with positive entries, or ``None`` for ``I``.

    Parameters
    ----------
    Lambda : float, sequence of float, array_like (p, p) or None
        The effectiveness: one number (``lambda I``), the diagonal, or the matrix.
    p : int
        Inputs of the plant.
    truth : callable or None
        The loop's general truth, which carries its own effectiveness.

    Returns
    -------
    numpy.ndarray or None
        ``None`` when ``Lambda`` is (exactly) the identity: the same loop as without it.

    Raises
    ------
    OcModInputError
        Naming ``Lambda``: not diagonal, a non-positive or non-finite entry, a wrong size,
        or given with ``truth=``.
    """
    if Lambda is None:
        return None
    arr = np.asarray(Lambda, dtype=float)
    if arr.ndim == 0:
        arr = np.full(p, float(arr))
    if arr.ndim == 1:
        if arr.size != p:
            raise OcModInputError("Lambda", f"needs {p} diagonal entries (one per input), "
                                  f"got {arr.size}")
        arr = np.diag(arr)
    if arr.shape != (p, p):
        raise OcModInputError("Lambda", f"must be {p}x{p} (one entry per input), got shape "
                              f"{arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise OcModInputError("Lambda", "must have finite entries")
    if np.any(arr != np.diag(np.diag(arr))):
        raise OcModInputError("Lambda", "must be diagonal: each input's effectiveness scales "
                              "its own column of B")
    d = np.diag(arr)
    if np.any(d <= 0):
        raise OcModInputError("Lambda", f"must have positive diagonal entries (the "
                              f"law knows sign(Lambda) = I), got {d.tolist()}")
    if truth is not None:
        raise OcModInputError("Lambda", "applies to the plant x' = A x + B Lambda (u + f(x)); "
                              "a truth= callable carries its own effectiveness")
    return None if np.array_equal(arr, np.eye(p)) else frozen(arr)


@dataclass(frozen=True)
class GainRegressor:
    """The regressor ``[x; r; Phi(x)]`` of adaptive state and feedforward gains.

    With ``u = K_x x + K_r r - Theta' [x; r; Phi(x)]`` the first ``n`` rows of ``Theta``
    adapt the state gain, the next ``q`` the feedforward gain (a loop built with
    ``basis_inputs="x,r"``).

    Parameters
    ----------
    basis : callable or None
        ``Phi(x)`` of the matched uncertainty (``None``: gains only).
    """

    basis: Callable | None = None

    def __call__(self, x: ca.SX, r: ca.SX) -> ca.SX:
        """``[x; r; Phi(x)]``."""
        parts = [x, r]
        if self.basis is not None:
            parts.append(self.basis(x))
        return ca.vertcat(*parts)


@dataclass(frozen=True)
class KnownUncertainty:
    """``f(x) = Theta*' Phi(x)`` (eq. 2 with ``eps = 0``) of a basis of ``x``, kept when the
    law's regressor reads the command as well; ``f = 0`` without a basis.

    Parameters
    ----------
    p : int
        Inputs.
    theta_star : tuple of tuple of float
        ``Theta*`` (m x p); empty without a basis.
    basis : callable or None
        ``Phi(x)``.
    """

    p: int
    theta_star: tuple[tuple[float, ...], ...] = ()
    basis: Callable | None = None

    def __call__(self, x: ca.SX) -> ca.SX:
        """``Theta*' Phi(x)``."""
        if self.basis is None:
            return ca.SX.zeros(self.p)
        return ca.DM(np.array(self.theta_star)).T @ self.basis(x)


def ideal_gain_weights(A: np.ndarray, B: np.ndarray, Am: np.ndarray, Bm: np.ndarray,
                       Kx: np.ndarray, Kr: np.ndarray, Lambda: np.ndarray | None,
                       theta_star: np.ndarray | None) -> np.ndarray | None:
    """The ideal weights of :class:`GainRegressor` on the plant ``A x + B Lambda (u + f)``.

    The closed loop equals the reference model when ``B Lambda (K_x - Theta_x') = A_m - A``
    and ``B Lambda (K_r - Theta_r') = B_m``: ``Theta_x' = K_x - Lambda^-1 K_x*``,
    ``Theta_r' = K_r - Lambda^-1 K_r*`` with ``K_x*``, ``K_r*`` the matching gains of eq. (8),
    and ``Theta_Phi = Theta*``.

    Parameters
    ----------
    A, B, Am, Bm : numpy.ndarray
        The plant and reference model.
    Kx, Kr : numpy.ndarray
        The baseline gains (zero without a baseline).
    Lambda : numpy.ndarray or None
        The effectiveness (``None``: ``I``).
    theta_star : numpy.ndarray or None
        ``Theta*`` of the basis (``None``: no basis).

    Returns
    -------
    numpy.ndarray or None
        ``(n + q + m) x p``; ``None`` when the matching conditions have no solution (the
        ideal gains do not exist).
    """
    Kx_star, *_ = np.linalg.lstsq(B, Am - A, rcond=None)
    Kr_star, *_ = np.linalg.lstsq(B, Bm, rcond=None)
    tol = 1e-9 * max(1.0, float(np.max(np.abs(Am))), float(np.max(np.abs(Bm))))
    if np.max(np.abs(B @ Kx_star - (Am - A))) > tol or np.max(np.abs(B @ Kr_star - Bm)) > tol:
        return None
    inv = np.eye(B.shape[1]) if Lambda is None else np.diag(1.0 / np.diag(Lambda))
    rows = [(Kx - inv @ Kx_star).T, (Kr - inv @ Kr_star).T]
    if theta_star is not None:
        rows.append(np.asarray(theta_star, dtype=float))
    return np.vstack(rows)


def regressor_parts(ctrl: MatchedController, A: np.ndarray, basis: Callable | None,
                    theta_star: Any, uncertainty: Callable | None, truth: Callable | None,
                    Lambda: Any, adaptive_gains: bool, kw: dict[str, Any]
                    ) -> tuple[Callable, Any, Callable | None]:
    """The basis, ``Theta*`` and true ``f`` of a Section II loop (``matched``), with the
    adaptive gains' regressor when asked for.

    Parameters
    ----------
    ctrl : MatchedController
        The baseline (its gains and the reference model).
    A : numpy.ndarray
        The plant's state matrix.
    basis, theta_star, uncertainty, truth, Lambda
        As given to :meth:`oc_mod.AdaptiveLoop.matched`.
    adaptive_gains : bool
        Build :class:`GainRegressor`; ``kw`` gets ``basis_inputs="x,r"``.
    kw : dict
        The further loop fields (changed in place).

    Returns
    -------
    (callable, array_like or None, callable or None)
        The law's regressor, its ideal weights and the plant's ``f(x)``.
    """
    if not adaptive_gains:
        if basis is None:
            raise OcModInputError("basis", "is missing: give Phi(x), or adaptive_gains=True "
                                  "for adaptive state and feedforward gains alone")
        return basis, theta_star, uncertainty
    if kw.get("basis_inputs", "x") != "x":
        raise OcModInputError("basis_inputs", "adaptive_gains builds the regressor [x; r; "
                              "Phi(x)] itself: give a basis of x")
    kw["basis_inputs"] = "x,r"
    p = ctrl.B.shape[1]
    ts = None if theta_star is None else np.asarray(theta_star, dtype=float)
    if ts is not None:
        ts = ts.reshape(-1, p) if ts.ndim < 2 else ts  # as AdaptiveLoop reads a vector
    if ts is not None and basis is None:
        raise OcModInputError("theta_star", "weights a basis: give basis= too")
    if uncertainty is None and truth is None:  # f of the plant, not of the law's regressor
        uncertainty = KnownUncertainty(p) if ts is None else KnownUncertainty(
            p, tuple(tuple(float(v) for v in row) for row in ts), basis)
    lam = check_effectiveness(Lambda, p, truth)
    ideal = None if truth is not None or (ts is None and basis is not None) else \
        ideal_gain_weights(A, ctrl.B, ctrl.Am, ctrl.Bm, ctrl.Kx, ctrl.Kr, lam, ts)
    return GainRegressor(basis), ideal, uncertainty
