"""Where a result came from: the software, the commit, the compiler and the machine."""

from __future__ import annotations

import logging
import platform
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from oc_mod._version import __version__
from oc_mod.sim.backends.batch import STEP_COMPILERS
from oc_mod.sim.backends.compiled import CompilerNotFoundError, find_compiler

__all__ = ["StageTimer", "provenance"]


def _git_commit() -> str | None:
    """The commit of the checkout oc_mod runs from (``+dirty`` with local changes), or None."""
    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=10)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head.stdout.strip() + ("+dirty" if dirty else "")


def _compiler() -> str | None:

    try:
        cc = find_compiler(STEP_COMPILERS)  # the compiler of the step libraries
    except CompilerNotFoundError:
        return None
    try:
        out = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return cc
    first = (out.stdout or out.stderr).strip().splitlines()
    return f"{cc}: {first[0]}" if first else cc


def provenance() -> dict[str, Any]:
    """The software and machine a run used.

    Returns
    -------
    dict
        ``oc_mod`` (version), ``git_commit`` (None outside a checkout), ``python``,
        ``casadi``, ``numpy``, ``scipy``, ``control`` (versions), ``compiler`` (the C compiler
        the compiled backend uses and its ``--version`` line; None without one) and
        ``platform``.
    """
    import casadi
    import control
    import numpy
    import scipy

    return {"oc_mod": __version__, "git_commit": _git_commit(),
            "python": sys.version.split()[0], "casadi": casadi.CasadiMeta.version(),
            "numpy": numpy.__version__, "scipy": scipy.__version__,
            "control": control.__version__, "compiler": _compiler(),
            "platform": platform.platform(), "machine": platform.machine()}


@dataclass
class StageTimer:
    """Time named stages and report each as it starts and ends.

    Attributes
    ----------
    total : int
        How many stages there are (for ``[i/total]``).
    stream : file-like or None
        Where progress goes (None: silent).
    times : dict of str to float
        Each finished stage's wall time, s, in the order the stages started.
    numbers : dict of str to int
        Each started stage's number.
    """

    total: int
    stream: TextIO | None = None
    times: dict[str, float] = field(default_factory=dict)
    numbers: dict[str, int] = field(default_factory=dict)

    def _start(self, name: str) -> int:
        i = self.numbers[name] = len(self.numbers) + 1
        if self.stream is not None:
            print(f"[{i}/{self.total}] {name} ...", file=self.stream, flush=True)
        return i

    def _end(self, name: str, seconds: float) -> None:
        self.times[name] = seconds
        self.times = dict(sorted(self.times.items(), key=lambda kv: self.numbers[kv[0]]))
        if self.stream is not None:
            print(f"[{self.numbers[name]}/{self.total}] {name}: {seconds:.1f} s",
                  file=self.stream, flush=True)

    def background(self, name: str) -> None:
        """Report the start of a stage that runs elsewhere (another process) meanwhile.

        Parameters
        ----------
        name : str
            What the stage does; :meth:`finish` reports its end.
        """
        self._start(name)

    def finish(self, name: str, seconds: float) -> None:
        """Report the end of a :meth:`background` stage and record its time.

        Parameters
        ----------
        name : str
            The stage.
        seconds : float
            Its wall time, measured where it ran.
        """
        self._end(name, seconds)

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Run the body as the next stage.

        Parameters
        ----------
        name : str
            What the stage does.
        """
        i = self._start(name)
        handler = None
        if self.stream is not None:
            # the compiles that happen meanwhile (oc_mod.compile), so that no stage is silent
            handler = logging.StreamHandler(self.stream)
            handler.setFormatter(logging.Formatter(f"[{i}/{self.total}]   %(message)s"))
            log = logging.getLogger("oc_mod.compile")
            log.addHandler(handler)
            log.setLevel(logging.INFO)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            if handler is not None:
                logging.getLogger("oc_mod.compile").removeHandler(handler)
        self._end(name, time.perf_counter() - t0)
