"""Generated C: the embeddable controller, and compiled simulations for sweeps."""

from oc_mod.codegen.compiled import (
    CompilerNotFoundError,
    cache_dir,
    compile_function,
    find_compiler,
)
from oc_mod.codegen.embed import write_controller

__all__ = ["CompilerNotFoundError", "cache_dir", "compile_function", "find_compiler",
           "write_controller"]
