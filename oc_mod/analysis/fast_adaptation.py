"""Fast-adaptation analysis of a reference model: Theorem 2 and the quantities it uses.

``P`` comes from the derived steady state (23), ``S`` from (24) and the limiting
closed-loop matrix from :func:`oc_mod.symbolic.derive_fast_limit`; nothing is re-typed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from oc_mod._np import to_np
from oc_mod.analysis.fast_limit_loop import fast_limit_closed_loop
from oc_mod.analysis.lti import fast_limit_margin
from oc_mod.errors import OcModInputError
from oc_mod.models.reference import ReferenceModel
from oc_mod.symbolic import derive_fast_limit, derive_ocm
from oc_mod.validation import check_positive

__all__ = ["FastAdaptationAnalysis", "analyze", "is_spr"]

#: Relative tolerance for "the limit's poles are Theorem 2's poles".
THEOREM2_RTOL = 1e-8


@dataclass(frozen=True)
class FastAdaptationAnalysis:
    """Result of :func:`analyze`; every array is a plain numpy array.

    Attributes
    ----------
    P : numpy.ndarray
        Solution of eq. (12)/(23), ``P A_m + A_m' P = -Q``.
    S : numpy.ndarray
        Eq. (24), ``S = -A_m^-T P B``.
    Am_inv : numpy.ndarray
        ``A_m^-1``.
    BtPAinvB : numpy.ndarray
        ``B' P A_m^-1 B`` (eq. 90 for the GTM rate loop).
    nu : float
        The modification weight the limit was evaluated at.
    fast_limit_matrix : numpy.ndarray
        ``A_f(nu)``: closed-loop error matrix as ``Gamma -> inf`` (general-``B`` (42)).
    fast_limit_eigenvalues : numpy.ndarray
        Eigenvalues of ``A_f(nu)`` (complex), sorted.
    fast_limit_stable : bool
        Whether ``A_f(nu)`` is Hurwitz.
    theorem2_poles : numpy.ndarray
        Theorem 2's poles ``-lambda(P^-1 Q)`` (they are stated for ``nu = 1``), sorted.
    theorem2_eigenvalues_nu1 : numpy.ndarray
        Eigenvalues of ``A_f(1)``, sorted.
    theorem2_holds : bool
        Whether the eigenvalues of ``A_f(1)`` equal Theorem 2's poles (rel. tol.
        :data:`THEOREM2_RTOL`).
    theorem2_real_negative : bool
        The weaker claim: all eigenvalues of ``A_f(1)`` real and negative.
    spr : bool
        Whether ``H(s) = (s I + P^-1 Q)^-1`` is strictly positive real.
    spr_margin : float
        Smallest eigenvalue of ``P^-1 Q + Q P^-1``: SPR exactly when it is positive
        (KYP lemma with ``B = C = I`` forces ``X = I``).
    lyapunov_residual : float
        ``max |P A_m + A_m' P + Q|``.
    loop_eigenvalues : numpy.ndarray or None
        Given a loop: the whole loop in the fast-adaptation limit (truth plant with its own
        states, actuators, controller; no position or rate limits), linearised at its
        equilibrium, largest real part first; the error model above knows none of the
        parts the law leaves out. ``None`` for a bare error model.
    loop_delay_s : float
        The loop's own input delay, s (0 for a bare error model).
    loop_delay_margin_s : float or None
        Given a loop: the linear theory's delay margin of that limit beyond the loop's own
        delay, s (negative: the loop's delay is already past it; ``inf``: no crossing).

    Examples
    --------
    >>> import oc_mod
    >>> a = oc_mod.analyze(oc_mod.gtm_rate_loop(), nu=0.1)
    >>> a.fast_limit_stable, a.fast_limit_eigenvalues.shape
    (True, (6,))
    """

    model: ReferenceModel
    P: np.ndarray
    S: np.ndarray
    Am_inv: np.ndarray
    BtPAinvB: np.ndarray
    nu: float
    fast_limit_matrix: np.ndarray
    fast_limit_eigenvalues: np.ndarray
    fast_limit_stable: bool
    theorem2_poles: np.ndarray
    theorem2_eigenvalues_nu1: np.ndarray
    theorem2_holds: bool
    theorem2_real_negative: bool
    spr: bool
    spr_margin: float
    lyapunov_residual: float
    loop_eigenvalues: np.ndarray | None = None
    loop_delay_s: float = 0.0
    loop_delay_margin_s: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary; complex eigenvalues as ``[re, im]`` pairs."""
        out: dict[str, Any] = {"system": self.model.name, "n": self.model.n,
                                  "p": self.model.p}
        for key, value in asdict(self).items():
            if key == "model":
                continue
            if isinstance(value, np.ndarray):
                if np.iscomplexobj(value) or key.endswith(("eigenvalues", "poles", "_nu1")):
                    out[key] = [[float(z.real), float(z.imag)] for z in np.asarray(value)]
                else:
                    out[key] = value.tolist()
            else:
                out[key] = value
        out["theorem2_nu"] = 1.0
        return out


def _sorted_eig(M: np.ndarray) -> np.ndarray:
    return np.sort_complex(np.linalg.eigvals(M).astype(complex))


def is_spr(P: np.ndarray, Q: np.ndarray) -> tuple[bool, float]:
    """Whether ``H(s) = (s I + P^-1 Q)^-1`` is strictly positive real.

    ``H = C (s I - A)^-1 B`` with ``A = -P^-1 Q``, ``B = C = I``. By the KYP lemma it is
    SPR iff some ``X > 0`` has ``X B = C'`` and ``A' X + X A < 0``; ``X B = C'`` forces
    ``X = I``, so the test is ``P^-1 Q + Q P^-1 > 0`` (``A`` is Hurwitz: ``P^-1 Q`` is
    similar to the SPD ``P^-1/2 Q P^-1/2``).

    Parameters
    ----------
    P : numpy.ndarray
        Symmetric positive definite, n x n (eq. 23's).
    Q : numpy.ndarray
        Symmetric positive definite, of ``P``'s size.

    Returns
    -------
    (spr, margin) : tuple of (bool, float)
        The verdict and the smallest eigenvalue of ``P^-1 Q + Q P^-1``.

    Examples
    --------
    >>> import numpy as np, oc_mod
    >>> rm = oc_mod.gtm_rate_loop()
    >>> oc_mod.is_spr(rm.P, rm.Q)[0]
    True
    """
    PiQ = np.linalg.solve(P, Q)
    margin = float(np.linalg.eigvalsh(PiQ + PiQ.T)[0])
    return margin > 0, margin


def analyze(model: object, nu: float = 1.0) -> FastAdaptationAnalysis:
    """Analyse the optimal control modification on ``model`` in the fast-adaptation limit.

    Parameters
    ----------
    model : AdaptiveLoop or ReferenceModel
        A loop (its error model is analysed, and the whole loop in the same limit:
        ``loop_eigenvalues``, ``loop_delay_margin_s``) or ``(A_m, B, Q)``, such as
        :func:`oc_mod.gtm_rate_loop`, the GTM rate loop (86)-(87) with ``Q = 2 I``.
    nu : float, optional
        Modification weight, > 0.

    Returns
    -------
    FastAdaptationAnalysis

    Examples
    --------
    >>> import oc_mod
    >>> a = oc_mod.analyze(oc_mod.gtm_rate_loop(), nu=0.1)
    >>> bool((a.fast_limit_eigenvalues.real < 0).all())
    True
    """
    if model is None:
        raise OcModInputError("model", "is missing: give a loop or a ReferenceModel (the "
                              "paper's is oc_mod.gtm_rate_loop())")
    loop = model if hasattr(model, "reference") else None
    model = getattr(model, "reference", model)
    if loop is not None and isinstance(model, ReferenceModel):  # named as the loop
        model = ReferenceModel(model.Am, model.B, model.Q, name=getattr(loop, "name", model.name))
    if not isinstance(model, ReferenceModel):
        raise OcModInputError("model", f"must be an AdaptiveLoop or a ReferenceModel, got "
                              f"{type(model).__name__}")
    nu = check_positive("nu", nu)
    n, p = model.n, model.p
    Am, B, Q = model.Am, model.B, model.Q
    P = np.array(model.P) + 0.0  # refuses a model whose (12) has no finite solution
    S = to_np(derive_ocm(n, 1, p).steady_S(Am, B, P))
    Am_inv = np.linalg.inv(Am) + 0.0
    fl = derive_fast_limit(n, p)
    A_f = to_np(fl.A_f(P, B, Am, nu))
    if not np.all(np.isfinite(A_f)):
        if 1e-12 <= nu <= 1e15:
            raise OcModInputError("system", "A_f is not finite in double precision: entries of "
                                  "A_m, B or Q too large or too small")
        raise OcModInputError("nu", f"{nu:g} is outside the range where A_f (which holds 1/nu) "
                              "is finite in double precision")
    A_f1 = to_np(fl.A_f(P, B, Am, 1.0))
    eig = _sorted_eig(A_f)
    eig1 = _sorted_eig(A_f1)
    poles = np.sort_complex(-np.linalg.eigvals(np.linalg.solve(P, Q)).astype(complex))
    scale = max(1.0, float(np.max(np.abs(poles))))
    holds = bool(np.max(np.abs(eig1 - poles)) <= THEOREM2_RTOL * scale)
    real_neg = bool(np.all(np.abs(eig1.imag) <= THEOREM2_RTOL * scale) and np.all(eig1.real < 0))
    spr, margin = is_spr(P, Q)
    return FastAdaptationAnalysis(
        model=model, P=P, S=S, Am_inv=Am_inv, BtPAinvB=B.T @ P @ Am_inv @ B + 0.0, nu=nu,
        fast_limit_matrix=A_f, fast_limit_eigenvalues=eig,
        fast_limit_stable=bool(np.all(eig.real < 0)), theorem2_poles=poles,
        theorem2_eigenvalues_nu1=eig1, theorem2_holds=holds, theorem2_real_negative=real_neg,
        spr=bool(spr), spr_margin=margin,
        lyapunov_residual=float(np.max(np.abs(P @ Am + Am.T @ P + Q))),
        **({} if loop is None else _whole_loop(loop, nu)),
    )


def _whole_loop(loop: Any, nu: float) -> dict[str, Any]:
    # what the user's loop does, beside what the law's error model does
    lim = fast_limit_closed_loop(loop, nu)
    m = fast_limit_margin(loop, nu)  # modes slower than robustness.omega_min not counted
    return {"loop_eigenvalues": np.asarray(lim.eigenvalues), "loop_delay_s": m.loop_delay_s,
            "loop_delay_margin_s": m.beyond_loop_delay}
