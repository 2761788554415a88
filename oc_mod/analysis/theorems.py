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
``|e_Gamma(t) - e_inf(t)|`` over the largest ``|e_inf|`` (bound 0.1). It is a limit
statement: small gains are expected to miss it.

**Theorem 3.** The bound (65) on ``limsup |e|`` and (70) on ``limsup |Theta~' Phi|`` with
``gamma = inf_t (1/T0) int Phi' Gamma Phi`` and ``beta = sup |Theta~' Phi_dot|`` measured.
The step from (68) to (69) cancels ``B B'``, singular when ``n > p``: for such problems
the rows say "not derived for n > p" and give no bound.

**Proposition 1, eq. (26)** (``nu = 1``): ``|Delta|``, the terminal error, bounded with
``sigma_t = sup |d(Theta' Phi)/dt|`` measured; compared with ``limsup |e|``.

Constants: ``delta_eps = sup_t |eps|`` and ``varphi = sup_t |Theta*' Phi|``, element-wise
over the run (Lemma 2 and Theorem 3 use ``|.|`` element-wise), then their 2-norms;
"ultimately" / ``limsup`` is the maximum over the second half of the run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.laws import AdaptiveLaw
from oc_mod.models.benchmarks import scalar_loop, two_state_loop

__all__ = ["BENCHMARKS", "TheoremTask", "constants", "moving_average", "structural_constants",
           "structural_rows", "theorem_grid", "theorem_rows"]

#: The benchmark loops: a linear basis (grows with the state) and a bounded one.
BENCHMARKS: dict[str, object] = {
    "scalar_linear": scalar_loop(a=1.0, b=1.0, theta_star=2.0, am=-1.0),
    "scalar_tanh": scalar_loop(a=1.0, b=1.0, theta_star=2.0, am=-1.0, basis="tanh_bias",
                               eps_amplitude=0.1),
    "two_state_linear": two_state_loop(),
    "two_state_tanh": two_state_loop(basis="tanh_bias", eps_amplitude=0.1),
}


def _norm(v: np.ndarray) -> float:
    return float(np.linalg.norm(v))


def structural_constants(problem: object, nu: float) -> dict[str, float]:
    """The constants of the bounds that depend on the model only.

    Parameters
    ----------
    problem : AdaptiveLoop
        The loop (its error model ``A_m, B, Q``).
    nu : float
        Modification weight.

    Returns
    -------
    dict
        ``lambda_min_Q``, ``lambda_max_P``, ``norm_B``, ``c2`` (``lambda_min(B' A^-T Q A^-1
        B)``), ``sigma_BPAinvB``, ``sigma_min_Am``, ``sigma_min_AtP_nuPA``, ``norm_Am``,
        ``norm_Am_inv``, ``norm_inv_BtAtPB``.
    """
    rm = problem.reference
    Am, B, Q, P = rm.Am, rm.B, rm.Q, rm.P
    Ai = np.linalg.inv(Am)
    BQB = B.T @ Ai.T @ Q @ Ai @ B
    BtAtPB = B.T @ Ai.T @ P @ B
    return {
        "lambda_min_Q": float(np.linalg.eigvalsh(Q)[0]),
        "lambda_max_P": float(np.linalg.eigvalsh(P)[-1]),
        "norm_B": float(np.linalg.norm(B, 2)),
        "c2": float(np.linalg.eigvalsh(0.5 * (BQB + BQB.T))[0]),
        "sigma_BPAinvB": float(np.linalg.norm(B.T @ P @ Ai @ B, 2)),
        "sigma_min_Am": float(np.linalg.svd(Am, compute_uv=False)[-1]),
        "sigma_min_AtP_nuPA": float(np.linalg.svd(Am.T @ P + nu * P @ Am,
                                                  compute_uv=False)[-1]),
        "norm_Am": float(np.linalg.norm(Am, 2)),
        "norm_Am_inv": float(np.linalg.norm(Ai, 2)),
        "norm_inv_BtAtPB": float(np.linalg.norm(np.linalg.inv(BtAtPB), 2)),
    }


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Means of every window of ``n`` consecutive samples (``np.convolve(x, ones(n)/n,
    "valid")``) by a running sum: O(len(x)) instead of O(len(x) n), which at
    Gamma = 1000 (160 000 samples, windows of 25 000) took 0.4 s of a 0.55 s task.

    Parameters
    ----------
    x : numpy.ndarray, shape (N,)
        Samples (non-negative here: the running sum loses no digits that matter).
    n : int
        Window length, ``1 <= n <= N``.

    Returns
    -------
    numpy.ndarray, shape (N - n + 1,)
    """
    cs = np.concatenate([[0.0], np.cumsum(x, dtype=float)])
    return (cs[n:] - cs[:-n]) / n


def constants(problem: object, res: object, gamma: float, nu: float,
              T0: float) -> dict[str, float]:
    """Every constant of the bounds, the measured ones from the run ``res``.

    Parameters
    ----------
    problem : AdaptiveLoop
        The loop (``Theta*`` known).
    res : SimulationResult
        The run, with extended recording.
    gamma, nu : float
        Gain and modification weight.
    T0 : float
        Window of the persistent-excitation average (Assumption 2, Theorem 3's ``gamma``).

    Returns
    -------
    dict
        The structural constants and ``delta_eps``, ``varphi``, ``sigma_t``, ``gamma``,
        ``beta`` (2-norms of the element-wise sups), ``Delta_1``, ``Delta_2``, ``e_W``,
        ``w_W``.
    """
    c = structural_constants(problem, nu)
    m, p = problem.m, problem.p
    Phi, eps = res["Phi"].T, res["eps"].T
    Theta = res["Theta"].T.reshape(m, p, -1, order="F")
    w = np.einsum("mpt,mt->pt", Theta, Phi)  # Theta' Phi
    w_star = problem.theta_star.T @ Phi
    dt = res.dt
    c["delta_eps"] = _norm(np.max(np.abs(eps), axis=1))
    c["varphi"] = _norm(np.max(np.abs(w_star), axis=1))
    c["sigma_t"] = _norm(np.max(np.abs(np.gradient(w, dt, axis=1)), axis=1))
    Phi_dot = np.gradient(Phi, dt, axis=1)
    Theta_t = Theta - problem.theta_star[:, :, None]
    c["beta"] = _norm(np.max(np.abs(np.einsum("mpt,mt->pt", Theta_t, Phi_dot)), axis=1))
    pgp = gamma * np.sum(Phi**2, axis=0)  # Phi' Gamma Phi, Gamma = gamma I
    n_w = max(1, round(T0 / dt))
    if pgp.size > n_w:
        c["gamma"] = float(np.min(moving_average(pgp, n_w)))
    else:
        c["gamma"] = float("nan")
    lq = c["lambda_min_Q"]
    c["Delta_1"] = c["lambda_max_P"] * c["norm_B"] * c["delta_eps"] / lq  # eq. (28)
    c["Delta_2"] = c["sigma_BPAinvB"] * c["varphi"] / c["c2"]  # eq. (29)
    d1, d2 = c["Delta_1"], c["Delta_2"]
    c["e_W"] = d1 + math.sqrt(d1**2 + nu * c["c2"] * d2**2 / lq)
    c["w_W"] = d2 + math.sqrt(d2**2 + lq * d1**2 / (nu * c["c2"]))
    return c


def _vdot_at(problem: object, res: object, gamma: float, nu: float,
             idx: np.ndarray) -> np.ndarray:
    """CasADi's ``V_dot`` (Theorem 1) at the samples ``idx`` of the run."""
    from oc_mod.symbolic import derive_theorem1

    rm = problem.reference
    n, m, p = rm.n, problem.m, problem.p
    N = int(idx.size)
    if N == 0:
        return np.zeros(0)
    f = derive_theorem1(n, m, p).Vdot
    Theta = res["Theta"].T[:, idx].reshape(m, p, N, order="F")
    Theta_t = Theta - problem.theta_star[:, :, None]
    out = f.map(N)(res["e"].T[:, idx],
                   np.concatenate([Theta_t[:, :, k] for k in range(N)], axis=1),
                   np.tile(problem.theta_star, (1, N)), res["Phi"].T[:, idx],
                   res["eps"].T[:, idx], rm.Am, rm.B, rm.P, nu, gamma * np.eye(m))
    return np.asarray(ca.DM(out)).ravel()


@dataclass(frozen=True)
class TheoremTask:
    """One benchmark run of the theorem grid (picklable).

    Parameters
    ----------
    problem : str or AdaptiveLoop
        Key of :data:`BENCHMARKS` (or ``"gtm"``), or a loop.
    gamma : float
        Adaptive gain.
    nu : float
        OCM weight.
    tf : float
        Horizon, s.
    dt : float or None
        Step, s; by default ``min(1e-3, 0.25 / Gamma)``, small enough for RK4 on the
        adaptation (the continuous-time laws are stable for every gain; a divergence at a
        larger step is numerical).
    T0 : float
        Persistent-excitation window, s.
    backend : {"auto", "vm", "compiled"}
        Where the runs go (compiled C when a compiler is present, by default).
    weight_step : {"exact", "coupled"}
        How the weights are stepped (:func:`oc_mod.simulate`).
    """

    problem: object
    gamma: float
    nu: float
    tf: float = 40.0
    dt: float | None = None
    T0: float = 2 * math.pi
    backend: str = "auto"
    weight_step: str = "exact"

    @property
    def loop(self) -> object:
        """The loop of the task."""
        from oc_mod.spec.loop import AdaptiveLoop

        if isinstance(self.problem, AdaptiveLoop):
            return self.problem
        if self.problem == "gtm":
            from oc_mod.models.gtm_loop import gtm_loop

            return gtm_loop()
        if self.problem not in BENCHMARKS:
            raise OcModInputError("problem", f"must be a loop or one of "
                                  f"{', '.join([*BENCHMARKS, 'gtm'])}, got {self.problem!r}")
        return BENCHMARKS[self.problem]

    @property
    def name(self) -> str:
        """The problem's name in the rows."""
        return self.problem if isinstance(self.problem, str) else self.problem.name

    @property
    def step(self) -> float:
        """The step used."""
        return self.dt if self.dt is not None else min(1e-3, 0.25 / self.gamma)


def theorem_rows(task: TheoremTask) -> list[dict[str, object]]:
    """Run one benchmark and report every bound against what it did.

    Parameters
    ----------
    task : TheoremTask
        Problem, gain, weight.

    Returns
    -------
    list of dict
        ``problem``, ``theorem``, ``gamma``, ``nu``, ``bound``, ``observed``, ``margin``
        (bound minus observed), ``holds`` (``None`` where no bound is derived), ``note``,
        ``constants``.
    """
    from oc_mod.codegen.compiled import resolve_backend
    from oc_mod.sim.run import simulate

    problem = task.loop
    if not problem.known_uncertainty:
        return structural_rows(task)
    dt = task.step
    backend = resolve_backend(task.backend)
    res = simulate(problem, AdaptiveLaw("ocm", task.gamma, task.nu), tf=task.tf, dt=dt,
                   backend=backend, extended=True, weight_step=task.weight_step)
    base = {"problem": task.name, "gamma": task.gamma, "nu": task.nu, "dt": dt,
            "backend": backend}
    if res.diverged_at is not None:
        return [{**base, "theorem": "all", "bound": None, "observed": None, "margin": None,
                 "holds": False, "note": f"run diverged at {res.diverged_at:g} s (numerical at "
                 f"dt = {dt:g} s, stiffness ratio {res.stiffness:.3g} against the step's bound "
                 f"{res.stiffness_bound:.3g}: the continuous-time law is stable)",
                 "constants": {}}]
    c = constants(problem, res, task.gamma, task.nu, task.T0)
    late = res.t >= 0.5 * task.tf
    e_norm = np.linalg.norm(res["e"], axis=1)
    w_norm = np.linalg.norm(res["w_tilde"], axis=1)
    outside = np.flatnonzero(e_norm > c["e_W"])
    vdot = _vdot_at(problem, res, task.gamma, task.nu, outside)
    rows = []

    def row(theorem: str, bound: float | None, observed: float, note: str = "",
            holds: bool | None = None) -> None:
        if bound is not None and holds is None:
            holds = bool(observed <= bound)
        rows.append({**base, "theorem": theorem, "bound": bound, "observed": observed,
                     "margin": None if bound is None else bound - observed, "holds": holds,
                     "note": note, "constants": c})

    scale = max(1.0, float(np.max(np.abs(vdot)))) if vdot.size else 1.0
    row("1: V decreases outside |e| > e_W", 0.0,
        float(np.max(vdot) / scale) if vdot.size else -math.inf,
        f"{outside.size} samples outside; observed is max Vdot / max(1, max|Vdot|) there",
        holds=bool(vdot.size == 0 or np.max(vdot) <= 1e-9 * scale))
    row("1: ultimately |e| <= e_W", c["e_W"], float(np.max(e_norm[late])),
        "the paper's reading of Theorem 1; not implied by its argument")
    row("1: ultimately |Theta~' Phi| <= w_W", c["w_W"], float(np.max(w_norm[late])),
        "the paper's reading of Theorem 1; not implied by its argument")
    lim = simulate(problem, AdaptiveLaw.fast_limit(task.nu), tf=task.tf, dt=dt,
                   backend=backend)
    if lim.diverged_at is None:
        e_inf = lim["tracking_error"]
        diff = float(np.max(np.abs(res["tracking_error"] - e_inf))
                     / max(np.max(np.abs(e_inf)), 1e-12))
        row("2: limit reached", 0.1, diff, "max|e - e_limit| / max|e_limit|, a Gamma -> inf "
            "statement")
    if problem.reference.n == problem.p:
        pre = c["lambda_max_P"] * c["norm_B"] / c["sigma_min_AtP_nuPA"]
        term = c["norm_inv_BtAtPB"] * c["beta"] / c["gamma"]
        b65 = pre * (task.nu * c["varphi"] + task.nu * c["norm_Am"] * c["norm_Am_inv"]
                     * c["delta_eps"] + term)
        pre70 = c["lambda_max_P"] * c["norm_Am"] / c["sigma_min_AtP_nuPA"]
        b70 = pre70 * (task.nu * c["varphi"] + c["norm_Am"] * c["norm_Am_inv"] * c["delta_eps"]
                       + term)
        row("3: limsup |e| (65)", b65, float(np.max(e_norm[late])))
        row("3: limsup |Theta~' Phi| (70)", b70, float(np.max(w_norm[late])))
    else:
        for name in ("3: limsup |e| (65)", "3: limsup |Theta~' Phi| (70)"):
            row(name, None, float(np.max((e_norm if "e|" in name else w_norm)[late])),
                f"not derived for n > p (n = {problem.reference.n}, p = {problem.p}): the step "
                "(68)-(69) "
                "cancels B B', which is singular")
    if task.nu == 1.0:
        b26 = (c["lambda_max_P"] * c["norm_B"] / c["lambda_min_Q"]
               * (c["varphi"] + c["delta_eps"] + c["sigma_t"] / c["sigma_min_Am"]))
        row("P1: |Delta| (26)", b26, float(np.max(e_norm[late])),
            "observed: limsup |e|, the tracking error the cost drives to Delta")
    return rows


def structural_rows(task: TheoremTask) -> list[dict[str, object]]:
    """A loop whose ``Theta*`` is unknown (the GTM): its structural constants, no bound.

    Parameters
    ----------
    task : TheoremTask
        The loop (its nominal step is used), gain and weight.

    Returns
    -------
    list of dict
    """
    from oc_mod.sim.run import simulate

    loop = task.loop
    rm = loop.reference
    Am, B, Q, P = rm.Am, rm.B, rm.Q, rm.P
    Ai = np.linalg.inv(Am)
    BQB = B.T @ Ai.T @ Q @ Ai @ B
    c = {"lambda_min_Q": float(np.linalg.eigvalsh(Q)[0]),
         "lambda_max_P": float(np.linalg.eigvalsh(P)[-1]), "norm_B": float(np.linalg.norm(B, 2)),
         "c2": float(np.linalg.eigvalsh(0.5 * (BQB + BQB.T))[0]),
         "sigma_BPAinvB": float(np.linalg.norm(B.T @ P @ Ai @ B, 2))}
    res = simulate(loop, AdaptiveLaw("ocm", task.gamma, task.nu), tf=task.tf)
    late = res.t >= 0.5 * task.tf
    e = res["tracking_error"].T  # model units (rad/s for the GTM)
    note = (f"Theta* and eps of {loop.name} are unknown: Delta_1, Delta_2 and every bound "
            "need them; the structural constants are reported")
    base = {"problem": task.name, "gamma": task.gamma, "nu": task.nu, "dt": res.dt}
    return [{**base, "theorem": name, "bound": None,
             "observed": float(np.max(np.linalg.norm(e[:, late], axis=0))) if res.stable
             else None, "margin": None, "holds": None, "note": note, "constants": c}
            for name in ("1: ultimately |e| <= e_W", "3: limsup |e| (65)")]


def theorem_grid(problems: list[str] | None = None, gammas: tuple[float, ...] = (10.0, 100.0,
                 1000.0), nus: tuple[float, ...] = (0.1, 0.5, 1.0), *,
                 executor: object = "process", progress: bool = True,
                 **kw: object) -> list[dict[str, object]]:
    """Every bound on every benchmark over a grid of ``Gamma`` and ``nu``.

    Parameters
    ----------
    problems : list of str or AdaptiveLoop, optional
        Keys of :data:`BENCHMARKS`, ``"gtm"``, or loops (all benchmarks and the GTM by
        default).
    gammas, nus : tuple of float, optional
        The grid.
    executor : Executor, "process" or "serial", optional
        See :func:`oc_mod.analysis.sweep.run_sweep`.
    progress : bool, optional
        Progress bar.
    **kw
        Further :class:`TheoremTask` fields.

    Returns
    -------
    list of dict
    """
    from oc_mod.analysis.sweep import run_sweep

    names = problems or [*BENCHMARKS, "gtm"]
    tasks = [TheoremTask(p, g, nu, **kw) for p in names  # type: ignore[arg-type]
             for g in gammas for nu in nus]
    out = run_sweep(theorem_rows, tasks, executor=executor, progress=progress, desc="theorems")
    return [r for rows in out for r in rows]
