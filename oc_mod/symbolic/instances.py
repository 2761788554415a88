"""Random numeric instances of the paper's symbols, for checking identities.

Every instance satisfies the paper's standing assumptions: ``A_m`` Hurwitz, ``Q``,
``Gamma`` symmetric positive definite, ``P`` solving eq. (12), ``B`` of full column rank.
``P`` is computed by SciPy here, independently of the derived (23).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

__all__ = ["Instance", "nudged", "random_instance"]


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
    #: Seeds the further random data of a check (``checks_theory``); kept by :func:`nudged`.
    key: int = 0

    @property
    def Theta_tilde(self) -> np.ndarray:
        """``Theta - Theta*``."""
        return self.Theta - self.Theta_star


def nudged(inst: Instance, ulps: int) -> Instance:
    """``inst`` with every floating-point entry moved ``ulps`` units in the last place.

    Exact zeros stay zero (they are structure, not round-off). A perturbation of round-off
    size only: the identities hold as before, and their residuals
    move as they would on a machine with other round-off (a test regenerates the derivation
    documents this way and finds them identical).

    Parameters
    ----------
    inst : Instance
        The instance.
    ulps : int
        Units in the last place, towards ``+inf`` (positive) or ``-inf`` (negative).

    Returns
    -------
    Instance
    """
    def nudge(x: np.ndarray | float) -> np.ndarray | float:
        y = x
        for _ in range(abs(ulps)):
            y = np.nextafter(y, np.inf if ulps > 0 else -np.inf)
        return np.where(np.asarray(x) == 0, x, y)  # a zero is structure (B = [0; 1]), kept

    changes: dict[str, Any] = {f.name: nudge(getattr(inst, f.name)) for f in fields(inst)
                               if f.name not in ("n", "m", "p", "key")}
    return replace(inst, **changes)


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
    import scipy.linalg as sla  # heavy: imported where the checks need it

    P = sla.solve_continuous_lyapunov(Am.T, -Q)
    P = 0.5 * (P + P.T)

    def col(k: int) -> np.ndarray:
        return rng.normal(size=(k, 1))

    inst = Instance(
        n=n, m=m, p=p, Am=Am, B=B, Q=Q, P=P, Gamma=_spd(rng, m), e=col(n), Delta=col(n),
        eps=col(p), Phi=col(m), Theta=rng.normal(size=(m, p)),
        Theta_star=rng.normal(size=(m, p)), adj=col(n), w_dot=col(p),
        Pdot=rng.normal(size=(n, n)), Sdot=rng.normal(size=(n, p)),
        S=rng.normal(size=(n, p)), nu=float(rng.uniform(0.05, 2.0)),
        omega=rng.uniform(0.3, 4.0, size=p), zeta=rng.uniform(0.2, 1.5, size=p),
    )
    return replace(inst, key=zlib.crc32(inst.e.tobytes() + inst.Phi.tobytes()))
