"""Benchmark loops of Section II with a known uncertainty: the scalar and two-state plants,
and the wing-rock benchmark of the adaptive-control literature.

``x' = A x + B [u + f(x)]``, ``f(x) = Theta*' Phi(x) + eps(x)`` (eqs. 1-2), reference
``x_m' = A_m x_m + B_m r`` (6), controller ``u = K_x x + K_r r - Theta' Phi(x)`` (7, 9)
with the matching gains: each is an :meth:`AdaptiveLoop.matched`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.loops.loop import AdaptiveLoop
from oc_mod.loops.parts import Robustness
from oc_mod.validation import check_positive

__all__ = ["BASES", "WING_ROCK_W", "PolynomialBasis", "SineBurst", "SmoothSquare",
           "scalar_loop", "two_state_loop", "wing_rock_loop"]

Basis = Literal["linear", "linear_bias", "tanh_bias"]
#: ``linear``: Phi = x (grows with the state); ``linear_bias``: [x; 1];
#: ``tanh_bias``: [tanh(x); 1] (bounded, Lipschitz with constant 1).
BASES: tuple[str, ...] = ("linear", "linear_bias", "tanh_bias")
#: Wing-rock weights of ``Phi = [1, phi, p, |phi| p, |p| p, phi^3]``.
WING_ROCK_W: tuple[float, ...] = (0.8, 0.2314, 0.6918, -0.6245, 0.0095, 0.0214)


@dataclass(frozen=True)
class SineBurst:
    """Command ``r_i(t) = sum_j a_j sin(w_j t + i)`` for ``t < t_off``, zero after.

    The quiet tail after ``t_off`` is where a delay margin's stability criterion looks.

    Parameters
    ----------
    amplitudes : tuple of float
        ``a_j`` (same for every input channel).
    frequencies : tuple of float
        ``w_j``, rad/s.
    t_off : float
        End of the excitation, s (``inf``: never).
    channels : int
        Command channels.
    """

    amplitudes: tuple[float, ...] = (1.0, 0.5)
    frequencies: tuple[float, ...] = (1.0, 2.7)
    t_off: float = math.inf
    channels: int = 1

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        """Command at times ``t``, shape ``(channels, len(t))``.

        Parameters
        ----------
        t : float or numpy.ndarray
            Times, s.

        Returns
        -------
        numpy.ndarray
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        r = np.zeros((self.channels, t.size))
        for i in range(self.channels):
            for a, w in zip(self.amplitudes, self.frequencies, strict=True):
                r[i] += a * np.sin(w * t + i)
        return np.where(t < self.t_off, r, 0.0)


@dataclass(frozen=True)
class SmoothSquare:
    """``r(t) = amplitude tanh(sharpness sin(omega t))`` for ``t < t_off``, zero after.

    Parameters
    ----------
    amplitude, sharpness, omega : float
        Level, edge sharpness and frequency (rad/s).
    t_off : float
        End of the command, s.
    """

    amplitude: float = 0.35
    sharpness: float = 5.0
    omega: float = 0.3
    t_off: float = math.inf

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        """Command at times ``t``, shape ``(1, len(t))``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        r = self.amplitude * np.tanh(self.sharpness * np.sin(self.omega * t))
        return np.where(t < self.t_off, r, 0.0)[None, :]


@dataclass(frozen=True)
class PolynomialBasis:
    """One of the benchmark bases of :data:`BASES` as a callable on CasADi symbols.

    Parameters
    ----------
    kind : {"linear", "linear_bias", "tanh_bias"}
        The basis.
    """

    kind: Basis = "linear"

    def __post_init__(self) -> None:
        if self.kind not in BASES:
            raise OcModInputError("basis", f"must be one of {', '.join(BASES)}, got "
                                  f"{self.kind!r}")

    def __call__(self, x: ca.SX) -> ca.SX:
        """``Phi(x)``."""
        if self.kind == "linear":
            return x
        if self.kind == "linear_bias":
            return ca.vertcat(x, 1)
        return ca.vertcat(ca.tanh(x), 1)


@dataclass(frozen=True)
class SineError:
    """Approximation error ``eps(x) = amplitude sin(x_1)`` in each of ``p`` channels, added to
    ``Theta*' Phi(x)``.

    Parameters
    ----------
    theta_star : tuple of tuple of float
        ``Theta*`` (m x p).
    basis : PolynomialBasis
        ``Phi``.
    amplitude : float
        Bound of ``eps``.
    """

    theta_star: tuple[tuple[float, ...], ...]
    basis: PolynomialBasis
    amplitude: float

    def __call__(self, x: ca.SX) -> ca.SX:
        """``f(x) = Theta*' Phi(x) + eps(x)``."""
        W = ca.DM(np.array(self.theta_star))
        return W.T @ self.basis(x) + self.amplitude * ca.sin(x[0]) * ca.DM.ones(W.shape[1])


def _benchmark(A: Any, B: Any, Am: Any, Bm: Any, theta_star: np.ndarray,
               basis: Basis, eps_amplitude: float, command: Any, name: str,
               **kw: Any) -> AdaptiveLoop:
    eps_amplitude = check_positive("eps_amplitude", eps_amplitude, allow_zero=True)
    phi = PolynomialBasis(basis)
    ts = tuple(tuple(float(v) for v in row) for row in np.atleast_2d(theta_star))
    unc = SineError(ts, phi, eps_amplitude) if eps_amplitude else None
    kw.setdefault("robustness", Robustness(command=SineBurst(t_off=10.0), tf=30.0))
    return AdaptiveLoop.matched(A, B, Am, Bm, basis=phi, theta_star=np.array(ts),
                                uncertainty=unc, command=command or SineBurst(), name=name,
                                **kw)


