"""The random quantities the checks of Section II's theory add to each instance
(``dPhi/dx``, ``x_m_dot``, ``Phi_dot``, ``gamma``, positive ``varphi``, ``beta``,
``delta_eps``), and the small helpers those checks share."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from oc_mod._np import to_np
from oc_mod.memo import cached
from oc_mod.symbolic.bounds import structural_constants
from oc_mod.symbolic.instances import Instance
from oc_mod.verify._checktypes import Pair


@dataclass(frozen=True)
class _Extra:
    J: np.ndarray
    xm_dot: np.ndarray
    Phi_dot: np.ndarray
    gamma: float
    varphi: np.ndarray
    beta: np.ndarray
    delta_eps: np.ndarray
    F: np.ndarray


@cached
def _extra_of(key: int, n: int, m: int, p: int) -> _Extra:
    rng = np.random.default_rng(key)
    return _Extra(J=rng.normal(size=(m, n)), xm_dot=rng.normal(size=(n, 1)),
                  Phi_dot=rng.normal(size=(m, 1)), gamma=float(rng.uniform(0.5, 50.0)),
                  varphi=rng.uniform(0.1, 2.0, size=(p, 1)), beta=rng.uniform(0.1, 2.0, (p, 1)),
                  delta_eps=rng.uniform(0.0, 1.0, size=(p, 1)), F=rng.normal(size=(p, n)))


def state_of(i: Instance) -> _Extra:
    return _extra_of(i.key, i.n, i.m, i.p)


def num(v: Any) -> np.ndarray:
    return np.atleast_1d(to_np(v)).astype(float).ravel()


def norm(v: object) -> float:
    return float(np.linalg.norm(num(v)))


def excess(value: float, bound: float) -> Pair:
    """An inequality ``value <= bound`` as a residual: the relative excess, 0 when it holds."""
    return max(value - bound, 0.0) / max(1.0, abs(bound)), 0.0


def constant(i: Instance, nu: float | None = None) -> dict[str, float]:
    return structural_constants(i.Am, i.B, i.P, i.Q, i.nu if nu is None else nu)


# --- Proposition 1: (21)-(22), (26) ---------------------------------------------------------

def w_star(i: Instance) -> np.ndarray:
    return i.Theta_star.T @ i.Phi
