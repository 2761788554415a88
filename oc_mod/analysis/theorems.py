"""Theorems 1-3 (and the bound (26) of Proposition 1) held against simulation.

On benchmark problems whose ``Theta*``, ``Phi`` and ``eps`` are known, every constant of
every bound is computed or measured from the run, and the bound is compared with what
the run does. What each argument honestly gives (PAPER_NOTES, "W"):

**Theorem 1.** Completing the squares (39) gives ``V_dot <= -lambda_min(Q) [(|e| -
D1)^2 - D1^2] - nu c2 [(|w~| - D2)^2 - D2^2]`` with ``w~ = Theta~' Phi``,
``c2 = lambda_min(B' A_m^-T Q A_m^-1 B)``, ``D1``, ``D2`` of (28)-(29). The second bracket
is at least ``-D2^2``, so ``V`` decreases whenever

    ``|e| > e_W = D1 + sqrt(D1^2 + nu c2 D2^2 / lambda_min(Q))``.

That is all the argument proves. ``W`` constrains only ``|e|`` and ``|Theta~' Phi|``; the
weight error orthogonal to ``Phi`` is free, so ``W`` is unbounded in ``(e, Theta~)`` and
so is "the smallest sublevel set of ``V`` containing ``W``": no bound on ``e`` follows
without persistent excitation. Two rows are reported:

* ``"1: V decreases outside |e| > e_W"`` - the proven statement: the largest ``V_dot``
  (CasADi's, along the run) at samples with ``|e| > e_W`` must be ``<= 0``;
* ``"1: ultimately |e| <= e_W"`` (and ``|w~| <= w_W``, the same construction for ``w~``)
  - the paper's reading ("trajectories approach W"), not implied; a violation is a
  finding.

**Theorem 2.** As ``Gamma -> inf`` the loop tends to the fast-adaptation limit
(:func:`oc_mod.symbolic.derive_fast_limit`). Row ``"2: limit reached"``: the largest
``|e_Gamma(t) - e_inf(t)|`` over the largest ``|e_inf|`` (bound 0.1), a limit statement.
Theorem 2 treats ``Theta*' Phi(x)`` as an input; rows ``"2: fast-limit closed loop with
Theta*' Phi(x) stable"`` (the whole loop in the limit, linearised at its equilibrium:
:mod:`oc_mod.analysis.fast_limit_loop`) and ``"2: fast-limit closed loop settles
(simulation)"`` (the same loop simulated from a perturbed equilibrium) put it in the loop.
Where that loop is not stable, the rows whose premise is a bounded ``Theta*' Phi`` ((26),
(65), (70), the limit rows) report ``holds: null`` and say why.

**Theorem 3.** The bound (65) on ``limsup |e|`` and (70) on ``limsup |Theta~' Phi|`` with
``gamma = inf_t (1/T0) int Phi' Gamma Phi`` and ``beta = sup |Theta~' Phi_dot|`` measured
(:mod:`oc_mod.symbolic.theorem3`). The step (68)-(69) cancels ``B B'``, singular when
``n > p``: for such problems those rows give no bound. (65) in its ``Gamma -> inf`` form,
and the bound that does hold in the limit for any ``B``: the peak-to-peak gain of the fast
limit's filter from ``Theta*' Phi + eps`` to ``Theta~' Phi``. The (70) row's note shows the
measured spectrum of ``Theta~' Phi`` against that filter.

**Proposition 1, eq. (26)** (``nu = 1``): ``|Delta|``, the terminal error, bounded with
``sigma_t = sup |d(Theta' Phi)/dt|`` measured; compared with ``limsup |e|``.

**The OCM equilibrium** (:func:`oc_mod.symbolic.bounds.derive_bounds`): under a step command
``Theta' Phi -> (K' + nu K)^-1 K' (Theta*' Phi + eps)`` (``/(1 + nu)`` for ``p = 1``), not
``Theta*' Phi``, and ``e -> nu / (1 + nu) A_m^-1 B (Theta*' Phi + eps)``, for every ``Gamma``.

Constants (:mod:`oc_mod.analysis.theorem_constants`): ``delta_eps = sup_t |eps|`` and
``varphi = sup_t |Theta*' Phi|``, element-wise over the run, then their 2-norms;
"ultimately" / ``limsup`` is the maximum over the second half of the run. Every bound is a
derived Function of these; none is typed here.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from oc_mod.analysis.fast_limit_loop import limit_filters
from oc_mod.analysis.loop_rows import equilibrium_rows, fast_limit_rows
from oc_mod.analysis.rows import Rows
from oc_mod.analysis.sweep import run_sweep
from oc_mod.analysis.theorem_constants import (
    known_theta_star,
    loop_constants,
    measured_constants,
    spectrum_note,
    vdot_at,
)
from oc_mod.analysis.theorem_row import TheoremRow
from oc_mod.laws import OCM, FastLimit
from oc_mod.loops.loop import AdaptiveLoop
from oc_mod.models.theorem_loops import THEOREM_LOOP_NAMES, theorem_loop
from oc_mod.numerics import Backend, Numerics, as_numerics
from oc_mod.sim.backends.compiled import resolve_backend
from oc_mod.sim.plan import default_backend
from oc_mod.sim.run import simulate
from oc_mod.symbolic.bounds import Bounds, derive_bounds
from oc_mod.symbolic.theorem3 import derive_theorem3

if TYPE_CHECKING:  # types for signatures only
    pass

__all__ = ["TheoremRow", "TheoremTask", "structural_rows", "theorem_grid",
           "theorem_rows"]


@dataclass(frozen=True)
class TheoremTask:
    """One benchmark run of the theorem grid (picklable).

    Parameters
    ----------
    problem : str or AdaptiveLoop
        A name of :data:`oc_mod.models.theorem_loops.THEOREM_LOOP_NAMES`, or a loop.
    gamma : float
        Adaptive gain.
    nu : float
        OCM weight.
    tf : float
        Horizon, s.
    numerics : Numerics or None
        Step (by default the largest that divides ``tf`` and is at most ``min(1e-3, 0.25 /
        Gamma)``, small enough for RK4 on the adaptation: the continuous-time laws are
        stable for every gain, a divergence at a larger step is numerical), method, weight
        step and backend (compiled C when a compiler is present, by default).
    T0 : float
        Persistent-excitation window, s.
    step_command : float or sequence of float, optional
        The step of the OCM equilibrium rows, in the loop's command units (one value, or
        one per command channel); by default each channel's peak over the loop's own
        command (:func:`oc_mod.analysis.loop_rows.command_scale`).

    Examples
    --------
    >>> import oc_mod
    >>> task = oc_mod.TheoremTask("scalar_linear", gamma=10.0, nu=0.5, tf=5.0)
    >>> task.name, task.loop.name
    ('scalar_linear', 'scalar')
    >>> oc_mod.theorem_rows(task)[0].rows()[0]["problem"]
    'scalar_linear'
    """

    problem: str | AdaptiveLoop
    gamma: float
    nu: float
    tf: float = 40.0
    numerics: Numerics = dataclasses.field(default_factory=Numerics)
    T0: float = 2 * math.pi
    step_command: float | tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        nm = as_numerics(self.numerics)
        backend = nm.backend_or(default_backend(batch=True))  # many runs: sim.plan's rule
        object.__setattr__(self, "numerics", nm.with_(backend=backend))

    @property
    def backend(self) -> Backend:
        """Where the runs go."""
        return self.numerics.backend_or(default_backend(batch=True))  # set in __post_init__

    def run_numerics(self) -> Numerics:
        """The numerics of the task's runs: its step (:attr:`step`) and resolved backend."""
        return self.numerics.with_(dt=self.step, backend=resolve_backend(self.backend))

    @property
    def loop(self) -> AdaptiveLoop:
        """The loop of the task."""
        if isinstance(self.problem, AdaptiveLoop):
            return self.problem
        return theorem_loop(self.problem)

    @property
    def name(self) -> str:
        """The problem's name in the rows."""
        return self.problem if isinstance(self.problem, str) else self.problem.name

    @property
    def step(self) -> float:
        """The step used."""
        if self.numerics.dt is not None:
            return self.numerics.dt
        # at most min(1e-3, 0.25 / Gamma), and a whole number of steps in tf
        return self.tf / math.ceil(self.tf / min(1e-3, 0.25 / self.gamma) - 1e-9)


