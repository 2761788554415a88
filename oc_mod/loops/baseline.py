"""The baseline controllers of the two loop forms, built from the user's matrices.

Section II: matching gains from ``A + B K_x = A_m``, ``B K_r = B_m`` (eq. 8). Section III:
PI + dynamic inversion on a design model (eqs. 82-83), with the reference model of eq. (82).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.loops._inputs import column, ss_matrices
from oc_mod.loops.controller import DynamicInversion, MatchedController
from oc_mod.loops.reference import ReferenceModel, gtm_rate_loop, rate_loop_gains
from oc_mod.validation import as_matrix

__all__ = ["inversion_baseline", "matched_baseline"]


#: Largest magnitude of a plant or reference-model entry (the gains' limit, 1e15).
MATRIX_LIMIT = 1e15


def matched_baseline(A: Any, B: Any, Am: Any, Bm: Any, Q: Any, plant: Any,
                     reference: Any, *, baseline: bool = True
                     ) -> tuple[MatchedController, ReferenceModel, np.ndarray]:
    """The matched controller, the error model and ``A`` of a Section II loop.

    Parameters
    ----------
    A, B, Am, Bm, Q, plant, reference, baseline
        As for :meth:`oc_mod.AdaptiveLoop.matched` (``baseline=False``: ``K_x = K_r = 0``).

    Returns
    -------
    (MatchedController, ReferenceModel, numpy.ndarray)

    Raises
    ------
    OcModInputError
        Missing matrices, or matching conditions without a solution.
    """
    if plant is not None:
        if A is not None or B is not None:
            raise OcModInputError("plant", "give plant= or A and B, not both")
        A, B = ss_matrices("plant", plant)
    if A is None or B is None:
        raise OcModInputError("A", "the plant is missing: give A and B, or plant=")
    A = as_matrix("A", A)
    n = A.shape[0]
    if reference is not None:
        if Am is not None or Bm is not None:
            raise OcModInputError("reference", "give reference= or Am and Bm, not both")
        # its C is not read: the error is on the whole state, x - x_m
        Am, Bm = ss_matrices("reference", reference, rows=n, full_state=False)
    if Am is None:
        raise OcModInputError("Am", "the reference model is missing: give Am and Bm, or "
                              "reference=")
    rm = ReferenceModel(Am, B, np.eye(n) if Q is None else Q)
    A = as_matrix("A", A, (rm.n, rm.n))
    Bm = rm.B if Bm is None else as_matrix("Bm", Bm, (rm.n, None))
    for name, M in (("A", A), ("B", rm.B), ("Am", rm.Am), ("Bm", Bm)):
        big = float(np.max(np.abs(M)))
        if big > MATRIX_LIMIT:  # products such as B Kx then lose every digit
            raise OcModInputError(name, f"has an entry of magnitude {big:g}, beyond "
                                  f"{MATRIX_LIMIT:g}: outside the range where the loop can be "
                                  "computed in double precision")
    if not baseline:  # u = -Theta' Phi alone: the law must find every gain
        Z = np.zeros((rm.p, rm.n))
        return MatchedController(Z, np.zeros((rm.p, Bm.shape[1])), rm.Am, Bm, rm.B), rm, A
    Kx, *_ = np.linalg.lstsq(rm.B, rm.Am - A, rcond=None)
    if np.max(np.abs(A + rm.B @ Kx - rm.Am)) > 1e-9 * max(1.0, np.max(np.abs(rm.Am))):
        raise OcModInputError("A", "does not satisfy the matching condition A + B Kx = Am "
                              "for any Kx (Am - A is not in the range of B)")
    Kr, *_ = np.linalg.lstsq(rm.B, Bm, rcond=None)
    if np.max(np.abs(rm.B @ Kr - Bm)) > 1e-9 * max(1.0, np.max(np.abs(Bm))):
        raise OcModInputError("Bm", "B Kr = Bm has no solution (Bm is not in the range "
                              "of B)")
    return MatchedController(Kx, Kr, rm.Am, Bm, rm.B), rm, A


def inversion_baseline(A: Any, B: Any, rates: int, omega: Sequence[float],
                       zeta: Sequence[float], design: tuple[Any, Any] | None, G: Any,
                       q: float) -> tuple[DynamicInversion, ReferenceModel, np.ndarray,
                                          np.ndarray]:
    """The PI + dynamic-inversion controller, its error model, ``A`` and ``B``.

    Parameters
    ----------
    A, B, rates, omega, zeta, design, G, q
        As for :meth:`oc_mod.AdaptiveLoop.dynamic_inversion`.

    Returns
    -------
    (DynamicInversion, ReferenceModel, numpy.ndarray, numpy.ndarray)
    """
    A = as_matrix("A", A)
    B = as_matrix("B", B, (A.shape[0], None))
    dA, dB = (A, B) if design is None else (as_matrix("design A", design[0], A.shape),
                                            as_matrix("design B", design[1], B.shape))
    k = int(rates)
    if not 1 <= k <= A.shape[0] or B.shape[1] != k:
        raise OcModInputError("rates", f"must equal the number of inputs ({B.shape[1]}) "
                              f"and not exceed the states ({A.shape[0]}), got {rates}")
    Kp, Ki = rate_loop_gains(omega, zeta)
    if Kp.shape[0] != k:
        raise OcModInputError("omega", f"needs one frequency per rate ({k})")
    G = np.diag(Ki) if G is None else column("G", G, k)
    ctrl = DynamicInversion(dA[:k, :k], dA[:k, k:], dB[:k], np.diag(Kp), np.diag(Ki), G)
    return ctrl, gtm_rate_loop(omega, zeta, q), A, B
