"""Benchmark problems of Section II: plants where ``Theta*``, ``Phi`` and ``eps`` are known.

``x_dot = A x + B [u + f(x)]``, ``f(x) = Theta*' Phi(x) + eps(x)`` (eqs. 1-2), reference
``x_m_dot = A_m x_m + B_m r`` (6), controller ``u = K_x x + K_r r - Theta' Phi(x)`` (7, 9)
with the matching conditions ``A + B K_x = A_m``, ``B K_r = B_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.models.reference import ReferenceModel
from oc_mod.validation import as_matrix, check_full_column_rank, check_positive, frozen

__all__ = ["BASES", "MRACProblem", "SineBurst", "scalar_problem", "two_state_problem"]

Basis = Literal["linear", "linear_bias", "tanh_bias"]
#: ``linear``: Phi = x (grows with the state); ``linear_bias``: [x; 1];
#: ``tanh_bias``: [tanh(x); 1] (bounded, Lipschitz with constant 1).
BASES: tuple[str, ...] = ("linear", "linear_bias", "tanh_bias")


@dataclass(frozen=True)
class SineBurst:
    """Command ``r_i(t) = sum_j a_ij sin(w_j t + i)`` for ``t < t_off``, zero after.

    The quiet tail after ``t_off`` is where a delay margin's stability criterion looks.

    Parameters
    ----------
    amplitudes : tuple of float
        ``a_j`` (same for every input channel).
    frequencies : tuple of float
        ``w_j``, rad/s.
    t_off : float
        End of the excitation, s (``inf``: never).
    """

    amplitudes: tuple[float, ...] = (1.0, 0.5)
    frequencies: tuple[float, ...] = (1.0, 2.7)
    t_off: float = math.inf

    def __call__(self, t: np.ndarray | float, p: int = 1) -> np.ndarray:
        """Command at times ``t`` for ``p`` inputs, shape ``(p, len(t))``.

        Parameters
        ----------
        t : float or numpy.ndarray
            Times, s.
        p : int
            Number of input channels.

        Returns
        -------
        numpy.ndarray
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        r = np.zeros((p, t.size))
        for i in range(p):
            for a, w in zip(self.amplitudes, self.frequencies, strict=True):
                r[i] += a * np.sin(w * t + i)
        return np.where(t < self.t_off, r, 0.0)


@dataclass(frozen=True)
class MRACProblem:
    """A plant of the form (1)-(2) with its reference model and known uncertainty.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Plant matrix.
    B : array_like, shape (n, p)
        Input matrix, full column rank.
    Am : array_like, shape (n, n)
        Hurwitz reference model; ``A_m - A`` must lie in the range of ``B`` (matching).
    Kr : array_like, shape (p, p)
        ``B_m = B K_r``.
    Theta_star : array_like, shape (m, p)
        Ideal weights.
    basis : {"linear", "linear_bias", "tanh_bias"}
        ``Phi(x)``.
    eps_amplitude : float
        Approximation error ``eps(x) = eps_amplitude sin(x_1)`` in every input channel
        (bounded by ``eps_amplitude``).
    Q : array_like, optional
        Weight of eq. (12); identity by default.
    command : SineBurst
        Reference command.
    name : str
        Label.
    """

    A: np.ndarray
    B: np.ndarray
    Am: np.ndarray
    Kr: np.ndarray
    Theta_star: np.ndarray
    basis: Basis = "linear"
    eps_amplitude: float = 0.0
    Q: np.ndarray | None = None
    command: SineBurst = field(default_factory=SineBurst)
    name: str = "custom"

    def __post_init__(self) -> None:
        rm = ReferenceModel(self.Am, self.B, self.Q if self.Q is not None else
                            np.eye(np.shape(self.Am)[0]), name=self.name)
        n, p = rm.n, rm.p
        A = as_matrix("A", self.A, (n, n))
        check_full_column_rank("B", self.B, rows=n)
        Kx, *_ = np.linalg.lstsq(rm.B, rm.Am - A, rcond=None)
        if np.max(np.abs(A + rm.B @ Kx - rm.Am)) > 1e-9 * max(1.0, np.max(np.abs(rm.Am))):
            raise OcModInputError("A", "does not satisfy the matching condition A + B Kx = Am "
                                  "for any Kx (Am - A is not in the range of B)")
        if self.basis not in BASES:
            raise OcModInputError("basis", f"must be one of {', '.join(BASES)}, got "
                                  f"{self.basis!r}")
        m = n + (self.basis != "linear")
        object.__setattr__(self, "Theta_star", frozen(as_matrix("Theta_star", self.Theta_star,
                                                                 (m, p))))
        object.__setattr__(self, "Kr", frozen(as_matrix("Kr", self.Kr, (p, p))))
        object.__setattr__(self, "A", frozen(A))
        object.__setattr__(self, "B", rm.B)
        object.__setattr__(self, "Am", rm.Am)
        object.__setattr__(self, "Q", rm.Q)
        object.__setattr__(self, "_Kx", frozen(Kx))
        check_positive("eps_amplitude", self.eps_amplitude, allow_zero=True)

    def digest(self) -> str:
        """A hash of every parameter (build caches key on it)."""
        import hashlib
        import pickle

        return hashlib.sha256(pickle.dumps(self)).hexdigest()[:16]

    @property
    def n(self) -> int:
        """States."""
        return int(self.A.shape[0])

    @property
    def p(self) -> int:
        """Inputs."""
        return int(self.B.shape[1])

    @property
    def m(self) -> int:
        """Basis functions."""
        return int(self.Theta_star.shape[0])

    @property
    def Kx(self) -> np.ndarray:
        """Feedback gain of the matching condition ``A + B K_x = A_m``."""
        return self._Kx  # type: ignore[attr-defined]

    @property
    def reference_model(self) -> ReferenceModel:
        """``(A_m, B, Q)``."""
        return ReferenceModel(self.Am, self.B, self.Q, name=self.name)

    def phi(self, x: ca.SX) -> ca.SX:
        """``Phi(x)`` as a CasADi expression.

        Parameters
        ----------
        x : casadi.SX
            State.

        Returns
        -------
        casadi.SX
        """
        if self.basis == "linear":
            return x
        if self.basis == "linear_bias":
            return ca.vertcat(x, 1)
        return ca.vertcat(ca.tanh(x), 1)

    def eps(self, x: ca.SX) -> ca.SX:
        """Approximation error ``eps(x)``, one entry per input.

        Parameters
        ----------
        x : casadi.SX
            State.

        Returns
        -------
        casadi.SX
        """
        return self.eps_amplitude * ca.sin(x[0]) * ca.DM.ones(self.p)

    @property
    def phi_lipschitz(self) -> float:
        """Lipschitz constant of ``Phi`` (eq. 3): 1 for every basis offered."""
        return 1.0


