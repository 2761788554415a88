"""Compile a CasADi Function to a shared library, cached by a hash of the Function.

The library's name carries a SHA-256 of the serialised Function, the compiler, its flags
and the CasADi version, so a changed model is never served by a stale library and an
unchanged one is not rebuilt (CasADi issue 1361). Sources are written into the cache
folder, never the current one (CasADi issue 3741): ``$OC_MOD_CACHE``, else
``$XDG_CACHE_HOME/oc_mod``, else ``~/.cache/oc_mod``.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from oc_mod.errors import OcModInputError

__all__ = ["DEFAULT_FLAGS", "CompilerNotFoundError", "cache_dir", "clean_generated_c",
           "compile_function", "compiled_cached", "find_compiler", "library_path",
           "resolve_backend"]

#: Flags of compiled simulations. No fast-math and no FMA contraction: the compiled
#: Function then performs the virtual machine's operations in its order.
DEFAULT_FLAGS: tuple[str, ...] = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")


class CompilerNotFoundError(OcModInputError):
    """No C compiler on this machine (``$CC``, ``cc``, ``gcc``, ``clang`` were tried)."""

    def __init__(self, tried: str = "$CC, cc, gcc, clang") -> None:
        super().__init__("C compiler", f"none found (looked for {tried}); install gcc or set "
                         "CC, or use the CasADi virtual machine")

    def __reduce__(self) -> tuple[type, tuple[str]]:
        return (type(self), ())


def find_compiler() -> str:
    """The C compiler to use: ``$CC`` if set, else the first of ``cc``, ``gcc``, ``clang``.

    Returns
    -------
    str
        Path of the compiler.

    Raises
    ------
    CompilerNotFoundError
    """
    names = [os.environ["CC"]] if os.environ.get("CC") else ["cc", "gcc", "clang"]
    for name in names:
        path = shutil.which(name)
        if path:
            return path
    raise CompilerNotFoundError(", ".join(names))


def cache_dir() -> Path:
    """The folder compiled libraries are cached in (created)."""
    base = os.environ.get("OC_MOD_CACHE")
    if base:
        path = Path(base)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        path = (Path(xdg) if xdg else Path.home() / ".cache") / "oc_mod"
    path.mkdir(parents=True, exist_ok=True)
    return path


def clean_generated_c(text: str) -> str:
    """Make CasADi's generated C pass ``-Wall -Wextra -Werror -pedantic``.

    CasADi's entry points take ``arg, res, iw, w, mem`` whether they use them or not;
    casting each to ``void`` marks them used. Nothing else is changed.

    Parameters
    ----------
    text : str
        Generated C source.

    Returns
    -------
    str
    """
    text = re.sub(r"(\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
                  r"casadi_real\* w, int mem\)\s*\{)",
                  r"\1\n  (void)arg; (void)res; (void)iw; (void)w; (void)mem;", text)
    return re.sub(r"(\(int mem\)\s*\{)", r"\1\n  (void)mem;", text)


def library_path(f: ca.Function, compiler: str, flags: tuple[str, ...]) -> Path:
    """Where the library of ``f`` built by ``compiler`` with ``flags`` is cached.

    Parameters
    ----------
    f : casadi.Function
        The Function.
    compiler : str
        Compiler path.
    flags : tuple of str
        Compiler flags.

    Returns
    -------
    pathlib.Path
    """
    h = hashlib.sha256()
    h.update(f.serialize().encode())
    h.update(" ".join((Path(compiler).name, *flags, ca.__version__)).encode())
    return cache_dir() / f"{f.name()}_{h.hexdigest()[:20]}.so"


def compile_function(f: ca.Function, *, flags: tuple[str, ...] = DEFAULT_FLAGS,
                     compiler: str | None = None) -> tuple[ca.Function, bool]:
    """``f`` as a compiled external Function, built once per hash.

    Parameters
    ----------
    f : casadi.Function
        The Function to compile.
    flags : tuple of str, optional
        Compiler flags (part of the hash).
    compiler : str, optional
        Compiler; :func:`find_compiler` by default.

    Returns
    -------
    (casadi.Function, bool)
        The loaded Function and whether it was built now (False: from the cache).
    """
    cc = compiler or find_compiler()
    lib = library_path(f, cc, flags)
    built = False
    if not lib.exists():
        with tempfile.TemporaryDirectory(dir=cache_dir(), prefix="build-") as tmp:
            src = Path(tmp) / f"{f.name()}.c"
            cg = ca.CodeGenerator(src.name, {"with_header": False, "casadi_real": "double"})
            cg.add(f)
            cg.generate(str(Path(tmp)) + os.sep)
            src.write_text(clean_generated_c(src.read_text()))
            out = Path(tmp) / lib.name
            proc = subprocess.run([cc, *flags, str(src), "-o", str(out), "-lm"],
                                  capture_output=True, text=True, check=False)
            if proc.returncode != 0:
                raise RuntimeError(f"compiling {f.name()} failed:\n{proc.stderr[-4000:]}")
            os.replace(out, lib)  # atomic: a concurrent process sees the whole library or none
        built = True
    return ca.external(f.name(), str(lib)), built


_LOADED: dict[int, ca.Function] = {}


def compiled_cached(f: ca.Function) -> ca.Function:
    """:func:`compile_function` of ``f``, remembered for the life of ``f`` in this process.

    Parameters
    ----------
    f : casadi.Function
        The Function.

    Returns
    -------
    casadi.Function
    """
    key = id(f)
    hit = _LOADED.get(key)
    if hit is None:
        hit, _ = compile_function(f)
        if len(_LOADED) > 64:
            old = next(iter(_LOADED))
            _LOADED.pop(old)
            _KEEP.pop(old, None)
        _LOADED[key] = hit
        _KEEP[key] = f  # keep f alive so that its id is not reused
    return hit


_KEEP: dict[int, ca.Function] = {}
_WARNED = False


def resolve_backend(backend: str) -> str:
    """``"auto"`` -> ``"compiled"`` when a C compiler is present, else ``"vm"`` with one
    warning per process; ``"vm"`` and ``"compiled"`` pass through.

    Parameters
    ----------
    backend : {"auto", "vm", "compiled"}
        Requested backend.

    Returns
    -------
    str
    """
    global _WARNED
    if backend != "auto":
        if backend not in ("vm", "compiled"):
            raise OcModInputError("backend", f"must be auto, vm or compiled, got {backend!r}")
        if backend == "compiled":
            find_compiler()
        return backend
    try:
        find_compiler()
        return "compiled"
    except CompilerNotFoundError as exc:
        if not _WARNED:
            import warnings

            warnings.warn(f"{exc}: sweeps run on the CasADi virtual machine instead",
                          RuntimeWarning, stacklevel=2)
            _WARNED = True
        return "vm"
