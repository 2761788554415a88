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


#: The compiler's keeper, a small Python process of its own session: it runs the compiler
#: in a process group of its own, ends that group whole (the driver's cc1, as, ld with it)
#: on SIGTERM or Ctrl-C, and on its parent's death (SIGKILL included: it watches its
#: parent) also removes the build folder it runs in. Status and output are the compiler's.
#: After the compile a watcher of its own stays until the parent has taken the library out
#: and removed the folder, and removes it if the parent dies first: a compile faster than
#: the parent's last steps leaves no folder behind either.
_KEEPER = r"""
import os, shutil, signal, subprocess, sys, time
parent, folder = os.getppid(), os.getcwd()
child = subprocess.Popen(sys.argv[1:], start_new_session=True)
def end(clean):
    try:
        os.killpg(child.pid, signal.SIGKILL)
    except OSError:
        pass
    child.wait()
    if clean:
        shutil.rmtree(folder, ignore_errors=True)
    os._exit(143)
def watch():  # after the compile: until the parent has emptied the folder, or dies
    if os.fork():
        return
    null = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):  # the parent reads the compiler's output to its end: let it
        os.dup2(null, fd)
    while os.path.isdir(folder):
        try:
            os.kill(parent, 0)
        except ProcessLookupError:
            shutil.rmtree(folder, ignore_errors=True)
            break
        time.sleep(0.2)
    os._exit(0)
signal.signal(signal.SIGTERM, lambda *a: end(False))
signal.signal(signal.SIGINT, lambda *a: end(False))
while True:
    try:
        status = child.wait(timeout=0.2)
    except subprocess.TimeoutExpired:
        if os.getppid() != parent:
            end(True)
        continue
    watch()
    sys.exit(status)
"""


def run_compiler(cmd: list[str], folder: Path) -> subprocess.CompletedProcess:
    """Run the compiler in ``folder``; on any interruption (Ctrl-C, SIGTERM) stop it, its
    own children included, before going on.

    Both signals are held while the compiler starts: one that arrived inside ``Popen``
    would leave a compiler nobody knows of running. The compiler runs under a keeper
    (:data:`_KEEPER`) that ends its whole process group, and ends it too if this process
    dies (SIGKILL included); its temporary files go to ``folder`` (``TMPDIR``), which the
    caller removes. (A pool worker's SIGTERM is turned into
    :class:`~oc_mod.errors.Terminated` for the whole build by :func:`build_guard`.)

    Parameters
    ----------
    cmd : list of str
        The compiler and its arguments (absolute paths: it runs in ``folder``).
    folder : pathlib.Path
        The build folder: the compiler's working directory and ``TMPDIR``.

    Returns
    -------
    subprocess.CompletedProcess
        The compiler's status and output.
    """
    import signal
    import sys

    held = {signal.SIGINT, signal.SIGTERM}
    env = {**os.environ, "TMPDIR": str(folder)}  # cc's temporaries with the build's files
    proc = None
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
        try:
            proc = subprocess.Popen([sys.executable, "-S", "-c", _KEEPER, *cmd], cwd=folder,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                    env=env, start_new_session=True,
                                    preexec_fn=_default_signals)
        finally:  # a signal held meanwhile is raised now, with the compiler known
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        out, err = proc.communicate()
    except BaseException:
        if proc is not None:
            with contextlib.suppress(OSError):
                proc.terminate()  # the keeper ends the compiler's group
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        raise
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)
