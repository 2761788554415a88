"""One run's settings on a loop's one step: the simulation's build.

* :func:`loop_stepper` - the loop's one step (:mod:`oc_mod.sim.integrate`), built once per
  loop, law, method and weight step; the step, delay, gains and horizon are its run-time
  inputs.
* :func:`build_loop` - one run's settings on that step.
* :func:`n_steps_of` - a horizon as a whole number of steps.
"""

from __future__ import annotations

import math
from functools import partial
from typing import TYPE_CHECKING

from oc_mod.errors import OcModInputError
from oc_mod.laws import Law, as_law
from oc_mod.limits import check_run_memory
from oc_mod.loops.functions import (
    c_name,
    loop_functions,
    weight_step_of,
)
from oc_mod.loops.weight_form import weight_form
from oc_mod.memo import loop_memo
from oc_mod.numerics import Numerics
from oc_mod.sim.integrate import (
    STABILITY_LIMIT,
    Horizon,
    Stepper,
    buffer_size,
    build_stepper,
)
from oc_mod.validation import check_positive

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["build_loop", "loop_stepper", "n_steps_of"]


def build_loop(loop: AdaptiveLoop, law: Law | None, dt: float, n_steps: int, *, delay: float = 0.0,
               method: str = "rk4", extended: bool = False, weight_step: str = "exact"
               ) -> Horizon:
    """One run of ``loop`` under ``law``: its step (built once per loop, law, method and
    weight step, cached by the loop's digest) with this run's step, steps and delay.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law or None
        The law (its class: the gains are run-time inputs); None: the baseline.
    dt : float
        Fixed step, s (a run-time input of the step).
    n_steps : int
        Steps.
    delay : float, optional
        Input delay, s (a run-time input: the history the driver keeps).
    method : {"rk4", "heun", "euler"}, optional
        Explicit Runge-Kutta method.
    extended : bool, optional
        Record the signals of the theorem checks too.
    weight_step : {"exact", "coupled"}, optional
        See :data:`WEIGHT_STEPS` (no effect on laws without weights).

    Returns
    -------
    oc_mod.sim.integrate.Horizon
        With the stepper's ``fns`` (:class:`LoopFunctions`).
    """
    law = as_law(law)
    # one set of checks: Numerics' for the step, the method and the weight step
    dt = Numerics(dt=dt, method=method, weight_step=weight_step).step(dt)  # type: ignore[arg-type]
    if loop.actuators is not None and loop.actuators.dynamic:
        lam = max(loop.actuators.bandwidth or (0.0,))  # dynamic: it has one
        if lam * dt > STABILITY_LIMIT[method]:
            raise OcModInputError(
                "dt", f"{dt:g} s is larger than the actuators allow: {method} on a {lam:g} /s "
                f"actuator is unstable above {STABILITY_LIMIT[method] / lam:.4g} s")
    if n_steps < 1:
        raise OcModInputError("tf", "must cover at least one step")
    delay = check_positive("delay", delay, allow_zero=True)
    stepper = loop_stepper(loop, law, method=method, extended=extended,
                           weight_step=weight_step)
    n_buffer = buffer_size(delay, dt)
    check_run_memory(n_steps, stepper.n_state, stepper.n_out, tf=n_steps * dt, dt=dt,
                     delay_steps=n_buffer)
    return Horizon(stepper=stepper, dt=dt, n_steps=int(n_steps), delay=delay,
                   n_buffer=n_buffer)


def loop_stepper(loop: AdaptiveLoop, law: Law | None, *, method: str = "rk4",
                 extended: bool = False, weight_step: str = "exact") -> Stepper:
    """The step Function of ``loop`` under ``law`` (cached per loop): every run of the
    loop and law, at any step, delay, gain and horizon, uses this one.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law or None
        The law (its class: the gains are run-time inputs); None: the baseline.
    method : {"rk4", "heun", "euler"}, optional
        Explicit Runge-Kutta method.
    extended : bool, optional
        Record the signals of the theorem checks too.
    weight_step : {"exact", "coupled"}, optional
        See :data:`WEIGHT_STEPS`.

    Returns
    -------
    oc_mod.sim.integrate.Stepper
    """
    law = as_law(law)
    exact = weight_step == "exact" and law.adapts
    if exact and not law.exact_step:
        raise OcModInputError("weight_step", f"{law.name} has no closed-form weight step: use "
                              "Numerics(weight_step='coupled')")
    memo = loop_memo(loop)
    key = ("stepper", law.key, method, extended, exact)
    if key in memo:
        return memo[key]
    if exact:
        weight_step_of(loop, law)  # refuses a loop the exact OCM step cannot take
    fns = loop_functions(loop, law, extended=extended)
    split = None
    if exact:  # a law with an exact step has both (loop_functions)
        assert fns.frozen is not None and fns.weights is not None
        split = (fns.frozen, fns.weights)
    # the compiled step's weights' structure, built when a library is first emitted
    form = None if extended else partial(weight_form, loop, law)
    st = build_stepper(fns.rhs, fns.out, method=method, name=f"{c_name(loop)}_{law.name}", fns=fns,
                       split=split, form=form)
    memo[key] = st
    return st


def n_steps_of(tf: float, dt: float) -> int:
    """Steps of a horizon ``tf`` at step ``dt``: ``tf`` must be a whole number of steps.

    A horizon that ``dt`` does not divide is refused rather than silently stretched (the
    last step would end past ``tf``).

    Parameters
    ----------
    tf, dt : float
        Horizon and step, s (positive).

    Returns
    -------
    int

    Raises
    ------
    OcModInputError
        Naming ``dt`` if it is longer than ``tf`` or does not divide it.
    """
    n = tf / dt
    if not n < 1e12:  # beyond any memory budget (and past int's range at inf)
        which = "dt" if dt < 1e-9 else "tf"
        raise OcModInputError(which, f"tf = {tf:g} s at dt = {dt:g} s is {n:.3g} steps: more "
                              "than any run can hold; " + ("lengthen dt" if which == "dt"
                                                           else "shorten tf"))
    if n < 1 - 1e-9:
        raise OcModInputError("dt", f"{dt:g} s is longer than the horizon tf = {tf:g} s")
    k = round(n)
    if abs(n - k) > 1e-9 * n:
        raise OcModInputError("dt", f"tf = {tf:g} s is not a whole number of steps of {dt:g} s "
                              f"({n:.6g}): the horizon would end at {math.ceil(n) * dt:g} s; "
                              "choose dt = tf / N")
    return max(1, k)
