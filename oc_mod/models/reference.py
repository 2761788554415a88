"""The reference model of eq. (12) and the GTM rate loop of eqs. (86)-(87).

They live in :mod:`oc_mod.loops.reference` (the loop definition owns its reference model);
this module keeps the names where they were.
"""

from oc_mod.loops.reference import (
    GTM_OMEGA,
    GTM_ZETA,
    ReferenceModel,
    gtm_rate_loop,
    rate_loop_gains,
)

__all__ = ["GTM_OMEGA", "GTM_ZETA", "ReferenceModel", "gtm_rate_loop", "rate_loop_gains"]
