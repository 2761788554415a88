"""The adaptive laws: one family of objects (:mod:`oc_mod.laws.family`) and the registry
of their names (:mod:`oc_mod.laws.registry`).

A law is a frozen object that names its own parameter and holds Section IV's defaults:
``MRAC(gamma)``, ``SigmaMod(gamma, sigma)``, ``EpsMod(gamma, mu)``, ``OCM(gamma, nu)``,
``FastLimit(nu)`` and ``Baseline()``. Every tool takes one.
"""

from oc_mod.laws.family import (
    MRAC,
    OCM,
    PARAMETER_MEANING,
    PARAMETER_RANGE,
    Baseline,
    EpsMod,
    FastLimit,
    Law,
    SigmaMod,
)
from oc_mod.laws.projected import Projected
from oc_mod.laws.registry import (
    ALIASES,
    KINDS,
    LAWS,
    as_law,
    law_from_fields,
    law_from_name,
    law_parameter_of,
    row_law_parameter,
)

__all__ = [
    "ALIASES",
    "KINDS",
    "LAWS",
    "MRAC",
    "OCM",
    "PARAMETER_MEANING",
    "PARAMETER_RANGE",
    "Baseline",
    "EpsMod",
    "FastLimit",
    "Law",
    "Projected",
    "SigmaMod",
    "as_law",
    "law_from_fields",
    "law_from_name",
    "law_parameter_of",
    "row_law_parameter",
]
