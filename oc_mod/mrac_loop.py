"""The Section II loop on a benchmark problem: plant (1), reference (6), controller (7),
any Table 1 law, an input delay, all stepped by :mod:`oc_mod.integrate`.

State ``y = [x; x_m; vec(Theta); J]``. The controller's ``u = K_x x + K_r r - Theta' Phi(x)``
reaches the plant through the delay (no actuator dynamics). The law ``"fast_limit"`` is
the optimal control modification as ``Gamma -> inf``: ``Theta' Phi`` replaced by its
limit (41) for any full-column-rank ``B`` (:func:`oc_mod.symbolic.derive_fast_limit`),
which makes the loop linear.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.integrate import Horizon, build_horizon, run_horizon
from oc_mod.laws import AdaptiveLaw
from oc_mod.models.benchmarks import MRACProblem
from oc_mod.symbolic import derive_fast_limit, law_function
from oc_mod.validation import check_positive

__all__ = ["LOOP_LAWS", "BenchmarkResult", "benchmark_functions", "simulate_problem"]

LOOP_LAWS = ("baseline", "mrac", "sigma", "emod", "ocm", "fast_limit")


def _P(problem: MRACProblem) -> np.ndarray:
    return problem.reference_model.P


@dataclass(frozen=True)
class _Fns:
    rhs: ca.Function
    out: ca.Function
    sizes: dict[str, int]


def _build(problem: MRACProblem, law: str) -> _Fns:
    n, p, m = problem.n, problem.p, problem.m
    y, r, u_p = ca.SX.sym("y", 2 * n + m * p + 1), ca.SX.sym("r", p), ca.SX.sym("u_p", p)
    gamma, k = ca.SX.sym("gamma"), ca.SX.sym("k")
    x, xm = y[:n], y[n:2 * n]
    Theta = ca.reshape(y[2 * n:2 * n + m * p], m, p)
    Phi = problem.phi(x)
    P, B, Am = _P(problem), problem.B, problem.Am
    e = xm - x
    if law == "fast_limit":  # Theta' Phi at its Gamma -> inf limit, nu = k
        u_ad = derive_fast_limit(n, p).w_limit(e, P, B, Am, k)
    elif law == "baseline":
        u_ad = ca.SX.zeros(p)
    else:
        u_ad = Theta.T @ Phi  # eq. (9)
    uc = problem.Kx @ x + problem.Kr @ r - u_ad  # eq. (7)
    f = problem.Theta_star.T @ Phi + problem.eps(x)  # eq. (2)
    x_dot = problem.A @ x + B @ (u_p + f)  # eq. (1)
    xm_dot = Am @ xm + (B @ problem.Kr) @ r  # eq. (6)
    if law in ("baseline", "fast_limit"):
        Theta_dot = ca.SX.zeros(m, p)
    else:
        Theta_dot = law_function(law, n, m, p)(e, Phi, Theta, gamma * ca.SX.eye(m), P, B, Am, k)
    y_dot = ca.vertcat(x_dot, xm_dot, ca.vec(Theta_dot), ca.sumsqr(e))
    rhs = ca.Function("mrac_rhs", [y, r, u_p, gamma, k], [y_dot, uc, uc],
                      ["y", "r", "u_p", "gamma", "k"], ["y_dot", "uc", "u_out"])
    w_tilde = (Theta - problem.Theta_star).T @ Phi if law not in ("baseline", "fast_limit") \
        else u_ad - problem.Theta_star.T @ Phi
    sig = ca.vertcat(x, xm, w_tilde, Phi, problem.eps(x), ca.vec(Theta), uc, y[-1])
    out = ca.Function("mrac_out", [y, r, gamma, k], [sig], ["y", "r", "gamma", "k"], ["out"])
    sizes = {"x": n, "xm": n, "w_tilde": p, "Phi": m, "eps": p, "Theta": m * p, "uc": p, "J": 1}
    return _Fns(rhs, out, sizes)


_CACHE: dict[tuple, tuple[Horizon, _Fns]] = {}


def benchmark_functions(problem: MRACProblem, law: str, dt: float, n_steps: int,
                        delay: float, method: str = "rk4",
                        delay_max: float | None = None) -> tuple[Horizon, _Fns]:
    """Build (cached) the horizon of ``problem`` under ``law``.

    Parameters
    ----------
    problem : MRACProblem
        The benchmark.
    law : str
        One of :data:`LOOP_LAWS`.
    dt : float
        Step, s.
    n_steps : int
        Steps.
    delay : float
        Input delay, s.
    method : str, optional
        Integrator.
    delay_max : float, optional
        Run-time delay weights up to this delay.

    Returns
    -------
    (Horizon, functions)
    """
    key = (problem.digest(), law, dt, n_steps, delay, method, delay_max)
    if key not in _CACHE:
        fns = _build(problem, law)
        h = build_horizon(fns.rhs, fns.out, dt, n_steps, delay=delay, method=method,
                          name=f"{problem.name}_{law}", delay_max=delay_max)
        if len(_CACHE) > 64:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = (h, fns)
    return _CACHE[key]


@dataclass(frozen=True)
class BenchmarkResult:
    """A benchmark run: time and named signals (each ``(size, len(t))``).

    Attributes
    ----------
    t : numpy.ndarray
        Times, s (cut at divergence).
    signals : dict
        ``x``, ``xm``, ``e``, ``w_tilde`` (``Theta~' Phi``), ``Phi``, ``eps``, ``Theta``,
        ``uc``, ``J``.
    law, gamma, k, delay, dt : see :func:`simulate_problem`
    diverged_at : float or None
        First time a value was non-finite or beyond ``limit``.
    run_s : float
        Wall time of the run.
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]
    law: str
    gamma: float
    k: float
    delay: float
    dt: float
    diverged_at: float | None
    run_s: float

    def __getitem__(self, name: str) -> np.ndarray:
        """Signal ``name``."""
        return self.signals[name]


