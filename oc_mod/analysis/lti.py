"""Exact time-delay margins of linear delay systems, and the linear-theory margin of any
loop (the optimal control modification as ``Gamma -> inf``).

**Exact.** A loop ``y_dot = A0 y + A1 y(t - tau)`` (a uniform delay on the plant input,
``A1 = B_p C_u``) loses stability at the smallest ``tau`` for which the characteristic
equation ``det(s I - A0 - A1 e^{-s tau}) = 0`` has a root ``s = j w``. With
``M(w) = (j w I - A0)^-1 A1`` that is ``e^{j w tau} = mu`` for an eigenvalue ``mu`` of
``M(w)`` with ``|mu| = 1``; the sorted moduli of the eigenvalues are continuous in ``w``,
so the crossings are found on a grid and refined by ``brentq``, and
``tau = (arg mu mod 2 pi) / w``. For the scalar ``x_dot = alpha x + beta x(t - tau)`` this
is ``arccos(-alpha/beta) / sqrt(beta^2 - alpha^2)``.

**Linear theory (Gamma -> inf).** The optimal control modification's fast-adaptation
limit replaces ``Theta' Phi`` by a linear function of ``e`` (eq. 41, general ``B``); the
loop, linearised about its equilibrium and without position limits, becomes such an LTI
delay system (Nguyen, "On Time Delay Margin Estimation for Adaptive Control and Optimal
Control Modification", AIAA GNC 2011). For a loop whose uncertainty is linear in ``x`` the
linearisation is exact.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from oc_mod.analysis.rows import Rows
from oc_mod.errors import OcModInputError
from oc_mod.laws import OCM, FastLimit
from oc_mod.loops.functions import loop_functions
from oc_mod.loops.parts import Actuators
from oc_mod.validation import check_positive

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["LTIDelayMargin", "equilibrium", "fast_limit_curve", "fast_limit_margin",
           "linear_delay_system", "loop_delay_matrices", "lti_delay_margin",
           "scalar_delay_margin"]


@dataclass(frozen=True)
class LTIDelayMargin:
    """Exact delay margin of an LTI delay system.

    Attributes
    ----------
    tau : float
        Margin, s (``inf``: stable for every delay; 0: unstable without delay).
    omega : float
        Crossing frequency, rad/s (``nan`` when there is none).
    slow_unstable : tuple of complex
        Unstable eigenvalues at ``tau = 0`` slower than ``omega_min`` (not counted).
    loop_delay_s : float
        The loop's own delay, s (:func:`fast_limit_margin`; 0 for a bare system): ``tau``
        counts the whole delay, :attr:`beyond_loop_delay` what is tolerated beyond it.
    """

    tau: float
    omega: float
    slow_unstable: tuple[complex, ...] = ()
    loop_delay_s: float = 0.0

    @property
    def beyond_loop_delay(self) -> float | None:
        """The margin beyond the loop's own delay, s, as a simulated margin counts it
        (``None``: unstable without any delay, no margin; negative: its own delay is past
        it)."""
        if self.tau == 0.0 and math.isnan(self.omega):
            return None
        return self.tau - self.loop_delay_s


def lti_delay_margin(A0: np.ndarray, A1: np.ndarray, *, omega_min: float = 0.0,
                     n_grid: int = 4000) -> LTIDelayMargin:
    """Exact margin of ``y_dot = A0 y + A1 y(t - tau)`` (see the module text).

    Parameters
    ----------
    A0, A1 : numpy.ndarray, shape (n, n)
        Undelayed and delayed parts.
    omega_min : float, optional
        Only modes of modulus at least ``omega_min`` (rad/s) count, at ``tau = 0`` and
        as crossings: slow modes that no delay creates (the GTM's, see
        :mod:`oc_mod.analysis.stability`) are reported in ``slow_unstable`` instead.
    n_grid : int, optional
        Frequencies of the search grid (log-spaced).

    Returns
    -------
    LTIDelayMargin
    """
    A0, A1 = np.atleast_2d(np.asarray(A0, float)), np.atleast_2d(np.asarray(A1, float))
    n = A0.shape[0]
    ev = np.linalg.eigvals(A0 + A1)
    slow = ev[(np.abs(ev) < omega_min) & (ev.real > 1e-12)]
    if np.any((ev.real >= 0) & (np.abs(ev) >= max(omega_min, 1e-12))):
        return LTIDelayMargin(0.0, float("nan"), tuple(complex(z) for z in slow))
    w_max = 10.0 * (np.linalg.norm(A0, 2) + np.linalg.norm(A1, 2)) + 1.0
    grid = np.logspace(np.log10(omega_min) if omega_min > 0 else -5, np.log10(w_max), n_grid)
    eye = np.eye(n)

    def mus(w: float) -> np.ndarray:
        return np.linalg.eigvals(np.linalg.solve(1j * w * eye - A0, A1))

    def g(w: float, k: int) -> float:
        return float(np.sort(np.abs(mus(w)))[::-1][k] - 1.0)

    from scipy.optimize import brentq  # heavy: imported where a crossing is refined

    # the grid in one stacked call: the same LAPACK routine per frequency, 40x fewer calls
    stack = np.linalg.eigvals(np.linalg.solve(1j * grid[:, None, None] * eye - A0, A1))
    mods = np.sort(np.abs(stack), axis=1)[:, ::-1]
    best = LTIDelayMargin(math.inf, float("nan"), tuple(complex(z) for z in slow))
    for k in range(n):
        f = mods[:, k] - 1.0
        for i in np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0):
            w = brentq(g, grid[i], grid[i + 1], args=(k,), xtol=1e-14, rtol=1e-13)
            mu = mus(w)
            j = int(np.argmin(np.abs(np.abs(mu) - 1.0)))
            tau = float(np.mod(np.angle(mu[j]), 2 * np.pi) / w)
            if tau < best.tau:
                best = LTIDelayMargin(tau, float(w), best.slow_unstable)
    return best


def scalar_delay_margin(alpha: float, beta: float) -> float:
    """Closed-form margin of ``x_dot = alpha x + beta x(t - tau)``.

    Parameters
    ----------
    alpha, beta : float
        Coefficients.

    Returns
    -------
    float
        0 if unstable at ``tau = 0`` (``alpha + beta >= 0``); ``inf`` if stable for every
        delay (``|beta| <= -alpha``); else ``arccos(-alpha/beta) / sqrt(beta^2 - alpha^2)``.
    """
    if alpha + beta >= 0:
        return 0.0
    if abs(beta) <= -alpha:
        return math.inf
    return math.acos(-alpha / beta) / math.sqrt(beta**2 - alpha**2)


def equilibrium(rhs: ca.Function, keep: np.ndarray, k: float = 0.0, *, tol: float = 1e-12,
                iterations: int = 50) -> np.ndarray:
    """An equilibrium of ``rhs(y, r=0, u_p = u_out(y))`` in the states ``keep`` (others 0).

    Newton's method from ``y = 0`` with CasADi's Jacobian (least-squares steps, so a
    singular Jacobian of integrator states does not stop it).

    Parameters
    ----------
    rhs : casadi.Function
        ``(y, r, u_p, gamma, k) -> (y_dot, uc, u_out)``.
    keep : numpy.ndarray of int
        The states solved for.
    k : float, optional
        The law's parameter.
    tol : float, optional
        Residual at which to stop.
    iterations : int, optional
        Newton steps at most.

    Returns
    -------
    numpy.ndarray
        The full state at the equilibrium.
    """
    y = ca.SX.sym("y", rhs.size1_in(0))
    uout = rhs(y, ca.DM.zeros(rhs.size1_in(1)), ca.SX.zeros(rhs.size1_in(2)), 0.0, k)[2]
    ydot = rhs(y, ca.DM.zeros(rhs.size1_in(1)), uout, 0.0, k)[0]  # no delay at equilibrium
    F = ca.Function("F", [y], [ydot[keep], ca.jacobian(ydot[keep], y[keep])])
    y0 = np.zeros(rhs.size1_in(0))
    for _ in range(iterations):
        r, J = (np.array(v, dtype=float) for v in F(y0))
        r = r.ravel()
        if np.max(np.abs(r), initial=0.0) <= tol:
            return y0
        y0[keep] -= np.linalg.lstsq(J, r, rcond=None)[0]
    raise OcModInputError("loop", f"no equilibrium found (residual {np.max(np.abs(r)):.3g} "
                          f"after {iterations} Newton steps)")


def loop_delay_matrices(rhs: ca.Function, keep: np.ndarray, k: float = 0.0,
                        y_eq: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``A0``, ``A1`` of a loop ``rhs(y, r, u_p, gamma, k) -> (y_dot, uc, u_out)``.

    ``A0 = d y_dot / d y`` with ``u_p`` held, ``A1 = d y_dot / d u_p  d u_out / d y``,
    both restricted to the states ``keep``, at ``y_eq`` (0 by default), ``r = 0``.

    Parameters
    ----------
    rhs : casadi.Function
        The loop.
    keep : numpy.ndarray of int
        State indices that form the linear system.
    k : float, optional
        The law's parameter (``nu`` of the fast limit).
    y_eq : numpy.ndarray, optional
        The point of linearisation.

    Returns
    -------
    (A0, A1) : tuple of numpy.ndarray
    """
    y = ca.SX.sym("y", rhs.size1_in(0))
    u = ca.SX.sym("u", rhs.size1_in(2))
    ydot, _, uout = rhs(y, ca.DM.zeros(rhs.size1_in(1)), u, 0.0, k)
    J = ca.Function("J", [y, u], [ca.jacobian(ydot, y), ca.jacobian(ydot, u),
                                   ca.jacobian(uout, y), uout])
    y0 = np.zeros(rhs.size1_in(0)) if y_eq is None else y_eq
    u0 = np.array(J(y0, np.zeros(rhs.size1_in(2)))[3]).ravel()
    Jy, Ju, Jo, _ = (np.array(M) for M in J(y0, u0))
    return Jy[np.ix_(keep, keep)], (Ju @ Jo)[np.ix_(keep, keep)]


