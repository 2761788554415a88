"""One run plan: a loop, its laws, ``Numerics``, horizon and delays resolved and checked in
one place (:func:`plan_runs`), which :func:`oc_mod.simulate` and
:func:`oc_mod.simulate_batch` both take; and the one rule of the default backend
(:func:`default_backend`), which the analyses read too.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.laws import Law, as_law
from oc_mod.loops.loop import AdaptiveLoop
from oc_mod.numerics import Backend, Numerics, as_numerics
from oc_mod.sim.build import n_steps_of
from oc_mod.validation import check_positive

__all__ = ["RunPlan", "check_loop", "default_backend", "per_run", "plan_runs"]


def default_backend(batch: bool) -> Backend:
    """Where runs go when the numerics do not say: the virtual machine for a single run (a
    C build costs more than the run it would serve), ``"auto"`` for a batch and every
    analysis (compiled C, one library for every gain and delay, where a compiler is
    present).

    Parameters
    ----------
    batch : bool
        Whether the tool makes many runs of one loop (a batch, a margin, a gain limit, a
        theorem grid).

    Returns
    -------
    {"vm", "auto"}

    Examples
    --------
    >>> default_backend(batch=False), default_backend(batch=True)
    ('vm', 'auto')
    """
    return "auto" if batch else "vm"


def check_loop(loop: AdaptiveLoop) -> AdaptiveLoop:
    """``loop``, or a clear error when it is not a loop.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.

    Returns
    -------
    AdaptiveLoop

    Raises
    ------
    OcModInputError
        ``loop`` is missing or not an :class:`~oc_mod.loops.loop.AdaptiveLoop`.
    """
    if loop is None:
        raise OcModInputError("loop", "is missing: give an AdaptiveLoop (oc_mod.gtm_loop() is "
                              "the paper's damaged GTM)")
    if not isinstance(loop, AdaptiveLoop):
        hint = " (the law comes second: simulate(loop, law))" if isinstance(
            loop, Law) else ""
        raise OcModInputError("loop", f"must be an AdaptiveLoop, got {type(loop).__name__}"
                              + hint)
    return loop


def per_run(name: str, value: object, n_runs: int, size: int | None) -> list[object]:
    """``value`` shared by every run, or one per run (a sequence of ``n_runs``).

    Parameters
    ----------
    name : str
        The parameter, for the error.
    value : object
        A value (a scalar, or a vector of ``size``) or one per run.
    n_runs : int
        Runs.
    size : int or None
        A shared value's length (None: a scalar).

    Returns
    -------
    list
    """
    if value is None:
        return [None] * n_runs
    arr = np.asarray(value, dtype=float)
    shared_ndim = 0 if size is None else 1
    if arr.ndim == shared_ndim:
        return [value] * n_runs
    if arr.shape[0] != n_runs:
        raise OcModInputError(name, f"give one value for every run or one per run ({n_runs}), "
                              f"got {arr.shape[0]}")
    return list(arr)


@dataclass(frozen=True)
class RunPlan:
    """Runs of one loop, resolved and checked (:func:`plan_runs`).

    Attributes
    ----------
    loop : AdaptiveLoop
        The loop.
    laws : tuple of Law
        One per run.
    delays : tuple of float
        Each run's input delay, s (``>= 0``, below ``tf``).
    tf, dt : float
        Horizon and step, s (``dt`` divides ``tf``).
    n_steps : int
        Steps of each run.
    numerics : Numerics
        The settings, ``dt`` and the backend resolved.
    """

    loop: AdaptiveLoop
    laws: tuple[Law, ...]
    delays: tuple[float, ...]
    tf: float
    dt: float
    n_steps: int
    numerics: Numerics

    @property
    def method(self) -> str:
        """The plant's Runge-Kutta method."""
        return self.numerics.method

    @property
    def weight_step(self) -> str:
        """How the weights are stepped."""
        return self.numerics.weight_step

    @property
    def backend(self) -> Backend:
        """Where the runs go (``vm``, ``compiled`` or ``auto``), as :func:`plan_runs` set it."""
        assert self.numerics.backend is not None  # plan_runs always sets it
        return self.numerics.backend


def plan_runs(loop: AdaptiveLoop, laws: Sequence[Law | None], *, tf: float | None = None,
              delay: float | Sequence[float] | None = None,
              numerics: Numerics | None = None, batch: bool = False) -> RunPlan:
    """Resolve and check runs of ``loop``: the one place a run's settings are read.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    laws : sequence of Law or None
        One law per run (None: the baseline); at least one.
    tf : float, optional
        Horizon, s (the loop's by default).
    delay : float or sequence of float, optional
        Input delay, s, shared or one per run (the loop's by default).
    numerics : Numerics, optional
        Step (the loop's by default), method, weight step and backend
        (:func:`default_backend` where unset).
    batch : bool, optional
        Whether the runs are a batch (the default backend's rule).

    Returns
    -------
    RunPlan

    Raises
    ------
    OcModInputError
        No run, a non-positive horizon, a negative delay or one not shorter than the
        horizon, a step that does not divide it.
    """
    loop = check_loop(loop)
    runs = tuple(as_law(law) for law in laws)
    if not runs:
        raise OcModInputError("laws", "give at least one run")
    nm = as_numerics(numerics)
    tf = check_positive("tf", loop.tf if tf is None else tf)
    dt = nm.step(loop.dt)
    given = loop.delay if delay is None else delay
    if np.ndim(given) == 0:  # one delay for every run: named as given
        delays = (check_positive("delay", given, allow_zero=True),) * len(runs)
    else:
        delays = tuple(check_positive(f"delay[{i}]", d, allow_zero=True)
                       for i, d in enumerate(per_run("delay", given, len(runs), None)))
    if max(delays) >= tf:
        raise OcModInputError("delay", f"{max(delays):g} s is not shorter than the horizon tf = "
                              f"{tf:g} s: no control would reach the plant")
    n_steps = n_steps_of(tf, dt)  # a horizon dt does not divide is refused before any build
    nm = nm.with_(dt=dt, backend=nm.backend_or(default_backend(batch)))
    return RunPlan(loop=loop, laws=runs, delays=delays, tf=float(tf), dt=float(dt),
                   n_steps=n_steps, numerics=nm)
