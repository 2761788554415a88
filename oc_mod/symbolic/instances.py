"""Random numeric instances of the paper's symbols, for checking identities.

Every instance satisfies the paper's standing assumptions: ``A_m`` Hurwitz, ``Q``,
``Gamma`` symmetric positive definite, ``P`` solving eq. (12), ``B`` of full column rank.
``P`` is computed by SciPy here, independently of the derived (23).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

__all__ = ["Instance", "random_instance"]


@dataclass(frozen=True)
class Instance:
    """One numeric instance (numpy arrays; vectors as column matrices).

    ``omega`` and ``zeta`` (p each) parameterise a random rate loop (86)-(87).
    """

    n: int
    m: int
    p: int
    Am: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    P: np.ndarray
    Gamma: np.ndarray
    e: np.ndarray
    Delta: np.ndarray
    eps: np.ndarray
    Phi: np.ndarray
    Theta: np.ndarray
    Theta_star: np.ndarray
    adj: np.ndarray
    w_dot: np.ndarray
    Pdot: np.ndarray
    Sdot: np.ndarray
    S: np.ndarray
    nu: float
    omega: np.ndarray
    zeta: np.ndarray

    @property
    def Theta_tilde(self) -> np.ndarray:
        """``Theta - Theta*``."""
        return self.Theta - self.Theta_star


def _spd(rng: np.random.Generator, k: int) -> np.ndarray:
    R = rng.normal(size=(k, k))
    return R @ R.T / k + 0.2 * np.eye(k)


def random_hurwitz(rng: np.random.Generator, n: int) -> np.ndarray:
    """A random Hurwitz matrix whose eigenvalues have real part in about [-3, -0.3]."""
    A = rng.normal(size=(n, n))
    shift = np.max(np.linalg.eigvals(A).real) + rng.uniform(0.3, 2.0)
    return A - shift * np.eye(n)


def random_instance(rng: np.random.Generator, n: int, m: int, p: int) -> Instance:
    """Draw one instance of dimensions ``n, m, p`` (``p <= n``).

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness (seed it for reproducible checks).
    n, m, p : int
        States, basis functions, inputs.

    Returns
    -------
    Instance
    """
    if p > n:
        raise ValueError(f"p: must be <= n for a full-column-rank B, got p={p}, n={n}")
    Am = random_hurwitz(rng, n)
    while True:
        B = rng.normal(size=(n, p))
        if np.linalg.svd(B, compute_uv=False)[-1] > 0.2:
            break
    Q = _spd(rng, n)
    P = sla.solve_continuous_lyapunov(Am.T, -Q)
    P = 0.5 * (P + P.T)

    def col(k: int) -> np.ndarray:
        return rng.normal(size=(k, 1))

    return Instance(
        n=n, m=m, p=p, Am=Am, B=B, Q=Q, P=P, Gamma=_spd(rng, m), e=col(n), Delta=col(n),
        eps=col(p), Phi=col(m), Theta=rng.normal(size=(m, p)),
        Theta_star=rng.normal(size=(m, p)), adj=col(n), w_dot=col(p),
        Pdot=rng.normal(size=(n, n)), Sdot=rng.normal(size=(n, p)),
        S=rng.normal(size=(n, p)), nu=float(rng.uniform(0.05, 2.0)),
        omega=rng.uniform(0.3, 4.0, size=p), zeta=rng.uniform(0.2, 1.5, size=p),
    )
