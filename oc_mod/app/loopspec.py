"""``--loop SPEC``: a loop by name, or from a user's file.

* built-in names: ``gtm`` (default), ``scalar`` (with ``a``, ``b``, ``theta_star``,
  ``am``), ``two-state``, ``wing-rock``;
* ``FILE.py:NAME``: ``NAME`` in the Python file ``FILE.py``, an :class:`AdaptiveLoop` or a
  function of no arguments returning one.
"""

from __future__ import annotations

import runpy
from pathlib import Path

from oc_mod.errors import OcModInputError
from oc_mod.loops.loop import AdaptiveLoop
from oc_mod.models import gtm_loop, scalar_loop, two_state_loop, wing_rock_loop

__all__ = ["BUILTIN_LOOPS", "load_loop"]

#: The loops the command line knows by name.
BUILTIN_LOOPS: tuple[str, ...] = ("gtm", "scalar", "two-state", "wing-rock")


def load_loop(spec: str | None, *, a: float | None = None, b: float | None = None,
              theta_star: float | None = None, am: float | None = None) -> object:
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
        return gtm_loop()
    if spec == "scalar":
        return scalar_loop(**{k: v for k, v in scalar_args.items() if v is not None})
    if spec == "two-state":
        return two_state_loop()
    if spec == "wing-rock":
        return wing_rock_loop()
    if ":" not in spec:
        raise OcModInputError("loop", f"must be one of {', '.join(BUILTIN_LOOPS)} or "
                              f"FILE.py:NAME, got {spec!r}")
    path_text, name = spec.rsplit(":", 1)
    path = Path(path_text)
    if not path.is_file():
        raise OcModInputError("loop", f"{path} is not a file")
    try:
        namespace = runpy.run_path(str(path), run_name=f"oc_mod_user_{path.stem}")
    except OcModInputError:
        raise
    except Exception as exc:
        raise OcModInputError("loop", f"{path} failed to run ({type(exc).__name__}: {exc})"
                              ) from None
    if name not in namespace:
        raise OcModInputError("loop", f"{path} defines no {name!r}")
    obj = namespace[name]
    if not isinstance(obj, AdaptiveLoop) and callable(obj):
        try:
            obj = obj()
        except OcModInputError:
            raise
        except Exception as exc:
            raise OcModInputError("loop", f"{path}:{name}() failed ({type(exc).__name__}: "
                                  f"{exc})") from None
    if not isinstance(obj, AdaptiveLoop):
        raise OcModInputError("loop", f"{path}:{name} is a {type(obj).__name__}, not an "
                              "AdaptiveLoop (or a function returning one)")
    return obj