def linear_delay_system(loop: AdaptiveLoop, nu: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A0, A1)`` of ``loop`` at ``Gamma -> inf`` (OCM, weight ``nu``), no position limits,
    linearised about its equilibrium; the weights and the cost state are left out.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    nu : float
        Modification weight, > 0.

    Returns
    -------
    (A0, A1) : tuple of numpy.ndarray
    """

    nu = check_positive("nu", nu)
    act = loop.actuators
    if act is not None and (act.lower is not None or act.rate_limit is not None):  # linear
        loop = loop.replace(actuators=Actuators(bandwidth=act.bandwidth, ideal=act.ideal))
    fns = loop_functions(loop, FastLimit())
    keep = np.r_[0:fns.states["Theta"].start]  # plant, actuators, controller states
    y_eq = equilibrium(fns.rhs, keep, nu)
    return loop_delay_matrices(fns.rhs, keep, nu, y_eq)


def fast_limit_margin(loop: AdaptiveLoop, nu: float, omega_min: float | None = None
                      ) -> LTIDelayMargin:
    """Linear-theory delay margin of ``loop``: OCM at ``Gamma -> inf``, no saturation.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop. The limit holds while ``Phi' Gamma Phi`` is large: with a bias in the
        basis it stays at least ``Gamma`` after the command ends; with ``Phi = x`` it
        vanishes with ``x``.
    nu : float
        Modification weight, > 0.
    omega_min : float, optional
        Modes slower than this (rad/s) are left out (reported in ``slow_unstable``); the
        loop's ``robustness.omega_min`` by default (the GTM's slow modes).

    Returns
    -------
    LTIDelayMargin
        ``tau`` the whole delay the limit loop tolerates, ``beyond_loop_delay`` the part
        beyond the loop's own ``delay``.

    Examples
    --------
    >>> import oc_mod
    >>> round(oc_mod.fast_limit_margin(oc_mod.scalar_loop(), 0.5).tau, 4)
    0.3199
    """
    A0, A1 = linear_delay_system(loop, nu)
    w = loop.robustness.omega_min if omega_min is None else omega_min
    return replace(lti_delay_margin(A0, A1, omega_min=w), loop_delay_s=float(loop.delay))


def fast_limit_curve(loop: AdaptiveLoop, nus: Sequence[float]) -> Rows:
    """The linear theory's delay margin against ``nu``: the ``Gamma -> inf`` curve a margin
    curve by simulation is drawn beside (:func:`fast_limit_margin` at each ``nu``).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    nus : sequence of float
        Modification weights, > 0.

    Returns
    -------
    Rows
        One row per ``nu``: ``tdm_s`` the margin beyond the loop's own delay (None: unstable
        without delay), ``loop_delay_s``, ``omega_rad_s`` and the slow unstable modes left
        out.

    Examples
    --------
    >>> import oc_mod
    >>> from oc_mod.analysis.lti import fast_limit_curve
    >>> rows = fast_limit_curve(oc_mod.scalar_loop(), [0.5, 1.0])
    >>> [r["nu"] for r in rows], rows.columns()[:4]
    ([0.5, 1.0], ['loop', 'law', 'gamma', 'nu'])
    """
    rows = Rows()
    for nu in nus:
        lin = fast_limit_margin(loop, float(nu))  # beyond the loop's own delay, as simulated
        rows.append({"loop": loop.name, "law": OCM.name, "gamma": None, "nu": float(nu),
                     "loop_delay_s": lin.loop_delay_s, "tdm_s": lin.beyond_loop_delay,
                     "omega_rad_s": lin.omega, "method": "linear theory, Gamma -> inf",
                     "slow_unstable_modes": [[z.real, z.imag] for z in lin.slow_unstable]})
    return rows
