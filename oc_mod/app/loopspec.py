"""``--loop SPEC``: a loop by name, or from a user's file.

* built-in names: ``gtm`` (default), ``scalar`` (with ``a``, ``b``, ``theta_star``,
  ``am``), ``two-state``, ``wing-rock``, ``rohrs`` (Rohrs' counterexample, the sinusoidal
  command; ``rohrs-step``: the constant one);
* ``FILE.py:NAME``: ``NAME`` in the Python file ``FILE.py``, an :class:`AdaptiveLoop` or a
  function of no arguments returning one.
"""

from __future__ import annotations

import contextlib
import math
import os
import pickle
import signal
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import cloudpickle

from oc_mod.errors import ECHO, OcModInputError, echo
from oc_mod.loops.loop import AdaptiveLoop
from oc_mod.memo import cached
from oc_mod.models import gtm_loop, rohrs_loop, scalar_loop, two_state_loop, wing_rock_loop

__all__ = ["BUILTIN_LOOPS", "LOOP_TIMEOUT", "default_loop", "load_law_class", "load_loop",
           "loop_timeout"]

#: The loops the command line knows by name.
BUILTIN_LOOPS: tuple[str, ...] = ("gtm", "scalar", "two-state", "wing-rock", "rohrs",
                                  "rohrs-step")
#: Seconds a loop file may take to load (``$OC_MOD_LOOP_TIMEOUT`` overrides it): the GTM
#: builds in about a second, so a file still running after a minute is stuck.
LOOP_TIMEOUT = 60.0


@cached
def default_loop() -> AdaptiveLoop:
    """The application's default loop: the damaged GTM of Section IV (one per process).

    The Python API takes its loop as an argument; the command line and the main job choose
    this one when none is named.

    Returns
    -------
    AdaptiveLoop
    """
    return gtm_loop()


def loop_timeout() -> float:
    """The time limit of loading a loop file, s (:data:`LOOP_TIMEOUT` or the environment's).

    Returns
    -------
    float

    Raises
    ------
    OcModInputError
        ``OC_MOD_LOOP_TIMEOUT`` is not a finite positive number of seconds.
    """
    text = os.environ.get("OC_MOD_LOOP_TIMEOUT")
    if text is None:
        return LOOP_TIMEOUT
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0 < value <= 86400):  # a day at most: a limit
        raise OcModInputError("OC_MOD_LOOP_TIMEOUT", f"must be a number of seconds in "
                              f"(0, 86400], got {text[:ECHO]!r}")
    return value


#: Run in a child process: the file, then NAME (called if it is a function), and the loop
#: pickled by value to the file argv[3]; the file's prints go to stderr, and whatever it
#: raises or however it exits is reported, never the parent's own outcome.
_CHILD = r"""
import os, sys, runpy, pickle
path, name, out, want = sys.argv[1:5]
os.dup2(2, 1)
sys.stdout = sys.stderr
def done(kind, value):
    with open(out, "wb") as fh:
        pickle.dump((kind, value), fh)
try:
    import cloudpickle
    from oc_mod.loops.loop import AdaptiveLoop
    ns = runpy.run_path(path, run_name="oc_mod_user_" + os.path.basename(path)[:-3])
    if name not in ns:
        done("error", f"defines no {name!r}")
    elif want == "law":
        from oc_mod.laws import Law
        obj = ns[name]
        if isinstance(obj, type) and issubclass(obj, Law):
            done("law", cloudpickle.dumps(obj))
        else:
            done("error", f"{name} is not a subclass of oc_mod.Law")
    else:
        obj = ns[name]
        called = not isinstance(obj, AdaptiveLoop) and callable(obj)
        try:
            obj = obj() if called else obj
        except BaseException as exc:
            done("error", f"{name}() failed ({type(exc).__name__}: {exc})"[:400])
            raise SystemExit(0)
        if isinstance(obj, AdaptiveLoop):
            done("loop", cloudpickle.dumps(obj))
        else:
            done("error", f"{name} is a {type(obj).__name__}, not an AdaptiveLoop (or a "
                 "function returning one)")
except SystemExit as exc:
    if not os.path.exists(out):
        done("error", f"called sys.exit({exc.code!r}) while loading")
except BaseException as exc:
    if not os.path.exists(out):
        done("error", f"failed to run ({type(exc).__name__}: {exc})"[:400])
"""


