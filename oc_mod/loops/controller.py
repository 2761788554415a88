"""The two baseline controllers of the paper, as symbolic pieces of one shape.

* :class:`MatchedController` (Section II): reference model (6) ``x_m' = A_m x_m + B_m r``,
  control (7) ``u = K_x x + K_r r - Theta' Phi`` with the matching gains, error
  ``e = x_m - x`` and error model ``(A_m, B)`` of (10).
* :class:`DynamicInversion` (Section III): the second-order rate reference model (82),
  PI + dynamic inversion (83) on a design model of the rate dynamics, error
  ``e = [int(x_m - x); x_m - x]`` and error model (86)-(87).

Each names its numeric data as parameter blocks, so one parametric Function
(:func:`oc_mod.loops.functions.controller_function`) serves the simulation (blocks folded to
constants) and the generated C (blocks in a parameter vector).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.symbolic.types import Expr
from oc_mod.validation import as_matrix, frozen

__all__ = ["ControllerEquations", "DynamicInversion", "MatchedController"]


@dataclass(frozen=True)
class ControllerEquations:
    """What a controller contributes to the closed loop, as CasADi expressions.

    Attributes
    ----------
    uc : casadi.SX
        The unsaturated command (p).
    xc_dot : casadi.SX
        Derivative of the controller's own state (reference model, integrators).
    e : casadi.SX
        The error the adaptive law sees.
    x_m : casadi.SX
        The reference the tracked states follow.
    y : casadi.SX
        The tracked states.
    record : casadi.SX
        The controller states kept in a result (``x_m`` first).
    Am, B : casadi.SX
        The error model ``(A_m, B)`` of the law, in the parameter symbols.
    """

    uc: ca.SX
    xc_dot: ca.SX
    e: ca.SX
    x_m: ca.SX
    y: ca.SX
    record: ca.SX
    Am: Expr
    B: Expr


@dataclass(frozen=True, eq=False)
class MatchedController:
    """``u = K_x x + K_r r - Theta' Phi`` (7), reference ``x_m' = A_m x_m + B_m r`` (6).

    Parameters
    ----------
    Kx : array_like, shape (p, n)
        Feedback gain, ``A + B K_x = A_m``.
    Kr : array_like, shape (p, q)
        Command gain, ``B K_r = B_m``.
    Am : array_like, shape (n, n)
        Reference model.
    Bm : array_like, shape (n, q)
        Reference input matrix.
    B : array_like, shape (n, p)
        The plant's input matrix (the error model's ``B``).
    """

    Kx: np.ndarray
    Kr: np.ndarray
    Am: np.ndarray
    Bm: np.ndarray
    B: np.ndarray

    def __post_init__(self) -> None:
        for name in ("Kx", "Kr", "Am", "Bm", "B"):
            object.__setattr__(self, name, frozen(as_matrix(name, getattr(self, name))))

    @property
    def n_state(self) -> int:
        """Controller states besides the weights: ``x_m``."""
        return int(self.Am.shape[0])

    @property
    def n_command(self) -> int:
        """Command channels ``q``."""
        return int(self.Bm.shape[1])

    @property
    def n_tracked(self) -> int:
        """Tracked states: all of ``x``."""
        return int(self.Am.shape[0])

    def blocks(self) -> dict[str, np.ndarray]:
        """The numeric data, in the parameter vector's order."""
        return {"Kx": self.Kx, "Kr": self.Kr, "Am": self.Am, "Bm": self.Bm, "B": self.B}

    def initial_state(self, x0: np.ndarray) -> np.ndarray:
        """``x_m(0) = x_0``."""
        return np.array(x0, dtype=float)

    def equations(self, q: dict[str, Expr], x: ca.SX, xc: ca.SX, r: ca.SX,
                  u_ad: ca.SX) -> ControllerEquations:
        """Eqs. (6), (7) and the error of (10).

        Parameters
        ----------
        q : dict of casadi.SX
            The parameter blocks (symbols or numbers).
        x : casadi.SX
            Plant state.
        xc : casadi.SX
            ``x_m``.
        r : casadi.SX
            Command.
        u_ad : casadi.SX
            Adaptive signal ``Theta' Phi`` (9).

        Returns
        -------
        ControllerEquations
        """
        uc = q["Kx"] @ x + q["Kr"] @ r - u_ad  # eq. (7)
        xm_dot = q["Am"] @ xc + q["Bm"] @ r  # eq. (6)
        return ControllerEquations(uc=uc, xc_dot=xm_dot, e=xc - x, x_m=xc, y=x, record=xc,
                                   Am=q["Am"], B=q["B"])