def scalar_loop(a: float = 1.0, b: float = 1.0, theta_star: float = 0.5, am: float = -1.0,
                *, basis: Basis = "linear", eps_amplitude: float = 0.0,
                command: Any = None, **kw: Any) -> AdaptiveLoop:
    """The scalar plant ``x' = a x + b (u + theta* x)``, reference ``x_m' = a_m x_m + b_m r``.

    ``b_m = -a_m b`` (so that ``K_r = -a_m / b``... unit steady-state gain). With
    ``basis="tanh_bias"`` the uncertainty is ``theta*' [tanh x; 1]`` (``theta_star`` sets
    both weights).

    Parameters
    ----------
    a : float
        The plant's own coefficient in ``x' = a x + b (u + theta* x)``.
    b : float
        Control effectiveness (``b != 0``).
    theta_star : float
        Ideal weight.
    am : float
        Reference pole, < 0.
    basis : {"linear", "linear_bias", "tanh_bias"}, optional
        ``Phi(x)``.
    eps_amplitude : float, optional
        Approximation error amplitude.
    command : callable, optional
        Command; a two-tone sine by default.
    **kw
        Further :class:`AdaptiveLoop` fields.

    Returns
    -------
    AdaptiveLoop

    Examples
    --------
    >>> import oc_mod
    >>> loop = oc_mod.scalar_loop(theta_star=0.5)
    >>> loop.n, loop.m, loop.p
    (1, 1, 1)
    """
    for name, v in (("a", a), ("b", b), ("theta_star", theta_star), ("am", am)):
        if np.ndim(v) != 0 or not np.isfinite(v):
            raise OcModInputError(name, f"must be one finite number (the scalar loop's), got "
                                  f"{np.asarray(v).tolist()!r}")
    if b == 0:
        raise OcModInputError("b", "must be non-zero")
    if am >= 0:
        raise OcModInputError("am", f"must be negative (a Hurwitz reference model), got {am:g}")
    m = 1 if basis == "linear" else 2
    return _benchmark([[a]], [[b]], [[am]], [[-am]], np.full((m, 1), theta_star), basis,
                      eps_amplitude, command, "scalar", **kw)


def two_state_loop(*, basis: Basis = "linear", eps_amplitude: float = 0.0,
                   command: Any = None, **kw: Any) -> AdaptiveLoop:
    """A two-state plant, ``x = [position, rate]``, with an unstable uncertainty.

    ``A = [[0, 1], [0, 0]]``, ``B = [0; 1]``, ``A_m = [[0, 1], [-4, -2.8]]``,
    ``B_m = [0; 4]``; ``Theta* = [2; -1]`` (plus ``0.5`` on the bias) makes the open loop
    unstable.

    Parameters
    ----------
    basis : {"linear", "linear_bias", "tanh_bias"}, optional
        ``Phi(x)``.
    eps_amplitude : float, optional
        Approximation error amplitude.
    command : callable, optional
        Command.
    **kw
        Further :class:`AdaptiveLoop` fields.

    Returns
    -------
    AdaptiveLoop

    Examples
    --------
    >>> import oc_mod
    >>> loop = oc_mod.two_state_loop(basis="tanh_bias")
    >>> loop.n, loop.p
    (2, 1)
    """
    ts = [[2.0], [-1.0]] if basis == "linear" else [[2.0], [-1.0], [0.5]]
    return _benchmark([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[0.0, 1.0], [-4.0, -2.8]],
                      [[0.0], [4.0]], np.array(ts), basis, eps_amplitude, command,
                      "two_state", **kw)


def wing_rock_basis(x: ca.SX) -> ca.SX:
    """``Phi = [1, phi, p, |phi| p, |p| p, phi^3]`` of the wing-rock benchmark."""
    return ca.vertcat(1, x[0], x[1], ca.fabs(x[0]) * x[1], ca.fabs(x[1]) * x[1], x[0] ** 3)


def wing_rock_loop(*, omega: float = 2.0, zeta: float = 0.7, x0: Any = (1.2, 1.0),
                   command: Any = None, **kw: Any) -> AdaptiveLoop:
    """The wing-rock benchmark: ``phi' = p``, ``p' = u + W' Phi(x)``.

    Roll angle and rate of a slender delta wing; ``W`` is :data:`WING_ROCK_W`, the
    reference a second-order model of ``omega`` and ``zeta`` with unit steady-state gain.

    Parameters
    ----------
    omega : float
        Reference natural frequency, rad/s.
    zeta : float
        Reference damping ratio.
    x0 : array_like, optional
        Initial ``[phi, p]`` (rad, rad/s).
    command : callable, optional
        Roll-angle command; ``0.35 tanh(5 sin(0.3 t))`` by default.
    **kw
        Further :class:`AdaptiveLoop` fields.

    Returns
    -------
    AdaptiveLoop

    Examples
    --------
    >>> import oc_mod
    >>> loop = oc_mod.wing_rock_loop()
    >>> loop.n, loop.p
    (2, 1)
    """
    Am = [[0.0, 1.0], [-omega**2, -2 * zeta * omega]]
    kw.setdefault("robustness", Robustness(command=SmoothSquare(t_off=15.0), tf=40.0,
                                           detrend=2))
    return AdaptiveLoop.matched(
        [[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], Am, [[0.0], [omega**2]],
        basis=wing_rock_basis, theta_star=np.array(WING_ROCK_W)[:, None], x0=x0,
        command=SmoothSquare() if command is None else command, tf=60.0, name="wing_rock",
        state_names=("phi", "p"), state_units=("rad", "rad/s"), input_units=("rad/s^2",),
        command_names=("phi_cmd",), command_units=("rad",), **kw)