def scalar_problem(a: float = 1.0, b: float = 1.0, theta_star: float = 0.5, am: float = -1.0,
                   *, basis: Basis = "linear", eps_amplitude: float = 0.0,
                   command: SineBurst | None = None) -> MRACProblem:
    """The scalar plant ``x_dot = a x + b (u + theta* x)``, reference ``x_m_dot = a_m x_m + b_m r``.

    ``b_m = -a_m`` (unit steady-state gain). With ``basis="tanh_bias"`` the uncertainty
    is ``theta*' [tanh x; 1]`` (``theta_star`` then sets both weights).

    Parameters
    ----------
    a, b : float
        Plant (``b != 0``).
    theta_star : float
        Ideal weight.
    am : float
        Reference pole, < 0.
    basis : {"linear", "linear_bias", "tanh_bias"}, optional
        ``Phi(x)``.
    eps_amplitude : float, optional
        Approximation error amplitude.
    command : SineBurst, optional
        Command; a two-tone sine by default.

    Returns
    -------
    MRACProblem
    """
    if b == 0:
        raise OcModInputError("b", "must be non-zero")
    if am >= 0:
        raise OcModInputError("am", f"must be negative (a Hurwitz reference model), got {am:g}")
    m = 1 if basis == "linear" else 2
    return MRACProblem(A=[[a]], B=[[b]], Am=[[am]], Kr=[[-am / b]],
                       Theta_star=np.full((m, 1), theta_star), basis=basis,
                       eps_amplitude=eps_amplitude, command=command or SineBurst(),
                       name="scalar")


def two_state_problem(*, basis: Basis = "linear", eps_amplitude: float = 0.0,
                      command: SineBurst | None = None) -> MRACProblem:
    """A two-state plant, ``x = [position, rate]``, with an unstable uncertainty.

    ``A = [[0, 1], [0, 0]]``, ``B = [0; 1]``, ``A_m = [[0, 1], [-4, -2.8]]``, ``K_r = 4``;
    ``Theta* = [2; -1]`` (plus ``0.5`` on the bias) makes the open loop unstable.

    Parameters
    ----------
    basis : {"linear", "linear_bias", "tanh_bias"}, optional
        ``Phi(x)``.
    eps_amplitude : float, optional
        Approximation error amplitude.
    command : SineBurst, optional
        Command.

    Returns
    -------
    MRACProblem
    """
    ts = [[2.0], [-1.0]] if basis == "linear" else [[2.0], [-1.0], [0.5]]
    return MRACProblem(A=[[0.0, 1.0], [0.0, 0.0]], B=[[0.0], [1.0]], Am=[[0.0, 1.0],
                       [-4.0, -2.8]], Kr=[[4.0]], Theta_star=ts, basis=basis,
                       eps_amplitude=eps_amplitude, command=command or SineBurst(),
                       name="two_state")
