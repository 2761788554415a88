"""The one in-process memo: what the toolkit builds once and reuses, in one bounded store.

Two kinds of entry share it:

* **per loop**, keyed by the loop's digest (:meth:`oc_mod.AdaptiveLoop.digest`, a hash of
  what the loop builds, never ``id()``): its closed-loop Functions for each law, its step
  Functions with their virtual-machine folds and loaded step libraries. Two loops with one
  digest build the same Functions, so they share them. At most :data:`MAX_LOOPS` loops are kept
  (least recently used first out).
* **per call** of a :func:`cached` function (the symbolic derivations, keyed by their
  sizes or their law's key; analyses keyed by their loop, as equal loops compare, and
  arguments; a law class loaded from a file; a generated controller's measured stack).
  At most :data:`MAX_ENTRIES` are kept.

On disk there is one more cache, of compiled libraries, verified before every load
(:func:`oc_mod.sim.backends.compiled.cached_library`). Beside them, a loop and its parts
compute a few of their own expressions once, and a margin's probe its command, as
attributes (``functools.cached_property``) that live and die with the object: what the
loop's digest does not cover (its scenario) is never looked up by it. Nothing else is
memoised.
"""

from __future__ import annotations

import functools
import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import Any, Protocol, TypeVar

__all__ = ["MAX_ENTRIES", "MAX_LOOPS", "Digested", "cached", "clear", "loop_memo", "stats"]

#: Loops whose built Functions are kept.
MAX_LOOPS = 16
#: Results of :func:`cached` calls kept.
MAX_ENTRIES = 2048

_LOOPS: OrderedDict[str, dict] = OrderedDict()
_CALLS: OrderedDict[tuple, Any] = OrderedDict()
_LOCK = threading.RLock()  # the batch runs' worker threads read the memo too

F = TypeVar("F", bound=Callable[..., Any])


class Digested(Protocol):
    """What the memo keys a loop by (an :class:`oc_mod.AdaptiveLoop`)."""

    def digest(self) -> str:
        """A hash of what the loop builds."""
        ...


def loop_memo(loop: Digested) -> dict:
    """The memo of ``loop``'s built Functions (one dict per digest).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.

    Returns
    -------
    dict
    """
    key = loop.digest()
    with _LOCK:
        memo = _LOOPS.get(key)
        if memo is None:
            memo = _LOOPS[key] = {}
            while len(_LOOPS) > MAX_LOOPS:
                _LOOPS.popitem(last=False)
        else:
            _LOOPS.move_to_end(key)
        return memo


def cached(fn: F) -> F:
    """Memoise ``fn`` in the one store, keyed by its arguments' values.

    A loop argument is keyed by the whole loop (its hash is its digest; equal loops also
    share command, initial states, delay, horizon and step, which an analysis may read).

    Parameters
    ----------
    fn : callable
        A function of hashable arguments whose result depends on them only.

    Returns
    -------
    callable
        ``fn`` memoised, with ``cache_clear()``.
    """
    name = f"{fn.__module__}.{fn.__qualname__}"

    @functools.wraps(fn)
    def wrapper(*args: object, **kwargs: object) -> object:
        key = (name, args, tuple(sorted(kwargs.items())))
        with _LOCK:
            if key in _CALLS:
                _CALLS.move_to_end(key)
                return _CALLS[key]
        value = fn(*args, **kwargs)
        with _LOCK:
            _CALLS[key] = value
            while len(_CALLS) > MAX_ENTRIES:
                _CALLS.popitem(last=False)
        return value

    def cache_clear() -> None:
        with _LOCK:
            for k in [k for k in _CALLS if k[0] == name]:
                del _CALLS[k]

    wrapper.cache_clear = cache_clear  # type: ignore[attr-defined]
    return wrapper  # type: ignore[return-value]


def clear() -> None:
    """Forget everything memoised in this process (the disk cache stays)."""
    with _LOCK:
        _LOOPS.clear()
        _CALLS.clear()


def stats() -> dict[str, int]:
    """How much is memoised: loops and call results.

    Returns
    -------
    dict
        ``loops`` and ``calls``.
    """
    with _LOCK:
        return {"loops": len(_LOOPS), "calls": len(_CALLS)}
