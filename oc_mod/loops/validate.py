"""Checking a loop's fields and completing them in place (its ``__post_init__``)."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.loops._inputs import as_command, check_theta0, check_theta_star, column
from oc_mod.loops.controller import DynamicInversion, MatchedController
from oc_mod.loops.effectiveness import check_effectiveness
from oc_mod.loops.parts import Actuators, Robustness
from oc_mod.loops.plant import Truth, as_truth
from oc_mod.loops.reference import ReferenceModel
from oc_mod.loops.settings import Presentation, RunDefaults, SignalNames
from oc_mod.loops.signals import complete_signals
from oc_mod.validation import as_matrix, check_positive, frozen

if TYPE_CHECKING:
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["validate_loop"]


def validate_loop(loop: AdaptiveLoop) -> None:
    """Check ``loop``'s fields and complete them (frozen fields set in place).

    Parameters
    ----------
    loop : AdaptiveLoop
        A loop in its ``__post_init__``.

    Raises
    ------
    OcModInputError
        A field of the wrong shape, type or value, named.
    """
    set_ = object.__setattr__
    A = as_matrix("A", loop.A)
    if A.shape[0] != A.shape[1]:
        raise OcModInputError("A", f"must be square, got {A.shape[0]}x{A.shape[1]}")
    n = A.shape[0]
    B = as_matrix("B", loop.B, (n, None))
    set_(loop, "A", frozen(A))
    set_(loop, "B", frozen(B))
    p = B.shape[1]
    if not isinstance(loop.controller, (MatchedController, DynamicInversion)):
        raise OcModInputError("controller", "must be a MatchedController or a "
                              "DynamicInversion")
    if not isinstance(loop.reference, ReferenceModel):
        raise OcModInputError("reference", "must be a ReferenceModel (A_m, B, Q)")
    if loop.reference.p != p:
        raise OcModInputError("reference", f"its B has {loop.reference.p} columns, the "
                              f"plant has {p} inputs")
    if loop.basis_inputs not in ("x", "x,u", "x,r"):
        raise OcModInputError("basis_inputs", f"must be 'x', 'x,u' or 'x,r', got "
                              f"{loop.basis_inputs!r}")
    if loop.actuators is not None:
        if not isinstance(loop.actuators, Actuators):
            raise OcModInputError("actuators", "must be an oc_mod.Actuators")
        size = loop.actuators.size()
        if size is not None and size != p:
            raise OcModInputError("actuators", f"describe {size} inputs, the plant has {p}")
    if loop.basis_inputs == "x,u" and not (loop.actuators and loop.actuators.dynamic):
        raise OcModInputError("basis_inputs", "'x,u' reads actuator positions: give "
                              "actuators with a rate")
    if not callable(loop.basis):
        raise OcModInputError("basis", "must be a callable Phi(x) returning a CasADi "
                              "expression")
    m = loop.basis_expression()[0].size1()
    if m == 0:
        raise OcModInputError("basis", "returned an empty vector")
    set_(loop, "theta_star", check_theta_star(loop.theta_star, m, p, loop.basis_inputs,
                                              loop.uncertainty))
    set_(loop, "truth", as_truth(loop.truth, n, p))
    set_(loop, "theta0", check_theta0(loop.theta0, m, p))
    set_(loop, "Lambda", check_effectiveness(loop.Lambda, p, loop.truth))
    for name, part in (("names", SignalNames), ("run", RunDefaults),
                       ("view", Presentation)):
        if not isinstance(getattr(loop, name), part):
            raise OcModInputError(name, f"must be an oc_mod.loops.settings.{part.__name__}")
    if not isinstance(loop.robustness, Robustness):
        raise OcModInputError("robustness", "must be an oc_mod.Robustness")
    run = dataclasses.replace(loop.run, command=as_command(loop.command))  # a table
    set_(loop, "run", run)
    for name in ("uncertainty", "command", "metrics"):
        v = getattr(loop, name)
        if v is not None and not callable(v):
            raise OcModInputError(name, f"must be callable, got {type(v).__name__}")
    loop.plant_expression()  # validates truth and uncertainty
    if isinstance(loop.truth, Truth) and loop.x0 is None:  # what the truth's x0 measures as
        set_(loop, "run", dataclasses.replace(loop.run, x0=loop.truth.measure(
            loop.truth.x0, n, p)))
    elif isinstance(loop.truth, Truth):  # a given x0 must be one the truth can start from
        loop.truth.initial_state(column("x0", loop.x0, n), n, p)
    x0 = column("x0", np.zeros(n) if loop.x0 is None else loop.x0, n)
    nc = loop.controller.n_state
    xm0 = loop.controller.initial_state(x0) if loop.xm0 is None else loop.xm0
    set_(loop, "run", dataclasses.replace(loop.run, x0=x0, xm0=column("xm0", xm0, nc)))
    for name in ("delay", "tf", "dt"):
        check_positive(name, getattr(loop, name), allow_zero=name == "delay")
    complete_signals(loop)  # the names and the view, completed from the sizes
    check_positive("weight_limit", loop.weight_limit)
    loop.command_values(np.array([0.0, loop.dt]))  # validates the command
