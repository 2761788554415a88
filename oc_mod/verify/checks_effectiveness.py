"""Checks of Theorem 1's argument with an unknown control effectiveness ``Lambda``
(:mod:`oc_mod.symbolic.effectiveness`, a toolkit extension).

Each instance gets a positive diagonal ``Lambda`` drawn from a generator seeded by the
instance itself (entries in ``[0.2, 2]``), so the other checks' instances do not change.
"""

from __future__ import annotations

import numpy as np

from oc_mod._np import to_np
from oc_mod.symbolic.effectiveness import derive_effectiveness
from oc_mod.symbolic.instances import Instance
from oc_mod.verify._checktypes import Numeric, Pair

__all__ = ["EFFECTIVENESS_CHECKS"]

_G = "Unknown control effectiveness (toolkit extension)"
#: The second entry of the diagonal Lambda = diag(1, t) that the sign check tries.
_STRETCH = (1.0, 10.0, 100.0, 1e3, 1e4)


def _lam(i: Instance) -> np.ndarray:
    return np.random.default_rng(1000 + i.key).uniform(0.2, 2.0, i.p)


def _args(i: Instance, nu: float) -> list:
    return [i.e, i.Theta - i.Theta_star, i.Theta_star, i.Phi, i.eps, i.Am, i.B, i.P, nu,
            i.Gamma, _lam(i)]


def _vdot(i: Instance) -> Pair:
    f = derive_effectiveness(i.n, i.m, i.p)
    a = _args(i, i.nu)
    return f.Vdot(*a), f.Vdot_reduced(*a)


def _vdot_mrac(i: Instance) -> Pair:
    f = derive_effectiveness(i.n, i.m, i.p)
    e, P, B, eps, lam = i.e, i.P, i.B, i.eps, _lam(i)
    Q = -(P @ i.Am + i.Am.T @ P)
    return f.Vdot(*_args(i, 0.0)), -(e.T @ Q @ e) - 2 * e.T @ P @ B @ np.diag(lam) @ eps


def _vdot_damped(i: Instance) -> Pair:
    f = derive_effectiveness(i.n, i.m, i.p)
    a = _args(i, abs(i.nu) + 0.1)  # sigma or mu > 0 in the nu slot
    return (np.concatenate([np.ravel(to_np(v)) for v in f.Vdot_damped(*a)]),
            np.concatenate([np.ravel(to_np(v)) for v in f.Vdot_damped_reduced(*a)]))


def _largest(i: Instance, lam: np.ndarray) -> float:
    S = to_np(derive_effectiveness(i.n, i.m, i.p).sym_K_Lambda(i.P, i.Am, i.B, lam))
    return float(np.linalg.eigvalsh(0.5 * (S + S.T))[-1])


def _scalar_sign(i: Instance) -> Pair:
    return max(_largest(i, np.full(i.p, float(_lam(i)[0]))), 0.0), 0.0


def _diagonal_sign(i: Instance) -> Pair:
    # Lambda = diag(1, t, 1, ...): the largest eigenvalue over the stretches tried
    worst = max(_largest(i, np.r_[1.0, t, np.ones(i.p - 2)]) for t in _STRETCH)
    return max(worst, 0.0), 0.0


EFFECTIVENESS_CHECKS: tuple[Numeric, ...] = (
    Numeric("lambda_vdot", _G, "(30)-(37) with Lambda", "with x' = A x + B Lambda (u + f), "
            "V = e' P e + trace(Theta~' Gamma^-1 Theta~ Lambda) and law (11) on the designer's "
            "B: Vdot = -e' Q e - 2 e' P B Lambda eps + 2 nu w' (B' P A_m^-1 B Lambda) w~ (the "
            "cross term cancels for any positive diagonal Lambda)", _vdot),
    Numeric("lambda_vdot_mrac", _G, "(30)-(37) with Lambda", "MRAC (nu = 0): Vdot = -e' Q e - "
            "2 e' P B Lambda eps, the known-B form with eps weighted by Lambda", _vdot_mrac),
    Numeric("lambda_vdot_damped", _G, "(30)-(37) with Lambda", "sigma and eps1 (Table 1): "
            "Vdot = -e' Q e - 2 e' P B Lambda eps - 2 c trace(Theta~' Theta Lambda), c = "
            "sigma or mu ||e' P B||: the damping keeps its sign for any positive diagonal "
            "Lambda", _vdot_damped),
    Numeric("lambda_scalar_sign", _G, "(34) with Lambda", "Lambda = lambda I: sym(B' P A_m^-1 "
            "B Lambda) = lambda sym(B' P A_m^-1 B) is negative definite: the OCM argument "
            "holds, its constants scaled by lambda", _scalar_sign, tol=0.0),
    Numeric("lambda_diagonal_sign", _G, "(34) with Lambda", "p >= 2, Lambda = diag(1, t) for t "
            "up to 1e4: sym(B' P A_m^-1 B Lambda) negative definite (refuted: a general "
            "diagonal Lambda can make the OCM term indefinite, and Theorem 1's argument then "
            "does not apply)", _diagonal_sign, tol=0.0, expect=False, any_fails=True,
            when=lambda n, m, p: p >= 2),
)
