"""Models: reference models of the error dynamics (and, later, plants)."""

from oc_mod.models.reference import ReferenceModel, gtm_rate_loop, rate_loop_gains

__all__ = ["ReferenceModel", "gtm_rate_loop", "rate_loop_gains"]
