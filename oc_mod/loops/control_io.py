"""python-control interoperation: a loop and a law as a ``control.NonlinearIOSystem``.

The closed loop's state is ``y = [x; u_act; xc; vec(Theta); J]`` (as
:func:`oc_mod.loops.functions.loop_functions` lays it out), its input the command ``r`` and its
output the design state ``x`` (``h(x_t)`` of a truth with states of its own). A loop that
carries an input delay is refused: python-control's nonlinear systems hold none, and the
delay is part of the loop.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.laws import Law, as_law
from oc_mod.loops.functions import loop_functions

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["closed_loop_x0", "to_nlsys"]


def closed_loop_x0(loop: AdaptiveLoop, law: Law | None = None) -> np.ndarray:
    """The closed loop's initial state ``[x_t0; 0; xm0; vec(theta0); 0]``.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law or None, optional
        The law (the layout is the same for every law with weights).

    Returns
    -------
    numpy.ndarray
    """
    st = loop_functions(loop, law).states
    y0 = np.zeros(st["J"].stop)
    y0[st["x"]] = loop.plant_initial_state()
    y0[st["xc"]] = loop.xm0
    y0[st["Theta"]] = loop.theta0.ravel(order="F")
    return y0


def to_nlsys(loop: AdaptiveLoop, law: Law | None = None, *, name: str | None = None) -> object:
    """``loop`` under ``law`` as a python-control ``NonlinearIOSystem``.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law or None, optional
        The law (``None``: baseline).
    name : str, optional
        System name (the loop's by default).

    Returns
    -------
    control.NonlinearIOSystem
        Inputs: the command channels; outputs: the plant states; states: the closed loop's
        (start it from :func:`closed_loop_x0`).

    Raises
    ------
    OcModInputError
        The loop carries an input delay (``loop.delay > 0``).
    """
    import casadi as ca
    import control


    if loop.delay:  # python-control's nonlinear systems hold no delay: never drop it
        raise OcModInputError("delay", f"the loop carries an input delay of {loop.delay:g} s, "
                              "which a control.NonlinearIOSystem cannot hold; "
                              "loop.replace(delay=0.0).to_nlsys(law) is the loop without it")
    law = as_law(law)
    gamma, k = law.gain, law.parameter
    fns = loop_functions(loop, law)
    ny = fns.states["J"].stop
    y, r = ca.SX.sym("y", ny), ca.SX.sym("r", loop.n_command)
    u_out = fns.rhs(y, r, ca.SX.zeros(loop.p), gamma, k)[2]
    F = ca.Function("F", [y, r], [fns.rhs(y, r, u_out, gamma, k)[0]])

    def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
        return np.asarray(F(x, u), dtype=float).ravel()

    meas = ca.Function("h", [y], [loop.plant_at(y[fns.states["x"]], ca.SX.zeros(loop.p))[1]])

    def outfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
        return np.asarray(meas(x), dtype=float).ravel()

    return control.nlsys(updfcn, outfcn, states=ny, inputs=list(loop.command_names),
                         outputs=list(loop.state_names), name=name or loop.name)
