"""oc_mod: the optimal control modification of model-reference adaptive control.

After Nguyen, Krishnakumar and Boskovic, "Robust Optimal Adaptive Control Method with
Large Adaptive Gain" ("the paper"). The symbolic layer (:mod:`oc_mod.symbolic`) derives
the paper's equations as CasADi Functions; everything else is built from it.
"""

from oc_mod.analysis import FastAdaptationAnalysis, analyze, is_spr
from oc_mod.errors import OcModInputError
from oc_mod.laws import AdaptiveLaw
from oc_mod.models import ReferenceModel, gtm_rate_loop, rate_loop_gains
from oc_mod.symbolic import (
    derive_fast_limit,
    derive_ocm,
    derive_theorem1,
    law_function,
)

__version__ = "0.1.0"

__all__ = [
    "AdaptiveLaw",
    "FastAdaptationAnalysis",
    "OcModInputError",
    "ReferenceModel",
    "__version__",
    "analyze",
    "derive_fast_limit",
    "derive_ocm",
    "derive_theorem1",
    "gtm_rate_loop",
    "is_spr",
    "law_function",
    "rate_loop_gains",
]
