"""The symbolic layer: the paper's equations, derived once, as named CasADi Functions.

Nothing in this package depends on the rest of ``oc_mod``.
"""

from oc_mod.symbolic.fast_adaptation import FastLimitDerivation, derive_fast_limit
from oc_mod.symbolic.laws import eps1_rate, law_function, mrac_rate, ocm_rate, sigma_rate
from oc_mod.symbolic.lyapunov import Theorem1, derive_theorem1
from oc_mod.symbolic.optimal_control import Dims, OCMDerivation, derive_ocm

__all__ = [
    "Dims",
    "FastLimitDerivation",
    "OCMDerivation",
    "Theorem1",
    "derive_fast_limit",
    "derive_ocm",
    "derive_theorem1",
    "eps1_rate",
    "law_function",
    "mrac_rate",
    "ocm_rate",
    "sigma_rate",
]
