"""Budgets checked before any work: a run's memory, a grid's size.

A request beyond a budget is refused with an :class:`~oc_mod.errors.OcModInputError`
naming the parameter (exit status 2 on the command line), before anything is built.

* **Memory of one run**, estimated from the arguments: the recording, ``8 (n_y +
  n_record)`` bytes per step three times over (CasADi's output, numpy's copy, the result's
  arrays), and :data:`BYTES_PER_STEP` of CasADi's work per step (the horizon is two nested
  folds of about ``sqrt(n)`` steps, so its graph stays small). The budget is
  ``$OC_MOD_MEMORY_BUDGET`` (bytes, or with a ``K``/``M``/``G`` suffix), by default half the
  machine's memory.
* **Values of one grid** (``--gamma 1,2,...,1e12``): at most :data:`MAX_GRID`; **runs of a
  sweep**: at most :data:`MAX_RUNS`.
"""

from __future__ import annotations

import math
import os

from oc_mod.errors import OcModInputError

__all__ = ["BYTES_PER_STEP", "MAX_GRID", "MAX_RUNS", "SYMBOLIC_SECONDS_PER_N6",
           "check_grid_size", "check_run_memory", "memory_budget", "run_memory", "time_budget"]

#: CasADi's work per step beyond the recording (a margin; the graph itself is O(sqrt(n))).
BYTES_PER_STEP = 256
#: Values in one grid parameter.
MAX_GRID = 10_000
#: Runs in one sweep.
MAX_RUNS = 100_000


def _physical_memory() -> int:
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 8 << 30