def simulate_problem(problem: MRACProblem, law: AdaptiveLaw | str | None = None, *,
                     tf: float = 20.0, dt: float = 0.001, delay: float = 0.0,
                     nu: float | None = None, method: str = "rk4",
                     limit: float = 1e6, backend: str = "vm",
                     delay_max: float | None = None) -> BenchmarkResult:
    """Simulate ``problem`` under ``law``.

    Parameters
    ----------
    problem : MRACProblem
        Benchmark plant and reference.
    law : AdaptiveLaw, "baseline", "fast_limit" or None
        ``None``/``"baseline"``: no adaptation; ``"fast_limit"``: OCM at ``Gamma -> inf``
        with weight ``nu``.
    tf, dt, delay : float, optional
        Horizon, step, input delay, s.
    nu : float, optional
        ``nu`` of the fast limit.
    method : str, optional
        Integrator.
    limit : float, optional
        Largest ``|x|`` or ``|Theta|`` before the run counts as diverged.
    backend : {"vm", "compiled", "auto"}, optional
        Virtual machine or compiled C (see :func:`oc_mod.simulate.simulate`).
    delay_max : float, optional
        Run-time delay weights up to this delay (one Function for a bisection).

    Returns
    -------
    BenchmarkResult
    """
    if law is None or law == "baseline":
        kind, gamma, k = "baseline", 0.0, 0.0
    elif law == "fast_limit":
        kind, gamma, k = "fast_limit", 0.0, check_positive("nu", 1.0 if nu is None else nu)
    elif isinstance(law, AdaptiveLaw):
        if np.ndim(law.gamma) != 0:
            raise OcModInputError("Gamma", "benchmark loops take a scalar gain")
        kind, gamma, k = law.kind, float(law.gamma), float(law.k)
    else:
        raise OcModInputError("law", f"must be an AdaptiveLaw, 'baseline' or 'fast_limit', "
                              f"got {law!r}")
    tf, dt = check_positive("tf", tf), check_positive("dt", dt)
    delay = check_positive("delay", delay, allow_zero=True)
    n_steps = max(1, math.ceil(tf / dt - 1e-9))
    from oc_mod.codegen.compiled import resolve_backend

    backend = resolve_backend(backend)
    h, fns = benchmark_functions(problem, kind, float(dt), n_steps,
                                 0.0 if delay_max is not None else float(delay), method,
                                 delay_max)
    tk = dt * np.arange(h.n_padded)
    R = np.concatenate([problem.command(tk + c * dt, problem.p) for c in h.stages], axis=0)
    y0 = np.zeros(h.n_state)
    t0 = time.perf_counter()
    out = run_horizon(h, y0, R, gamma, k, delay=delay, dt=dt, backend=backend)
    run_s = time.perf_counter() - t0
    t = dt * np.arange(n_steps + 1)
    with np.errstate(invalid="ignore"):
        bad = ~np.all(np.isfinite(out), axis=0) | (np.max(np.abs(out), axis=0) > limit)
    idx = np.flatnonzero(bad)
    first = int(idx[0]) if idx.size else None
    if first is not None:
        out, t = out[:, :first], t[:first]
    sig, i = {}, 0
    for name, size in fns.sizes.items():
        sig[name] = out[i:i + size]
        i += size
    sig["e"] = sig["xm"] - sig["x"]
    return BenchmarkResult(t=t, signals=sig, law=kind, gamma=gamma, k=k, delay=delay, dt=dt,
                           diverged_at=None if first is None else float(dt * first),
                           run_s=run_s)
