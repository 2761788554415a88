"""The adaptive laws, one module each, and the registry of their names
(:mod:`oc_mod.laws.registry`).

A law is a frozen object that names its own parameter and holds Section IV's defaults:
``MRAC(gamma)``, ``SigmaMod(gamma, sigma)``, ``EpsMod(gamma, mu)``, ``OCM(gamma, nu)``,
``FastLimit(nu)`` and ``Baseline()``; :class:`Projected` modifies any of the adapting ones.
What every law is and can do is :class:`~oc_mod.laws.base.Law`. Every tool takes one.
"""

from oc_mod.laws.base import PARAMETER_RANGE, Law
from oc_mod.laws.baseline import Baseline
from oc_mod.laws.eps_mod import EpsMod
from oc_mod.laws.fast_limit import FastLimit
from oc_mod.laws.mrac import MRAC
from oc_mod.laws.ocm import OCM
from oc_mod.laws.projected import Projected
from oc_mod.laws.registry import (
    ALIASES,
    CONTROLLERS,
    DEFAULT_LAW,
    KINDS,
    LAWS,
    PARAMETER_MEANING,
    as_law,
    law_from_fields,
    law_from_name,
    law_parameter_of,
    row_law_parameter,
)
from oc_mod.laws.sigma_mod import SigmaMod

__all__ = [
    "ALIASES",
    "CONTROLLERS",
    "DEFAULT_LAW",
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