@dataclass(frozen=True, eq=False)
class DynamicInversion:
    """PI + dynamic inversion (83) on a design model, reference model (82).

    The first ``k`` plant states are the controlled rates ``x``; the rest are ``z``.
    ``u_c = B1^-1 [-(K_p + K_i/s) x + G r - A11 x - A12 z - Theta' Phi]``.

    Parameters
    ----------
    A11 : array_like, shape (k, k)
        Design rate dynamics.
    A12 : array_like, shape (k, n - k)
        Design coupling to ``z``.
    B1 : array_like, shape (k, k)
        Design control effectiveness (invertible).
    Kp, Ki, G : array_like, shape (k,)
        Diagonals of (82).
    """

    A11: np.ndarray
    A12: np.ndarray
    B1: np.ndarray
    Kp: np.ndarray
    Ki: np.ndarray
    G: np.ndarray

    def __post_init__(self) -> None:
        for name in ("A11", "A12", "B1"):
            object.__setattr__(self, name, frozen(as_matrix(name, getattr(self, name))))
        for name in ("Kp", "Ki", "G"):
            object.__setattr__(self, name, frozen(np.ravel(np.asarray(getattr(self, name),
                                                                       dtype=float))))
        k = self.Kp.size
        if self.A11.shape != (k, k) or self.B1.shape != (k, k) or self.A12.shape[0] != k:
            raise OcModInputError("design", f"A11 and B1 must be {k}x{k} and A12 {k}xN for "
                                  f"{k} rates")
        if np.linalg.matrix_rank(self.B1) < k:
            raise OcModInputError("B1", "must be invertible: dynamic inversion (83) divides "
                                  "by it")

    @property
    def n_state(self) -> int:
        """Controller states besides the weights: ``x_m``, ``int x_m``, ``int x``."""
        return 3 * int(self.Kp.size)

    @property
    def n_command(self) -> int:
        """Command channels: one per rate."""
        return int(self.Kp.size)

    @property
    def n_tracked(self) -> int:
        """Tracked states: the rates."""
        return int(self.Kp.size)

    def blocks(self) -> dict[str, np.ndarray]:
        """The numeric data, in the parameter vector's order."""
        return {"A11": self.A11, "A12": self.A12, "B1": self.B1, "Kp": self.Kp[:, None],
                "Ki": self.Ki[:, None], "G": self.G[:, None]}

    def initial_state(self, x0: np.ndarray) -> np.ndarray:
        """Reference model and integrators at rest (trim)."""
        return np.zeros(self.n_state)

    def equations(self, q: dict[str, Expr], x: ca.SX, xc: ca.SX, r: ca.SX,
                  u_ad: ca.SX) -> ControllerEquations:
        """Eqs. (82), (83) and the error of (85).

        Parameters
        ----------
        q : dict of casadi.SX
            The parameter blocks (symbols or numbers).
        x : casadi.SX
            Plant state ``[x; z]``.
        xc : casadi.SX
            ``[x_m; int x_m; int x]``.
        r : casadi.SX
            Command.
        u_ad : casadi.SX
            Adaptive signal ``Theta' Phi``.

        Returns
        -------
        ControllerEquations
        """
        k = int(self.Kp.size)
        w, z = x[:k], x[k:]
        xm, ixm, ix = xc[0:k], xc[k:2 * k], xc[2 * k:3 * k]
        Kp, Ki, G = ca.diag(q["Kp"]), ca.diag(q["Ki"]), ca.diag(q["G"])
        Am = ca.vertcat(ca.horzcat(ca.SX.zeros(k, k), ca.SX.eye(k)), ca.horzcat(-Ki, -Kp))  # (86)
        B = ca.DM(np.vstack([np.zeros((k, k)), np.eye(k)]))  # eq. (87)
        uc = ca.solve(q["B1"], -Kp @ w - Ki @ ix + G @ r - q["A11"] @ w - q["A12"] @ z
                      - u_ad)  # eq. (83)
        xm_dot = -Kp @ xm - Ki @ ixm + G @ r  # eq. (82)
        return ControllerEquations(uc=uc, xc_dot=ca.vertcat(xm_dot, xm, w),
                                   e=ca.vertcat(ixm - ix, xm - w), x_m=xm, y=w,
                                   record=ca.vertcat(xm, ixm), Am=Am, B=B)
