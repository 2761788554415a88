"""Adaptive laws as parameter objects over the symbolic Table 1 Functions, and the one
table of law names, parameter names and Section IV defaults that every tool reads.

An :class:`AdaptiveLaw` holds the user's choice (which law, ``Gamma``, its scalar) and
evaluates the Function from :func:`oc_mod.symbolic.law_function`; the update itself is
never re-typed here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oc_mod._np import to_np
from oc_mod.errors import OcModInputError
from oc_mod.symbolic.laws import LAW_NAMES, LAW_PARAMETER, law_function
from oc_mod.validation import as_matrix, check_positive, check_spd

__all__ = ["DEFAULT_GAMMA", "DEFAULT_K", "KINDS", "PARAMETER_MEANING", "AdaptiveLaw", "law_args",
           "law_fields", "law_parameter_of", "make_law", "row_law_parameter"]

#: Every law a loop runs and the name of its scalar (``None``: it has none).
KINDS: dict[str, str | None] = {"baseline": None, **LAW_PARAMETER, "fast_limit": "nu"}
#: Section IV's gains (the paper's for MRAC, eps1 and OCM; sigma as MRAC).
DEFAULT_GAMMA: dict[str, float] = {"mrac": 60.0, "sigma": 60.0, "emod": 800.0, "ocm": 2580.0}
#: What each gain and law parameter is, as the command line's help and the FMU's
#: variables describe it.
PARAMETER_MEANING: dict[str, str] = {"gamma": "adaptive gain Gamma", "nu": "OCM weight nu (eq. 11)",
                                     "mu": "eps1-modification mu",
                                     "sigma": "sigma-modification sigma"}
#: Section IV's law parameters (``mu = nu = 0.1``; ``sigma = 0.1``).
DEFAULT_K: dict[str, float] = {"sigma": 0.1, "emod": 0.1, "ocm": 0.1, "fast_limit": 0.1}


#: Gains and law parameters are refused outside [1e-12, 1e15]: beyond, products such as
#: ``Gamma dt |Phi|^2`` or ``nu B' P A_m^-1 B`` leave the range where double precision
#: computes the law (the gains studied go to 1e7).
PARAMETER_RANGE = (1e-12, 1e15)


def _in_range(name: str, value: float) -> float:
    lo, hi = PARAMETER_RANGE
    if not lo <= value <= hi:
        raise OcModInputError(name, f"{value:g} is outside [{lo:g}, {hi:g}], where the law can "
                              "be computed in double precision")
    return value


@dataclass(frozen=True)
class AdaptiveLaw:
    """One row of Table 1 with its gains (or the optimal control modification's limit).

    Parameters
    ----------
    kind : {"mrac", "sigma", "emod", "ocm", "fast_limit"}
        The law (``"emod"`` is the eps1-modification; ``"fast_limit"`` the optimal control
        modification as ``Gamma -> inf``, ``Theta' Phi`` at its limit (41)).
    gamma : float or array_like
        Adaptive gain: a positive scalar (``Gamma = gamma I``) or an m x m symmetric
        positive-definite matrix (ignored by ``fast_limit``).
    k : float, optional
        The law's own scalar, > 0: ``sigma``, ``mu`` or ``nu``. Must be omitted (or 0)
        for MRAC.
    """

    kind: str
    gamma: float | np.ndarray = 0.0
    k: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS or self.kind == "baseline":
            raise OcModInputError("law", f"must be one of {', '.join(LAW_NAMES)} or "
                                  f"fast_limit, got {self.kind!r} (baseline: None)")
        if self.kind == "fast_limit":
            object.__setattr__(self, "gamma", 0.0)
        elif np.ndim(self.gamma) == 0:
            object.__setattr__(self, "gamma", _in_range("Gamma", check_positive("Gamma",
                                                                               self.gamma)))
        else:
            g = check_spd("Gamma", self.gamma)
            g.flags.writeable = False
            object.__setattr__(self, "gamma", g)
        pname = KINDS[self.kind]
        if pname is None:
            if self.k not in (0, 0.0):
                raise OcModInputError("k", "MRAC has no modification parameter; omit it")
            object.__setattr__(self, "k", 0.0)
        else:
            object.__setattr__(self, "k", _in_range(pname, check_positive(pname, self.k)))

    @classmethod
    def fast_limit(cls, nu: float) -> AdaptiveLaw:
        """The optimal control modification as ``Gamma -> inf`` with weight ``nu``.

        Parameters
        ----------
        nu : float
            Modification weight, > 0.

        Returns
        -------
        AdaptiveLaw
        """
        return cls("fast_limit", 0.0, nu)

    def gamma_matrix(self, m: int) -> np.ndarray:
        """``Gamma`` as an m x m matrix (checked against ``m`` when given as a matrix).

        Parameters
        ----------
        m : int
            Basis functions.

        Returns
        -------
        numpy.ndarray
        """
        if np.ndim(self.gamma) == 0:
            return float(self.gamma) * np.eye(m)
        G = np.asarray(self.gamma)
        if G.shape != (m, m):
            raise OcModInputError("Gamma", f"has shape {G.shape[0]}x{G.shape[1]}, but the basis "
                                  f"has {m} functions")
        return G

    def theta_dot(self, e: object, Phi: object, Theta: object, P: object, B: object,
                  Am: object) -> np.ndarray:
        """Weight derivative ``Theta_dot`` of this law at one instant.

        Parameters
        ----------
        e : array_like, shape (n,)
            Tracking error.
        Phi : array_like, shape (m,)
            Basis vector.
        Theta : array_like, shape (m, p)
            Current weights.
        P, B, Am : array_like
            ``P`` (n x n), ``B`` (n x p), ``A_m`` (n x n) of the error model.

        Returns
        -------
        numpy.ndarray, shape (m, p)
        """
        if self.kind == "fast_limit":
            raise OcModInputError("law", "fast_limit has no weight update")
        Am_ = as_matrix("Am", Am)
        n = Am_.shape[0]
        e_ = as_matrix("e", np.reshape(np.asarray(e, float), (-1, 1)), (n, 1))
        Phi_ = np.reshape(np.asarray(Phi, float), (-1, 1))
        m = Phi_.shape[0]
        B_ = as_matrix("B", B, (n, None))
        p = B_.shape[1]
        Theta_ = as_matrix("Theta", Theta, (m, p))
        P_ = as_matrix("P", P, (n, n))
        f = law_function(self.kind, n, m, p)
        return to_np(f(e_, Phi_, Theta_, self.gamma_matrix(m), P_, B_, Am_, self.k))


def law_args(law: AdaptiveLaw | str | None) -> tuple[str, float, float]:
    """``(kind, gamma, k)`` of a law as the simulation takes it (scalar ``Gamma``).

    Parameters
    ----------
    law : AdaptiveLaw, "baseline" or None
        The law (``None`` or ``"baseline"``: no adaptation).

    Returns
    -------
    (str, float, float)
    """
    if law is None or (isinstance(law, str) and law == "baseline"):
        return "baseline", 0.0, 0.0
    if not isinstance(law, AdaptiveLaw):
        raise OcModInputError("law", f"must be an AdaptiveLaw with its gains (or None for the "
                              f"baseline), got {law!r}")
    if np.ndim(law.gamma) != 0:
        raise OcModInputError("Gamma", "the simulation takes a scalar adaptive gain "
                              "(Gamma = gamma I)")
    return law.kind, float(law.gamma), float(law.k)


def make_law(kind: str, gamma: float | None = None, k: float | None = None
             ) -> AdaptiveLaw | None:
    """A law by name with Section IV's defaults where a value is omitted.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    gamma : float, optional
        Adaptive gain (:data:`DEFAULT_GAMMA`).
    k : float, optional
        The law's parameter (:data:`DEFAULT_K`).

    Returns
    -------
    AdaptiveLaw or None
        ``None`` for the baseline.
    """
    if kind not in KINDS:
        raise OcModInputError("law", f"must be one of {', '.join(KINDS)}, got {kind!r}")
    if kind == "baseline":
        return None
    if KINDS[kind] is None:
        if k not in (None, 0, 0.0):
            raise OcModInputError("k", f"{kind} has no modification parameter")
        k = 0.0
    g = DEFAULT_GAMMA.get(kind, 0.0) if gamma is None else gamma
    return AdaptiveLaw(kind, g, DEFAULT_K.get(kind, 0.0) if k is None else k)


def law_parameter_of(law: str) -> str | None:
    """The name of a law's parameter: ``"nu"`` (OCM), ``"mu"``, ``"sigma"``, or None.

    Parameters
    ----------
    law : str
        One of :data:`oc_mod.laws.KINDS`.

    Returns
    -------
    str or None
    """
    return KINDS.get(law)


def law_fields(law: str, gamma: float | None, k: float | None) -> dict[str, object]:
    """The law's part of an output row: ``law``, ``gamma`` and its parameter by its own name.

    Parameters
    ----------
    law : str
        The law's kind.
    gamma : float or None
        Its adaptive gain.
    k : float or None
        Its parameter (nu, mu or sigma); omitted from the row for a law without one.

    Returns
    -------
    dict
    """
    pname = law_parameter_of(law)
    return {"law": law, "gamma": gamma, **({pname: k} if pname else {})}


def row_law_parameter(row: dict) -> float | None:
    """The law parameter a row carries, whatever its name (None for MRAC and the baseline).

    Parameters
    ----------
    row : dict
        An output row with a ``law`` key.

    Returns
    -------
    float or None
    """
    pname = law_parameter_of(str(row.get("law")))
    return row.get(pname) if pname else None
