"""Theorem 2 with the uncertainty in the loop, for any loop.

Theorem 2 treats ``Theta*' Phi(x) + eps(x)`` as an input of the error dynamics (42). It is
not: it depends on ``x = x_m - e``. The fast-adaptation limit of the *whole* loop (plant
with its true ``f``, actuators, controller with ``u_ad = w_limit(e)``, reference model) is
built from :func:`oc_mod.loops.functions.loop_functions` (law ``"fast_limit"``, whose adaptive
signal is the derived :attr:`oc_mod.symbolic.FastLimitDerivation.w_limit`), its equilibrium under a
zero command found by Newton's method, and its Jacobian there taken by CasADi.

:func:`settles` is the independent check: the same loop simulated from a perturbed
equilibrium, and the growth rate of the deviation measured.

:func:`limit_filters` gives, for the error model, the filters that map ``u = Theta*' Phi +
eps`` to ``e`` and to ``Theta~' Phi`` in the limit (``e = -(sI - A_f)^-1 B u``,
``Theta~' Phi = W_L e - u + eps``) and their peak-to-peak gains (L1 norms of the impulse
responses), which bound ``limsup |e|`` and ``limsup |Theta~' Phi|`` in the limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from oc_mod._np import to_np
from oc_mod.errors import OcModInputError
from oc_mod.laws import Baseline, FastLimit
from oc_mod.loops.functions import loop_functions
from oc_mod.memo import cached
from oc_mod.numerics import Numerics, as_numerics
from oc_mod.sim.run import simulate
from oc_mod.symbolic import derive_fast_limit

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["SETTLE_RATE", "STABLE_TOL", "FastLimitLoop", "LimitFilters", "Settling",
           "fast_limit_closed_loop", "limit_filters", "settles"]

#: An eigenvalue counts as stable when its real part is below ``-STABLE_TOL * max(1, |lambda|)``.
STABLE_TOL = 1e-9
#: The simulated deviation settles when it decays faster than this (1/s): a slower decay over
#: a horizon of tens of seconds cannot be told from a neutral mode.
SETTLE_RATE = 1e-3


@dataclass(frozen=True)
class FastLimitLoop:
    """The fast-adaptation limit of a whole loop, linearised at its equilibrium.

    Attributes
    ----------
    nu : float
        Modification weight.
    states : tuple of str
        The closed-loop states kept (plant, actuators, controller; no weights, no cost).
    equilibrium : numpy.ndarray
        The equilibrium under a zero command.
    A : numpy.ndarray
        The Jacobian there.
    eigenvalues : numpy.ndarray
        Its eigenvalues, largest real part first.
    """

    nu: float
    states: tuple[str, ...]
    equilibrium: np.ndarray
    A: np.ndarray
    eigenvalues: np.ndarray

    @property
    def max_real(self) -> float:
        """The largest real part."""
        return float(self.eigenvalues[0].real)

    @property
    def stable(self) -> bool:
        """Every eigenvalue strictly in the left half-plane (see :data:`STABLE_TOL`)."""
        scale = max(1.0, float(np.max(np.abs(self.eigenvalues))))
        return bool(self.max_real < -STABLE_TOL * scale)

    def not_stable(self) -> np.ndarray:
        """The eigenvalues with non-negative real part (within :data:`STABLE_TOL`)."""
        scale = max(1.0, float(np.max(np.abs(self.eigenvalues))))
        return self.eigenvalues[self.eigenvalues.real >= -STABLE_TOL * scale]

    def describe(self, k: int = 4) -> str:
        """The ``k`` rightmost eigenvalues as text, four significant digits.

        A real or imaginary part within :data:`STABLE_TOL` (relative to the largest modulus)
        of zero prints as ``0``: it is round-off of a neutral mode, and its digits would
        depend on the machine's BLAS.
        """
        zero = STABLE_TOL * max(1.0, float(np.max(np.abs(self.eigenvalues))))

        def part(x: float) -> str:
            return "0" if abs(x) < zero else f"{x:+.4g}"

        def one(v: complex) -> str:
            if abs(v.imag) < zero:
                return part(v.real)
            return f"{part(v.real)}{v.imag:+.4g}j"
        return ", ".join(one(complex(v)) for v in self.eigenvalues[:k])


@cached
def _reduced(loop: AdaptiveLoop, adapted: bool
             ) -> tuple[ca.Function, list[int], tuple[str, ...], int]:
    """``(y, r, nu) -> (y_dot, d y_dot / dy)`` on the kept states, built once per loop."""
    fns = loop_functions(loop, FastLimit() if adapted else Baseline())
    st = fns.states
    ny = st["J"].stop
    y, r, nu = ca.SX.sym("y", ny), ca.SX.sym("r", loop.n_command), ca.SX.sym("nu")
    u_out = fns.rhs(y, r, ca.SX.zeros(loop.p), 0.0, nu)[2]
    f = fns.rhs(y, r, u_out, 0.0, nu)[0]
    keep = [i for part in ("x", "u_act", "xc") for i in range(st[part].start, st[part].stop)]
    names = (tuple(loop.state_names) + tuple(f"u_act{i + 1}" for i in range(st["u_act"].stop
             - st["u_act"].start)) + tuple(f"xc{i + 1}" for i in range(st["xc"].stop
                                                                       - st["xc"].start)))
    fk = f[keep]
    F = ca.Function("fast_limit_loop", [y, r, nu], [fk, ca.jacobian(fk, y)[:, keep]])
    return F, keep, names, ny


@cached
def fast_limit_closed_loop(loop: AdaptiveLoop, nu: float, adapted: bool = True
                           ) -> FastLimitLoop:
    """The whole loop in the fast-adaptation limit, linearised at its equilibrium.

    Memoised per ``(loop, nu, adapted)``: the rows, :func:`settles` and the derivation
    documents share one linearisation (its arrays are read-only).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop (its true ``f`` is in the plant).
    nu : float
        Modification weight.
    adapted : bool, optional
        False: the loop without adaptation, for comparison (``nu`` unused).

    Returns
    -------
    FastLimitLoop

    Raises
    ------
    OcModInputError
        If Newton's method finds no equilibrium.
    """
    F, keep, names, ny = _reduced(loop, bool(adapted))
    y = np.zeros(ny)
    r0 = np.zeros(loop.n_command)
    for _ in range(60):
        val, J = (to_np(v) for v in F(y, r0, nu))
        val = val.ravel()
        if np.linalg.norm(val) <= 1e-12 * max(1.0, float(np.linalg.norm(y))):
            break
        y[keep] -= np.linalg.lstsq(J, val, rcond=None)[0]
    else:
        raise OcModInputError("loop", f"the fast-limit loop at nu = {nu:g} has no equilibrium "
                              "under a zero command that Newton's method finds")
    J = to_np(F(y, r0, nu)[1])
    ev = np.linalg.eigvals(J).astype(complex)
    ev = ev[np.lexsort((ev.imag, -ev.real))]
    eq = y[keep]
    for a in (eq, J, ev):
        a.flags.writeable = False
    return FastLimitLoop(nu=float(nu), states=names, equilibrium=eq, A=J, eigenvalues=ev)


@dataclass(frozen=True)
class Settling:
    """Outcome of :func:`settles`.

    Attributes
    ----------
    rate : float
        Measured growth rate of the deviation from the equilibrium over the second half of
        the run (or of the time it takes to reach round-off), 1/s; ``None`` if the run
        diverged.
    settles : bool
        ``rate < -SETTLE_RATE``.
    tf, dt : float
        Horizon and step of the run.
    note : str
        How it was measured.
    """

    rate: float | None
    settles: bool
    tf: float
    dt: float
    note: str


def settles(loop: AdaptiveLoop, nu: float, *, tf: float = 40.0, numerics: Numerics | None = None,
            amplitude: float = 1e-3) -> Settling:
    """Simulate the fast-limit loop from a perturbed equilibrium and measure the deviation.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    nu : float
        Modification weight.
    tf : float, optional
        Horizon, s.
    numerics : Numerics, optional
        Step (the loop's by default), method, backend (the virtual machine by default).
    amplitude : float, optional
        Size of the perturbation of each plant state (relative to ``1 + |x_eq|``).

    Returns
    -------
    Settling
    """

    lim = fast_limit_closed_loop(loop, nu)
    n, nc = loop.n, loop.controller.n_state
    x_eq = lim.equilibrium[:n]
    xc_eq = lim.equilibrium[len(lim.equilibrium) - nc:]
    delta = amplitude * (1 + np.abs(x_eq)) * np.random.default_rng(0).normal(size=n)
    nm = as_numerics(numerics)
    dt = nm.step(loop.dt)
    res = simulate(loop, FastLimit(nu), tf=tf, numerics=nm.with_(dt=dt), x0=x_eq + delta,
                   xm0=xc_eq, command=lambda t: np.zeros((loop.n_command, np.size(t))))
    how = (f"fast-limit loop at nu = {nu:g} from its equilibrium + {amplitude:g} (1 + |x_eq|) "
           f"in each plant state, zero command, {tf:g} s at dt = {dt:g} s")
    if res.diverged_at is not None:
        return Settling(None, False, tf, dt, f"{how}: diverged at {res.diverged_at:g} s")
    dev = np.linalg.norm(res.generic("x") - x_eq, axis=1)
    t = res.t
    # below the floor the deviation is the round-off of the equilibrium itself: measure
    # up to where it gets there
    floor = max(1e-8 * float(dev[0]), 1e-12 * (1 + float(np.max(np.abs(x_eq), initial=0.0))))
    low = np.flatnonzero(dev <= 1e3 * floor)
    last = int(low[0]) if low.size and low[0] > 10 else t.size - 1
    mid, w = last // 2, max(1, last // 10)
    m_mid, m_end = float(np.max(dev[mid - w:mid + 1])), float(np.max(dev[last - w:last + 1]))
    rate = math.log(m_end / m_mid) / float(t[last] - t[mid])
    upto = (f"{t[last]:g} s, where it reached round-off" if last < t.size - 1
            else f"{t[last]:g} s")
    return Settling(rate, bool(rate < -SETTLE_RATE), tf, dt,
                    f"{how}: growth rate of max |x - x_eq| between 10 % windows ending at "
                    f"{t[mid]:g} s and at {upto}: {rate:+.4g} /s (settles below "
                    f"-{SETTLE_RATE:g} /s)")


@dataclass(frozen=True)
class LimitFilters:
    """The fast limit's filters from ``u = Theta*' Phi + eps`` (error model, Theorem 2).

    Attributes
    ----------
    A_f, B, W_L : numpy.ndarray
        ``e_dot = A_f e - B u``, ``w = W_L e``.
    l1_e, l1_w : numpy.ndarray
        Element-wise L1 norms of the impulse responses from ``u`` to ``e`` (n x p) and to
        ``W_L e - u = Theta~' Phi - eps`` (p x p, the direct ``-I`` included):
        ``limsup |e_i| <= sum_j l1_e[i, j] limsup |u_j|``.
    """

    A_f: np.ndarray
    B: np.ndarray
    W_L: np.ndarray
    l1_e: np.ndarray
    l1_w: np.ndarray

    def gain_w(self, omega: float) -> float:
        """``|H(j omega)|`` (2-norm) of ``u -> W_L e - u``."""
        n = self.A_f.shape[0]
        G = -np.linalg.solve(1j * omega * np.eye(n) - self.A_f, self.B)
        return float(np.linalg.norm(self.W_L @ G - np.eye(self.B.shape[1]), 2))


@cached
def limit_filters(loop: AdaptiveLoop, nu: float, samples: int = 4000) -> LimitFilters:
    """The filters of the fast limit from the derived ``A_f`` and ``W_L`` (kept per loop and
    ``nu``: they do not depend on ``Gamma``, and a theorem grid asks for them at every gain).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop (its error model ``A_m, B, P``).
    nu : float
        Modification weight.
    samples : int, optional
        Points of the trapezoidal rule per decade of the impulse responses.

    Returns
    -------
    LimitFilters
    """
    rm = loop.reference
    fl = derive_fast_limit(rm.n, rm.p)
    A_f = to_np(fl.A_f(rm.P, rm.B, rm.Am, nu))
    W_L = to_np(fl.W_L(rm.P, rm.B, rm.Am, nu))
    lam = np.abs(np.linalg.eigvals(A_f).real)
    # log-spaced times from a tenth of the fastest time constant to 40 of the slowest
    t = np.concatenate([[0.0], np.logspace(math.log10(0.01 / lam.max()),
                                           math.log10(40 / lam.min()), samples)])
    import scipy.linalg as sla  # heavy: imported where the filters are computed

    H = np.stack([sla.expm(A_f * tk) @ rm.B for tk in t])  # e response to -u is -e^{A t} B
    l1_e = np.trapezoid(np.abs(H), t, axis=0)
    l1_w = np.trapezoid(np.abs(np.einsum("ij,tjk->tik", W_L, H)), t, axis=0) + np.eye(rm.p)
    return LimitFilters(A_f=A_f, B=np.asarray(rm.B, float), W_L=W_L, l1_e=l1_e, l1_w=l1_w)
