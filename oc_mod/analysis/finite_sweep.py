"""Proposition 1's sweep at a finite horizon: (19)-(20) integrated backward from
``P(t_f) = S(t_f) = 0``, and how long before ``t_f`` they reach their steady states
(23)-(24), which the law (11) assumes throughout.

The rates are the symbolic layer's (:attr:`oc_mod.symbolic.optimal_control.OCMDerivation.
sweep_rates`, (19)-(20) solved for ``P_dot`` and ``S_dot``); CasADi's integrator (CVODES)
advances them in the time to go ``tau = t_f - t``. In ``tau``, ``P`` obeys the Lyapunov
differential equation ``dP/dtau = A_m' P + P A_m + Q`` and ``S`` the linear
``dS/dtau = A_m' S + P B``. With ``lambda = max Re eig(A_m) < 0``, ``P``'s error decays as
``e^{2 lambda tau}`` and ``S``'s as ``e^{lambda tau}`` (``S`` is driven by ``P`` and relaxes
through ``A_m'`` itself): the time to go after which the relative error is below ``tol`` is
predicted as ``ln(tol) / (2 lambda)`` and ``ln(tol) / lambda``, the eigenvalues' part of
the answer (a non-normal ``A_m`` adds a constant factor the prediction leaves out).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError, kept_interrupts
from oc_mod.loops.reference import ReferenceModel
from oc_mod.symbolic import derive_ocm
from oc_mod.validation import check_positive

__all__ = ["FiniteSweep", "finite_horizon_sweep"]


@dataclass(frozen=True)
class FiniteSweep:
    """The sweep of (19)-(20) over the time to go, and when it reaches (23)-(24).

    Attributes
    ----------
    tau : numpy.ndarray, shape (k,)
        Time to go ``t_f - t``, s.
    P : numpy.ndarray, shape (k, n, n)
        ``P`` at each ``tau``.
    S : numpy.ndarray, shape (k, n, p)
        ``S`` at each ``tau``.
    P_ss, S_ss : numpy.ndarray
        The steady states (23) and (24).
    error_P, error_S : numpy.ndarray, shape (k,)
        Relative Frobenius distance to them, ``|P(tau) - P_ss| / |P_ss|``.
    tol : float
        The tolerance of the times below.
    time_to_go_P, time_to_go_S : float or None
        The smallest ``tau`` after which the error stays below ``tol`` (None: not within
        the horizon).
    slowest : float
        ``max Re eig(A_m)``, 1/s (negative).
    predicted_P, predicted_S : float
        ``ln(tol) / (2 slowest)`` and ``ln(tol) / slowest``, s.
    rate_P, rate_S : float
        The error's decay rates measured over the tail (least squares on the log of the
        error where it is above round-off), 1/s: ``2 slowest`` and ``slowest`` in theory.
    """

    tau: np.ndarray
    P: np.ndarray
    S: np.ndarray
    P_ss: np.ndarray
    S_ss: np.ndarray
    error_P: np.ndarray
    error_S: np.ndarray
    tol: float
    time_to_go_P: float | None
    time_to_go_S: float | None
    slowest: float
    predicted_P: float
    predicted_S: float
    rate_P: float
    rate_S: float

    def to_dict(self) -> dict[str, Any]:
        """The figures as a JSON row (no arrays)."""
        return {"tol": self.tol, "slowest_eigenvalue": self.slowest,
                "time_to_go_P": self.time_to_go_P, "predicted_P": self.predicted_P,
                "time_to_go_S": self.time_to_go_S, "predicted_S": self.predicted_S,
                "rate_P": self.rate_P, "rate_S": self.rate_S, "horizon": float(self.tau[-1])}


def _settled(tau: np.ndarray, err: np.ndarray, tol: float) -> float | None:
    above = np.flatnonzero(err > tol)
    if above.size == 0:
        return float(tau[0])
    last = above[-1]
    if last == tau.size - 1:
        return None
    # the crossing between the last sample above and the next, on the log of the error
    t0, t1 = tau[last], tau[last + 1]
    l0, l1 = math.log(err[last]), math.log(max(err[last + 1], 1e-300))
    return float(t0 + (math.log(tol) - l0) / (l1 - l0) * (t1 - t0))


def _rate(tau: np.ndarray, err: np.ndarray) -> float:
    # the tail above round-off: from 1e-2 down to 1e-10 of the error
    sel = (err < 1e-2) & (err > 1e-10)
    if np.count_nonzero(sel) < 3:
        return float("nan")
    return float(np.polyfit(tau[sel], np.log(err[sel]), 1)[0])


def finite_horizon_sweep(model: ReferenceModel | object, *, horizon: float | None = None,
                         tol: float = 1e-3, samples: int = 400) -> FiniteSweep:
    """Integrate (19)-(20) backward from ``P(t_f) = S(t_f) = 0`` over the time to go.

    Parameters
    ----------
    model : ReferenceModel or AdaptiveLoop
        The error model (a loop's ``reference``).
    horizon : float, optional
        Longest time to go, s; by default long enough for ``S`` to settle to 1e-12 by the
        eigenvalue prediction.
    tol : float, optional
        Relative tolerance of the time to go, in (0, 1).
    samples : int, optional
        Points of the time-to-go grid (at least 10).

    Returns
    -------
    FiniteSweep

    Raises
    ------
    OcModInputError
        ``tol`` outside (0, 1), a non-positive horizon, too few samples, or a model that is
        neither a reference model nor a loop.

    Examples
    --------
    >>> import oc_mod
    >>> s = oc_mod.finite_horizon_sweep(oc_mod.gtm_rate_loop(), horizon=10.0)
    >>> type(s).__name__
    'FiniteSweep'
    """
    rm = getattr(model, "reference", model)
    if not isinstance(rm, ReferenceModel):
        raise OcModInputError("model", f"must be a ReferenceModel or an AdaptiveLoop, got "
                              f"{type(model).__name__}")
    if not 0.0 < tol < 1.0:
        raise OcModInputError("tol", f"must be in (0, 1), got {tol!r}")
    if int(samples) < 10:
        raise OcModInputError("samples", f"must be at least 10, got {samples!r}")
    n, p = rm.n, rm.p
    slowest = float(np.max(np.linalg.eigvals(rm.Am).real))
    pred_P, pred_S = math.log(tol) / (2 * slowest), math.log(tol) / slowest
    T = check_positive("horizon", math.log(1e-12) / slowest if horizon is None else horizon)
    d = derive_ocm(n, 1, p)
    P, S = ca.SX.sym("P", n, n), ca.SX.sym("S", n, p)
    Pdot, Sdot = d.sweep_rates(P, S, rm.Am, rm.B, rm.Q)
    x = ca.vertcat(ca.vec(P), ca.vec(S))
    # in the time to go the sweep runs forward: d/dtau = -d/dt
    ode = {"x": x, "ode": -ca.vertcat(ca.vec(Pdot), ca.vec(Sdot))}
    tau = np.linspace(0.0, T, int(samples))
    F = ca.integrator("sweep", "cvodes", ode, 0.0, tau[1:], {"abstol": 1e-14, "reltol": 1e-12})
    with kept_interrupts():  # CasADi would turn a Ctrl-C into a failed solve
        X = np.hstack([np.zeros((x.numel(), 1)), np.asarray(F(x0=np.zeros(x.numel()))["xf"])])
    Ps = X[:n * n].T.reshape(-1, n, n, order="F")
    Ss = X[n * n:].T.reshape(-1, n, p, order="F")
    P_ss = np.asarray(rm.P)
    S_ss = np.asarray(d.steady_S(rm.Am, rm.B, P_ss))
    err_P = np.linalg.norm(Ps - P_ss, axis=(1, 2)) / np.linalg.norm(P_ss)
    err_S = np.linalg.norm(Ss - S_ss, axis=(1, 2)) / np.linalg.norm(S_ss)
    return FiniteSweep(tau=tau, P=Ps, S=Ss, P_ss=P_ss, S_ss=S_ss, error_P=err_P, error_S=err_S,
                       tol=float(tol), time_to_go_P=_settled(tau, err_P, tol),
                       time_to_go_S=_settled(tau, err_S, tol), slowest=slowest,
                       predicted_P=pred_P, predicted_S=pred_S, rate_P=_rate(tau, err_P),
                       rate_S=_rate(tau, err_S))