def theorem_rows(task: TheoremTask) -> list[TheoremRow]:
    """Run one benchmark and report every bound against what it did.

    Parameters
    ----------
    task : TheoremTask
        Problem, gain, weight.

    Returns
    -------
    list of TheoremRow
        One per statement (``holds`` None where no bound is derived or its premise fails).

    Examples
    --------
    >>> import oc_mod
    >>> from oc_mod.analysis.theorems import TheoremTask
    >>> rows = oc_mod.theorem_rows(TheoremTask("scalar_linear", 10.0, 0.5, tf=5.0))
    >>> rows[0].rows()[0]["theorem"] == rows[0].theorem
    True
    """
    return [TheoremRow.from_dict(r) for r in _theorem_dicts(task)]


def _theorem_dicts(task: TheoremTask) -> list[dict[str, Any]]:
    """The rows of :func:`theorem_rows` as the grid's JSON rows."""

    problem = task.loop
    if not problem.known_uncertainty:
        return structural_rows(task)
    nm = task.run_numerics()
    dt, backend = nm.step(0.0), nm.backend
    task = dataclasses.replace(task, numerics=nm)
    res = simulate(problem, OCM(task.gamma, task.nu), tf=task.tf, numerics=nm, extended=True)
    base = {"problem": task.name, "gamma": task.gamma, "nu": task.nu, "dt": dt,
            "loop_delay_s": problem.delay, "backend": backend}
    if res.diverged_at is not None:
        return [{**base, "theorem": "all", "bound": None, "observed": None, "margin": None,
                 "holds": False, "note": f"run diverged at {res.diverged_at:g} s (numerical at "
                 f"dt = {dt:g} s, stiffness ratio {res.stiffness:.3g} against the step's bound "
                 f"{res.stiffness_bound:.3g}: the continuous-time law is stable)",
                 "constants": {}}]
    c = measured_constants(problem, res, task.gamma, task.nu, task.T0)
    late = res.t >= 0.5 * task.tf
    e_norm = np.linalg.norm(res.generic("e"), axis=1)
    w_norm = np.linalg.norm(res.generic("w_tilde"), axis=1)
    e_late, w_late = float(np.max(e_norm[late])), float(np.max(w_norm[late]))
    outside = np.flatnonzero(e_norm > c["e_W"])
    vdot = vdot_at(problem, res, task.gamma, task.nu, outside)
    fl_rows, lim = fast_limit_rows(task, problem, base)
    premise = "" if lim.stable else (
        f"premise fails: the fast-limit closed loop with Theta*' Phi(x) is not asymptotically "
        f"stable (rightmost eigenvalue {lim.describe(1)}), so Theta*' Phi is not an input "
        "bounded independently of the loop and the measured varphi depends on the horizon; ")
    rows = []

    def row(theorem: str, bound: float | None, observed: float | None, note: str = "",
            holds: bool | None = None, gated: bool = False) -> None:
        if bound is not None and observed is not None and holds is None:
            holds = bool(observed <= bound)
        if gated and premise:
            holds, note = None, premise + note
        rows.append({**base, "theorem": theorem, "bound": bound, "observed": observed,
                     "margin": None if bound is None or observed is None else bound - observed,
                     "holds": holds, "note": note, "constants": c})

    scale = max(1.0, float(np.max(np.abs(vdot)))) if vdot.size else 1.0
    row("1: V decreases outside |e| > e_W", 0.0,
        float(np.max(vdot) / scale) if vdot.size else None,
        f"{outside.size} samples outside; observed is max Vdot / max(1, max|Vdot|) there",
        holds=bool(vdot.size == 0 or np.max(vdot) <= 1e-9 * scale))
    row("1: ultimately |e| <= e_W", c["e_W"], e_late,
        "the paper's reading of Theorem 1; not implied by its argument")
    row("1: ultimately |Theta~' Phi| <= w_W", c["w_W"], w_late,
        "the paper's reading of Theorem 1; not implied by its argument")
    limit = simulate(problem, FastLimit(task.nu), tf=task.tf, numerics=nm)
    if limit.diverged_at is None:
        e_inf = limit.generic("tracking_error")
        diff = float(np.max(np.abs(res.generic("tracking_error") - e_inf))
                     / max(np.max(np.abs(e_inf)), 1e-12))
        row("2: limit reached", 0.1, diff, "max|e - e_limit| / max|e_limit|, a Gamma -> inf "
            "statement", gated=True)
    rows.extend({**r, "constants": c} for r in fl_rows)

    t3 = derive_theorem3(problem.reference.n, problem.m, problem.p)
    nu = task.nu
    filt = limit_filters(problem, nu)
    b65_in = [c[k] for k in ("lambda_max_P", "norm_B", "norm_Am", "sigma_min_AtP_nuPA")] + [nu]
    if problem.reference.n == problem.p and c["gamma"] is not None:
        tail = [c["norm_inv_K"], c["beta"], c["gamma"]]
        mid = [c["varphi"], c["norm_Am_inv"], c["delta_eps"]]
        row("3: limsup |e| (65)", float(t3.bound_65(*b65_in, *mid, *tail)), e_late, gated=True)
        row("3: limsup |Theta~' Phi| (70)", float(t3.bound_70(*b65_in, *mid, *tail)), w_late,
            spectrum_note(res, problem, filt), gated=True)
        lim_in = [c["varphi_late"], c["norm_Am_inv"], c["delta_eps_late"], c["norm_inv_K"]]
        row("3: limsup |e| (65), Gamma -> inf form", float(t3.bound_65_limit(*b65_in, *lim_in)),
            e_late, "nu (varphi + |A_m| |A_m^-1| delta_eps) lambda_max(P) |B| / sigma_min(A_m' P "
            "+ nu P A_m), a Gamma -> inf statement, with varphi, delta_eps their limsup (sup over "
            f"the second half: {c['varphi_late']:.4g}, {c['delta_eps_late']:.4g}; over the run: "
            f"{c['varphi']:.4g}, {c['delta_eps']:.4g})", gated=True)
    else:
        why = (f"not derived for n > p (n = {problem.reference.n}, p = {problem.p}): the step "
               "(68)-(69) cancels B B', which is singular" if problem.reference.n != problem.p
               else f"the run is shorter than T0 = {task.T0:g} s: no gamma")
        for name in ("3: limsup |e| (65)", "3: limsup |Theta~' Phi| (70)",
                     "3: limsup |e| (65), Gamma -> inf form"):
            row(name, None, e_late if "e|" in name else w_late, why)
    Phi_late, eps_l = res.generic("Phi")[late], res.generic("eps")[late]
    u_late = np.max(np.abs(Phi_late @ known_theta_star(problem) + eps_l), axis=0)
    eps_late = np.max(np.abs(res.generic("eps")[late]), axis=0)
    row("3: limsup |Theta~' Phi| as Gamma -> inf (peak-to-peak)",
        float(np.linalg.norm(filt.l1_w @ u_late + eps_late)), w_late,
        "|Theta~' Phi| <= L1(H) limsup|Theta*' Phi + eps| + limsup|eps| with H = W_L G - I the "
        "fast limit's filter (any B); a Gamma -> inf statement", gated=True)
    if nu == 1.0:
        b26 = float(_bounds_of(problem).bound_26(
            c["lambda_max_P"], c["norm_B"], c["lambda_min_Q"], c["varphi"], c["delta_eps"],
            c["sigma_t"], c["sigma_min_Am"]))
        row("P1: |Delta| (26)", b26, e_late,
            "observed: limsup |e|, the tracking error the cost drives to Delta", gated=True)
    rows.extend(equilibrium_rows(task, problem, base, lim.stable))
    return rows


