"""Whose a divergence is, the loop's or the integrator's, decided by evidence.

A numerical blow-up moves with the step; a physical one does not. And the stiffness
ratio at the blow-up itself is set by the blow-up, whatever caused it: the evidence is
the ratio before it (:attr:`oc_mod.SimulationResult.stiffness_before`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, cast

from oc_mod.errors import OcModInputError
from oc_mod.numerics import Method, Numerics, WeightStep
from oc_mod.sim.result import SimulationResult
from oc_mod.sim.run import simulate

__all__ = ["DivergenceEvidence", "whose_divergence"]


@dataclass(frozen=True)
class DivergenceEvidence:
    """Whose a divergence is, and why.

    Attributes
    ----------
    limited_by : str
        ``"loop"`` or ``"integrator"``.
    at_half_step : float or None
        When the run at half the step diverges (``None``: it stays in range).
    moved : bool
        Whether the divergence moved with the step (by more than two steps or 1 %).
    text : str
        One line: the verdict and the evidence that decided it.
    """

    limited_by: str
    at_half_step: float | None
    moved: bool
    text: str


def whose_divergence(res: SimulationResult, *, x0: Any = None) -> DivergenceEvidence:
    """Re-run a diverged ``res`` at half its step and read the evidence.

    Parameters
    ----------
    res : SimulationResult
        A run of :func:`oc_mod.simulate` that diverged.
    x0 : array_like, optional
        Its initial state, when it was given to the run.

    Returns
    -------
    DivergenceEvidence
    """
    if res.diverged_at is None or res.loop is None:
        raise OcModInputError("res", "is not a diverged run of simulate (nothing to decide)")
    ws = cast(WeightStep, "exact" if res.weight_step == "none" else res.weight_step)
    numerics = Numerics(dt=res.dt / 2, method=cast(Method, res.method), weight_step=ws,
                        backend=res.meta.get("backend", "vm"))
    half = simulate(res.loop, res.law, tf=res.tf, delay=res.delay, x0=x0, numerics=numerics)
    moved = half.diverged_at is None or abs(half.diverged_at - res.diverged_at) > max(
        2 * res.dt, 0.01 * res.diverged_at)
    at_half = ("in range at half the step" if half.diverged_at is None else
               f"at half the step it diverges at {half.diverged_at:g} s")
    ratio = (f"stiffness ratio {res.stiffness_before:.3g} before the blow-up against the "
             f"step's bound {res.stiffness_bound:.3g} ({res.stiffness:.3g} at the blow-up "
             "itself)") if res.stiffness_before is not None else "no weights"
    if moved or res.numerics()["limited_by"] == "integrator":
        hint = "; a smaller --dt" + ("" if res.weight_step in ("exact", "none")
                                     else " or --weight-step exact")
        return DivergenceEvidence("integrator", half.diverged_at, moved,
                                  f"NUMERICAL: {at_half}; {ratio}{hint}")
    return DivergenceEvidence("loop", half.diverged_at, moved,
                              f"the loop's, not the integrator's: {at_half}, and {ratio}")
