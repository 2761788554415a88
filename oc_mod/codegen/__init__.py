"""Generated C to embed: the controller as a C library and as an FMU (the compiler and its
cache, shared with the compiled simulation, are in :mod:`oc_mod.sim.backends.compiled`)."""

from oc_mod.codegen.embed import write_controller
from oc_mod.codegen.fmu import write_fmu
from oc_mod.loops.discrete import controller_step
from oc_mod.loops.functions import controller_params
from oc_mod.sim.backends.compiled import (
    CompilerNotFoundError,
    cache_dir,
    compile_function,
    find_compiler,
)

__all__ = ["CompilerNotFoundError", "cache_dir", "compile_function", "controller_params",
           "controller_step", "find_compiler", "write_controller", "write_fmu"]
