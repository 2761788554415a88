"""Generated C to embed: the controller as a C library and as an FMU (the compiler and its
cache, shared with the compiled simulation, are in :mod:`oc_mod.sim.backends.compiled`)."""

from oc_mod.codegen.embed import write_controller
from oc_mod.sim.backends.compiled import (
    CompilerNotFoundError,
    cache_dir,
    compile_function,
    find_compiler,
)

__all__ = ["CompilerNotFoundError", "cache_dir", "compile_function", "find_compiler",
           "write_controller"]
