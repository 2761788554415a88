"""Proposition 1 as the optimal control problem it states, made well posed: the weight
trajectory that minimises the tracking error's L2 norm plus a penalty on the adaptation
rate, beside what MRAC and the optimal control modification reach.

    minimise   1/2 int_0^tf e' Q e dt  +  rho/2 int_0^tf Theta_dot' W Theta_dot dt

over ``Theta_dot(t)`` (piecewise constant on ``intervals`` steps), subject to the loop's
own dynamics with the weights held except for ``Theta_dot`` (the loop builder's
``frozen`` right-hand side: plant, truth, reference model, baseline and the adaptive term
``Theta' Phi``), the loop's command and initial state: direct multiple shooting, one RK4
step per interval, solved by IPOPT through ``casadi.Opti``. ``W = I`` and ``Q`` is the
reference model's. The optimum knows the command and the truth in advance, so it is a
bound no causal law reaches; each law's own two integrals (``J_e = int e'Qe``, the effort
``int Theta_dot' Theta_dot``, from its simulation with ``Theta_dot`` by differences) are
placed against it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.laws import MRAC, OCM, Law
from oc_mod.loops.functions import loop_functions
from oc_mod.loops.loop import AdaptiveLoop
from oc_mod.numerics import Numerics
from oc_mod.sim.build import build_loop
from oc_mod.sim.run import initial_state, simulate, stage_command
from oc_mod.validation import check_positive

if TYPE_CHECKING:  # types for signatures only
    from oc_mod.sim.result import SimulationResult

__all__ = ["LawPoint", "OptimalAdaptation", "OptimumPoint", "optimal_adaptation"]


@dataclass(frozen=True)
class OptimumPoint:
    """One solve of the penalised problem.

    Attributes
    ----------
    rho : float
        Weight of the adaptation effort.
    J_e, effort : float
        ``int e'Qe dt`` and ``int Theta_dot' W Theta_dot dt`` of the solution (NaN when the
        solve failed: a failed solve is reported, never placed on the front).
    status : str
        IPOPT's return status.
    iterations : int
        IPOPT's iterations.
    success : bool
        Whether IPOPT reports a solution.
    stationarity : float
        The minimum principle's check, independent of the solver's multipliers: the costate
        integrated backward along the solution (``p_dot = -(df/dy)' p - dL/dy``,
        ``p(t_f) = 0``), and ``max |Theta_dot + p_Theta / rho| / max |Theta_dot|``, the
        stationarity of the Hamiltonian in ``Theta_dot`` (NaN after a failed solve).
    multipliers : float
        ``max |lambda_k - p(t_k)| / max |p|``: the shooting constraints' multipliers against
        that costate (the adjoint recovered from the solver).
    nodes : numpy.ndarray or None
        The solution's loop states at the shooting nodes ``t_0 .. t_N`` (states x nodes);
        not in the JSON rows.
    adjoint : numpy.ndarray or None
        The adjoint recovered from IPOPT's multipliers, at ``t_1 .. t_N`` (states x N, the
        loop's state order); not in the JSON rows.
    """

    rho: float
    J_e: float
    effort: float
    status: str
    iterations: int
    success: bool
    stationarity: float = float("nan")
    multipliers: float = float("nan")
    nodes: np.ndarray | None = field(default=None, repr=False, compare=False)
    adjoint: np.ndarray | None = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class LawPoint:
    """A law's own two integrals over the same horizon.

    Attributes
    ----------
    law : Law
        ``MRAC`` or ``OCM`` with its gains.
    J_e, effort : float
        ``int e'Qe dt`` and ``int Theta_dot' Theta_dot dt`` of its run.
    """

    law: Law
    J_e: float
    effort: float

    def to_dict(self) -> dict[str, Any]:
        """The JSON row: the law's fields, ``J_e`` and ``effort``."""
        return {**self.law.fields(), "J_e": self.J_e, "effort": self.effort}