def load_law_class(spec: str) -> type:
    """The law class ``NAME`` of the file ``FILE.py`` (``--law FILE.py:NAME``), loaded as a
    loop file is (a child process, the same time limit).

    Parameters
    ----------
    spec : str
        ``FILE.py:NAME``.

    Returns
    -------
    type
        A subclass of :class:`oc_mod.Law`.
    """
    path_text, name = spec.rsplit(":", 1)
    path = Path(path_text)
    if not path.is_file():
        raise OcModInputError("law", f"{echo(str(path))} is not a file")
    return _load_in_child(path.resolve(), name, loop_timeout(), shown=path,  # type: ignore[return-value]
                          want="law")


def _load_in_child(path: Path, name: str, limit: float, *, shown: Path,
                   want: str = "loop") -> object:
    """The loop of ``path:name``, built in a child process within ``limit`` seconds.

    The file cannot change this process: its working directory, its signals, its
    ``sys.exit``, ``os._exit`` or what it prints (to stderr, never into a ``--json``
    result); the limit holds whatever the file does, the child killed with its group.
    """
    with tempfile.TemporaryDirectory(prefix="oc_mod_loop_") as tmp:
        out = Path(tmp) / "loop.pickle"
        proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(path), name, str(out),
                                 want],
                                stdin=subprocess.DEVNULL, stdout=sys.stderr.fileno()
                                if _has_fileno(sys.stderr) else None,
                                start_new_session=True)
        try:
            code = proc.wait(timeout=limit)
        except subprocess.TimeoutExpired:
            code = None
        except BaseException:  # Ctrl-C, SIGTERM: the file's process goes with this one
            _kill_group(proc)
            raise
        if code is None:
            _kill_group(proc)
            raise OcModInputError("loop", f"{shown} did not finish loading within {limit:g} s "
                                  "(OC_MOD_LOOP_TIMEOUT sets the limit)")
        if not out.exists():
            raise OcModInputError("loop", f"{shown} ended the process while loading (exit "
                                  f"status {code}: os._exit or a signal), before any loop")
        kind, value = pickle.loads(out.read_bytes())
    if kind == "error":
        raise OcModInputError("loop", f"{shown}: {value}" if not str(value).startswith(
            ("failed", "called")) else f"{shown} {value}")
    try:
        return cloudpickle.loads(value)
    except Exception as exc:
        raise OcModInputError("loop", f"{shown}:{name} could not be brought back from the "
                              f"process that built it ({_short(exc)})") from None


def _has_fileno(stream: object) -> bool:
    try:
        return isinstance(stream.fileno(), int)  # type: ignore[attr-defined]
    except (AttributeError, OSError, ValueError):
        return False


def _kill_group(proc: subprocess.Popen) -> None:
    with contextlib.suppress(OSError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(Exception):
        proc.wait(timeout=5)


def _short(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}"
    return text if len(text) <= 4 * ECHO else text[:4 * ECHO] + "..."


def load_loop(spec: str | None, *, a: float | None = None, b: float | None = None,
              theta_star: float | None = None, am: float | None = None) -> AdaptiveLoop:
    """The loop named by ``spec``.

    Parameters
    ----------
    spec : str or None
        A name of :data:`BUILTIN_LOOPS` or ``FILE.py:NAME`` (``None``: ``gtm``).
    a, b, theta_star, am : float, optional
        The scalar plant's parameters (only with ``spec="scalar"``).

    Returns
    -------
    AdaptiveLoop
    """

    spec = "gtm" if spec is None else spec
    scalar_args = {"a": a, "b": b, "theta_star": theta_star, "am": am}
    given = [k for k, v in scalar_args.items() if v is not None]
    if given and spec != "scalar":
        raise OcModInputError(given[0].replace("_", "-"), f"applies to --loop scalar only, not "
                              f"{spec!r}")
    if spec == "gtm":
        return default_loop()
    if spec == "scalar":
        given_args: dict[str, Any] = {k: v for k, v in scalar_args.items() if v is not None}
        return scalar_loop(**given_args)
    if spec == "two-state":
        return two_state_loop()
    if spec == "wing-rock":
        return wing_rock_loop()
    if spec in ("rohrs", "rohrs-step"):
        return rohrs_loop("sine" if spec == "rohrs" else "step")
    if ":" not in spec:
        raise OcModInputError("loop", f"must be one of {', '.join(BUILTIN_LOOPS)} or "
                              f"FILE.py:NAME, got {echo(spec)}")
    path_text, name = spec.rsplit(":", 1)
    path = Path(path_text)
    if not path.is_file():
        raise OcModInputError("loop", f"{echo(str(path))} is not a file")
    obj = _load_in_child(path.resolve(), name, loop_timeout(), shown=path)
    if not isinstance(obj, AdaptiveLoop):
        raise OcModInputError("loop", f"{path}:{name} is a {type(obj).__name__}, not an "
                              "AdaptiveLoop (or a function returning one)")
    return obj
