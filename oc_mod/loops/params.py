"""The controller's parameter vector: its layout, its numbers, and the spectral data of the
OCM's coupling that the exact weight step reads from it."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from oc_mod.memo import loop_memo
from oc_mod.symbolic.weight_step import derive_weight_flow, spectral_data

if TYPE_CHECKING:  # the loop type, for signatures only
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


def controller_params(loop: AdaptiveLoop, gamma: float, param: float) -> np.ndarray:
    """The numeric parameter vector of ``loop`` (layout :func:`param_layout`).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    gamma, param : float
        Adaptive gain and the law's own parameter (``nu``, ``mu``, ``sigma``; 0 for none).

    Returns
    -------
    numpy.ndarray
    """
    lo, hi = loop.bounds
    spec = weight_spectrum(loop)
    lam, R = spec if spec is not None else (np.full((loop.p, 2), np.nan),
                                            np.full((loop.p, 2 * loop.p**2), np.nan))
    parts = {**loop.controller.blocks(), "P": loop.P, "lo": lo, "hi": hi, "lam": lam, "R": R,
             "gamma": gamma, "param": param}
    return np.concatenate([np.ravel(np.asarray(parts[n], float), order="F")
                           for n in param_layout(loop)])


def weight_spectrum(loop: AdaptiveLoop) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`~oc_mod.symbolic.weight_step.spectral_data` of the OCM's ``L / nu`` for
    ``loop`` (``None`` when it is not diagonalisable: the exact OCM step is then refused).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray) or None
    """
    memo = loop_memo(loop)
    if "spectrum" not in memo:
        rm = loop.reference
        L1 = np.asarray(derive_weight_flow("ocm", rm.n, rm.p).terms(
            np.zeros(rm.n), rm.P, rm.B, rm.Am, 1.0)[2], dtype=float)
        try:
            memo["spectrum"] = spectral_data(L1)
        except ValueError:
            memo["spectrum"] = None
    return memo["spectrum"]
