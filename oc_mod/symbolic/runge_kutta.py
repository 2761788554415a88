"""The explicit Runge-Kutta methods the toolkit steps with: their Butcher tableaux.

Data, not code: the simulation's step (:mod:`oc_mod.sim.integrate`) and the discrete
controller of the generated C (:mod:`oc_mod.loops.discrete`) are both built from these.
"""

from __future__ import annotations

__all__ = ["METHODS", "STABILITY_LIMIT"]

#: Butcher tableaux (c, A, b) of the explicit methods offered.
METHODS: dict[str, tuple[tuple[float, ...], tuple[tuple[float, ...], ...], tuple[float, ...]]] = {
    "rk4": ((0.0, 0.5, 0.5, 1.0), ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
            (1 / 6, 1 / 3, 1 / 3, 1 / 6)),
    "heun": ((0.0, 1.0), ((), (1.0,)), (0.5, 0.5)),
    "euler": ((0.0,), ((),), (1.0,)),
}
#: Real-axis stability limit ``|lambda dt|`` of each method.
STABILITY_LIMIT = {"rk4": 2.785, "heun": 2.0, "euler": 2.0}
