"""Compile a CasADi Function to a shared library, cached by a hash of the Function.

One cache serves every compiled library of the toolkit (:func:`cached_library`: any
Function compiled by CasADi's code generator here, and the step libraries of simulations,
single runs and lock-step batches alike, of :mod:`oc_mod.sim.backends.batch`).
A library's name carries a SHA-256 of what it is built from (the serialised Function or
the emitted source), the compiler, its flags and the CasADi version, so a changed model is
never served by a stale library and an unchanged one is not rebuilt (CasADi issue 1361).
Each library is written atomically (a temporary name, then a rename) with the SHA-256 of
its bytes beside it, checked before every load: a truncated or altered library is rebuilt
with one warning, never loaded. Sources are written into the cache folder, never the
current one (CasADi issue 3741): ``$OC_MOD_CACHE``, else ``$XDG_CACHE_HOME/oc_mod``, else
``~/.cache/oc_mod``; a folder that cannot be written falls back to a temporary one, with
one warning.
"""

from __future__ import annotations

import atexit
import hashlib
import logging
import os
import re
import shutil
import tempfile
import time
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TypeVar

import casadi as ca

from oc_mod.errors import OcModEnvironmentError, OcModInputError
from oc_mod.sim.backends._process import build_guard, run_compiler
from oc_mod.sim.backends.cache_files import (
    clear_non_regular,
    folder_problem,
    is_users_file,
    read_users_file,
)

__all__ = ["DEFAULT_FLAGS", "KEY_SYMBOL", "CompilerNotFoundError", "cache_dir", "cached_library",
           "clean_generated_c", "compile_function", "find_compiler",
           "library_path", "resolve_backend", "run_compiler"]

T = TypeVar("T")
#: Each compile is logged as it starts and ends (``logging`` at INFO, name "oc_mod.compile").
_LOG = logging.getLogger("oc_mod.compile")
#: Part of every library's hash: a change of the cache's layout never reuses an old file.
_LAYOUT = "oc_mod-cache-2"

#: Flags of compiled simulations. No fast-math and no FMA contraction: the compiled
#: Function then performs the virtual machine's operations in its order.
DEFAULT_FLAGS: tuple[str, ...] = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")


class CompilerNotFoundError(OcModEnvironmentError):
    """No C compiler on this machine (``$CC``, ``cc``, ``gcc``, ``clang`` were tried)."""

    def __init__(self, tried: str = "$CC, cc, gcc, clang") -> None:
        super().__init__("C compiler", f"none found (looked for {tried}); install gcc or set "
                         "CC, or use the CasADi virtual machine")

    def __reduce__(self) -> tuple[type, tuple[str, ...]]:
        return (type(self), ())  # __init__ rebuilds the text


def find_compiler(prefer: tuple[str, ...] = ("cc", "gcc", "clang")) -> str:
    """The C compiler to use: ``$CC`` if set, else the first of ``prefer`` on the path.

    Parameters
    ----------
    prefer : tuple of str, optional
        Compiler names in order of preference.

    Returns
    -------
    str
        Path of the compiler.

    Raises
    ------
    CompilerNotFoundError
    """
    names = [os.environ["CC"]] if os.environ.get("CC") else list(prefer)
    for name in names:
        path = shutil.which(name)
        if path:
            return path
    raise CompilerNotFoundError(", ".join(names))


def is_clang(compiler: str) -> bool:
    """Whether ``compiler`` is clang, by its name once links are followed (``cc`` may be
    either); without running it, which a signal could leave behind.

    Parameters
    ----------
    compiler : str
        Path or name of a C compiler.

    Returns
    -------
    bool
    """
    path = shutil.which(compiler) or compiler
    return "clang" in Path(os.path.realpath(path)).name


def cache_dir() -> Path:
    """The folder compiled libraries are cached in (created; a temporary one, with one
    warning, when the configured folder cannot be written).

    Returns
    -------
    pathlib.Path
    """
    global _FALLBACK
    base = os.environ.get("OC_MOD_CACHE")
    if base:
        path = Path(base)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        path = (Path(xdg) if xdg else Path.home() / ".cache") / "oc_mod"
    try:
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
        # a library here is loaded and runs as the user: nobody else may write the folder
        problem = folder_problem(path)
        if problem is None and os.access(path, os.W_OK | os.X_OK):
            return path
        problem = problem or "is not writable"
    except OSError as exc:
        problem = f"cannot be created ({exc.strerror})"
    if _FALLBACK is None or not _FALLBACK.is_dir():
        _FALLBACK = _fallback_dir()
        warnings.warn(f"cache folder {path} {problem}: compiled libraries go to {_FALLBACK}, "
                      "a private folder (set OC_MOD_CACHE to a folder of yours that others "
                      "cannot write)", RuntimeWarning, stacklevel=2)
    return _FALLBACK


def _fallback_dir() -> Path:
    """One fallback cache per user, shared by its processes (not a new folder per process);
    a private temporary folder, removed at exit, if that one is not the user's alone."""
    shared = Path(tempfile.gettempdir()) / f"oc_mod_cache-{os.getuid()}"
    try:
        shared.mkdir(mode=0o700, exist_ok=True)
        st = shared.lstat()
        if shared.is_dir() and not shared.is_symlink() and st.st_uid == os.getuid() \
                and not st.st_mode & 0o022:
            return shared
    except OSError:
        pass
    own = Path(tempfile.mkdtemp(prefix="oc_mod_cache_"))
    atexit.register(shutil.rmtree, own, ignore_errors=True)
    return own


_FALLBACK: Path | None = None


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


