"""python-control interoperation: a loop and a law as a ``control.NonlinearIOSystem``.

The closed loop's state is ``y = [x; u_act; xc; vec(Theta); J]`` (as
:func:`oc_mod.loops.functions.loop_functions` lays it out), its input the command ``r`` and its
output the plant state ``x``. The input delay is not part of the system (python-control's
nonlinear systems have none): compare with ``simulate(..., delay=0)``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from oc_mod.laws import Law, as_law
from oc_mod.loops.functions import loop_functions

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["closed_loop_x0", "to_nlsys"]


def closed_loop_x0(loop: AdaptiveLoop) -> np.ndarray:
    """The closed loop's initial state ``[x0; 0; xm0; 0; 0]``.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.

    Returns
    -------
    numpy.ndarray
    """
    st = loop_functions(loop, None).states
    y0 = np.zeros(st["J"].stop)
    y0[st["x"]] = loop.x0
    y0[st["xc"]] = loop.xm0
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
    """
    import casadi as ca
    import control


    law = as_law(law)
    gamma, k = law.gain, law.parameter
    fns = loop_functions(loop, law)
    ny = fns.states["J"].stop
    y, r = ca.SX.sym("y", ny), ca.SX.sym("r", loop.n_command)
    u_out = fns.rhs(y, r, ca.SX.zeros(loop.p), gamma, k)[2]
    F = ca.Function("F", [y, r], [fns.rhs(y, r, u_out, gamma, k)[0]])

    def updfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
        return np.asarray(F(x, u), dtype=float).ravel()

    def outfcn(t: float, x: np.ndarray, u: np.ndarray, params: dict) -> np.ndarray:
        return np.asarray(x[: loop.n], dtype=float)

    return control.nlsys(updfcn, outfcn, states=ny, inputs=list(loop.command_names),
                         outputs=list(loop.state_names), name=name or loop.name)
