"""Time-delay margins: exact for linear time-invariant delay systems, and by simulation.

**Exact.** A loop ``y_dot = A0 y + A1 y(t - tau)`` (a uniform delay on the plant input,
``A1 = B_p C_u``) loses stability at the smallest ``tau`` for which the characteristic
equation ``det(s I - A0 - A1 e^{-s tau}) = 0`` has a root ``s = j w``. With
``M(w) = (j w I - A0)^-1 A1`` that is ``e^{j w tau} = mu`` for an eigenvalue ``mu`` of
``M(w)`` with ``|mu| = 1``; the sorted moduli of the eigenvalues are continuous in ``w``,
so the crossings are found on a grid and refined by ``brentq``, and
``tau = (arg mu mod 2 pi) / w``. For the scalar ``x_dot = alpha x + beta x(t - tau)`` this
is ``arccos(-alpha/beta) / sqrt(beta^2 - alpha^2)``.

**Linear theory (Gamma -> inf).** The optimal control modification's fast-adaptation
limit replaces ``Theta' Phi`` by a linear function of ``e`` (eq. 41, general ``B``): the
loop with a delay becomes such an LTI delay system (Nguyen, "On Time Delay Margin
Estimation for Adaptive Control and Optimal Control Modification", AIAA GNC 2011).

**By simulation** (the paper's Fig. 16 method). A probe runs the loop at a delay and
judges it with :class:`~oc_mod.analysis.stability.OscillationCriterion`; the margin is
bracketed by doubling and bisected to a stated resolution.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from oc_mod.analysis.stability import OscillationCriterion, Verdict
from oc_mod.errors import OcModInputError
from oc_mod.laws import AdaptiveLaw
from oc_mod.validation import check_positive

__all__ = [
    "GTMProbe",
    "LTIDelayMargin",
    "ProblemProbe",
    "TDMResult",
    "TDMTask",
    "delay_margin",
    "delay_search",
    "gtm_fast_limit_margin",
    "lockstep_delay_margins",
    "loop_delay_matrices",
    "lti_delay_margin",
    "problem_fast_limit_margin",
    "scalar_delay_margin",
    "tdm_curve",
    "tdm_task",
]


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
    """

    tau: float
    omega: float
    slow_unstable: tuple[complex, ...] = ()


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

    mods = np.array([np.sort(np.abs(mus(w)))[::-1] for w in grid])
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


