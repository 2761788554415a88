"""A run's state at t = 0: the truth plant's (its own states where it has them), the
actuators at rest, the controller's, and the initial weights."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from oc_mod.errors import OcModInputError

if TYPE_CHECKING:  # types for signatures only
    from oc_mod.loops.loop import AdaptiveLoop
    from oc_mod.sim.integrate import Horizon

__all__ = ["initial_state"]


def initial_state(loop: AdaptiveLoop, h: Horizon, x0: Any = None, xm0: Any = None,
                  index: int | None = None) -> np.ndarray:
    """The closed loop's state at t = 0: ``[x_t0; actuators at rest; xm0; vec(theta0); J = 0]``.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop (its ``x0``, ``xm0`` where these are omitted).
    h : Horizon
        The built horizon (its state layout).
    x0, xm0 : array_like, optional
        Initial plant and controller states.
    index : int, optional
        Run index, for error messages of a batch.

    Returns
    -------
    numpy.ndarray
    """
    st = h.fns.states
    y0 = np.zeros(h.n_state)
    th = st["Theta"]
    y0[th] = loop.theta0.ravel(order="F")  # vec(Theta(0)), column-major as ca.vec
    for name, v, sl, default in (("x0", x0, slice(0, loop.n), loop.x0),
                                 ("xm0", xm0, slice(st["xc"].start, st["xc"].stop),
                                  loop.xm0)):
        if name == "x0":  # the truth's own state measures as x0 (oc_mod.loops.plant)
            where = "x0" if index is None else f"x0[{index}]"
            if v is not None:
                _check_initial(where, v, loop.n)
            try:
                y0[st["x"]] = loop.plant_initial_state(v)
            except OcModInputError as exc:
                raise OcModInputError(where, exc.problem) from None
            continue
        if v is None:
            y0[sl] = default
            continue
        arr = np.asarray(v, dtype=float)
        size = sl.stop - sl.start
        where = name if index is None else f"{name}[{index}]"
        if np.shape(arr) not in ((size,), (size, 1)):
            raise OcModInputError(where, f"must be {size} number{'s' * (size != 1)} (one per "
                                  f"state), got shape {np.shape(v)}")
        if not np.all(np.isfinite(arr)):
            raise OcModInputError(where, f"must be finite, got {arr.ravel().tolist()}")
        y0[sl] = arr.ravel()
    return y0


def _check_initial(where: str, v: Any, size: int) -> None:
    arr = np.asarray(v, dtype=float)
    if np.shape(arr) not in ((size,), (size, 1)):
        raise OcModInputError(where, f"must be {size} number{'s' * (size != 1)} (one per "
                              f"state), got shape {np.shape(v)}")
    if not np.all(np.isfinite(arr)):
        raise OcModInputError(where, f"must be finite, got {arr.ravel().tolist()}")
