"""The controller's parameter vector: its layout, its numbers, and the spectral data of a
law's coupling (the OCM's ``B' P A_m^-1 B``) that its exact weight step reads from it."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from oc_mod.memo import loop_memo
from oc_mod.symbolic.weight_step import derive_weight_flow, spectral_data

if TYPE_CHECKING:  # the loop and law types, for signatures only
    from oc_mod.laws import Law
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["controller_params", "param_layout", "weight_spectrum"]


def param_layout(loop: AdaptiveLoop) -> dict[str, tuple[int, int]]:
    """The parameter vector of the controller: block name -> (rows, cols), column-major.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.

    Returns
    -------
    dict
    """
    out = {name: np.atleast_2d(v).shape if np.ndim(v) == 2 else (np.size(v), 1)
           for name, v in loop.controller.blocks().items()}
    n_e, p = loop.reference.n, loop.p
    out.update(P=(n_e, n_e), lo=(p, 1), hi=(p, 1), lam=(p, 2), R=(p, 2 * p * p),
               gamma=(1, 1), param=(1, 1))
    return out


def controller_params(loop: AdaptiveLoop, law: Law | None, gamma: float | None = None,
                      param: float | None = None) -> np.ndarray:
    """The numeric parameter vector of ``loop`` under ``law`` (layout :func:`param_layout`).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law or None
        The law (None: the baseline). Its coupling's spectral data fill ``lam`` and ``R``
        (zeros, which no step reads, for a law without one, or where the coupling is not
        diagonalisable and the exact step is refused).
    gamma, param : float, optional
        Adaptive gain and the law's own parameter (``nu``, ``mu``, ``sigma``): the law's by
        default (0 for a law without them).

    Returns
    -------
    numpy.ndarray
    """
    gamma = (0.0 if law is None else law.gain) if gamma is None else gamma
    param = (0.0 if law is None else law.parameter) if param is None else param
    lo, hi = loop.bounds
    spec = None if law is None or not law.adapts else weight_spectrum(loop, law)
    lam, R = spec if spec is not None else (np.zeros((loop.p, 2)),
                                            np.zeros((loop.p, 2 * loop.p**2)))
    parts = {**loop.controller.blocks(), "P": loop.P, "lo": lo, "hi": hi, "lam": lam, "R": R,
             "gamma": gamma, "param": param}
    return np.concatenate([np.ravel(np.asarray(parts[n], float), order="F")
                           for n in param_layout(loop)])


def weight_spectrum(loop: AdaptiveLoop, law: Law) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`~oc_mod.symbolic.weight_step.spectral_data` of the law's coupling ``L / param``
    on ``loop`` (the OCM's ``-(B' P A_m^-1 B)'``).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law
        A law whose weights have a closed-form step.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray) or None
        None where the law has no coupling, or where it is not diagonalisable (the exact
        step is then refused).
    """
    flow_law = law.weight_flow_law
    if flow_law is None:
        return None
    memo = loop_memo(loop)
    key = ("spectrum", flow_law.key)
    if key not in memo:
        rm = loop.reference
        flow = derive_weight_flow(flow_law, rm.n, rm.p)
        memo[key] = None
        if flow.has_coupling:
            L1 = np.asarray(flow.terms(np.zeros(rm.n), rm.P, rm.B, rm.Am, 1.0)[2], dtype=float)
            try:
                memo[key] = spectral_data(L1)
            except ValueError:
                pass
    return memo[key]
