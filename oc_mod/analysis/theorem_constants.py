"""The constants of the bounds, measured along a run, and the spectrum behind (70).

The structural constants come from :func:`oc_mod.symbolic.bounds.structural_constants`,
``Delta_1``, ``Delta_2``, ``e_W``, ``w_W`` from the derived Functions
(:func:`oc_mod.symbolic.bounds.derive_bounds`); what is measured here is what only the
run knows: ``delta_eps = sup |eps|``, ``varphi = sup |Theta*' Phi|``, ``sigma_t = sup
|d(Theta' Phi)/dt|``, ``beta = sup |Theta~' Phi_dot|`` (element-wise sups, then 2-norms, as
Lemma 2 and Theorem 3 use ``|.|``), ``gamma = inf_t (1/T0) int Phi' Gamma Phi``, and the
same sups over the second half of the run (``*_late``) for the statements about
``limsup``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.symbolic import derive_theorem1
from oc_mod.symbolic.bounds import derive_bounds, structural_constants

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.analysis.fast_limit_loop import LimitFilters
    from oc_mod.loops.loop import AdaptiveLoop
    from oc_mod.sim.result import SimulationResult

__all__ = [
    "known_theta_star",
    "loop_constants",
    "measured_constants",
    "moving_average",
    "spectrum_note",
    "vdot_at",
]


def known_theta_star(loop: AdaptiveLoop) -> np.ndarray:
    """``Theta*`` of ``loop``, or a clear error when the loop does not know it.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.

    Returns
    -------
    numpy.ndarray, shape (m, p)
    """
    if loop.theta_star is None:
        raise OcModInputError("theta_star", f"of {loop.name} is unknown: the bounds and the "
                              "equilibrium need it (AdaptiveLoop(theta_star=...))")
    return loop.theta_star


def loop_constants(loop: AdaptiveLoop, nu: float) -> dict[str, float]:
    """The structural constants of ``loop``'s error model.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    nu : float
        Modification weight.

    Returns
    -------
    dict
        See :func:`oc_mod.symbolic.bounds.structural_constants`.
    """
    rm = loop.reference
    return structural_constants(rm.Am, rm.B, rm.P, rm.Q, nu)


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Means of every window of ``n`` consecutive samples (``np.convolve(x, ones(n)/n,
    "valid")``) by a running sum: O(len(x)) instead of O(len(x) n).

    Parameters
    ----------
    x : numpy.ndarray, shape (N,)
        Samples (non-negative here: the running sum loses no digits that matter).
    n : int
        Window length, ``1 <= n <= N``.

    Returns
    -------
    numpy.ndarray, shape (N - n + 1,)
    """
    cs = np.concatenate([[0.0], np.cumsum(x, dtype=float)])
    return (cs[n:] - cs[:-n]) / n


def _sup(v: np.ndarray) -> float:
    """2-norm of the element-wise sup over time (``v`` is channels x samples)."""
    return float(np.linalg.norm(np.max(np.abs(v), axis=1))) if v.size else 0.0


def measured_constants(loop: AdaptiveLoop, res: SimulationResult, gamma: float, nu: float,
                       T0: float) -> dict[str, Any]:
    """Every constant of the bounds, the measured ones from the run ``res``.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop (``Theta*`` known).
    res : SimulationResult
        The run, with extended recording.
    gamma, nu : float
        Gain and modification weight.
    T0 : float
        Window of the persistent-excitation average (Assumption 2, Theorem 3's ``gamma``).

    Returns
    -------
    dict
        The structural constants and ``delta_eps``, ``varphi``, ``sigma_t``, ``gamma``
        (``None`` when the run is shorter than ``T0``), ``beta``, ``varphi_late``,
        ``delta_eps_late``, ``Delta_1``, ``Delta_2``, ``e_W``, ``w_W``.
    """
    c: dict[str, Any] = dict(loop_constants(loop, nu))  # floats; None where unmeasured
    m, p = loop.m, loop.p
    theta_star = known_theta_star(loop)
    Phi, eps = res.generic("Phi").T, res.generic("eps").T
    Theta = res.generic("Theta").T.reshape(m, p, -1, order="F")
    w = np.einsum("mpt,mt->pt", Theta, Phi)  # Theta' Phi
    w_star = theta_star.T @ Phi
    dt = res.dt
    late = res.t >= 0.5 * res.t[-1]
    c["delta_eps"], c["varphi"] = _sup(eps), _sup(w_star)
    c["delta_eps_late"], c["varphi_late"] = _sup(eps[:, late]), _sup(w_star[:, late])
    c["sigma_t"] = _sup(np.gradient(w, dt, axis=1))
    Theta_t = Theta - theta_star[:, :, None]
    c["beta"] = _sup(np.einsum("mpt,mt->pt", Theta_t, np.gradient(Phi, dt, axis=1)))
    pgp = gamma * np.sum(Phi**2, axis=0)  # Phi' Gamma Phi, Gamma = gamma I
    n_w = max(1, round(T0 / dt))
    c["gamma"] = float(np.min(moving_average(pgp, n_w))) if pgp.size > n_w else None
    b = derive_bounds(loop.reference.n, m, p)
    c["Delta_1"] = float(b.Delta_1_28(c["lambda_max_P"], c["norm_B"], c["delta_eps"],
                                      c["lambda_min_Q"]))
    c["Delta_2"] = float(b.Delta_2_29(c["sigma_BPAinvB"], c["varphi"], c["c2"]))
    e_W, w_W = b.radii_W(c["lambda_min_Q"], c["c2"], nu, c["Delta_1"], c["Delta_2"])
    c["e_W"], c["w_W"] = float(e_W), float(w_W)
    return c