def _bounds_of(loop: AdaptiveLoop) -> Bounds:
    return derive_bounds(loop.reference.n, loop.m, loop.p)


def structural_rows(task: TheoremTask) -> list[dict[str, Any]]:
    """A loop whose ``Theta*`` is unknown (the GTM): its structural constants, no bound, and
    Theorem 2 with the true uncertainty in the loop.

    Parameters
    ----------
    task : TheoremTask
        The loop (its nominal step is used), gain and weight.

    Returns
    -------
    list of dict
    """

    loop = task.loop
    c = loop_constants(loop, task.nu)
    res = simulate(loop, OCM(task.gamma, task.nu), tf=task.tf)
    late = res.t >= 0.5 * task.tf
    e = res.generic("tracking_error").T  # model units (rad/s for the GTM)
    note = (f"Theta* and eps of {loop.name} are unknown: Delta_1, Delta_2 and every bound "
            "need them; the structural constants are reported")
    base = {"problem": task.name, "gamma": task.gamma, "nu": task.nu, "dt": res.dt,
            "loop_delay_s": loop.delay}
    rows = [{**base, "theorem": name, "bound": None,
             "observed": float(np.max(np.linalg.norm(e[:, late], axis=0))) if res.stable
             else None, "margin": None, "holds": None, "note": note, "constants": c}
            for name in ("1: ultimately |e| <= e_W", "3: limsup |e| (65)")]
    fl_rows, _ = fast_limit_rows(dataclasses.replace(task, numerics=task.numerics.with_(
        backend="vm")), loop,
                                  {**base, "dt": loop.dt})
    return rows + [{**r, "constants": c} for r in fl_rows]


