"""Proposition 1's adjoint along a run: the true ``p(t)`` of (15), integrated backward from
``p(t_f) = 0`` with ``Delta = e(t_f)``, against what the law assumes of it, the sweep
``P e + S Theta' Phi`` (18) at the steady states (23)-(24) and its ``nu``-weighted form (25).

The adjoint's rate is the symbolic layer's (15) (:attr:`oc_mod.symbolic.optimal_control.
OCMDerivation.adjoint`, ``-dH/de`` by CasADi), driven by the run's recorded ``e(t)``
(linear between samples) and advanced backward by CVODES. The comparison is reported over
the whole run and over the part that ends one sweep settling time before ``t_f``
(:func:`oc_mod.analysis.finite_sweep.finite_horizon_sweep`), where the steady states hold.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from oc_mod.analysis.finite_sweep import finite_horizon_sweep
from oc_mod.errors import OcModInputError, kept_interrupts
from oc_mod.laws import OCM
from oc_mod.sim.result import SimulationResult
from oc_mod.symbolic import derive_ocm

__all__ = ["AdjointCheck", "adjoint_along_run"]


@dataclass(frozen=True)
class AdjointCheck:
    """The true adjoint of a run beside the sweep's.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times, s.
    p : numpy.ndarray, shape (k, n)
        The adjoint of (15), backward from ``p(t_f) = 0``, ``Delta = e(t_f)``.
    p_sweep : numpy.ndarray, shape (k, n)
        ``P e + S Theta' Phi``, (18) at (23)-(24).
    p_25 : numpy.ndarray, shape (k, n)
        ``P e + nu S Theta' Phi``, (25) with the run's ``nu`` (0 for MRAC).
    settled_before : float
        Time to go after which the sweep's steady states hold (to 0.1 %), s.
    error_sweep, error_25 : float
        ``max |p - q| / max |p|`` over ``t <= t_f - settled_before``, for ``q`` the sweep and
        (25).
    error_sweep_all, error_25_all : float
        The same over the whole run.
    contributions : dict of str to float
        Where the sweep's error comes from: ``p - p_sweep`` obeys ``d_dot = -A_m' d - E21``
        with ``d(t_f) = -p_sweep(t_f)``, so it is the backward-filtered remainder (21) plus
        the terminal mismatch. Each term's share, ``max |d_term| / max |p|`` over the whole
        run: ``"S w_dot"``, ``"P B (Theta*' Phi + eps)"``, ``"Q Delta"`` (the three terms of
        (21)) and ``"terminal"``.
    closure : float
        ``max |sum of the terms - (p - p_sweep)| / max |p|``: how well the split accounts for
        the error (round-off and the time discretisation of ``w_dot``).
    """

    t: np.ndarray
    p: np.ndarray
    p_sweep: np.ndarray
    p_25: np.ndarray
    settled_before: float
    error_sweep: float
    error_25: float
    error_sweep_all: float
    error_25_all: float
    contributions: dict
    closure: float

    def to_dict(self) -> dict[str, Any]:
        """The figures as a JSON row."""
        return {"settled_before": self.settled_before, "error_sweep": self.error_sweep,
                "error_25": self.error_25, "error_sweep_all": self.error_sweep_all,
                "error_25_all": self.error_25_all, "tf": float(self.t[-1]),
                "contributions": dict(self.contributions), "closure": self.closure}


def _relative(p: np.ndarray, q: np.ndarray) -> float:
    scale = float(np.max(np.abs(p)))
    return float(np.max(np.abs(p - q))) / scale if scale > 0 else float("nan")


def _backward(t: np.ndarray, source: np.ndarray, end: np.ndarray, Am: np.ndarray
              ) -> np.ndarray:
    """``x(t)`` of ``x_dot = -A_m' x - source(t)`` from ``x(t_f) = end``, ``source`` linear
    between samples (CVODES in the time to go)."""
    n = Am.shape[0]
    tf = float(t[-1])
    sv = ca.MX.sym("s")
    x = ca.MX.sym("x", n)
    src = ca.interpolant("src", "linear", [t], source.T.ravel(order="F").tolist())(tf - sv)
    dae = {"t": sv, "x": x, "ode": ca.DM(Am.T) @ x + src}
    F = ca.integrator("back", "cvodes", dae, 0.0, (tf - t[::-1])[1:],
                      {"abstol": 1e-12, "reltol": 1e-10, "max_step_size": float(t[1] - t[0])})
    with kept_interrupts():  # CasADi would turn a Ctrl-C into a failed solve
        out = np.hstack([np.reshape(end, (n, 1)), np.asarray(F(x0=np.asarray(end, float))["xf"])])
    return out[:, ::-1].T


def adjoint_along_run(res: SimulationResult) -> AdjointCheck:
    """The true adjoint of ``res`` against the sweep's (18) and (25).

    Parameters
    ----------
    res : SimulationResult
        A run with the extended recording (``simulate(..., extended=True)``) that did not
        diverge, of a law with weights.

    Returns
    -------
    AdjointCheck

    Raises
    ------
    OcModInputError
        The run has no extended recording, diverged, or has no weights.

    Examples
    --------
    >>> import oc_mod
    >>> res = oc_mod.simulate(oc_mod.scalar_loop(), oc_mod.OCM(100.0, 0.5), tf=10.0,
    ...                       extended=True, numerics=oc_mod.Numerics(dt=0.002))
    >>> c = oc_mod.adjoint_along_run(res)
    >>> c.error_25 > 0
    True
    """
    if res.loop is None or "e" not in res.signals or "Theta" not in res.signals:
        raise OcModInputError("res", "needs the extended recording: simulate(..., "
                              "extended=True)")
    if not res.stable:
        raise OcModInputError("res", f"diverged at {res.diverged_at:g} s: no adjoint to compare")
    if not res.law.adapts:
        raise OcModInputError("res", f"law {res.law.name} has no weights: the sweep's S Theta' Phi "
                              "term is undefined")
    rm = res.loop.reference
    n, p = rm.n, rm.p
    t = np.asarray(res.t, dtype=float)
    e = np.asarray(res.generic("e"), dtype=float).reshape(t.size, n)
    Phi = np.asarray(res.generic("Phi"), dtype=float).reshape(t.size, -1)
    m = Phi.shape[1]
    Theta = np.asarray(res.generic("Theta"), dtype=float).reshape(t.size, m * p)
    w = np.einsum("kip,ki->kp", Theta.reshape(t.size, m, p, order="F"), Phi)
    d = derive_ocm(n, m, p)
    tf = float(t[-1])
    Delta = e[-1]
    # (15) in the time to go s = t_f - t, driven by e(t_f - s), linear between samples
    s = ca.MX.sym("s")
    pv = ca.MX.sym("p", n)
    e_of = ca.interpolant("e_of_t", "linear", [t], e.T.ravel(order="F").tolist())
    e_s = e_of(tf - s)
    p_dot = d.adjoint(e_s, ca.MX.zeros(m, p), ca.MX.zeros(m), pv, rm.Am, rm.B, rm.Q, Delta,
                      ca.MX.zeros(p))
    dae = {"t": s, "x": pv, "ode": -p_dot}
    grid = (tf - t[::-1])[1:]
    F = ca.integrator("adjoint_back", "cvodes", dae, 0.0, grid,
                      {"abstol": 1e-12, "reltol": 1e-10, "max_step_size": float(t[1] - t[0])})
    with kept_interrupts():  # CasADi would turn a Ctrl-C into a failed solve
        back = np.hstack([np.zeros((n, 1)), np.asarray(F(x0=np.zeros(n))["xf"])])
    p_true = back[:, ::-1].T
    P_ss = np.asarray(rm.P)
    S_ss = np.asarray(d.steady_S(rm.Am, rm.B, P_ss))
    nu = res.law.parameter if isinstance(res.law, OCM) else 0.0  # (25): nu = 0 is MRAC
    p_sweep = e @ P_ss.T + w @ S_ss.T
    p_25 = e @ P_ss.T + nu * (w @ S_ss.T)
    # where the sweep's error comes from: the terms of (21), each filtered backward
    f = np.asarray(res.generic("f"), dtype=float).reshape(t.size, p)
    eps = np.asarray(res.generic("eps"), dtype=float).reshape(t.size, p)
    w_star = f - eps
    w_dot = np.gradient(w, t, axis=0)
    Am, B, Q = (np.asarray(M, float) for M in (rm.Am, rm.B, rm.Q))
    zn = np.zeros(n)

    many = d.eq21.map(t.size)  # (21) at every sample at once, each term with the rest zero
    Zp, Zn = np.zeros((p, t.size)), np.zeros((n, t.size))

    def e21(ws: np.ndarray, ep: np.ndarray, wd: np.ndarray, D: np.ndarray) -> np.ndarray:
        return np.asarray(many(ws, ep, wd, P_ss, S_ss, B, Q, D)).T

    terms = {
        "S w_dot": e21(Zp, Zp, w_dot.T, Zn),
        "P B (Theta*' Phi + eps)": e21(w_star.T, eps.T, Zp, Zn),
        "Q Delta": e21(Zp, Zp, Zp, np.tile(Delta[:, None], (1, t.size))),
    }
    parts = {name: _backward(t, src, zn, Am) for name, src in terms.items()}
    parts["terminal"] = _backward(t, np.zeros((t.size, n)), -p_sweep[-1], Am)
    scale = float(np.max(np.abs(p_true)))
    total = sum(parts.values())
    closure = float(np.max(np.abs(total - (p_true - p_sweep)))) / scale
    contributions = {name: float(np.max(np.abs(v))) / scale for name, v in parts.items()}
    settled = finite_horizon_sweep(rm).time_to_go_S
    settled = float(settled if settled is not None else tf)
    early = t <= tf - settled
    if not np.any(early):
        raise OcModInputError("res", f"the run ({tf:g} s) is shorter than the sweep's settling "
                              f"time ({settled:g} s): run longer")
    return AdjointCheck(t=t, p=p_true, p_sweep=p_sweep, p_25=p_25, settled_before=settled,
                        error_sweep=_relative(p_true[early], p_sweep[early]),
                        error_25=_relative(p_true[early], p_25[early]),
                        error_sweep_all=_relative(p_true, p_sweep),
                        error_25_all=_relative(p_true, p_25), contributions=contributions,
                        closure=closure)
