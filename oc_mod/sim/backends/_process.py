"""The compiler as a child process: started so that a signal never leaves it running, and
a pool worker's SIGTERM turned into a clean end of its build."""

from __future__ import annotations

import contextlib
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

from oc_mod.errors import Terminated

__all__ = ["build_guard", "run_compiler"]


@contextlib.contextmanager
def build_guard() -> Iterator[None]:
    """A process whose SIGTERM would kill it outright (a pool worker) turns it into
    :class:`~oc_mod.errors.Terminated` for the whole build, from its folder's creation to
    the library's rename: the compiler is stopped and the folder removed as the exception
    leaves, and the process then ends as SIGTERM would have ended it (a pool worker would
    otherwise wait for its next task). Elsewhere SIGTERM stays as it is."""
    import signal
    import threading

    def stop(signum: int, frame: object) -> None:
        raise Terminated()

    swap = threading.current_thread() is threading.main_thread() and \
        signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    if swap:
        signal.signal(signal.SIGTERM, stop)
    try:
        yield
    except Terminated:
        if swap:  # the build folder is gone by now (its context has exited)
            os._exit(143)
        raise
    finally:
        if swap:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _default_signals() -> None:  # in the child: not a pool worker's ignored Ctrl-C
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})


def run_compiler(cmd: list[str], folder: Path) -> subprocess.CompletedProcess:
    """Run the compiler; on any interruption (Ctrl-C, SIGTERM) stop it before going on.

    Both signals are held while the compiler starts: one that arrived inside ``Popen``
    would leave a compiler nobody knows of running. (A pool worker's SIGTERM is turned
    into :class:`~oc_mod.errors.Terminated` for the whole build by :func:`build_guard`.)"""
    import signal

    held = {signal.SIGINT, signal.SIGTERM}
    proc = None
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
        try:
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    text=True, preexec_fn=_default_signals)
        finally:  # a signal held meanwhile is raised now, with the compiler known
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        out, err = proc.communicate()
    except BaseException:
        if proc is not None:
            proc.kill()
            proc.wait()
        raise
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)
