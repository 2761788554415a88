"""Models: reference models of the error dynamics, and the loops the toolkit ships."""

from oc_mod.models.benchmarks import scalar_loop, two_state_loop, wing_rock_loop
from oc_mod.models.gtm import SurfaceActuators, Trim
from oc_mod.models.gtm_loop import gtm_loop
from oc_mod.models.reference import ReferenceModel, gtm_rate_loop, rate_loop_gains
from oc_mod.models.rohrs import rohrs_loop
from oc_mod.models.theorem_loops import theorem_loops

__all__ = ["ReferenceModel", "SurfaceActuators", "Trim", "gtm_loop", "gtm_rate_loop",
           "rate_loop_gains", "rohrs_loop", "scalar_loop", "theorem_loops", "two_state_loop",
           "wing_rock_loop"]