def loop_delay_matrices(rhs: ca.Function, keep: np.ndarray,
                        k: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``A0``, ``A1`` of a linear loop ``rhs(y, r, u_p, gamma, k) -> (y_dot, uc, u_out)``.

    ``A0 = d y_dot / d y`` with ``u_p`` held, ``A1 = d y_dot / d u_p  d u_out / d y``,
    both restricted to the states ``keep``, at ``y = 0``, ``r = 0``.

    Parameters
    ----------
    rhs : casadi.Function
        The loop.
    keep : numpy.ndarray of int
        State indices that form the linear system.
    k : float, optional
        The law's parameter (``nu`` of the fast limit).

    Returns
    -------
    (A0, A1) : tuple of numpy.ndarray
    """
    y = ca.SX.sym("y", rhs.size1_in(0))
    u = ca.SX.sym("u", rhs.size1_in(2))
    ydot, _, uout = rhs(y, ca.DM.zeros(rhs.size1_in(1)), u, 0.0, k)
    J = ca.Function("J", [y, u], [ca.jacobian(ydot, y), ca.jacobian(ydot, u),
                                   ca.jacobian(uout, y)])
    Jy, Ju, Jo = (np.array(M) for M in J(np.zeros(rhs.size1_in(0)), np.zeros(rhs.size1_in(2))))
    return Jy[np.ix_(keep, keep)], (Ju @ Jo)[np.ix_(keep, keep)]


def gtm_fast_limit_margin(nu: float, loop: object = None,
                          omega_min: float = 0.1) -> LTIDelayMargin:
    """Linear-theory margin of the GTM loop: OCM at ``Gamma -> inf``, no saturation.

    Parameters
    ----------
    nu : float
        Modification weight, > 0.
    loop : GTMLoop, optional
        The loop (its position limits are ignored: the limit system is linear).
    omega_min : float, optional
        Modes slower than this (rad/s) are left out (the GTM's slow modes, reported in
        ``slow_unstable``).

    Returns
    -------
    LTIDelayMargin
    """
    import dataclasses

    from oc_mod.loop import STATE_SLICES, GTMLoop, build_loop

    nu = check_positive("nu", nu)
    loop = GTMLoop() if loop is None else loop
    loop = dataclasses.replace(loop, saturation=False)
    rhs = build_loop(loop, "fast_limit", 0.01, 1).rhs
    keep = np.r_[0:STATE_SLICES["Theta"].start]  # all but the weights and J
    return lti_delay_margin(*loop_delay_matrices(rhs, keep, nu), omega_min=omega_min)


def problem_fast_limit_margin(problem: object, nu: float) -> LTIDelayMargin:
    """Linear-theory margin of a benchmark problem: OCM at ``Gamma -> inf``.

    Parameters
    ----------
    problem : MRACProblem
        The benchmark (its uncertainty must be linear in ``x`` for the limit to be an LTI
        system: ``basis`` ``"linear"`` or ``"linear_bias"``, no ``eps``). The limit holds
        while ``Phi' Gamma Phi`` is large: with ``"linear_bias"`` it stays at least
        ``Gamma`` after the command ends, with ``"linear"`` it vanishes with ``x``.
    nu : float
        Modification weight, > 0.

    Returns
    -------
    LTIDelayMargin
    """
    from oc_mod.mrac_loop import _build

    nu = check_positive("nu", nu)
    if problem.basis not in ("linear", "linear_bias") or problem.eps_amplitude != 0:
        raise OcModInputError("problem", "the linear-theory margin needs an uncertainty linear "
                              "in x (basis 'linear' or 'linear_bias', eps_amplitude 0)")
    rhs = _build(problem, "fast_limit").rhs
    keep = np.arange(2 * problem.n)  # x and x_m
    return lti_delay_margin(*loop_delay_matrices(rhs, keep, nu))


@dataclass(frozen=True)
class TDMResult:
    """A delay margin found by simulation.

    Attributes
    ----------
    tdm_s : float
        Largest delay found stable, s (the lower end of the final bracket).
    upper_s : float
        Smallest delay found unstable (``inf`` if none up to ``tau_max``).
    resolution : float
        Bisection resolution, s.
    evaluations : int
        Simulations run.
    verdict_at_upper : str
        Why the run at ``upper_s`` was judged unstable.
    """

    tdm_s: float
    upper_s: float
    resolution: float
    evaluations: int
    verdict_at_upper: str = ""


def delay_search(*, resolution: float = 1e-3, tau_max: float = 2.0, tau_start: float = 0.02
                 ) -> Generator[float, Verdict, TDMResult]:
    """The margin search as a generator: it yields each delay to try, is sent the verdict,
    and returns the :class:`TDMResult` (``StopIteration.value``).

    One algorithm serves :func:`delay_margin` (one probe at a time) and
    :func:`lockstep_delay_margins` (many searches advanced together, one batch of runs
    per round). Bracket by doubling from ``tau_start``, then bisect.

    Parameters
    ----------
    resolution, tau_max, tau_start : float, optional
        As for :func:`delay_margin`.

    Returns
    -------
    generator
    """
    resolution = check_positive("resolution", resolution)
    tau_max = check_positive("tau_max", tau_max)
    check_positive("tau_start", tau_start)
    return _search(resolution, tau_max, tau_start)


def _search(resolution: float, tau_max: float, tau_start: float
            ) -> Generator[float, Verdict, TDMResult]:
    n = 1
    v0 = yield 0.0
    if not v0.stable:
        return TDMResult(0.0, 0.0, resolution, n, v0.reason)
    lo, hi = 0.0, min(tau_start, tau_max)
    while True:
        v = yield hi
        n += 1
        if not v.stable:
            why = v.reason
            break
        lo = hi
        if hi >= tau_max:
            return TDMResult(lo, math.inf, resolution, n, "")
        hi = min(2 * hi, tau_max)
    while hi - lo > resolution:
        mid = 0.5 * (lo + hi)
        v = yield mid
        n += 1
        if v.stable:
            lo = mid
        else:
            hi, why = mid, v.reason
    return TDMResult(lo, hi, resolution, n, why)


def delay_margin(probe: Callable[[float], Verdict], *, resolution: float = 1e-3,
                 tau_max: float = 2.0, tau_start: float = 0.02) -> TDMResult:
    """Bracket and bisect the largest stable delay.

    Parameters
    ----------
    probe : callable
        ``probe(tau) -> Verdict``; one simulation.
    resolution : float, optional
        Width of the final bracket, s.
    tau_max : float, optional
        Largest delay tried; the margin is reported as ``>= tau_max`` beyond.
    tau_start : float, optional
        First delay of the doubling bracket search.

    Returns
    -------
    TDMResult
    """
    search = delay_search(resolution=resolution, tau_max=tau_max, tau_start=tau_start)
    try:
        tau = next(search)
        while True:
            tau = search.send(probe(tau))
    except StopIteration as stop:
        return stop.value


def lockstep_delay_margins(searches: Sequence[Generator[float, Verdict, TDMResult]],
                           probe_many: Callable[[list[int], list[float]], list[Verdict]],
                           on_done: Callable[[int], None] | None = None) -> list[TDMResult]:
    """Advance several :func:`delay_search` searches together, one batch per round.

    Each round collects the next delay of every unfinished search and judges them all
    in one call, so the runs of a whole Fig. 16 curve go through
    :func:`oc_mod.simulate.simulate_batch` together. Each search sees the verdicts it
    would see on its own: the margins equal those of :func:`delay_margin`.

    Parameters
    ----------
    searches : sequence of generator
        From :func:`delay_search`.
    probe_many : callable
        ``probe_many(ids, taus) -> verdicts``: judge search ``ids[i]`` at ``taus[i]``.
    on_done : callable, optional
        Called with a search's index when it finishes (a progress bar).

    Returns
    -------
    list of TDMResult
        In the order of ``searches``.
    """
    pending = {i: next(s) for i, s in enumerate(searches)}
    done: dict[int, TDMResult] = {}
    while pending:
        ids = list(pending)
        verdicts = probe_many(ids, [pending[i] for i in ids])
        for i, v in zip(ids, verdicts, strict=True):
            try:
                pending[i] = searches[i].send(v)
            except StopIteration as stop:
                done[i] = stop.value
                del pending[i]
                if on_done is not None:
                    on_done(i)
    return [done[i] for i in range(len(searches))]


def _backend_args(backend: str, tau: float, delay_max: float) -> dict[str, object]:
    from oc_mod.codegen.compiled import resolve_backend

    if resolve_backend(backend) == "compiled" and tau <= delay_max:
        return {"backend": "compiled", "delay_max": delay_max}
    return {"backend": "vm"}


@functools.cache
def _gtm_tdm_loop():
    from oc_mod.loop import GTMLoop
    from oc_mod.models.command import PitchDoublets

    return GTMLoop(command=PitchDoublets(count=1))


@dataclass(frozen=True)
class GTMProbe:
    """Run the GTM loop at a delay and judge its quiet tail (picklable, for sweeps).

    Default scenario: one ramp doublet (over by 14 s), 30 s horizon, the last 10 s judged.

    Parameters
    ----------
    law : AdaptiveLaw or None
        The law (``None``: baseline).
    dt : float
        Step, s.
    tf : float
        Horizon, s.
    loop : GTMLoop or None
        The loop; one doublet of Section IV's command by default.
    criterion : OscillationCriterion
        The instability test (error in deg/s).
    backend : {"auto", "vm", "compiled"}
        ``auto``: compiled C when a compiler is present (one library with run-time delay
        weights serves every delay up to ``delay_max``), else the virtual machine.
    delay_max : float
        Largest delay of the compiled library; longer delays run on the virtual machine.
    """

    law: AdaptiveLaw | None
    dt: float = 0.005
    tf: float = 30.0
    loop: object = None
    criterion: OscillationCriterion = field(
        default_factory=lambda: OscillationCriterion(tail=10.0, floor=1e-6))
    backend: str = "auto"
    delay_max: float = 0.64

    def __call__(self, tau: float) -> Verdict:
        """Judge one run at delay ``tau``."""
        from oc_mod.simulate import simulate

        res = simulate(self.law, loop=self._loop(), tf=self.tf, dt=self.dt, delay=tau,
                       **_backend_args(self.backend, tau, self.delay_max))
        return self.judge(res)

    def _loop(self):
        return self.loop if self.loop is not None else _gtm_tdm_loop()

    def many(self, laws: Sequence[AdaptiveLaw | None], taus: Sequence[float], *,
             threads: int | None = None) -> list[Verdict]:
        """Judge run ``i`` under ``laws[i]`` at delay ``taus[i]``, lock-step batched.

        The runs up to ``delay_max`` go through one
        :func:`oc_mod.simulate.simulate_batch` (the run-time-delay library
        :meth:`__call__` uses, so each verdict is the one :meth:`__call__` gives); longer
        delays run one by one as :meth:`__call__` runs them.

        Parameters
        ----------
        laws : sequence of AdaptiveLaw or None
            One law per run.
        taus : sequence of float
            One delay per run, s.
        threads : int, optional
            Groups run at once (all CPUs by default).

        Returns
        -------
        list of Verdict
        """
        from oc_mod.simulate import simulate_batch

        inside = [i for i, tau in enumerate(taus) if tau <= self.delay_max]
        verdicts: list[Verdict | None] = [None] * len(taus)
        if inside:
            batch = simulate_batch([laws[i] for i in inside], loop=self._loop(), tf=self.tf,
                                   dt=self.dt, delay=[taus[i] for i in inside],
                                   delay_max=self.delay_max, threads=threads,
                                   summarize=self.judge, backend="batch")
            for i, v in zip(inside, batch, strict=True):
                verdicts[i] = v
        for i, tau in enumerate(taus):
            if verdicts[i] is None:
                verdicts[i] = replace(self, law=laws[i])(tau)
        return verdicts  # type: ignore[return-value]

    def judge(self, res: object) -> Verdict:
        """The verdict on one GTM result: tracking error on the quiet tail, saturation.

        Parameters
        ----------
        res : SimulationResult
            A run of :attr:`loop`.

        Returns
        -------
        Verdict
        """
        loop = self._loop()
        err = np.vstack([res[f"{a}_m"] - res[a] for a in "pqr"])
        lo, hi = (np.degrees(v) + np.degrees(loop.trim.surfaces)
                  for v in loop.actuators.perturbation_limits(loop.trim))
        cmd = np.vstack([res[f"delta_{s}_cmd"] for s in "aer"])
        sat = np.any((cmd <= lo[:, None] + 1e-9) | (cmd >= hi[:, None] - 1e-9), axis=0) \
            if loop.saturation else None
        return self.criterion.assess(res.t, err, self.tf, res.diverged_at, sat)


@dataclass(frozen=True)
class ProblemProbe:
    """Run a benchmark problem at a delay and judge its quiet tail (picklable).

    Parameters
    ----------
    problem : MRACProblem
        The benchmark; its command must end before ``tf - tail``.
    law : AdaptiveLaw, "baseline", "fast_limit" or None
        The law.
    nu : float or None
        ``nu`` of the fast limit.
    dt, tf : float
        Step and horizon, s.
    criterion : OscillationCriterion
        The instability test: a 15 s tail, no detrending (the benchmarks have no slow
        modes).
    backend : {"auto", "vm", "compiled"}
        As for :class:`GTMProbe`.
    delay_max : float
        As for :class:`GTMProbe`.
    """

    problem: object
    law: object = None
    nu: float | None = None
    dt: float = 0.001
    tf: float = 30.0
    criterion: OscillationCriterion = field(
        default_factory=lambda: OscillationCriterion(tail=15.0, detrend=-1))
    backend: str = "auto"
    delay_max: float = 0.64

    def __call__(self, tau: float) -> Verdict:
        """Judge one run at delay ``tau``."""
        from oc_mod.mrac_loop import simulate_problem

        res = simulate_problem(self.problem, self.law, tf=self.tf, dt=self.dt, delay=tau,
                               nu=self.nu, **_backend_args(self.backend, tau, self.delay_max))
        return self.criterion.assess(res.t, res["e"], self.tf, res.diverged_at)


_PARAM_NAME = {"ocm": "nu", "emod": "mu", "sigma": "sigma", "mrac": None, "baseline": None}


@dataclass(frozen=True)
class TDMTask:
    """One delay margin to find by simulation (a picklable unit of a sweep).

    Parameters
    ----------
    law : str
        ``baseline``, ``mrac``, ``sigma``, ``emod`` or ``ocm``.
    gamma : float
        Adaptive gain.
    k : float
        The law's parameter (``nu``, ``mu`` or ``sigma``; 0 for MRAC and baseline).
    dt : float
        Step, s.
    resolution : float
        Bisection resolution, s.
    tau_max : float
        Largest delay tried, s.
    problem : MRACProblem or None
        A benchmark problem instead of the GTM loop.
    tf : float or None
        Horizon (default: 30 s for the GTM probe and for benchmark problems).
    backend : {"auto", "vm", "compiled"}
        Where the simulations run (see :class:`GTMProbe`).
    """

    law: str
    gamma: float
    k: float = 0.0
    dt: float = 0.005
    resolution: float = 1e-3
    tau_max: float = 2.0
    problem: object = None
    tf: float | None = None
    backend: str = "auto"

    def __post_init__(self) -> None:
        check_positive("gamma", self.gamma, allow_zero=self.law == "baseline")
        check_positive("dt", self.dt)
        check_positive("resolution", self.resolution)
        check_positive("tau_max", self.tau_max)
        if self.law not in _PARAM_NAME:
            raise OcModInputError("law", f"must be one of {', '.join(_PARAM_NAME)}, got "
                                  f"{self.law!r}")
        if _PARAM_NAME[self.law]:
            check_positive(_PARAM_NAME[self.law], self.k)


def tdm_task(task: TDMTask) -> dict[str, object]:
    """Find one delay margin; the row of a Fig. 16 table.

    Parameters
    ----------
    task : TDMTask
        What to find.

    Returns
    -------
    dict
        ``law``, ``gamma``, the law's parameter by name (``nu``...), ``tdm_s``,
        ``upper_s``, ``resolution_s``, ``evaluations``, ``verdict_at_upper``, ``dt``,
        ``backend`` (where the simulations ran).
    """
    law = None if task.law == "baseline" else AdaptiveLaw(task.law, task.gamma, task.k)
    from oc_mod.codegen.compiled import resolve_backend

    backend = resolve_backend(task.backend)
    if task.problem is None:
        probe: Callable[[float], Verdict] = GTMProbe(law, dt=task.dt, tf=task.tf or 30.0,
                                                     backend=backend)
    else:
        probe = ProblemProbe(task.problem, law or "baseline", dt=task.dt, tf=task.tf or 30.0,
                             backend=backend)
    r = delay_margin(probe, resolution=task.resolution, tau_max=task.tau_max)
    return _tdm_row(task, r, backend)


def _tdm_row(task: TDMTask, r: TDMResult, backend: str) -> dict[str, object]:
    row: dict[str, object] = {"law": task.law, "gamma": task.gamma}
    pname = _PARAM_NAME[task.law]
    if pname:
        row[pname] = task.k
    row.update(tdm_s=r.tdm_s, upper_s=r.upper_s, resolution_s=r.resolution,
               evaluations=r.evaluations, verdict_at_upper=r.verdict_at_upper, dt=task.dt,
               backend=backend)
    return row


def tdm_curve(law: str, gamma: float, values: list[float], *, executor: object = "process",
              workers: int | None = None, progress: bool = True, **kw: object
              ) -> list[dict[str, object]]:
    """Delay margin against the law's parameter (Fig. 16 for ``law="ocm"``), in parallel.

    Parameters
    ----------
    law : str
        The law.
    gamma : float
        Adaptive gain.
    values : list of float
        The law's parameter values (``nu`` for OCM); ignored for MRAC and the baseline.
    executor : Executor, "process", "serial" or "lockstep", optional
        See :func:`oc_mod.analysis.sweep.run_sweep`. ``"lockstep"``: every value's search
        advanced together in this process, each round's runs one
        :func:`oc_mod.simulate.simulate_batch` of compiled lock-step groups on ``workers``
        threads (GTM loop only; the margins equal the other executors'; without a C
        compiler it runs serially on the virtual machine after one warning).
    workers : int, optional
        Process-pool size (threads for ``"lockstep"``).
    progress : bool, optional
        Progress bar.
    **kw
        Further :class:`TDMTask` fields (``dt``, ``resolution``, ``tau_max``, ``problem``).

    Returns
    -------
    list of dict
    """
    from oc_mod.analysis.sweep import run_sweep

    if _PARAM_NAME.get(law, "?") is None:
        values = [0.0]
    tasks = [TDMTask(law, float(gamma), float(v), **kw) for v in values]  # type: ignore[arg-type]
    if executor == "lockstep":
        return _tdm_lockstep(tasks, workers, progress)
    return run_sweep(tdm_task, tasks, executor=executor, workers=workers, progress=progress,
                     desc=f"TDM {law}")


def _tdm_lockstep(tasks: list[TDMTask], threads: int | None, progress: bool
                  ) -> list[dict[str, object]]:
    from tqdm.auto import tqdm

    from oc_mod.analysis.sweep import run_sweep
    from oc_mod.codegen.compiled import resolve_backend

    if any(t.problem is not None for t in tasks):
        raise OcModInputError("executor", "lockstep runs the GTM loop; benchmark problems "
                              "take 'process' or 'serial'")
    if tasks[0].backend == "vm" or resolve_backend(tasks[0].backend) != "compiled":
        return run_sweep(tdm_task, tasks, executor="serial", progress=progress,
                         desc=f"TDM {tasks[0].law}")
    probes = [GTMProbe(None if t.law == "baseline" else AdaptiveLaw(t.law, t.gamma, t.k),
                       dt=t.dt, tf=t.tf or 30.0, backend="compiled") for t in tasks]
    searches = [delay_search(resolution=t.resolution, tau_max=t.tau_max) for t in tasks]

    def probe_many(ids: list[int], taus: list[float]) -> list[Verdict]:
        return probes[0].many([probes[i].law for i in ids], taus, threads=threads)

    with tqdm(total=len(tasks), desc=f"TDM {tasks[0].law} (lock-step)", disable=not progress,
              leave=False) as bar:
        results = lockstep_delay_margins(searches, probe_many, on_done=lambda _: bar.update())
    return [_tdm_row(t, r, "batch") for t, r in zip(tasks, results, strict=True)]
