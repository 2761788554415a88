"""Proposition 1's gradient law (17) at a finite horizon, beside the steady-state OCM (11).

The proof of Proposition 1 takes the gradient step (17), ``Theta_dot = -Gamma Phi p' B``,
with the sweep ``p = P e + nu S Theta' Phi`` (18), and then the steady states (23)-(24) of
the sweep's equations (19)-(20) as ``t_f -> inf``. At a finite horizon ``t_f`` the sweep is
time-varying: ``P(t)`` and ``S(t)`` integrated backward from ``P(t_f) = S(t_f) = 0``
(:func:`oc_mod.analysis.finite_sweep.finite_horizon_sweep`), and the law weights the error
less as the end nears. :func:`finite_horizon_run` simulates a Section II loop under that
time-varying law (RK4 with the sweep at every stage time, the same ``nu`` inserted as in
(25)), or under the steady one (``steady=True``, law 11); :func:`horizon_cost` compares
their tracking costs ``J_e = int e' Q e dt`` over horizons: what the steady-state
assumption costs, or saves, at short horizons.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError, kept_interrupts
from oc_mod.laws import OCM
from oc_mod.loops.controller import MatchedController
from oc_mod.symbolic.optimal_control import derive_ocm
from oc_mod.symbolic.runge_kutta import METHODS
from oc_mod.validation import check_positive

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["FiniteHorizonRun", "finite_horizon_run", "horizon_cost"]


@dataclass(frozen=True)
class FiniteHorizonRun:
    """A run of a Section II loop under law (17) with the finite-horizon sweep, or (11).

    Attributes
    ----------
    t : numpy.ndarray
        Sample times, s.
    e : numpy.ndarray, shape (samples, n)
        Tracking error ``x_m - x``.
    Theta : numpy.ndarray, shape (samples, m * p)
        The weights, column-major.
    J_e : float
        ``int e' Q e dt`` over the run (trapezoid).
    tf : float
        The horizon, s (the sweep's end).
    steady : bool
        Law (11) (steady sweep) rather than the finite-horizon one.
    """

    t: np.ndarray
    e: np.ndarray
    Theta: np.ndarray
    J_e: float
    tf: float
    steady: bool


def _sweep_at(loop: AdaptiveLoop, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``P`` and ``S`` (columns ``vec``) at the times to go ``tau`` (increasing from 0)."""
    rm = loop.reference
    n, p = rm.n, rm.p
    d = derive_ocm(n, 1, p)
    P, S = ca.SX.sym("P", n, n), ca.SX.sym("S", n, p)
    Pdot, Sdot = d.sweep_rates(P, S, rm.Am, rm.B, rm.Q)
    x = ca.vertcat(ca.vec(P), ca.vec(S))
    ode = {"x": x, "ode": -ca.vertcat(ca.vec(Pdot), ca.vec(Sdot))}  # d/dtau = -d/dt
    F = ca.integrator("sweep", "cvodes", ode, 0.0, tau[1:], {"abstol": 1e-14, "reltol": 1e-12})
    with kept_interrupts():  # CasADi would turn a Ctrl-C into a failed solve
        X = np.hstack([np.zeros((x.numel(), 1)), np.asarray(F(x0=np.zeros(x.numel()))["xf"])])
    return X[:n * n], X[n * n:]


def finite_horizon_run(loop: AdaptiveLoop, law: OCM, tf: float, *, dt: float | None = None,
                       steady: bool = False) -> FiniteHorizonRun:
    """Simulate ``loop`` under the gradient law (17) with the sweep of horizon ``tf``.

    Parameters
    ----------
    loop : AdaptiveLoop
        A Section II loop (``AdaptiveLoop.matched``) without actuator states.
    law : OCM
        Its ``Gamma`` (scalar) and ``nu`` (the weight of (25)'s second term).
    tf : float
        The horizon, s: the sweep ends there, ``P(tf) = S(tf) = 0``.
    dt : float, optional
        RK4 step, s (the loop's); it must divide ``tf``.
    steady : bool, optional
        Use the steady sweep (23)-(24) throughout: law (11), as :func:`oc_mod.simulate`
        with ``Numerics(weight_step="coupled")`` runs it.

    Returns
    -------
    FiniteHorizonRun

    Raises
    ------
    OcModInputError
        A loop of another form, a law other than OCM, or a step that does not divide
        ``tf``.
    """
    if not isinstance(loop.controller, MatchedController) or loop.n_actuator_states:
        raise OcModInputError("loop", "must be a Section II loop (AdaptiveLoop.matched) "
                              "without actuator states")
    if loop.truth_has_states:
        raise OcModInputError("truth", "has states of its own; the finite-horizon law is "
                              "written on the design state (use simulate for this loop)")
    if not isinstance(law, OCM):
        raise OcModInputError("law", f"must be OCM(gamma, nu) (law 17 with the sweep "
                              f"of (18)), got {type(law).__name__}")
    tf = check_positive("tf", tf)
    h = check_positive("dt", loop.dt if dt is None else dt)
    N = round(tf / h)
    if abs(N * h - tf) > 1e-9 * tf:
        raise OcModInputError("dt", f"{h:g} s does not divide the horizon {tf:g} s")
    ctrl, rm = loop.controller, loop.reference
    n, m, p, q = loop.n, loop.m, loop.p, loop.n_command
    gamma, nu = law.gain, law.parameter

    x, xm, th = ca.SX.sym("x", n), ca.SX.sym("xm", n), ca.SX.sym("th", m * p)
    r, Pv, Sv = ca.SX.sym("r", q), ca.SX.sym("P", n * n), ca.SX.sym("S", n * p)
    Theta = ca.reshape(th, m, p)
    Phi = loop.basis_at(x, r=r if loop.basis_inputs == "x,r" else None)
    u = ca.DM(ctrl.Kx) @ x + ca.DM(ctrl.Kr) @ r - Theta.T @ Phi  # eq. (7)
    xdot_s, xs, us = loop.truth_expression()
    x_dot = ca.substitute(xdot_s, ca.vertcat(xs, us), ca.vertcat(x, u))
    xm_dot = ca.DM(ctrl.Am) @ xm + ca.DM(ctrl.Bm) @ r  # eq. (6)
    e = xm - x
    p_sweep = ca.reshape(Pv, n, n) @ e + nu * ca.reshape(Sv, n, p) @ (Theta.T @ Phi)  # (18)
    G = law.gamma_shape  # Gamma = gamma G
    GPhi = Phi if G is None else ca.DM(G) @ Phi
    Theta_dot = -gamma * GPhi @ (p_sweep.T @ ca.DM(rm.B))  # (17): -Gamma dH/dTheta
    y = ca.vertcat(x, xm, th)
    f = ca.Function("f", [y, r, Pv, Sv], [ca.vertcat(x_dot, xm_dot, ca.vec(Theta_dot))])
    c, A, b = METHODS["rk4"]
    stage_in = [[ca.SX.sym(f"{nm}{i}", k) for i in range(3)]
                for nm, k in (("r", q), ("P", n * n), ("S", n * p))]
    ks: list[ca.SX] = []
    for i in range(len(c)):
        j = {0.0: 0, 0.5: 1, 1.0: 2}[float(c[i])]
        yi = y + h * sum((A[i][jj] * ks[jj] for jj in range(i)), ca.SX.zeros(y.numel()))
        ks.append(f(yi, stage_in[0][j], stage_in[1][j], stage_in[2][j]))
    y_next = y + h * sum((bi * ki for bi, ki in zip(b, ks, strict=True)),
                         ca.SX.zeros(y.numel()))
    step = ca.Function("step", [y, *stage_in[0], *stage_in[1], *stage_in[2]], [y_next])

    t = h * np.arange(N + 1)
    half = 0.5 * h * np.arange(2 * N + 1)  # every stage time, t_k and t_k + h / 2
    R = np.atleast_2d(loop.command_values(half))
    if steady:
        P_ss = np.asarray(rm.P)
        S_ss = np.asarray(derive_ocm(n, 1, p).steady_S(rm.Am, rm.B, P_ss))
        Ph = np.repeat(P_ss.reshape(-1, 1, order="F"), 2 * N + 1, axis=1)
        Sh = np.repeat(S_ss.reshape(-1, 1, order="F"), 2 * N + 1, axis=1)
    else:
        P_tau, S_tau = _sweep_at(loop, half)  # tau = 0 .. tf on the stage grid
        Ph, Sh = P_tau[:, ::-1], S_tau[:, ::-1]  # at t = tf - tau
    k2 = 2 * np.arange(N)

    def stages(Z: np.ndarray) -> list[np.ndarray]:
        return [Z[:, k2], Z[:, k2 + 1], Z[:, k2 + 2]]

    y0 = np.concatenate([loop.x0, loop.xm0, np.zeros(m * p)])
    Y = np.asarray(step.mapaccum(N)(y0, *stages(R), *stages(Ph), *stages(Sh)))
    Y = np.hstack([y0[:, None], Y])
    if not np.all(np.isfinite(Y)):
        raise FloatingPointError("the finite-horizon run diverged (a state is not finite)")
    E = (Y[n:2 * n] - Y[:n]).T
    Qe = np.einsum("ti,ij,tj->t", E, np.asarray(rm.Q), E)
    J_e = float(np.sum(0.5 * (Qe[1:] + Qe[:-1])) * h)
    return FiniteHorizonRun(t=t, e=E, Theta=Y[2 * n:].T, J_e=J_e, tf=float(tf), steady=steady)


def horizon_cost(loop: AdaptiveLoop, law: OCM, horizons: tuple[float, ...] = (1.0, 2.0, 5.0,
                 10.0, 20.0), *, dt: float | None = None) -> list[dict[str, Any]]:
    """``J_e`` of law (17) with the finite-horizon sweep against the steady law (11), each
    over its own horizon.

    Parameters
    ----------
    loop : AdaptiveLoop
        A Section II loop without actuator states.
    law : OCM
        ``Gamma`` and ``nu``.
    horizons : tuple of float, optional
        The horizons ``tf``, s.
    dt : float, optional
        RK4 step, s (the loop's).

    Returns
    -------
    list of dict
        ``tf``, ``J_e_finite``, ``J_e_steady``, ``ratio`` (finite / steady) per horizon.
    """
    rows = []
    for tf in horizons:
        fin = finite_horizon_run(loop, law, tf, dt=dt)
        ss = finite_horizon_run(loop, law, tf, dt=dt, steady=True)
        rows.append({"tf": float(tf), "J_e_finite": fin.J_e, "J_e_steady": ss.J_e,
                     "ratio": fin.J_e / ss.J_e if ss.J_e > 0 else float("nan")})
    return rows