def memory_budget() -> int:
    """The memory one run may use, bytes (``$OC_MOD_MEMORY_BUDGET`` or half the RAM).

    Returns
    -------
    int
    """
    text = os.environ.get("OC_MOD_MEMORY_BUDGET", "").strip()
    if not text:
        return _physical_memory() // 2
    scale = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30}.get(text[-1].upper(), 1)
    try:
        value = float(text[:-1] if scale > 1 else text) * scale
    except ValueError:
        raise OcModInputError("OC_MOD_MEMORY_BUDGET", f"must be bytes, optionally with K, M "
                              f"or G, got {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise OcModInputError("OC_MOD_MEMORY_BUDGET", f"must be a finite positive size (e.g. "
                              f"8G), got {text[:40]!r}")
    return int(value)


def run_memory(n_steps: int, n_y: int, n_record: int, delay_steps: int = 0) -> int:
    """Estimated bytes of one simulation (see the module text).

    Parameters
    ----------
    n_steps : int
        Steps of the horizon.
    n_y, n_record : int
        Closed-loop states and recorded signals.
    delay_steps : int, optional
        Samples of the delay buffer.

    Returns
    -------
    int
    """
    return int(n_steps * (BYTES_PER_STEP + 3 * 8 * (n_y + n_record)) + 8 * delay_steps * n_y)


def check_run_memory(n_steps: int, n_y: int, n_record: int, *, tf: float, dt: float,
                     delay_steps: int = 0) -> None:
    """Refuse a run whose estimated memory exceeds :func:`memory_budget`.

    Parameters
    ----------
    n_steps, n_y, n_record, delay_steps : int
        See :func:`run_memory`.
    tf, dt : float
        The horizon and step, for the message.

    Raises
    ------
    OcModInputError
        Naming ``tf``, or ``dt`` when the step is what makes it large, or ``delay`` when the
        delay buffer is.
    """
    need, have = run_memory(n_steps, n_y, n_record, delay_steps), memory_budget()
    if need > have:
        name = "dt" if dt < 1e-5 else "tf"
        if 2 * run_memory(0, n_y, 0, delay_steps) > need:
            name = "delay"
        # the remedy names only what is to blame (a margin's tf is its scenario's, no option)
        remedy = {"dt": "lengthen dt", "tf": "shorten the horizon (tf, or a margin "
                  "scenario's, Robustness(tf=...)) or lengthen dt",
                  "delay": "shorten the delay or lengthen dt"}[name]
        raise OcModInputError(name, f"tf = {tf:g} s at dt = {dt:g} s is {n_steps:.3g} steps, "
                              f"about {need / 2**30:.3g} GiB against a budget of "
                              f"{have / 2**30:.3g} GiB (OC_MOD_MEMORY_BUDGET): {remedy}")


def check_grid_size(n: int, name: str, limit: int = MAX_GRID, *, what: str = "values"
                    ) -> None:
    """Refuse a grid of more than ``limit`` values (or runs).

    Parameters
    ----------
    n : int
        Its size.
    name : str
        The parameter.
    limit : int, optional
        The cap.
    what : str, optional
        What is counted, for the message.

    Raises
    ------
    OcModInputError
    """
    if n > limit:
        raise OcModInputError(name, f"{n:.4g} {what}, more than the {limit} one sweep may "
                              "have: split it")


#: Bytes the symbolic steady state of eq. (23) takes, per n^6 (n error states): its
#: expressions grow as n^6; measured 0.58, 1.41, 3.07 and 11.6 GB at n = 12, 14, 16, 20.
SYMBOLIC_BYTES_PER_N6 = 200


#: Seconds the symbolic steady state of eq. (23) takes, per n^6: it grows as its
#: expressions do; measured 1.5, 5.0 and 7.9 s at n = 10, 12, 13 (2-core EPYC), doubled for
#: a slower or busier machine.
SYMBOLIC_SECONDS_PER_N6 = 3.3e-6


def time_budget() -> float:
    """The seconds a derivation may take, ``$OC_MOD_TIME_BUDGET`` or 120.

    Returns
    -------
    float
    """
    text = os.environ.get("OC_MOD_TIME_BUDGET", "").strip()
    if not text:
        return 120.0
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise OcModInputError("OC_MOD_TIME_BUDGET", f"must be a finite positive number of "
                              f"seconds, got {text[:40]!r}")
    return value


def check_symbolic_size(n: int, parameter: str = "Am") -> None:
    """Refuse a reference model whose symbolic ``P`` (eq. 23) would exceed the budget.

    Parameters
    ----------
    n : int
        Error states.
    parameter : str, optional
        The input to name.

    Raises
    ------
    OcModInputError
        When ``200 n^6`` bytes exceed :func:`memory_budget`, or the estimated seconds
        (:data:`SYMBOLIC_SECONDS_PER_N6`) :func:`time_budget`.
    """
    need, have = SYMBOLIC_BYTES_PER_N6 * float(n) ** 6, memory_budget()
    if need > have:
        largest = int((have / SYMBOLIC_BYTES_PER_N6) ** (1 / 6))
        raise OcModInputError(parameter, f"has {n} states: the symbolic steady state P of eq. "
                              f"(23) would take about {need / 2**30:.3g} GiB against a budget "
                              f"of {have / 2**30:.3g} GiB (OC_MOD_MEMORY_BUDGET); at most "
                              f"{largest} states fit")
    secs, limit = SYMBOLIC_SECONDS_PER_N6 * float(n) ** 6, time_budget()
    if secs > limit:  # a size that fits in memory can still take hours
        largest = int((limit / SYMBOLIC_SECONDS_PER_N6) ** (1 / 6))
        raise OcModInputError(parameter, f"has {n} states: the symbolic steady state P of eq. "
                              f"(23) would take about {secs:.3g} s against a budget of "
                              f"{limit:g} s (OC_MOD_TIME_BUDGET); at most {largest} states fit")


#: Bytes of building a loop's Functions, per ``m^2 p`` (``m`` basis functions, ``p``
#: inputs): the exact weight step's ``Phi Phi'`` terms make it quadratic in ``m``; measured
#: on a one-state OCM loop, 85 and 183 MB in all at m = 200 and 400 (55 MB at m = 50).
BUILD_BYTES_PER_M2P = 900


def check_build_size(m: int, p: int, parameter: str = "basis") -> None:
    """Refuse a loop whose Functions would take more than the budget to build.

    Parameters
    ----------
    m, p : int
        Basis functions and inputs.
    parameter : str, optional
        The input to name.

    Raises
    ------
    OcModInputError
        When ``900 m^2 p`` bytes exceed :func:`memory_budget`.
    """
    need, have = BUILD_BYTES_PER_M2P * float(m) ** 2 * p, memory_budget()
    if need > have:
        raise OcModInputError(parameter, f"has {m} functions ({p} inputs): building the loop "
                              f"would take about {need / 2**30:.3g} GiB against a budget of "
                              f"{have / 2**30:.3g} GiB (OC_MOD_MEMORY_BUDGET)")
