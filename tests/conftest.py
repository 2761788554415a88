import os
from pathlib import Path

import pytest
from threadpoolctl import threadpool_limits

os.environ.setdefault("MPLBACKEND", "Agg")
# BLAS on one thread in every worker and every process a test starts (CLI runs, the
# notebooks' kernels): pytest-xdist already runs a worker per core, and OpenBLAS's threads
# on top of them spin on the other's core, as in oc_mod's own pool workers
# (oc_mod.analysis.sweep.worker_init). Measured on 2 cores beside two busy processes: the
# notebook's theorem grid 16.0 s with two BLAS threads, 5.3 s with one.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"
_BLAS_LIMIT = threadpool_limits(limits=1, user_api="blas")  # those loaded already

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def checks() -> dict:
    """Every identity check of the derivation by key, computed once per session."""
    from oc_mod.verify.checks import run_checks

    return {c.key: c for c in run_checks()}


@pytest.fixture(scope="session")
def executors():
    """One process pool and one Dask cluster of two workers each, shared by the tests that
    check every executor gives the same results (starting them costs seconds)."""
    # the scheduler serves HTTP even with dashboard_address=None, on 8787: a free port
    # instead, so that a second session's cluster (another xdist worker) does not warn
    from concurrent.futures import ProcessPoolExecutor

    distributed = pytest.importorskip("distributed")
    from oc_mod.analysis.sweep import worker_init

    with ProcessPoolExecutor(max_workers=2, initializer=worker_init) as pool, \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        yield {"process": pool, "dask": client.get_executor(),
               "dask_address": cluster.scheduler_address}


@pytest.fixture(scope="session", autouse=True)
def _private_compile_cache(tmp_path_factory):
    """Compiled libraries of a test session go to a fresh folder, not the user's cache."""
    # one folder for the session, shared by pytest-xdist's workers (each library is built
    # once per session, not once per worker); the cold-cache behaviour has its own tests
    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent
    cache = base / "oc_mod_cache"
    cache.mkdir(exist_ok=True)
    os.environ["OC_MOD_CACHE"] = str(cache)
    yield