def spectrum_note(res: SimulationResult, loop: AdaptiveLoop, filters: LimitFilters) -> str:
    """The measured spectrum of ``Theta~' Phi`` against the filter (69) assumes.

    The step (68)-(69) takes the steady state of a comparison system driven by constants:
    ``Theta~' Phi`` at its DC value. In the fast limit ``Theta~' Phi = H(s) u + eps``, ``u =
    Theta*' Phi + eps``, with ``H = W_L G - I`` (:class:`LimitFilters`), whose gain rises from
    ``|H(0)|`` to 1 at high frequency: not a low-pass filter.

    Parameters
    ----------
    res : SimulationResult
        The run (extended recording).
    loop : AdaptiveLoop
        The loop.
    filters : LimitFilters
        The fast limit's filters at the run's ``nu``.

    Returns
    -------
    str
    """
    late = res.t >= 0.5 * res.t[-1]
    wt = res.generic("w_tilde")[late]
    u = (res.generic("Phi")[late] @ known_theta_star(loop)) + res.generic("eps")[late]
    wt, u = wt - wt.mean(axis=0), u - u.mean(axis=0)
    W, U = np.fft.rfft(wt, axis=0), np.fft.rfft(u, axis=0)
    f = np.fft.rfftfreq(wt.shape[0], res.dt) * 2 * np.pi
    k = 1 + int(np.argmax(np.linalg.norm(W[1:], axis=1)))
    measured = float(np.linalg.norm(W[k])) / max(float(np.linalg.norm(U[k])), 1e-300)
    # power at frequencies Theta*' Phi + eps does not carry: made by the loop itself (the
    # adaptation rate Phi' Gamma Phi varies along the period), no linear filter's doing
    pw, pu = np.sum(np.abs(W) ** 2, axis=1), np.sum(np.abs(U) ** 2, axis=1)
    new = float(np.sum(pw[pu < 1e-4 * pu.max()]) / max(np.sum(pw), 1e-300))
    return (f"spectrum of Theta~' Phi over the second half: dominant at {f[k]:.3g} rad/s, "
            f"measured |Theta~'Phi / (Theta*'Phi + eps)| there {measured:.3g}; the fast "
            f"limit's filter H = W_L G - I has |H| {filters.gain_w(f[k]):.3g} there and "
            f"{filters.gain_w(0.0):.3g} at DC, the value the steady state (69) uses: (70) "
            f"treats Theta~' Phi as low-pass filtered, and it is not; {100 * new:.0f} % of its "
            "power lies at frequencies Theta*' Phi + eps does not carry (below 1e-4 of its peak "
            "power)")


def vdot_at(problem: AdaptiveLoop, res: SimulationResult, gamma: float, nu: float,
             idx: np.ndarray) -> np.ndarray:
    """CasADi's ``V_dot`` (Theorem 1) at the samples ``idx`` of the run.

    Parameters
    ----------
    problem : AdaptiveLoop
        A loop with a known ``Theta*``.
    res : SimulationResult
        Its run, extended (``e``, ``Theta``, ``Phi``, ``eps`` recorded).
    gamma, nu : float
        The OCM's gain and weight.
    idx : numpy.ndarray
        Sample indices.

    Returns
    -------
    numpy.ndarray
    """
    rm = problem.reference
    n, m, p = rm.n, problem.m, problem.p
    N = int(idx.size)
    if N == 0:
        return np.zeros(0)
    f = derive_theorem1(n, m, p).Vdot
    Theta = res.generic("Theta").T[:, idx].reshape(m, p, N, order="F")
    theta_star = known_theta_star(problem)
    Theta_t = Theta - theta_star[:, :, None]
    out = f.map(N)(res.generic("e").T[:, idx],
                   np.concatenate([Theta_t[:, :, k] for k in range(N)], axis=1),
                   np.tile(theta_star, (1, N)), res.generic("Phi").T[:, idx],
                   res.generic("eps").T[:, idx], rm.Am, rm.B, rm.P, nu, gamma * np.eye(m))
    return np.asarray(ca.DM(out)).ravel()
