"""The ``oc-mod`` executable's entry point: the command line, with Ctrl-C during its
imports reported as Ctrl-C is everywhere else (one line, exit status 130)."""

from __future__ import annotations

import sys

__all__ = ["main"]


def main() -> int:
    """Run ``oc-mod`` (:func:`oc_mod.app.cli.main`).

    Returns
    -------
    int
        Its exit status; 130 when interrupted before it could start.
    """
    import signal

    def terminated(signum: int, frame: object) -> None:
        raise _TerminatedWhileLoading

    # SIGTERM while the imports run ended the process with status 143 and no line
    signal.signal(signal.SIGTERM, terminated)
    try:
        # imported here, inside the guard: Ctrl-C while CasADi and numpy load is not a traceback
        from oc_mod.app.cli import main as run
    except _TerminatedWhileLoading:
        print("oc-mod: terminated (SIGTERM)", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("oc-mod: interrupted", file=sys.stderr)
        return 130
    try:
        return run()  # it installs its own SIGTERM handler as it starts
    except _TerminatedWhileLoading:
        print("oc-mod: terminated (SIGTERM)", file=sys.stderr)
        return 143


class _TerminatedWhileLoading(BaseException):
    pass
