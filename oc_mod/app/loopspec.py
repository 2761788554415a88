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
import runpy
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from oc_mod.errors import ECHO, OcModInputError
from oc_mod.loops.loop import AdaptiveLoop
from oc_mod.memo import cached
from oc_mod.models import gtm_loop, rohrs_loop, scalar_loop, two_state_loop, wing_rock_loop

__all__ = ["BUILTIN_LOOPS", "LOOP_TIMEOUT", "default_loop", "load_loop", "loop_timeout"]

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
    if not (math.isfinite(value) and value > 0):
        raise OcModInputError("OC_MOD_LOOP_TIMEOUT", f"must be a finite positive number of "
                              f"seconds, got {text[:ECHO]!r}")
    return value


class _TooLongError(Exception):
    pass


@contextlib.contextmanager
def _time_limit(seconds: float) -> Iterator[None]:
    """Raise :class:`_TooLongError` in the code run inside after ``seconds`` (main thread only:
    elsewhere there is no timer signal to raise it, and no limit)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def expire(signum: int, frame: object) -> None:
        raise _TooLongError()

    old = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, old)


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
                              f"FILE.py:NAME, got {spec!r}")
    path_text, name = spec.rsplit(":", 1)
    path = Path(path_text)
    if not path.is_file():
        raise OcModInputError("loop", f"{path} is not a file")
    limit = loop_timeout()
    try:
        with _time_limit(limit):
            namespace = runpy.run_path(str(path), run_name=f"oc_mod_user_{path.stem}")
            if name not in namespace:
                raise OcModInputError("loop", f"{path} defines no {name!r}")
            obj = namespace[name]
            if not isinstance(obj, AdaptiveLoop) and callable(obj):
                try:
                    obj = obj()
                except (OcModInputError, _TooLongError, SystemExit):
                    raise
                except Exception as exc:
                    raise OcModInputError("loop", f"{path}:{name}() failed ({_short(exc)})"
                                          ) from None
    except OcModInputError:
        raise
    except _TooLongError:
        raise OcModInputError("loop", f"{path} did not finish loading within {limit:g} s "
                              "(OC_MOD_LOOP_TIMEOUT sets the limit)") from None
    except SystemExit as exc:  # a file that exits must not end the command with status 0
        raise OcModInputError("loop", f"{path} called sys.exit({exc.code!r}) while loading"
                              ) from None
    except Exception as exc:
        raise OcModInputError("loop", f"{path} failed to run ({_short(exc)})") from None
    if not isinstance(obj, AdaptiveLoop):
        raise OcModInputError("loop", f"{path}:{name} is a {type(obj).__name__}, not an "
                              "AdaptiveLoop (or a function returning one)")
    return obj
