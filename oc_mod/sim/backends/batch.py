"""Compiled step libraries: one loop's step and its driver, for one run or several in
lock-step.

C is emitted from the step Function's own SX algorithm (``Function.instruction_*``) with
a driver loop around it: any number of steps per call, and the history of delivered inputs
that the delay reads kept in a ring buffer (each run its own delay taps). With ``width``
above 1 every work variable is a GCC vector of ``width`` runs (``__attribute__((
vector_size))``, understood by gcc and clang), so each operation of the step is one SIMD
instruction over the runs; at width 1 (a single compiled simulation) they are plain
doubles. The runs share the command ``R``; everything that differs between them (gains,
step, delay weights, initial state) rides in the carried state or the taps. Nothing of a
run's step size, delay or horizon is in the source, so one library serves every run of a
loop and law.

The operations and their order are those of the scalar Function and floating-point
contraction is off, so each lane computes what the single compiled run computes:
the tests compare them to 1e-12 and ``benchmarks/bench_batch.py`` prints the
difference (0.0 on this machine; the step itself runs on CasADi's virtual machine, with
the same operations, in :func:`oc_mod.sim.advance.run_horizon`). The libraries live in
:mod:`oc_mod.sim.backends.compiled`'s verified cache, named by a hash of the emitted source,
the compiler, its flags and, because of ``-march=native``, the processor.
"""

from __future__ import annotations

import ctypes
import platform
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.sim.backends.compiled import cached_library, find_compiler, is_clang
from oc_mod.sim.backends.emit import batch_source

if TYPE_CHECKING:  # the step type, for signatures only (integrate.py does not import this)
    from oc_mod.sim.integrate import Stepper

__all__ = ["BATCH_FLAGS", "STEP_COMPILERS", "BatchRun", "BatchStepper", "batch_source",
           "batch_stepper", "step_flags"]

#: Flags of batch libraries: ``-march=native`` for the widest vectors the processor has,
#: no FMA contraction (the lanes then equal the scalar Function exactly), and no global
#: common-subexpression or partial redundancy elimination: on the one long function of a
#: step they take most of gcc's time, CasADi has already shared the subexpressions, and the
#: arithmetic, hence every result, is the same.
# measured: GTM OCM, 8 lanes, 22.4 s of gcc against 12.3 s; a three-state loop 67 s against
# 24 s; the Fig. 16 curve with a warm cache 1.23 s against 1.33 s
BATCH_FLAGS: tuple[str, ...] = ("-O2", "-fno-gcse", "-fno-tree-pre", "-march=native",
                                "-ffp-contract=off", "-fPIC", "-shared", "-Wno-psabi")
#: The compilers step libraries look for, in order, when ``$CC`` is not set: clang first,
#: which compiles a step several times faster than gcc and runs it as fast or faster
#: (``benchmarks/bench_step_library.py`` prints both); the arithmetic, with contraction
#: off, is the same.
STEP_COMPILERS: tuple[str, ...] = ("clang", "cc", "gcc")
_GCC_ONLY = ("-fno-gcse", "-fno-tree-pre", "-Wno-psabi")


def step_flags(compiler: str, flags: tuple[str, ...] = BATCH_FLAGS) -> tuple[str, ...]:
    """``flags`` as ``compiler`` takes them: gcc's own passes dropped for clang (which has
    neither pass nor the ABI note the last silences).

    Parameters
    ----------
    compiler : str
        The C compiler.
    flags : tuple of str, optional
        gcc-style flags.

    Returns
    -------
    tuple of str
    """
    return tuple(f for f in flags if f not in _GCC_ONLY) if is_clang(compiler) else flags

