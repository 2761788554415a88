"""The one bracket-and-bisect search, for delay margins and gain limits alike.

A search is a generator: it yields each point to try and is sent whether the point
passed (and why not); it returns a :class:`Bracket`. Written as a generator, one
algorithm serves a probe called one run at a time and many searches advanced together in
lock-step batches.
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from dataclasses import dataclass
from typing import TypeVar

S = TypeVar("S")  # what a search is sent
R = TypeVar("R")  # what it returns

__all__ = ["Bracket", "bracket_bisect", "drive"]


@dataclass(frozen=True)
class Bracket:
    """Outcome of :func:`bracket_bisect`.

    Attributes
    ----------
    lo : float or None
        Largest passing point found (``None``: the first point failed).
    hi : float
        Smallest failing point found (``inf``: none up to the cap).
    evaluations : int
        Points tried.
    why : str
        Why ``hi`` failed.
    """

    lo: float | None
    hi: float
    evaluations: int
    why: str


def bracket_bisect(first: float, second: float, cap: float, *, grow: Callable[[float], float],
                   mid: Callable[[float, float], float],
                   converged: Callable[[float, float], bool]
                   ) -> Generator[float, tuple[bool, str], Bracket]:
    """Try ``first``, then ``second``, growing by ``grow`` up to ``cap`` until a point
    fails; then bisect by ``mid`` until ``converged(lo, hi)``.

    Parameters
    ----------
    first, second : float
        The first two points (``second`` is capped).
    cap : float
        Largest point tried.
    grow : callable
        Next bracketing point after a pass.
    mid : callable
        The bisection point of ``(lo, hi)``.
    converged : callable
        When the bracket is narrow enough (the bisection also stops when no
        floating-point number is left between the ends).

    Returns
    -------
    generator
        Sent ``(passed, why)`` for each yielded point; returns a :class:`Bracket`.
    """
    n = 1
    ok, why = yield first
    if not ok:
        return Bracket(None, first, n, why)
    lo, hi = first, min(second, cap)
    while True:
        ok, why_hi = yield hi
        n += 1
        if not ok:
            why = why_hi
            break
        lo = hi
        if hi >= cap:
            return Bracket(lo, float("inf"), n, "")
        hi = min(grow(hi), cap)
    while not converged(lo, hi):
        m = mid(lo, hi)
        if not lo < m < hi:  # the floating-point spacing: no point left between them
            break
        ok, why_m = yield m
        n += 1
        if ok:
            lo = m
        else:
            hi, why = m, why_m
    return Bracket(lo, hi, n, why)


def drive(search: Generator[float, S, R], probe: Callable[[float], S]) -> R:
    """Run ``search`` to its end with ``probe`` judging one point at a time.

    Parameters
    ----------
    search : generator
        From :func:`bracket_bisect` (sent ``(passed, why)``), or any search that yields
        points, is sent ``probe``'s answers and returns its result.
    probe : callable
        ``probe(point) -> (passed, why)`` for :func:`bracket_bisect`.

    Returns
    -------
    Bracket
        Or what ``search`` returns.
    """
    try:
        point = next(search)
        while True:
            point = search.send(probe(point))
    except StopIteration as stop:
        return stop.value
