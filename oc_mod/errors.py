"""Exceptions raised by oc_mod.

Every error caused by user input is an :class:`OcModInputError` whose message names the
offending parameter, so that the command line can print it as one readable line (exit
status 2); what the environment cannot do is an :class:`OcModEnvironmentError` (status 3).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

__all__ = ["ECHO", "OcModEnvironmentError", "OcModInputError", "Terminated", "echo",
           "exit_with_parent", "kept_interrupts", "raise_on_sigterm"]


class _NamedError(Exception):
    """An error about one named parameter, picklable (a sweep's worker raises it to the
    caller)."""

    def __init__(self, parameter: str, problem: str) -> None:
        self.parameter = parameter
        self.problem = problem
        super().__init__(f"{parameter}: {problem}")

    def __reduce__(self) -> tuple[type, tuple[str, ...]]:
        return (type(self), (self.parameter, self.problem))


class OcModInputError(_NamedError, ValueError):
    """Invalid user input: the message names the parameter and what is wrong with it.

    Parameters
    ----------
    parameter : str
        Name of the offending parameter, as the user spells it (``"Am"``, ``"nu"``...).
    problem : str
        What is wrong, in a short sentence fragment.

    Examples
    --------
    >>> import oc_mod
    >>> try:
    ...     oc_mod.simulate(oc_mod.scalar_loop(), oc_mod.MRAC(10.0), tf=-1.0)
    ... except oc_mod.OcModInputError as err:
    ...     print(err.parameter)
    tf
    """


class OcModEnvironmentError(_NamedError, RuntimeError):
    """The environment cannot do what was asked: a missing or failing compiler, an output
    that cannot be written. The command line exits with status 3 for it.

    Parameters
    ----------
    parameter : str
        What it concerns, as the user spells it (``"out"``, ``"C compiler"``...).
    problem : str
        What is wrong.

    Examples
    --------
    >>> import oc_mod
    >>> err = oc_mod.OcModEnvironmentError("out", "no C compiler")
    >>> err.parameter, isinstance(err, RuntimeError)
    ('out', True)
    """


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the process is (:func:`raise_on_sigterm`): a ``KeyboardInterrupt``
    so that every cleanup Ctrl-C runs (partial outputs removed, compilers stopped) runs for
    it too. The command line exits with status 143 for it."""


def raise_on_sigterm() -> None:
    """Turn SIGTERM into :class:`Terminated` in this process (the main thread's).

    A handler's exception that lands inside a finalizer (a ``__del__`` or a weakref
    callback run by the garbage collector) is printed as "Exception ignored" and lost: the
    command went on as if nothing had been sent. Such an interruption (Ctrl-C too) is
    caught by ``sys.unraisablehook`` and raised again a moment later, outside the
    finalizer, by a one-shot timer signal.
    """
    import signal
    import sys

    lost: list[type[BaseException]] = []

    def handler(signum: int, frame: object) -> None:
        raise Terminated()

    def again(signum: int, frame: object) -> None:
        if lost:
            raise lost.pop()()

    previous = sys.unraisablehook

    def unraisable(u: Any) -> None:
        if u.exc_type is not None and issubclass(u.exc_type, KeyboardInterrupt):
            lost.append(u.exc_type)
            signal.setitimer(signal.ITIMER_REAL, 0.01)  # raised again, outside the finalizer
            return
        previous(u)

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGALRM, again)
    sys.unraisablehook = unraisable


def exit_with_parent(poll: float = 0.25) -> None:
    """End this helper process when the process that started it dies (SIGKILL included).

    A daemon thread watches the parent's pid; once the process is re-parented it sends
    itself SIGTERM (its handlers clean up: a compile's keeper ends the compiler) and exits
    2 s later at the latest.

    Parameters
    ----------
    poll : float, optional
        Seconds between looks.
    """
    import os
    import signal
    import threading
    import time

    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(2.0)
        os._exit(143)

    threading.Thread(target=watch, name="oc-mod-parent-watch", daemon=True).start()


@contextlib.contextmanager
def kept_interrupts() -> Iterator[None]:
    """Ctrl-C and SIGTERM kept through a CasADi solver call (CVODES).

    CasADi runs a signal's Python handler inside its solver's callbacks and turns what the
    handler raises into a ``RuntimeError`` of its own (CVODES: ``CV_RHSFUNC_FAIL``), which
    a caller takes for a failed solve, and the command goes on. In this block each signal
    whose handler is Python's is recorded as it arrives; if one did, leaving the block
    (normally or by an exception) raises the interruption itself: ``KeyboardInterrupt``
    for Ctrl-C, :class:`Terminated` for SIGTERM. Off the main thread (where no handler
    runs) the block changes nothing.

    Yields
    ------
    None
    """
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    saved = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        old = signal.getsignal(sig)
        if callable(old):  # ignored or default: nothing for CasADi to swallow
            def handler(signum: int, frame: object, old: object = old) -> None:
                got.append(signum)
                old(signum, frame)  # type: ignore[operator]

            saved[sig] = old
            signal.signal(sig, handler)

    def interruption() -> BaseException:
        return Terminated() if got[0] == signal.SIGTERM else KeyboardInterrupt()

    try:
        yield
    except KeyboardInterrupt:
        raise  # the handler's own exception reached us: nothing was swallowed
    except BaseException:
        if got:
            raise interruption() from None
        raise
    finally:
        for sig, old in saved.items():
            signal.signal(sig, old)
    if got:
        raise interruption()


#: Longest stretch of a bad value echoed back in a message.
ECHO = 60


def echo(text: str) -> str:
    """``text`` quoted for a message, cut to :data:`ECHO` characters (a 100 000-character
    value is not printed whole).

    Parameters
    ----------
    text : str
        What the user gave.

    Returns
    -------
    str
    """
    return repr(text) if len(text) <= ECHO else f"{text[:ECHO]!r}... ({len(text)} characters)"
