"""oc_mod: the optimal control modification of model-reference adaptive control.

After Nguyen, Krishnakumar and Boskovic, "Robust Optimal Adaptive Control Method with
Large Adaptive Gain" ("the paper"). The symbolic layer (:mod:`oc_mod.symbolic`) derives
the paper's equations as CasADi Functions; an :class:`AdaptiveLoop` describes a closed
loop of the paper's form, and every tool takes one.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # what the names below are, for type checkers and readers
    from oc_mod.analysis import (
        FastAdaptationAnalysis,
        LoopProbe,
        TheoremTask,
        adjoint_along_run,
        analyze,
        fast_limit_curve,
        fast_limit_margin,
        finite_horizon_sweep,
        gain_limit,
        is_spr,
        optimal_adaptation,
        tdm_curve,
        theorem_grid,
        theorem_rows,
    )
    from oc_mod.analysis.delay_margin import delay_margin
    from oc_mod.app.campaign import campaign
    from oc_mod.codegen import write_controller
    from oc_mod.errors import OcModEnvironmentError, OcModInputError
    from oc_mod.laws import MRAC, OCM, Baseline, EpsMod, FastLimit, Law, Projected, SigmaMod
    from oc_mod.loops import Actuators, AdaptiveLoop, Channel, Limit, Robustness
    from oc_mod.models import (
        ReferenceModel,
        gtm_loop,
        gtm_rate_loop,
        rate_loop_gains,
        rohrs_loop,
        scalar_loop,
        two_state_loop,
        wing_rock_loop,
    )
    from oc_mod.numerics import Numerics
    from oc_mod.sim import SimulationResult, simulate, simulate_batch
    from oc_mod.symbolic import (
        derive_fast_limit,
        derive_ocm,
        derive_theorem1,
        law_function,
    )

from oc_mod._version import __version__

__all__ = [
    "MRAC",
    "OCM",
    "Actuators",
    "AdaptiveLoop",
    "Baseline",
    "Channel",
    "EpsMod",
    "FastAdaptationAnalysis",
    "FastLimit",
    "Law",
    "Limit",
    "LoopProbe",
    "Numerics",
    "OcModEnvironmentError",
    "OcModInputError",
    "Projected",
    "ReferenceModel",
    "Robustness",
    "SigmaMod",
    "SimulationResult",
    "TheoremTask",
    "Truth",
    "__version__",
    "adjoint_along_run",
    "analyze",
    "campaign",
    "delay_margin",
    "derive_fast_limit",
    "derive_ocm",
    "derive_theorem1",
    "fast_limit_curve",
    "fast_limit_margin",
    "finite_horizon_sweep",
    "gain_limit",
    "gtm_loop",
    "gtm_rate_loop",
    "is_spr",
    "law_function",
    "optimal_adaptation",
    "rate_loop_gains",
    "rohrs_loop",
    "scalar_loop",
    "simulate",
    "simulate_batch",
    "tdm_curve",
    "theorem_grid",
    "theorem_rows",
    "two_state_loop",
    "wing_rock_loop",
    "write_controller",
]

#: Where each public name lives: ``import oc_mod`` loads none of them (the command line's
#: ``--version`` and ``--help`` stay fast); the first use of a name imports its module.
_WHERE = {
    "FastAdaptationAnalysis": "oc_mod.analysis",
    "LoopProbe": "oc_mod.analysis",
    "adjoint_along_run": "oc_mod.analysis",
    "analyze": "oc_mod.analysis",
    "fast_limit_curve": "oc_mod.analysis",
    "fast_limit_margin": "oc_mod.analysis",
    "finite_horizon_sweep": "oc_mod.analysis",
    "gain_limit": "oc_mod.analysis",
    "is_spr": "oc_mod.analysis",
    "optimal_adaptation": "oc_mod.analysis",
    "tdm_curve": "oc_mod.analysis",
    "TheoremTask": "oc_mod.analysis",
    "theorem_grid": "oc_mod.analysis",
    "theorem_rows": "oc_mod.analysis",
    "delay_margin": "oc_mod.analysis.delay_margin",
    "write_controller": "oc_mod.codegen",
    "OcModEnvironmentError": "oc_mod.errors",
    "OcModInputError": "oc_mod.errors",
    "Numerics": "oc_mod.numerics",
    "Baseline": "oc_mod.laws",
    "EpsMod": "oc_mod.laws",
    "FastLimit": "oc_mod.laws",
    "Law": "oc_mod.laws",
    "MRAC": "oc_mod.laws",
    "OCM": "oc_mod.laws",
    "Projected": "oc_mod.laws",
    "SigmaMod": "oc_mod.laws",
    "campaign": "oc_mod.app.campaign",
    "ReferenceModel": "oc_mod.models",
    "gtm_loop": "oc_mod.models",
    "gtm_rate_loop": "oc_mod.models",
    "rate_loop_gains": "oc_mod.models",
    "scalar_loop": "oc_mod.models",
    "two_state_loop": "oc_mod.models",
    "wing_rock_loop": "oc_mod.models",
    "rohrs_loop": "oc_mod.models",
    "Truth": "oc_mod.loops",
    "SimulationResult": "oc_mod.sim",
    "simulate": "oc_mod.sim",
    "simulate_batch": "oc_mod.sim",
    "Actuators": "oc_mod.loops",
    "AdaptiveLoop": "oc_mod.loops",
    "Channel": "oc_mod.loops",
    "Limit": "oc_mod.loops",
    "Robustness": "oc_mod.loops",
    "derive_fast_limit": "oc_mod.symbolic",
    "derive_ocm": "oc_mod.symbolic",
    "derive_theorem1": "oc_mod.symbolic",
    "law_function": "oc_mod.symbolic",
}


def __getattr__(name: str) -> object:
    """Import a public name (or a subpackage, ``oc_mod.analysis``) on first use."""
    if name.startswith("__"):  # probes such as __wrapped__ are not subpackages
        raise AttributeError(f"module 'oc_mod' has no attribute {name!r}")
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name]), name)
        globals()[name] = value
        return value
    try:
        return importlib.import_module(f"oc_mod.{name}")
    except ModuleNotFoundError as exc:
        if exc.name != f"oc_mod.{name}":
            raise
        raise AttributeError(f"module 'oc_mod' has no attribute {name!r}") from None


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
