"""How a loop's step runs compiled: the verified library cache and the C compiler
(:mod:`~oc_mod.sim.backends.compiled`), and the step's own C with its driver loop, for one
run or several in lock-step (:mod:`~oc_mod.sim.backends.batch`)."""
