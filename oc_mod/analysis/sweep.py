"""One sweep runner for every grid: delay-margin curves, gain limits, theorem grids.

Tasks are independent; they run on any :class:`concurrent.futures.Executor`: a process
pool on this machine by default, or a ``dask.distributed`` cluster through
``Client.get_executor()`` when one machine is not enough. Results come back in task
order whatever the executor, with a progress bar on long sweeps (the tables are written by
the application, :mod:`oc_mod.app.tables`).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from typing import Any

from oc_mod._progress import progress_bar
from oc_mod.errors import OcModInputError, exit_with_parent
from oc_mod.limits import MAX_RUNS, check_grid_size

__all__ = ["run_sweep", "stop_pool", "worker_init"]


def worker_init() -> None:
    """Set up a process-pool worker: Ctrl-C is left to the parent, which stops the workers
    with SIGTERM (no traceback from each; a compile in progress is stopped and its files
    removed, :func:`oc_mod.sim.backends.compiled.cached_library`), and BLAS runs on one thread.

    A pool already has a worker per core; OpenBLAS's own threads on top of them spin on the
    other workers' cores.
    """
    # measured on 2 cores, theorem grid, warm cache: 29-114 s wall (55-225 s CPU) with two
    # BLAS threads per worker, 11-12 s (20 s CPU) with one
    import signal

    from threadpoolctl import threadpool_limits

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    exit_with_parent()  # a worker of a command that was SIGKILLed does not live on
    # SIGTERM instant (save in a compile): a forked worker would inherit the command line's
    # handler, raise in its task, and live on waiting for the next one
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    # libraries loaded later read the variables (SciPy's own OpenBLAS, loaded with
    # scipy.linalg), those loaded already are limited now (NumPy's)
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    _KEEP_LIMITS.append(threadpool_limits(limits=1, user_api="blas"))


_KEEP_LIMITS: list[object] = []  # the limit holds for the worker's life


def run_sweep(fn: Callable[[Any], Any], tasks: Sequence[Any], *,
              executor: Executor | str | None = "process", workers: int | None = None,
              progress: bool = True, desc: str = "sweep") -> list[Any]:
    """Apply ``fn`` to every task, in parallel, results in task order.

    Parameters
    ----------
    fn : callable
        Module-level function (picklable), one task in, one result out.
    tasks : sequence
        The tasks (picklable).
    executor : Executor, "process", "serial" or None, optional
        Where to run: an executor you own (left open), a new process pool of ``workers``
        processes (``"process"``, default), or in this process (``"serial"`` or None).
    workers : int, optional
        Size of the default process pool (all cores by default).
    progress : bool, optional
        Show a progress bar (tqdm).
    desc : str, optional
        Progress-bar label.

    Returns
    -------
    list
    """
    tasks = list(tasks)
    if not tasks:
        raise OcModInputError("grid", "is empty: nothing to sweep")
    check_grid_size(len(tasks), "grid", MAX_RUNS, what="runs")
    bar = progress_bar(len(tasks), desc, progress)
    try:
        if executor in (None, "serial"):
            out = []
            for t in tasks:
                out.append(fn(t))
                bar.update()
            return out
        own = isinstance(executor, str)
        if own and executor != "process":
            raise OcModInputError("executor", f"must be an Executor, 'process' or 'serial', got "
                                  f"{executor!r}")
        ex: Executor
        if isinstance(executor, str):
            pool = ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1,
                                       initializer=worker_init)
            ex = pool
        else:
            ex = executor
        done = False
        try:
            futures = {ex.submit(fn, t): i for i, t in enumerate(tasks)}
            results: list[Any] = [None] * len(tasks)
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                bar.update()
            done = True
            return results
        finally:
            if own and done:
                ex.shutdown()
            elif isinstance(ex, ProcessPoolExecutor) and own:
                stop_pool(ex)  # interrupted or failed: stop the workers now, not after their tasks
    finally:
        bar.close()


def stop_pool(ex: ProcessPoolExecutor) -> None:
    """Terminate a pool's workers now (they ignore Ctrl-C, see :func:`worker_init`), cancel
    what is queued, and wait (up to 10 s each) until they are gone.

    Parameters
    ----------
    ex : concurrent.futures.ProcessPoolExecutor
        A pool this process made.
    """
    procs = list(getattr(ex, "_processes", {}).values())
    manager = getattr(ex, "_executor_manager_thread", None)  # shutdown forgets it
    for proc in procs:
        proc.terminate()
    ex.shutdown(wait=False, cancel_futures=True)
    # gone before the caller cleans up: a worker still writing into a folder being removed
    # would leave it behind
    for proc in procs:
        proc.join(timeout=10)
    # and the pool's manager thread gone too: at exit CPython 3.11 wakes it through a pipe
    # that thread may be closing at that moment, and the process then ended with a
    # traceback ("OSError: [Errno 9] Bad file descriptor") after its one line
    if manager is not None:
        manager.join(timeout=10)
