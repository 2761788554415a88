"""Closed-loop analysis built on the symbolic layer: the fast-adaptation limit, delay
margins (exact, linear theory, by simulation), gain limits, theorem checks, sweeps."""

from oc_mod.analysis.adjoint_check import AdjointCheck, adjoint_along_run
from oc_mod.analysis.delay_margin import LoopProbe, tdm_curve
from oc_mod.analysis.delay_search import TDMResult
from oc_mod.analysis.fast_adaptation import FastAdaptationAnalysis, analyze, is_spr
from oc_mod.analysis.fast_limit_loop import fast_limit_closed_loop
from oc_mod.analysis.finite_sweep import FiniteSweep, finite_horizon_sweep
from oc_mod.analysis.gain_limit import GainLimit, gain_limit
from oc_mod.analysis.lti import (
    fast_limit_curve,
    fast_limit_margin,
    lti_delay_margin,
    scalar_delay_margin,
)
from oc_mod.analysis.optimal_adaptation import OptimalAdaptation, optimal_adaptation
from oc_mod.analysis.theorems import TheoremTask, theorem_grid, theorem_rows

__all__ = ["AdjointCheck", "FastAdaptationAnalysis", "FiniteSweep", "GainLimit", "LoopProbe",
           "OptimalAdaptation", "TDMResult", "TheoremTask", "adjoint_along_run", "analyze",
           "fast_limit_closed_loop", "fast_limit_curve", "fast_limit_margin",
           "finite_horizon_sweep", "gain_limit", "is_spr",
           "lti_delay_margin", "optimal_adaptation", "scalar_delay_margin", "tdm_curve",
           "theorem_grid", "theorem_rows"]