def library_path(stem: str, key: Iterable[str], compiler: str, flags: tuple[str, ...]) -> Path:
    """Where the library built from ``key`` by ``compiler`` with ``flags`` is cached.

    Parameters
    ----------
    stem : str
        Start of the file name.
    key : iterable of str
        What the library is built from (serialised Function, emitted source, ...).
    compiler : str
        Compiler path.
    flags : tuple of str
        Compiler flags.

    Returns
    -------
    pathlib.Path
    """
    return cache_dir() / f"{stem}_{_request(key, compiler, flags)[:20]}.so"


def _request(key: Iterable[str], compiler: str, flags: tuple[str, ...]) -> str:
    """The SHA-256 of everything a library is built from: its name's hash, and the key
    compiled into it (:data:`KEY_SYMBOL`)."""
    h = hashlib.sha256()
    for part in (*key, Path(compiler).name, " ".join(flags), ca.CasadiMeta.version(), _LAYOUT):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()


#: A function compiled into every library, returning the SHA-256 of its request: a library
#: is loaded only if it says it was built for the request at hand (a library and its
#: record copied over from another model's are rebuilt, not used).
KEY_SYMBOL = "oc_mod_library_key"


def _built_for(lib: Path, want: str) -> bool:
    """Whether ``lib`` holds the key of ``want`` (read from its bytes, not by loading it:
    a process that loaded the wrong library could not load the right one by that path)."""
    try:
        return want.encode("ascii") in read_users_file(lib)
    except OSError:
        return False


def _digest_file(path: Path) -> str:
    return hashlib.sha256(read_users_file(path)).hexdigest()


def _check_file(lib: Path) -> str | None:
    """Why the cached ``lib`` may not be loaded, or None when its bytes are as built."""
    stamp = lib.with_name(lib.name + ".sha256")
    if not is_users_file(lib):
        return "is not a regular file of yours (a link, a folder, another's, or too large)"
    try:
        want = read_users_file(stamp).decode("ascii").strip()
        return None if _digest_file(lib) == want else "does not match its SHA-256 record"
    except (OSError, UnicodeDecodeError):
        return "has no readable SHA-256 record"


def cached_library(stem: str, key: Iterable[str], write_source: Callable[[Path], Path],
                   load: Callable[[Path], T], *, compiler: str,
                   flags: tuple[str, ...]) -> tuple[T, Path, bool]:
    """Build (once per hash), verify and load a shared library of the cache.

    Parameters
    ----------
    stem : str
        Start of the file name.
    key : iterable of str
        What the library is built from; with the compiler, flags and CasADi version it
        names the file.
    write_source : callable
        ``write_source(folder) -> path of the C source`` written into ``folder``.
    load : callable
        ``load(library) -> object``; an exception counts as a broken library.
    compiler : str
        Compiler path.
    flags : tuple of str
        Compiler flags.

    Returns
    -------
    (object, pathlib.Path, bool)
        What ``load`` returned, the library, and whether it was built now.

    Raises
    ------
    RuntimeError
        The compiler failed (its messages attached), or a library just built cannot be
        loaded.
    """
    key = tuple(key)
    lib = library_path(stem, key, compiler, flags)
    want = _request(key, compiler, flags)
    if os.path.lexists(lib):
        problem = _check_file(lib)
        if problem is None and not _built_for(lib, want):
            problem = "does not carry this request's key (another model's, or an older oc_mod's)"
        if problem is None:
            try:
                return load(lib), lib, False
            except Exception as exc:  # a broken file: rebuild it, never crash on it
                problem = f"cannot be loaded ({type(exc).__name__})"
        warnings.warn(f"cached library {lib.name} {problem}: rebuilding it", RuntimeWarning,
                      stacklevel=3)
    with build_guard(), tempfile.TemporaryDirectory(dir=lib.parent, prefix="build-") as tmp:
        src = write_source(Path(tmp))
        with src.open("a", encoding="utf-8") as fh:  # what it is built for, inside it
            fh.write(f'\nconst char* {KEY_SYMBOL}(void) {{ return "{want}"; }}\n')
        out = Path(tmp) / lib.name
        # a compile takes seconds to tens of seconds: say so while it runs (reproduce shows
        # these records under the stage that waits for them)
        _LOG.info("compiling %s (%d kB of C)", stem, src.stat().st_size // 1024)
        t0 = time.perf_counter()
        proc = run_compiler([compiler, *flags, str(src.resolve()), "-o", str(out.resolve()),
                             "-lm"], Path(tmp).resolve())
        _LOG.info("compiled %s in %.1f s", stem, time.perf_counter() - t0)
        if proc.returncode != 0 or not out.exists():
            last = (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1]
            raise OcModEnvironmentError("C compiler", f"compiling {stem} with {compiler} failed: "
                                        f"{last[-300:]}")
        stamp = Path(tmp) / (lib.name + ".sha256")
        stamp.write_text(_digest_file(out) + "\n", encoding="ascii")
        # atomic: a concurrent process sees the whole library or none, its record first; a
        # folder or link in the way (a broken cache) is cleared, never fatal
        for path in (lib.with_name(stamp.name), lib):
            clear_non_regular(path)
        os.replace(stamp, lib.with_name(stamp.name))
        os.replace(out, lib)
    return load(lib), lib, True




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
    def write(folder: Path) -> Path:
        src = folder / f"{f.name()}.c"
        cg = ca.CodeGenerator(src.name, {"with_header": False, "casadi_real": "double"})
        cg.add(f)
        cg.generate(str(folder) + os.sep)
        src.write_text(clean_generated_c(src.read_text()))
        return src

    fn, _, built = cached_library(f.name(), (f.serialize(),), write,
                                  lambda lib: ca.external(f.name(), str(lib)),
                                  compiler=compiler or find_compiler(), flags=flags)
    return fn, built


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
