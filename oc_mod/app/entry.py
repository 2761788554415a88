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
    try:
        # imported here, inside the guard: Ctrl-C while CasADi and numpy load is not a traceback
        from oc_mod.app.cli import main as run
    except KeyboardInterrupt:
        print("oc-mod: interrupted", file=sys.stderr)
        return 130
    return run()
