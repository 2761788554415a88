"""Campaigns: every combination of gains, law parameters and delays, one row per run.

The runs go through :func:`oc_mod.simulate_batch` in lock-step groups of
compiled C (the virtual machine, after one warning, without a compiler); each run keeps
only its :meth:`~oc_mod.SimulationResult.metrics`, so a campaign of thousands
of runs holds a table, not thousands of signal arrays.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Sequence
from concurrent.futures import Executor
from typing import TYPE_CHECKING, Any

from oc_mod.analysis.rows import Rows
from oc_mod.errors import OcModInputError
from oc_mod.laws import Law, as_law
from oc_mod.limits import MAX_RUNS, check_grid_size
from oc_mod.numerics import Numerics
from oc_mod.sim.batch import simulate_batch
from oc_mod.sim.plan import check_loop

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop
    from oc_mod.sim.result import SimulationResult

__all__ = ["campaign"]


def campaign(loop: AdaptiveLoop, law: Law | None, *, gammas: Sequence[float] | None = None,
             parameters: Sequence[float] | None = None, delays: Sequence[float] = (0.0,),
             tf: float | None = None, numerics: Numerics | None = None, width: int = 8,
             workers: int | None = None, progress: bool = False,
             executor: Executor | None = None) -> Rows:
    """Simulate every ``(gamma, parameter, delay)`` of a grid under one law; a row each.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law or None
        The law, its gains the grid's where a grid is omitted (None: the baseline, which
        ignores ``gammas`` and ``parameters``).
    gammas : sequence of float, optional
        Adaptive gains (the law's own by default).
    parameters : sequence of float, optional
        Values of the law's own parameter (``nu``, ``mu`` or ``sigma``; the law's by
        default; refused for a law without one).
    delays : sequence of float, optional
        Input delays added to the loop's own ``loop.delay``, s (each row carries both,
        ``loop_delay_s`` and ``added_delay_s``; its ``delay`` is their sum).
    tf : float, optional
        Horizon, s (the loop's by default).
    numerics : Numerics, optional
        Step, method and weight step, as for :func:`oc_mod.simulate_batch`.
    width : int, optional
        Runs per lock-step group (a power of two).
    workers : int, optional
        Groups run at once (threads; all CPUs by default).
    progress : bool, optional
        A progress bar over the runs.
    executor : concurrent.futures.Executor, optional
        Where the batches run, one lock-step batch of ``width`` runs a task (a
        ``dask.distributed`` client's executor, a process pool); this process by default.
        The rows are the same.

    Returns
    -------
    Rows
        :meth:`~oc_mod.SimulationResult.metrics` of each run (a list of dicts), grid order (gain
        slowest, delay fastest), with ``backend`` and ``run_ms`` (the run's share of its
        group's wall time).

    Examples
    --------
    >>> import oc_mod
    >>> rows = oc_mod.campaign(oc_mod.scalar_loop(), oc_mod.MRAC(), gammas=(5.0, 10.0),
    ...                        delays=(0.0, 0.05), tf=2.0)
    >>> [(r["gamma"], r["added_delay_s"]) for r in rows.rows()]
    [(5.0, 0.0), (5.0, 0.05), (10.0, 0.0), (10.0, 0.05)]
    """

    loop = check_loop(loop)
    law = as_law(law)
    if law.is_limit:
        raise OcModInputError("law", f"the {law.title} has no gain to sweep; use the law it is "
                              "the limit of")
    gs: list[float | None] = [None]  # None: the law as given
    vs: list[float | None] = [None]
    if law.adapts:
        gs = [law.gain] if gammas is None else list(gammas)
        if law.parameter_name is None:
            if parameters is not None:
                raise OcModInputError("parameters", f"{law.name} has no modification "
                                      "parameter")
        else:
            vs = [law.parameter] if parameters is None else list(parameters)
    # the product's size before the product: 1e8 runs are refused, not built
    check_grid_size(len(gs) * len(vs) * len(delays), "grid", MAX_RUNS, what="runs")
    grid = []
    for g, v, d in itertools.product(gs, vs, delays):
        one = law if g is None else law.with_gamma(g)
        # the loop's own delay is part of its plant: a campaign's delays add to it
        grid.append((one if v is None else one.with_parameter(v), loop.delay + d))
    if not grid:
        raise OcModInputError("grid", "is empty: nothing to simulate")

    t0 = time.perf_counter()
    if executor is None:
        rows = simulate_batch(loop, [g[0] for g in grid], tf=tf, delay=[g[1] for g in grid],
                              numerics=numerics, width=width, workers=workers,
                              summarize=_summary, progress=progress)
    else:  # one lock-step batch a task; the lanes give what single runs give
        tasks = [(loop, grid[i:i + width], tf, numerics, width)
                 for i in range(0, len(grid), width)]
        rows = [r for part in executor.map(_batch_rows, tasks) for r in part]
    wall = time.perf_counter() - t0
    added = [d for _g, _v, d in itertools.product(gs, vs, delays)]
    for r, d in zip(rows, added, strict=True):
        r["loop_delay_s"], r["added_delay_s"] = loop.delay, float(d)
        r["campaign_wall_s"] = wall
    return Rows(rows)


def _summary(res: SimulationResult) -> dict[str, Any]:
    m = res.metrics()
    m.update(backend=res.meta["backend"], run_ms=1e3 * res.run_s)
    m.pop("run_s")
    return m


def _batch_rows(task: tuple) -> list[dict[str, Any]]:
    """One lock-step batch of a campaign, run where the executor puts it."""
    loop, part, tf, numerics, width = task
    return simulate_batch(loop, [g[0] for g in part], tf=tf, delay=[g[1] for g in part],
                          numerics=numerics, width=width, workers=1, summarize=_summary)
