"""Closed-loop analysis built on the symbolic layer."""

from oc_mod.analysis.fast_adaptation import FastAdaptationAnalysis, analyze, is_spr

__all__ = ["FastAdaptationAnalysis", "analyze", "is_spr"]
