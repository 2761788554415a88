"""The types of the identity checks (shared by the check modules)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from oc_mod._np import to_np
from oc_mod.symbolic.instances import Instance

__all__ = ["TOL", "CheckResult", "Numeric", "Pair", "dm", "rel"]

#: Default relative tolerance of a numeric identity.
TOL = 1e-9


@dataclass(frozen=True)
class CheckResult:
    """Outcome of one check.

    Attributes
    ----------
    key : str
        Stable identifier (``"eq15"``, ``"thm2_general_B"``...).
    group : str
        Which derivation document it belongs to.
    equation : str
        The paper's equation number(s), e.g. ``"(15)"``.
    statement : str
        What is checked, in words.
    kind : str
        ``"structural"`` or ``"numeric"``.
    residual : float
        Largest relative residual (``expect=True``) or smallest (``expect=False``);
        0 or 1 for a structural check.
    tol : float
        Tolerance the residual is held to.
    expect : bool
        Whether the paper's identity is expected to hold.
    instances : int
        Number of random instances (0 for structural checks).
    dims : tuple
        The dimensions ``(n, m, p)`` checked.
    failing : int or None
        For a claim refuted by counterexample (``Numeric.any_fails``): how many instances
        fail it; ``None`` otherwise.
    shown : float
        The residual bound the derivation document states for an identity that holds
        (:attr:`Numeric.shown`); a residual above it is printed as measured, and
        ``oc-mod derive --check`` reports the difference.
    """

    key: str
    group: str
    equation: str
    statement: str
    kind: str
    residual: float
    tol: float
    expect: bool
    instances: int
    dims: tuple[tuple[int, int, int], ...]
    failing: int | None = None
    shown: float = 0.0

    @property
    def within_shown(self) -> bool:
        """True when an identity that holds stays below the bound its document states."""
        return not self.expect or self.kind == "structural" or self.residual <= self.shown

    @property
    def passed(self) -> bool:
        """True when the outcome is the expected one."""
        holds = self.residual <= self.tol
        return holds if self.expect else not holds


Pair = tuple[object, object]


@dataclass(frozen=True)
class Numeric:
    """One numeric check (see :func:`oc_mod.verify.checks.run_checks`)."""

    key: str
    group: str
    equation: str
    statement: str
    evaluate: Callable[[Instance], Pair]
    tol: float = TOL
    expect: bool = True
    when: Callable[[int, int, int], bool] = lambda n, m, p: True
    #: With ``expect=False``: a universal claim, refuted by one failing instance (the
    #: residual is then the largest seen) instead of failing on every instance.
    any_fails: bool = False
    #: The bound the derivation document states for the residual of an identity that holds
    #: (default ``tol / 100``). It is fixed, not measured, so that every machine prints the
    #: same document: round-off moves the residual by factors of 2-10 between BLAS kernels,
    #: and each bound sits at least 25 times above the residuals measured on two kernels
    #: (eq65_limit's is a truncation error, the same on both: 8 times).
    shown_bound: float | None = None

    @property
    def shown(self) -> float:
        """The residual bound the document states (:attr:`shown_bound` or ``tol / 100``)."""
        return self.tol / 100 if self.shown_bound is None else self.shown_bound


def rel(a: Any, b: Any) -> float:
    """``max|a - b| / max(1, max|b|)``."""
    a, b = np.atleast_1d(to_np(a)), np.atleast_1d(to_np(b))
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def dm(x: np.ndarray) -> ca.DM:
    """A CasADi DM of ``x``."""
    return ca.DM(x)