@dataclass(frozen=True)
class OptimalAdaptation:
    """The front of the penalised optimum and the laws beside it.

    Attributes
    ----------
    front : tuple of OptimumPoint
        One per ``rho``.
    laws : tuple of LawPoint
        MRAC and the OCM over their grids.
    tf : float
        Horizon, s.
    intervals : int
        Shooting intervals.
    """

    front: tuple[OptimumPoint, ...]
    laws: tuple[LawPoint, ...]
    tf: float
    intervals: int
    note: str = field(default=(
        "the optimum knows the command and the truth in advance: a bound no causal law "
        "reaches"))

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: ``front`` and ``laws`` rows, the horizon and the note."""
        return {"tf": self.tf, "intervals": self.intervals, "note": self.note,
                "front": [{k: v for k, v in vars(p).items() if k not in ("nodes", "adjoint")}
                          for p in self.front],
                "laws": [p.to_dict() for p in self.laws]}

    def comparison(self) -> list[dict[str, Any]]:
        """Each law's ``J_e`` against the optimum's at the same effort, beside MRAC's.

        The front and MRAC's points are interpolated linearly in ``log effort`` ->
        ``log J_e``; a point outside the front's efforts (or MRAC's) is not compared
        (``None``), never set against the front's end. The ratio measures what the
        optimum gains by knowing the command and the truth in advance as much as the law's
        shortfall: MRAC's ratio at the same effort is the causal baseline beside it.

        Returns
        -------
        list of dict
            Per law point: its fields, ``J_e``, ``effort``, ``optimum_J_e``,
            ``ratio_to_optimum``, ``mrac_J_e`` (MRAC at the same effort) and
            ``mrac_ratio_to_optimum``.
        """
        ok = sorted((p for p in self.front if p.success), key=lambda p: p.effort)
        mrac = sorted((p for p in self.laws if isinstance(p.law, MRAC)), key=lambda p: p.effort)
        rows = []
        for p in self.laws:
            opt = _log_interp(p.effort, [(q.effort, q.J_e) for q in ok])
            base = _log_interp(p.effort, [(q.effort, q.J_e) for q in mrac])
            rows.append({**p.to_dict(), "optimum_J_e": opt,
                         "ratio_to_optimum": None if opt is None else p.J_e / opt,
                         "mrac_J_e": base,
                         "mrac_ratio_to_optimum": None if opt is None or base is None
                         else base / opt})
        return rows

    def law_front(self, law: type[Law] = OCM) -> list[LawPoint]:
        """The laws' own front: the points of ``law`` no other point of it beats in both
        ``J_e`` and effort.

        Parameters
        ----------
        law : type, optional
            :class:`~oc_mod.laws.OCM` or :class:`~oc_mod.laws.MRAC`.

        Returns
        -------
        list of LawPoint
            Sorted by effort.
        """
        pts = sorted((p for p in self.laws if isinstance(p.law, law)), key=lambda p: p.effort)
        out, best = [], np.inf
        for p in pts:
            if p.J_e < best:
                out.append(p)
                best = p.J_e
        return out


def _log_interp(x: float, pts: list[tuple[float, float]]) -> float | None:
    """``y(x)`` from ``(x, y)`` points, linear in ``log x`` -> ``log y``; ``None`` outside."""
    pts = [(a, b) for a, b in pts if a > 0 and b > 0]
    if len(pts) < 2 or not pts[0][0] <= x <= pts[-1][0]:
        return None
    xs, ys = np.log([a for a, _ in pts]), np.log([b for _, b in pts])
    return float(np.exp(np.interp(np.log(x), xs, ys)))


def _minimum_principle(costate: ca.Function, Y: np.ndarray, V: np.ndarray, lam: np.ndarray,
                       r_nodes: np.ndarray, r_half: np.ndarray, dt: float, rho: float,
                       th: slice) -> tuple[float, float]:
    """The stationarity residual and the multipliers' distance from the costate (see
    :class:`OptimumPoint`): the costate by RK4 backward on the shooting grid, the state
    between nodes taken as their mean."""
    n_int = V.shape[1]
    P = np.zeros_like(Y)

    def g(y: np.ndarray, r: np.ndarray, p: np.ndarray) -> np.ndarray:
        return np.asarray(costate(y, r, p)).ravel()

    for k in range(n_int - 1, -1, -1):  # backward from p(t_f) = 0
        ym = 0.5 * (Y[:, k] + Y[:, k + 1])
        p1 = P[:, k + 1]
        k1 = g(Y[:, k + 1], r_nodes[:, k + 1], p1)
        k2 = g(ym, r_half[:, k], p1 - dt / 2 * k1)
        k3 = g(ym, r_half[:, k], p1 - dt / 2 * k2)
        k4 = g(Y[:, k], r_nodes[:, k], p1 - dt * k3)
        P[:, k] = p1 - dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    p_mid = 0.5 * (P[th, :-1] + P[th, 1:])
    stat = float(np.max(np.abs(V + p_mid / rho))) / max(float(np.max(np.abs(V))), 1e-300)
    scale = max(float(np.max(np.abs(P))), 1e-300)
    # IPOPT's multipliers of Y_(k+1) = F(Y_k, V_k), with its sign, against p(t_(k+1))
    mult = float(np.max(np.abs(-lam - P[:, 1:]))) / scale
    return stat, mult


def _integrals(res: SimulationResult, Q: np.ndarray) -> tuple[float, float]:
    t = res.t
    e = np.asarray(res.generic("e")).reshape(t.size, -1)
    theta = np.asarray(res.generic("Theta")).reshape(t.size, -1)
    je = float(np.trapezoid(np.einsum("ki,ij,kj->k", e, Q, e), t))
    rate = np.gradient(theta, t, axis=0)
    return je, float(np.trapezoid(np.sum(rate ** 2, axis=1), t))


def optimal_adaptation(loop: AdaptiveLoop,
                       rho: Sequence[float] = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0),
                       *,
                       tf: float | None = None, intervals: int = 400,
                       mrac_gammas: Sequence[float] = (1.0, 10.0, 100.0),
                       ocm_gammas: Sequence[float] = (10.0, 100.0),
                       nus: Sequence[float] = (0.1, 0.5, 1.0),
                       max_iter: int = 500, numerics: Numerics | None = None
                       ) -> OptimalAdaptation:
    """Solve the penalised problem for each ``rho`` and place MRAC and the OCM beside it.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop (its truth, command, initial state and reference model).
    rho : sequence of float, optional
        Effort weights, each > 0 (the default spans the efforts MRAC and the OCM take on
        the built-in loops; on the scalar loop the optimum's effort stays below 0.9 as rho -> 0).
    tf : float, optional
        Horizon, s (the loop's, at most 10 s, by default).
    intervals : int, optional
        Shooting intervals (one RK4 step each).
    mrac_gammas : sequence of float, optional
        MRAC's gains, each simulated beside the optimum.
    ocm_gammas : sequence of float, optional
        The OCM's gains, each with every ``nus``.
    nus : sequence of float, optional
        The OCM's weights.
    max_iter : int, optional
        IPOPT's iteration limit.
    numerics : Numerics, optional
        How the laws' runs are simulated (:func:`oc_mod.simulate`; the loop's step and the
        virtual machine by default).

    Returns
    -------
    OptimalAdaptation

    Raises
    ------
    OcModInputError
        A non-positive ``rho``, horizon or interval count, or a loop that is not one.

    Examples
    --------
    >>> import oc_mod
    >>> r = oc_mod.optimal_adaptation(oc_mod.scalar_loop(), rho=(0.1, 1.0), tf=5.0,
    ...                               intervals=100, mrac_gammas=(10.0,), ocm_gammas=(10.0,),
    ...                               nus=(0.5,))
    >>> [p.success for p in r.front], len(r.laws)
    ([True, True], 2)
    """
    if not isinstance(loop, AdaptiveLoop):
        raise OcModInputError("loop", f"must be an AdaptiveLoop, got {type(loop).__name__}")
    rhos = [check_positive("rho", r) for r in rho]
    if not rhos:
        raise OcModInputError("rho", "give at least one value")
    tf = check_positive("tf", min(loop.tf, 10.0) if tf is None else tf)
    if int(intervals) < 10:
        raise OcModInputError("intervals", f"must be at least 10, got {intervals!r}")
    N = int(intervals)
    dt = tf / N
    fns = loop_functions(loop, MRAC(), extended=True)
    h = build_loop(loop, MRAC(), dt, N, extended=True)
    y0 = initial_state(loop, h)
    R = stage_command(loop, h, dt)  # rows: the command at t_k, t_k + dt/2, t_k + dt
    nr = loop.n_command
    th = fns.states["Theta"]
    ny = y0.size
    mp = th.stop - th.start
    Q = np.asarray(loop.reference.Q, dtype=float)
    e_rows = fns.layout["e"]

    # SX: the expressions keep only what e and y_dot depend on (the recorded |Theta| would
    # give the solver a NaN derivative at Theta = 0)
    ys, rs, vs = ca.SX.sym("y", ny), ca.SX.sym("r", nr), ca.SX.sym("v", mp)
    frozen = fns.frozen  # the loop with the weights as states, without their law
    if frozen is None:
        raise OcModInputError("loop", "has no weights to optimise (no basis)")
    u_out = frozen(ys, rs, ca.SX.zeros(loop.p), 0.0, 0.0)[2]
    ydot = frozen(ys, rs, u_out, 0.0, 0.0)[0]
    ydot = ydot + ca.vertcat(ca.SX.zeros(th.start), vs, ca.SX.zeros(ny - th.stop))
    f = ca.Function("f", [ys, rs, vs], [ydot])
    ev = fns.out(ys, rs, 0.0, 0.0)[e_rows.start:e_rows.stop]
    cost_e = ca.Function("cost_e", [ys, rs], [ca.bilin(ca.DM(Q), ev, ev)])
    # the costate of the penalised problem, for the minimum principle's check
    ps = ca.SX.sym("p", ny)
    costate = ca.Function("costate", [ys, rs, ps], [
        -ca.mtimes(ca.jacobian(ydot, ys).T, ps) - ca.gradient(0.5 * ca.bilin(ca.DM(Q), ev, ev),
                                                               ys)])
    ym, vm = ca.MX.sym("y", ny), ca.MX.sym("v", mp)
    r0, rh, r1 = ca.MX.sym("r0", nr), ca.MX.sym("rh", nr), ca.MX.sym("r1", nr)
    k1 = f(ym, r0, vm)
    k2 = f(ym + dt / 2 * k1, rh, vm)
    k3 = f(ym + dt / 2 * k2, rh, vm)
    k4 = f(ym + dt * k3, r1, vm)
    step = ca.Function("rk4", [ym, r0, rh, r1, vm], [ym + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    stepN = step.map(N)
    costN = cost_e.map(N + 1)
    r_nodes = R[:nr, :N + 1]
    r_half = R[nr:2 * nr, :N]

    front, guess = [], None
    for rv in sorted(rhos, reverse=True):  # large rho first: each solve warm-starts the next
        opti = ca.Opti()
        Y = opti.variable(ny, N + 1)
        V = opti.variable(mp, N)
        opti.subject_to(Y[:, 0] == y0)
        opti.subject_to(Y[:, 1:] == stepN(Y[:, :N], r_nodes[:, :N], r_half, r_nodes[:, 1:], V))
        c = costN(Y, r_nodes)
        Je = dt * (ca.sum2(c) - 0.5 * (c[0] + c[N]))  # trapezoid
        effort = dt * ca.sumsqr(V)  # W = I
        opti.minimize(0.5 * Je + 0.5 * rv * effort)
        if guess is not None:
            opti.set_initial(Y, guess[0])
            opti.set_initial(V, guess[1])
        else:
            opti.set_initial(Y, np.tile(y0[:, None], (1, N + 1)))
        opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes",
                                                     "max_iter": int(max_iter)})
        src: Any  # the solution, or the solver's last iterate
        try:
            src = opti.solve()
            ok = True
        except RuntimeError:
            ok, src = False, opti.debug
        stats = opti.stats()
        status = str(stats.get("return_status", "unknown"))
        ok = ok and bool(stats.get("success", False))
        je_v, eff_v = float(src.value(Je)), float(src.value(effort))
        stat = mult = float("nan")
        lam = None
        if ok:
            guess = (np.reshape(np.asarray(src.value(Y)), (ny, N + 1)),
                     np.reshape(np.asarray(src.value(V)), (mp, N)))
            lam = np.reshape(np.asarray(src.value(opti.lam_g))[ny:], (ny, N), order="F")
            stat, mult = _minimum_principle(costate, guess[0], guess[1], lam, r_nodes, r_half,
                                            dt, rv, th)
        front.append(OptimumPoint(rho=float(rv), J_e=je_v if ok else float("nan"),
                                  effort=eff_v if ok else float("nan"), status=status,
                                  iterations=int(stats.get("iter_count", -1)), success=ok,
                                  stationarity=stat, multipliers=mult,
                                  nodes=guess[0] if ok and guess is not None else None,
                                  adjoint=None if lam is None else -lam))
    front.sort(key=lambda p: p.rho)

    laws = []
    grid: list[Law] = [MRAC(g) for g in mrac_gammas]
    grid += [OCM(g, nu) for g in ocm_gammas for nu in nus]
    for law in grid:
        res = simulate(loop, law, tf=tf, extended=True, numerics=numerics)
        if not res.stable:
            continue
        je_l, eff_l = _integrals(res, Q)
        laws.append(LawPoint(law=law, J_e=je_l, effort=eff_l))
    return OptimalAdaptation(front=tuple(front), laws=tuple(laws), tf=float(tf), intervals=N)