def _processor() -> str:
    """What ``-march=native`` depends on: the CPU model and its feature flags."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            info = [ln for ln in fh if ln.startswith(("model name", "flags", "Features"))]
        return "".join(sorted(set(info)))
    except OSError:
        return platform.processor() + platform.machine()


class BatchRun(NamedTuple):
    """What :meth:`BatchStepper.run` returns.

    Attributes
    ----------
    state : numpy.ndarray, shape (n_state, width)
        Final carried states.
    out : numpy.ndarray, shape (width, n_out, n_steps)
        Recorded signals, each run's contiguous.
    peak : numpy.ndarray, shape (width, n_out)
        Largest ``|value|`` of each signal of each run, NaN ignored (gathered while the
        signals are written: a run in range is then recognised without reading them).
    total : numpy.ndarray, shape (width, n_out)
        Sum of each signal; not finite when the signal has a NaN or an infinity.
    history : tuple of numpy.ndarray
        Each run's delivered inputs at the end, newest first (``(n_buffer + 1, n_input)``
        for a run with delay taps, ``(0, n_input)`` without): with ``state``, where a
        continued run starts (:meth:`BatchStepper.run`'s ``history``).
    """

    state: np.ndarray
    out: np.ndarray
    peak: np.ndarray
    total: np.ndarray
    history: tuple = ()


@dataclass
class BatchStepper:
    """A loaded batch library: ``width`` runs of one step Function per call.

    Attributes
    ----------
    library : pathlib.Path
        The cached shared library.
    width : int
        Runs per lock-step group.
    n_state, n_command, n_out : int
        Sizes of the step's carried state, command and recorded signals.
    built : bool
        Whether the library was compiled now (False: from the cache).
    """

    library: Path
    width: int
    n_state: int
    n_command: int
    n_out: int
    built: bool
    n_input: int = 1
    n_delayed: int = 0

    def __post_init__(self) -> None:
        self._lib = ctypes.CDLL(str(self.library))
        self._lib.run.restype = None
        p, n = ctypes.c_void_p, ctypes.c_long
        self._lib.run.argtypes = [p, p, p, p, n, p, p, n, p, p, p]
        if self._lib.width() != self.width:
            raise RuntimeError(f"{self.library} was built for another width")

    def run(self, S: np.ndarray, R: np.ndarray, out: np.ndarray | None = None, *,
            taps: Sequence[tuple[np.ndarray, np.ndarray, int]] | None = None,
            history: Sequence[np.ndarray | None] | None = None) -> BatchRun:
        """Advance ``width`` runs over ``R.shape[0]`` steps.

        The call releases the GIL (ctypes), so threads run groups on several cores.

        Parameters
        ----------
        S : numpy.ndarray, shape (n_state, width)
            Initial carried state of each run (a column per run).
        R : numpy.ndarray, shape (n_steps, n_command)
            The command of each step, shared by the runs.
        out : numpy.ndarray, shape (width, n_out, n_steps), optional
            Where to record the signals (C-contiguous float64), reused across calls to
            spare the allocation; a new array by default.
        taps : sequence of (first, w, n_buffer), optional
            Each run's delay taps (:func:`oc_mod.sim.integrate.delay_taps`, its last three
            items); no delay by default.
        history : sequence of numpy.ndarray or None, optional
            Each run's past delivered inputs, newest first (``BatchRun.history`` of the run
            it continues); zero (nothing delivered before ``t_0``) by default.

        Returns
        -------
        BatchRun
        """
        if np.shape(S) != (self.n_state, self.width):
            raise OcModInputError("S", f"must have shape ({self.n_state}, {self.width}), got "
                                  f"{np.shape(S)}")
        if np.ndim(R) != 2 or np.shape(R)[1] != self.n_command:
            raise OcModInputError("R", f"must have shape (n_steps, {self.n_command}), got "
                                  f"{np.shape(R)}")
        s = np.array(S, dtype=float, order="C")
        s2 = np.empty_like(s)
        Rc = np.ascontiguousarray(R, dtype=float)
        shape = (self.width, self.n_out, Rc.shape[0])
        if out is None:
            out = np.empty(shape)
        elif out.shape != shape or out.dtype != np.float64 or not out.flags.c_contiguous \
                or not out.flags.writeable:
            raise OcModInputError("out", f"must be a writeable C-contiguous float64 array of "
                                  f"shape {shape}, got {out.dtype} {out.shape}")
        n_st = self.n_delayed // self.n_input if self.n_input else 0
        first = np.zeros((n_st, self.width), dtype=np.int64)
        w = np.zeros((n_st, 2, self.width))
        H = 0
        if taps is not None:
            if len(taps) > self.width:
                raise OcModInputError("taps", f"at most {self.width} runs, got {len(taps)}")
            for b, (f_b, w_b, nb) in enumerate(taps):
                first[:, b], w[:, :, b] = f_b, w_b
                H = max(H, nb + 1 if nb else 0)  # one spare: the second tap always exists
        hist = np.zeros((max(H, 1), self.n_input, self.width))
        lengths = [(nb + 1 if nb else 0) for _, _, nb in taps] if taps is not None else []
        lengths += [0] * (self.width - len(lengths))
        if history is not None:
            if len(history) > self.width:
                raise OcModInputError("history", f"at most {self.width} runs, got "
                                      f"{len(history)}")
            for b, past in enumerate(history):
                if past is None:
                    continue
                past = np.asarray(past, dtype=float)
                if past.shape != (lengths[b], self.n_input):
                    raise OcModInputError(f"history[{b}]", f"must have shape ({lengths[b]}, "
                                          f"{self.n_input}) for its taps, got {past.shape}")
                hist[:lengths[b], :, b] = past  # head 0: slot j holds u_(k-1-j)
        stats = np.empty((2, self.width, self.n_out))
        head = ctypes.c_long(0)
        self._lib.run(s.ctypes.data, s2.ctypes.data, Rc.ctypes.data, out.ctypes.data,
                      Rc.shape[0], stats.ctypes.data, hist.ctypes.data, H, first.ctypes.data,
                      w.ctypes.data, ctypes.byref(head))
        order = (head.value + np.arange(H)) % H if H else np.zeros(0, dtype=int)
        kept_inputs = [hist[order[:lengths[b]], :, b].copy() for b in range(self.width)]
        return BatchRun(s, out, stats[0], stats[1], tuple(kept_inputs))


def batch_stepper(step: Stepper | ca.Function, width: int = 8, *,
                  flags: tuple[str, ...] = BATCH_FLAGS,
                  compiler: str | None = None) -> BatchStepper:
    """Compile (once per hash) and load the batch library of ``step``.

    Parameters
    ----------
    step : Stepper or casadi.Function
        A loop's step (:class:`oc_mod.sim.integrate.Stepper`: the library loaded is kept
        with it, in the loop's memo, :mod:`oc_mod.memo`), or a bare step Function
        ``(s, R) -> (s_next, out)`` (see :func:`batch_source`; loaded from the verified disk
        cache at each call).
    width : int, optional
        Runs per group; 8 fills one AVX-512 register (measured fastest here, see
        ``benchmarks/bench_batch.py``).
    flags : tuple of str, optional
        Compiler flags (part of the hash).
    compiler : str, optional
        A gcc-compatible compiler; by default ``$CC``, else the first of
        :data:`STEP_COMPILERS` found.

    Returns
    -------
    BatchStepper

    Raises
    ------
    oc_mod.sim.backends.compiled.CompilerNotFoundError
        No C compiler.
    RuntimeError
        The compiler failed (its messages attached).
    """
    cc = compiler or find_compiler(STEP_COMPILERS)  # a clear error first, even when cached
    flags = step_flags(cc, flags)
    kept, key, parts = None, (width, flags, cc), None
    if not isinstance(step, ca.Function):  # a Stepper: its loaded libraries are kept with it
        kept = step.libraries
        hit = kept.get(key)
        if hit is not None:
            return hit
        # one run: the parts, as loops over arrays; several in lock-step: the same
        # operations as straight-line code over vectors of runs
        parts = step.parts if width == 1 else None
        step = step.step if width == 1 else step.lockstep_step
    fn: ca.Function = step
    src = batch_source(fn, width, parts)

    def write(folder: Path) -> Path:
        (folder / "batch.c").write_text(src)
        return folder / "batch.c"

    def load(lib: Path) -> BatchStepper:
        return BatchStepper(lib, width, fn.size1_in(0), fn.size1_in(1),
                            fn.size1_out(1), False, fn.size1_out(2), fn.size1_in(2))

    stepper, _, built = cached_library(f"batch_{fn.name()}_w{width}", (src, _processor()),
                                       write, load, compiler=cc, flags=flags)
    stepper.built = built
    if kept is not None:
        kept[key] = stepper
    return stepper
