"""Rows of the theorem checks that put ``Theta*' Phi(x)`` in the loop.

* Theorem 2's fast-adaptation limit of the *whole* loop, linearised and simulated
  (:mod:`oc_mod.analysis.fast_limit_loop`);
* the OCM equilibrium under a step command: ``Theta' Phi`` against the derived equilibrium
  (:attr:`oc_mod.symbolic.bounds.Bounds.ocm_equilibrium`), which is ``Theta*' Phi / (1 + nu)``
  and not ``Theta*' Phi``, and ``|e|`` against its ``nu / (1 + nu)`` scale.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from oc_mod.analysis.fast_limit_loop import (
    SETTLE_RATE,
    FastLimitLoop,
    fast_limit_closed_loop,
    settles,
)
from oc_mod.analysis.theorem_constants import known_theta_star
from oc_mod.errors import OcModInputError
from oc_mod.laws import OCM
from oc_mod.memo import cached
from oc_mod.numerics import Backend, Numerics
from oc_mod.sim.run import simulate
from oc_mod.symbolic.bounds import derive_bounds

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.analysis.theorems import TheoremTask
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["EQUILIBRIUM_RTOL", "command_scale", "equilibrium_rows", "fast_limit_rows",
           "step_of"]

#: How close the OCM's final ``Theta' Phi`` and ``|e|`` must be to the derived equilibrium.
EQUILIBRIUM_RTOL = 0.02


def command_scale(loop: AdaptiveLoop) -> np.ndarray:
    """Each command channel's peak ``|r|`` over the loop's own command and horizon (sampled
    at its step): the default step of the OCM equilibrium rows, in the loop's units (1 for
    a loop without a command).

    A step of 1 loop unit suits the benchmarks, but on a loop in radians it drives the
    actuators onto their stops; the loop's own command says what it is built to follow.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.

    Returns
    -------
    numpy.ndarray, shape (n_command,)
    """
    t = loop.dt * np.arange(round(loop.tf / loop.dt) + 1)
    peak = np.max(np.abs(loop.command_values(t)), axis=1)
    return peak if np.any(peak > 0) else np.ones(loop.n_command)


def step_of(step_command: float | tuple[float, ...] | None, loop: AdaptiveLoop) -> np.ndarray:
    """The equilibrium rows' step: as given (one value or one per channel), or
    :func:`command_scale`.

    Parameters
    ----------
    step_command : float, tuple of float or None
        :attr:`oc_mod.analysis.theorems.TheoremTask.step_command`.
    loop : AdaptiveLoop
        The loop.

    Returns
    -------
    numpy.ndarray, shape (n_command,)
    """
    if step_command is None:
        return command_scale(loop)
    arr = np.broadcast_to(np.asarray(step_command, dtype=float), (loop.n_command,)) \
        if np.size(step_command) in (1, loop.n_command) else None
    if arr is None or not np.all(np.isfinite(arr)):
        raise OcModInputError("step_command", f"must be one finite number or one per command "
                              f"channel ({loop.n_command}), got {step_command!r}")
    return np.array(arr)


def fast_limit_rows(task: TheoremTask, loop: AdaptiveLoop, base: dict
                    ) -> tuple[list[dict], FastLimitLoop]:
    """The two rows of Theorem 2 with ``Theta*' Phi(x)`` in the loop, and the linearisation.

    Parameters
    ----------
    task : TheoremTask
        Weight, horizon, backend.
    loop : AdaptiveLoop
        The loop.
    base : dict
        Fields every row starts from.

    Returns
    -------
    rows : list of dict
    lim : FastLimitLoop
    """
    lim, ref, sim = _fast_limit_evidence(loop, task.nu, task.tf, task.backend)
    bad = lim.not_stable()
    note = (f"eigenvalues of the whole loop as Gamma -> inf, linearised at its equilibrium under "
            f"a zero command (rightmost first): {lim.describe()}"
            + (f"; not in the open left half-plane: {len(bad)}" if bad.size else "")
            + f"; the loop without adaptation: {ref}")
    agree = "confirms" if sim.settles == lim.stable else "refutes"
    rows = [{**base, "theorem": "2: fast-limit closed loop with Theta*' Phi(x) stable",
             "bound": 0.0, "observed": lim.max_real,
             "margin": -lim.max_real, "holds": lim.stable, "note": note, "constants": {}},
            {**base, "theorem": "2: fast-limit closed loop settles (simulation)",
             "bound": -SETTLE_RATE, "observed": sim.rate,
             "margin": None if sim.rate is None else -SETTLE_RATE - sim.rate,
             "holds": sim.settles, "note": f"{sim.note}; {agree} the linearised verdict",
             "constants": {}}]
    return rows, lim


@cached
def _fast_limit_evidence(loop: AdaptiveLoop, nu: float, tf: float, backend: Backend
                         ) -> tuple:
    """The linearised limit, the loop without adaptation and the simulated settling: they do
    not depend on ``Gamma``, so a theorem grid computes them once per loop and ``nu``."""

    lim = fast_limit_closed_loop(loop, nu)
    try:
        ref = fast_limit_closed_loop(loop, nu, adapted=False).describe(2)
    except OcModInputError:
        ref = "no equilibrium found"
    return lim, ref, settles(loop, nu, tf=tf, numerics=Numerics(backend=backend))


def equilibrium_rows(task: TheoremTask, loop: AdaptiveLoop, base: dict, settled: bool
                     ) -> list[dict]:
    """The OCM equilibrium under a step command: the bias of ``Theta' Phi`` and the scale of
    ``e``.

    Parameters
    ----------
    task : TheoremTask
        Gain, weight, horizon, step, backend.
    loop : AdaptiveLoop
        The loop (``Theta*`` known).
    base : dict
        Fields every row starts from.
    settled : bool
        Whether the fast-limit loop is stable (otherwise the state ramps: said in the notes).

    Returns
    -------
    list of dict
        Empty if the run diverged.
    """

    step = step_of(task.step_command, loop)
    res = simulate(loop, OCM(task.gamma, task.nu), tf=task.tf,
                   numerics=task.numerics.with_(dt=task.step), extended=True,
                   command=lambda t: np.repeat(step[:, None], np.size(t), axis=1))
    if res.diverged_at is not None:
        return []
    rm, m, p = loop.reference, loop.m, loop.p
    Phi, eps = res.generic("Phi")[-1], res.generic("eps")[-1]
    w_star = known_theta_star(loop).T @ Phi
    w = res.generic("Theta")[-1].reshape(m, p, order="F").T @ Phi
    w_eq, e_eq = (np.asarray(v, float).ravel() for v in derive_bounds(rm.n, m, p)
                  .ocm_equilibrium(w_star, eps, rm.P, rm.B, rm.Am, task.nu))
    late = res.t >= 0.5 * task.tf
    e_late = float(np.max(np.linalg.norm(res.generic("e")[late], axis=1)))
    dw = float(np.linalg.norm(w - w_eq)) / max(float(np.linalg.norm(w_eq)), 1e-300)
    de = abs(e_late - float(np.linalg.norm(e_eq))) / max(float(np.linalg.norm(e_eq)), 1e-300)
    shape = "" if settled else ("; the fast-limit loop is not stable, so the state has no "
                                "equilibrium (it ramps): the ratio tends to the formula as "
                                "Theta*' Phi grows")
    nu = task.nu
    scale = float(np.linalg.norm(np.linalg.solve(rm.Am, rm.B @ (w_star + eps))))
    rows = [{**base, "theorem": "OCM: Theta' Phi -> Theta*' Phi / (1 + nu)",
             "bound": EQUILIBRIUM_RTOL, "observed": dw, "margin": EQUILIBRIUM_RTOL - dw,
             "holds": dw <= EQUILIBRIUM_RTOL,
             "note": f"step command {_vec(step)}: final Theta' Phi = {_vec(w)} against the "
                     f"derived equilibrium (K' + nu K)^-1 K' (Theta*' Phi + eps) = {_vec(w_eq)} "
                     f"(Theta*' Phi / (1 + nu) = {_vec(w_star / (1 + nu))}); observed is the "
                     f"relative distance; Theta does not converge to Theta*{shape}",
             "constants": {}},
            {**base, "theorem": "OCM: limsup |e| scales with nu / (1 + nu)",
             "bound": EQUILIBRIUM_RTOL, "observed": de, "margin": EQUILIBRIUM_RTOL - de,
             "holds": de <= EQUILIBRIUM_RTOL,
             "note": f"step command: limsup |e| = {e_late:.5g} against the derived equilibrium's "
                     f"|e| = {np.linalg.norm(e_eq):.5g}; limsup |e| (1 + nu) / nu = "
                     f"{e_late * (1 + nu) / nu:.5g} against |A_m^-1 B (Theta*' Phi + eps)| = "
                     f"{scale:.5g} (p = 1: equal; nearly independent of Gamma). Theta*' Phi is "
                     f"taken at the equilibrium state, which moves with nu when Phi depends on "
                     f"x, so |e| is nu / (1 + nu) times a nu-dependent factor (Phi = x on "
                     f"scalar_linear: |e| = 2 nu r / (1 - nu)){shape}",
             "constants": {}}]
    return rows


def _vec(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{x:.5g}" for x in np.ravel(v)) + "]"
