"""Campaigns: every combination of gains, law parameters and delays, one row per run.

The runs go through :func:`oc_mod.simulate_batch` in lock-step groups of
compiled C (the virtual machine, after one warning, without a compiler); each run keeps
only its :meth:`~oc_mod.SimulationResult.metrics`, so a campaign of thousands
of runs holds a table, not thousands of signal arrays.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence

from oc_mod.errors import OcModInputError
from oc_mod.laws import AdaptiveLaw
from oc_mod.limits import MAX_RUNS, check_grid_size
from oc_mod.sim.batch import simulate_batch
from oc_mod.sim.run import resolve_loop

__all__ = ["campaign"]


def campaign(law: str, gammas: Sequence[float], ks: Sequence[float] = (0.0,),
             delays: Sequence[float] = (0.0,), *, loop: object = None,
             tf: float | None = None, dt: float | None = None, method: str = "rk4", width: int = 8,
             threads: int | None = None, backend: str = "auto",
             progress: bool = False, weight_step: str = "exact") -> list[dict[str, object]]:
    """Simulate every ``(gamma, k, delay)`` of a grid under one law; one metrics row each.

    Parameters
    ----------
    law : {"baseline", "mrac", "sigma", "emod", "ocm"}
        The law (the baseline ignores ``gammas`` and ``ks``).
    gammas : sequence of float
        Adaptive gains.
    ks : sequence of float, optional
        The law's parameter (``nu``, ``mu`` or ``sigma``; ignored for MRAC).
    delays : sequence of float, optional
        Input delays, s.
    loop : AdaptiveLoop, optional
        The loop; the damaged GTM by default.
    tf, dt : float, optional
        Horizon and step, s (the loop's by default).
    method : {"rk4", "heun", "euler"}, optional
        Integrator.
    width, threads, backend, progress, weight_step : optional
        As for :func:`oc_mod.simulate_batch`.

    Returns
    -------
    list of dict
        :meth:`~oc_mod.SimulationResult.metrics` of each run, grid order (gain
        slowest, delay fastest), with ``backend`` and ``run_ms`` (the run's share of its
        group's wall time).
    """

    loop = resolve_loop(loop)
    # the product's size before the product: 1e8 runs are refused, not built
    axes = {"baseline": (delays,), "mrac": (gammas, delays)}.get(law, (gammas, ks, delays))
    check_grid_size(math.prod(len(a) for a in axes), "grid", MAX_RUNS, what="runs")
    if law == "baseline":
        grid = [(None, d) for d in delays]
    elif law == "mrac":
        grid = [(AdaptiveLaw("mrac", g), d) for g, d in itertools.product(gammas, delays)]
    elif law in ("sigma", "emod", "ocm"):
        grid = [(AdaptiveLaw(law, g, k), d) for g, k, d in itertools.product(gammas, ks, delays)]
    else:
        raise OcModInputError("law", f"must be baseline, mrac, sigma, emod or ocm, got {law!r}")
    if not grid:
        raise OcModInputError("grid", "is empty: nothing to simulate")

    def summary(res: object) -> dict[str, object]:
        m = res.metrics()  # type: ignore[attr-defined]
        m.update(backend=res.meta["backend"], run_ms=1e3 * res.run_s)  # type: ignore[attr-defined]
        m.pop("run_s")
        return m

    t0 = time.perf_counter()
    rows = simulate_batch(loop, [g[0] for g in grid], tf=tf, dt=dt,
                          delay=[g[1] for g in grid], method=method, width=width,
                          threads=threads, summarize=summary, backend=backend,
                          progress=progress, weight_step=weight_step)
    wall = time.perf_counter() - t0
    for r in rows:
        r["campaign_wall_s"] = wall
    return rows
