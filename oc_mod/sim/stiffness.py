"""How close a run came to its integrator's stability bound: the stiffness ratio.

Along a run the weight dynamics have two rates (recorded as ``weight_rates``):

* the weight flow's own decay, ``rate_w = gamma (a + |Phi|^2 nu rho(L1))`` (the damping of
  sigma/eps1, the OCM's ``-nu Gamma Phi Phi' Theta B' P A_m^-1 B``);
* the weight-error coupling, ``rate_c = sqrt(gamma |Phi|^2 ||B' P B||)``, the frequency at
  which ``e`` and ``Theta`` exchange energy (MRAC's oscillation at large gains).

With the weights integrated together with the plant (``coupled``) the method must resolve
both: ratio ``dt max(rate_w, rate_c)`` against its real-axis bound (RK4 2.785). The exact
weight step absorbs the decay; what is left is the coupling, slowed by the damping to the
fast-adaptation limit's rates when the decay dominates: ratio
``dt min(rate_c, max(rho(A_f), rate_c^2 / rate_w))`` against 2 (a split step of an
oscillator). Both are estimates of the fastest mode the step has to follow; a verdict
taken at a ratio past half the bound is re-run at half the step before it counts.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, TypeVar

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.laws import Law
from oc_mod.loops.functions import weight_spectrum
from oc_mod.memo import loop_memo
from oc_mod.sim.integrate import STABILITY_LIMIT
from oc_mod.symbolic import derive_fast_limit

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop



class Judged(Protocol):
    """What :func:`confirm` reads of a verdict (a dataclass: it returns a changed copy)."""

    __dataclass_fields__: ClassVar[dict[str, Any]]

    @property
    def stable(self) -> bool | None: ...

    @property
    def near_bound(self) -> bool: ...

    @property
    def past_bound(self) -> bool: ...


V = TypeVar("V", bound=Judged)

__all__ = ["HALVINGS", "NEAR", "ORDERS", "STIFF_DECAY", "confirm", "confirm_many", "decay_ratio",
           "stiffness_bound", "stiffness_ratio", "weight_step_order"]

#: The order in ``dt`` of each integration: RK4 (coupled weights) 4; the exact weight step
#: split with RK4 (Strang) 2, and 1 in the stiff limit, where ``dt`` times the weight
#: flow's decay rate passes :data:`STIFF_DECAY` (the splitting's order reduction).
#: Measured on the GTM's OCM (nu 0.1, 10 s) against a run at 0.125 ms, errors per halving
#: of dt from 5 ms: Gamma = 1e4 (decay ratio 5.3 at 5 ms) 3.7, 4.0, 4.2 times; 1e5 (52.7)
#: 3.9, 4.2, 4.5; 1e6 (527) 2.2, 2.4, 2.9; 1e7 (5274, against the Gamma -> inf loop) 2.1 to
#: 2.7.
ORDERS = {"coupled": 4, "exact": 2, "exact, stiff": 1, "none": 4}
#: The decay ratio from which the exact weight step counts as first order (between 53,
#: still second order, and 132, first, measured).
STIFF_DECAY = 100.0

#: A verdict at a ratio of at least this fraction of the bound is checked at half the step.
NEAR = 0.5
#: At most this many halvings of the step confirm a failure.
HALVINGS = 3


def stiffness_bound(weight_step: str, method: str) -> float:
    """The ratio at which the step stops being stable.

    Parameters
    ----------
    weight_step : {"exact", "coupled"}
        How the weights are stepped.
    method : str
        The plant's Runge-Kutta method.

    Returns
    -------
    float
    """
    return 2.0 if weight_step == "exact" else STABILITY_LIMIT[method]


def _constants(loop: AdaptiveLoop, law: Law) -> tuple[float, float, float]:
    """``(nu rho(L1), ||B' P B||, rho(A_f))`` of the loop's error model."""

    memo = loop_memo(loop)
    k = law.parameter
    flow_law = law.weight_flow_law
    key = ("stiff", law.key if flow_law is None else flow_law.key, k)
    if key not in memo:
        rm = loop.reference
        bpb = float(np.linalg.norm(rm.B.T @ rm.P @ rm.B, 2))
        rho_l = rho_f = 0.0
        spec = None if flow_law is None else weight_spectrum(loop, flow_law)
        if spec is not None:  # the coupling's rate (the OCM's nu B' P A_m^-1 B)
            rho_l = k * float(np.max(np.hypot(spec[0][:, 0], spec[0][:, 1])))
        if law.fast_limit() is not None:  # the fast-adaptation limit's own rate
            A_f = np.asarray(derive_fast_limit(rm.n, rm.p).A_f(rm.P, rm.B, rm.Am, k), float)
            if not np.all(np.isfinite(A_f)):
                raise OcModInputError("B", "the fast-adaptation limit A_f is not finite in "
                                      "double precision: entries of B, A_m or Q too large or "
                                      "too small")
            rho_f = float(np.max(np.abs(np.linalg.eigvals(A_f))))
        memo[key] = (rho_l, bpb, rho_f)
    return memo[key]


def stiffness_ratio(loop: AdaptiveLoop, law: Law, rates: np.ndarray, dt: float,
                    weight_step: str) -> float:
    """The largest stiffness ratio of a run.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law
        The law (0 for laws without weights).
    rates : numpy.ndarray, shape (2, samples)
        Recorded ``[gamma a, gamma |Phi|^2]``.
    dt : float
        Step, s.
    weight_step : {"exact", "coupled"}
        How the weights were stepped.

    Returns
    -------
    float
    """
    if not law.adapts or rates.size == 0:
        return 0.0
    rho_l, bpb, rho_f = _constants(loop, law)
    ga, gphi2 = np.abs(rates[0]), np.abs(rates[1])
    rate_w = ga + gphi2 * rho_l
    rate_c = np.sqrt(gphi2 * bpb)
    if weight_step == "coupled":
        r = np.maximum(rate_w, rate_c)
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            slow = np.where(rate_w > 0, rate_c**2 / np.where(rate_w > 0, rate_w, 1.0), np.inf)
        r = np.minimum(rate_c, np.maximum(rho_f, slow))
    r = r[np.isfinite(r)]
    return float(dt * np.max(r)) if r.size else 0.0


def decay_ratio(loop: AdaptiveLoop, law: Law, rates: np.ndarray, dt: float) -> float:
    """``dt`` times the weight flow's fastest own decay rate along a run.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law
        The law.
    rates : numpy.ndarray, shape (2, samples)
        Recorded ``[gamma a, gamma |Phi|^2]``.
    dt : float
        Step, s.

    Returns
    -------
    float
    """
    if not law.adapts or rates.size == 0:
        return 0.0
    rho_l = _constants(loop, law)[0]
    r = np.abs(rates[0]) + np.abs(rates[1]) * rho_l
    r = r[np.isfinite(r)]
    return float(dt * np.max(r)) if r.size else 0.0


def weight_step_order(weight_step: str, method: str, ratio: float) -> int:
    """The order in ``dt`` of a run's step in its regime (:data:`ORDERS`).

    Parameters
    ----------
    weight_step : {"exact", "coupled", "none"}
        How the weights were stepped.
    method : str
        The plant's method (``rk4``: 4, ``heun``: 2, ``euler``: 1).
    ratio : float
        :func:`decay_ratio` of the run.

    Returns
    -------
    int
    """
    plant = {"rk4": 4, "heun": 2, "euler": 1}.get(method, 1)
    if weight_step == "exact":
        return min(plant, ORDERS["exact, stiff"] if ratio >= STIFF_DECAY else ORDERS["exact"])
    return plant


def confirm(run: Callable[[float], V], dt: float, *, halvings: int = HALVINGS) -> V:
    """A verdict that counts: a failure near the step's bound, or any verdict past it, is
    re-run at half the step.

    ``run(dt)`` simulates and judges at step ``dt``, returning a
    :class:`~oc_mod.analysis.stability.Verdict` (stiffness and bound filled in). A failing
    (or undecided) verdict whose ratio reached :data:`NEAR` of the bound, and any verdict
    whose ratio exceeded the bound, is re-run at ``dt / 2``, up to ``halvings`` times. The
    last verdict counts, with its own run's ratio; one still near the bound (a failure) or
    past it (any verdict) at the smallest step is marked ``limited_by="integrator"``: the
    step, not the loop, may have decided it.

    Parameters
    ----------
    run : callable
        ``run(dt) -> Verdict``.
    dt : float
        The nominal step, s.
    halvings : int, optional
        Most re-runs.

    Returns
    -------
    Verdict
    """
    return confirm_many(lambda _, steps: [run(steps[0])], 1, dt, halvings=halvings)[0]


def _doubtful(v: Any) -> bool:
    # a failure near the step's bound, or any verdict past it: the step may have decided
    return bool((not v.stable and v.near_bound) or v.past_bound)


def confirm_many(run: Callable[[list[int], list[float]], list[V]], n: int, dt: float, *,
                 halvings: int = HALVINGS) -> list[V]:
    """:func:`confirm` for ``n`` runs judged together: the one place of the policy.

    ``run(indices, steps)`` judges the runs ``indices`` at their ``steps`` (all at once,
    a lock-step batch, or one by one) and returns their verdicts in that order. Each round
    re-runs, at half its step, every run whose verdict is in doubt, up to ``halvings``
    times; each run's verdict is the one :func:`confirm` gives it alone.

    Parameters
    ----------
    run : callable
        ``run(indices, steps) -> verdicts``.
    n : int
        Runs.
    dt : float
        The nominal step, s.
    halvings : int, optional
        Most re-runs of a run.

    Returns
    -------
    list of Verdict
    """
    steps = [dt] * n
    verdicts = run(list(range(n)), steps)
    for _ in range(halvings):
        redo = [i for i, v in enumerate(verdicts) if _doubtful(v)]
        if not redo:
            break
        for i in redo:
            steps[i] /= 2
        for i, v in zip(redo, run(redo, [steps[i] for i in redo]), strict=True):
            verdicts[i] = v
    return [replace(v, limited_by="integrator") if _doubtful(v) else v
            for v in verdicts]
