"""oc_mod: the optimal control modification of model-reference adaptive control.

After Nguyen, Krishnakumar and Boskovic, "Robust Optimal Adaptive Control Method with
Large Adaptive Gain" ("the paper"). The symbolic layer (:mod:`oc_mod.symbolic`) derives
the paper's equations as CasADi Functions; an :class:`AdaptiveLoop` describes a closed
loop of the paper's form, and every tool takes one.
"""

from oc_mod.analysis import (
    FastAdaptationAnalysis,
    LoopProbe,
    analyze,
    fast_limit_margin,
    gain_limit,
    is_spr,
    tdm_curve,
    theorem_grid,
    theorem_rows,
)
from oc_mod.analysis.delay_search import delay_margin
from oc_mod.codegen import write_controller
from oc_mod.errors import OcModInputError
from oc_mod.laws import AdaptiveLaw
from oc_mod.models import (
    ReferenceModel,
    gtm_loop,
    gtm_rate_loop,
    rate_loop_gains,
    scalar_loop,
    two_state_loop,
    wing_rock_loop,
)
from oc_mod.sim import SimulationResult, simulate, simulate_batch
from oc_mod.spec import Actuators, AdaptiveLoop, Channel, Limit, Robustness
from oc_mod.symbolic import (
    derive_fast_limit,
    derive_ocm,
    derive_theorem1,
    law_function,
)

__version__ = "0.3.0"

__all__ = [
    "Actuators",
    "AdaptiveLaw",
    "AdaptiveLoop",
    "Channel",
    "FastAdaptationAnalysis",
    "Limit",
    "LoopProbe",
    "OcModInputError",
    "ReferenceModel",
    "Robustness",
    "SimulationResult",
    "__version__",
    "analyze",
    "delay_margin",
    "derive_fast_limit",
    "derive_ocm",
    "derive_theorem1",
    "fast_limit_margin",
    "gain_limit",
    "gtm_loop",
    "gtm_rate_loop",
    "is_spr",
    "law_function",
    "rate_loop_gains",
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
