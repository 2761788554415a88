"""Rohrs' loop under r = 2, carrying an input delay of 50 ms (a loop file)."""

import oc_mod

loop = oc_mod.rohrs_loop("step").replace(delay=0.05)
