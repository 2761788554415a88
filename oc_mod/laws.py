"""Adaptive laws as parameter objects over the symbolic Table 1 Functions.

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

__all__ = ["AdaptiveLaw"]


@dataclass(frozen=True)
class AdaptiveLaw:
    """One row of Table 1 with its gains.

    Parameters
    ----------
    kind : {"mrac", "sigma", "emod", "ocm"}
        The law (``"emod"`` is the eps1-modification).
    gamma : float or array_like
        Adaptive gain: a positive scalar (``Gamma = gamma I``) or an m x m symmetric
        positive-definite matrix.
    k : float, optional
        The law's own scalar, > 0: ``sigma`` (sigma-mod.), ``mu`` (eps1-mod.) or ``nu``
        (optimal control modification). Ignored (must be omitted or 0) for MRAC.
    """

    kind: str
    gamma: float | np.ndarray
    k: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in LAW_NAMES:
            raise OcModInputError("law", f"must be one of {', '.join(LAW_NAMES)}, got "
                                  f"{self.kind!r}")
        if np.ndim(self.gamma) == 0:
            object.__setattr__(self, "gamma", check_positive("Gamma", self.gamma))
        else:
            g = check_spd("Gamma", self.gamma)
            g.flags.writeable = False
            object.__setattr__(self, "gamma", g)
        pname = LAW_PARAMETER[self.kind]
        if pname is None:
            if self.k not in (0, 0.0):
                raise OcModInputError("k", "MRAC has no modification parameter; omit it")
            object.__setattr__(self, "k", 0.0)
        else:
            object.__setattr__(self, "k", check_positive(pname, self.k))

    def gamma_matrix(self, m: int) -> np.ndarray:
        """``Gamma`` as an m x m matrix (checked against ``m`` when given as a matrix)."""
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
