"""Work sent to a running ``dask.distributed`` scheduler (``--scheduler ADDRESS``).

The command line reaches a cluster through its scheduler's address only: a client is made
for the command and closed after it, and the work goes out as tasks of an ordinary
:class:`concurrent.futures.Executor` (``Client.get_executor()``), so every sweep takes it
as it takes a process pool. Compiled libraries are built once per worker from the verified
cache (:mod:`oc_mod.sim.backends.compiled`).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from concurrent.futures import Executor
from contextlib import contextmanager

from oc_mod.errors import OcModEnvironmentError, OcModInputError

__all__ = ["ENV", "scheduler_executor"]

#: The environment variable a scheduler's address is read from when ``--scheduler`` is not
#: given (dask's own name).
ENV = "DASK_SCHEDULER_ADDRESS"


@contextmanager
def scheduler_executor(address: str | None, timeout: float = 20.0) -> Iterator[Executor | None]:
    """An executor on the scheduler at ``address`` (or ``$DASK_SCHEDULER_ADDRESS``), or None.

    Parameters
    ----------
    address : str or None
        ``tcp://host:port``; None: the environment's, or no cluster.
    timeout : float, optional
        Seconds to wait for the scheduler.

    Yields
    ------
    concurrent.futures.Executor or None
    """
    address = address or os.environ.get(ENV) or None
    if address is None:
        yield None
        return
    try:
        from dask.distributed import Client  # optional: the [dask] extra
    except ImportError:
        raise OcModEnvironmentError("scheduler", "needs dask.distributed: pip install "
                                    "'oc-mod[dask]'") from None
    shown = address if len(address) <= 80 else address[:77] + "..."
    try:
        client = Client(address, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise OcModInputError("scheduler", f"no scheduler answered at {shown!r} within "
                              f"{timeout:g} s ({type(exc).__name__})") from None
    except (ValueError, TypeError) as exc:  # not an address at all ('tcp://', '::::')
        where = "$" + ENV if address == os.environ.get(ENV) else "scheduler"
        raise OcModInputError(where, f"{shown!r} is not a scheduler address "
                              f"(tcp://host:port): {exc}") from None
    try:
        yield client.get_executor()
    finally:
        client.close()
