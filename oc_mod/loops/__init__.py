"""The adaptive-loop spec every tool takes, and its assembly into CasADi Functions."""

from oc_mod.loops.controller import DynamicInversion, MatchedController
from oc_mod.loops.loop import AdaptiveLoop
from oc_mod.loops.parts import Actuators, Channel, Limit, Robustness
from oc_mod.loops.plant import Truth

__all__ = ["Actuators", "AdaptiveLoop", "Channel", "DynamicInversion", "Limit",
           "MatchedController", "Robustness", "Truth"]