def theorem_grid(problems: Sequence[str | AdaptiveLoop] | None = None,
                 gammas: tuple[float, ...] = (10.0, 100.0, 1000.0),
                 nus: tuple[float, ...] = (0.1, 0.5, 1.0), *,
                 executor: Executor | str = "process", progress: bool = True,
                 workers: int | None = None, **kw: Any) -> Rows:
    """Every bound on every benchmark over a grid of ``Gamma`` and ``nu``.

    Parameters
    ----------
    problems : list of str or AdaptiveLoop, optional
        Names of :data:`oc_mod.models.theorem_loops.THEOREM_LOOP_NAMES`, or loops (all of them by
        default).
    gammas : tuple of float, optional
        The adaptive gains of the grid.
    nus : tuple of float, optional
        The OCM weights of the grid.
    executor : Executor, "process" or "serial", optional
        See :func:`oc_mod.analysis.sweep.run_sweep`.
    progress : bool, optional
        Progress bar.
    workers : int, optional
        Processes of the pool (all cores by default); a pool never has more than the grid
        has tasks (one per loop and step).
    **kw
        Further :class:`TheoremTask` fields.

    Returns
    -------
    Rows
        One row per theorem, loop and grid point (a list of dicts).

    Examples
    --------
    >>> import oc_mod
    >>> rows = oc_mod.theorem_grid(["scalar_linear"], gammas=(10.0,), nus=(0.5,), tf=5.0,
    ...                            executor="serial", progress=False)
    >>> len(rows) > 0, "holds" in rows.columns()
    (True, True)
    """
    names = list(problems or THEOREM_LOOP_NAMES)
    # One sweep task per loop and step: its runs share compiled libraries (one per step,
    # law and horizon) and, within the loop, the Gamma-free fast-limit rows, which a task per
    # grid point would build again in every worker (the pool was twice as slow as one
    # process). Tasks keep their order in the result.
    tasks = [TheoremTask(p, g, nu, **kw) for p in names
             for g in gammas for nu in nus]
    keyed: dict[tuple, list[int]] = {}
    for i, t in enumerate(tasks):
        keyed.setdefault((t.name, t.step), []).append(i)
    groups = [tuple(tasks[i] for i in ids) for ids in keyed.values()]
    order = sorted(range(len(groups)), key=lambda i: -_group_cost(groups[i]))
    out = run_sweep(_group_rows, [groups[i] for i in order], executor=executor,
                    workers=workers, progress=progress, desc="theorems")
    per_task: list[list[dict[str, Any]]] = [[] for _ in tasks]
    for g, rows in zip(order, out, strict=True):
        for i, r in zip(list(keyed.values())[g], rows, strict=True):
            per_task[i] = r
    return Rows(r for rows in per_task for r in rows)


def _group_rows(tasks: tuple[TheoremTask, ...]) -> list[list[dict[str, Any]]]:
    """:func:`theorem_rows` of each task, in order (one sweep task: see theorem_grid)."""
    return [_theorem_dicts(t) for t in tasks]


def _group_cost(tasks: tuple[TheoremTask, ...]) -> float:
    """Steps simulated, a proxy for the work (the longest groups go to the pool first)."""
    return sum(t.tf / t.step for t in tasks) if tasks[0].loop.known_uncertainty else 0.0
