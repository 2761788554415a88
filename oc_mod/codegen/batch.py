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
the same operations, in :func:`oc_mod.sim.integrate.run_horizon`). The libraries live in
:mod:`oc_mod.codegen.compiled`'s verified cache, named by a hash of the emitted source,
the compiler, its flags and, because of ``-march=native``, the processor.
"""

from __future__ import annotations

import ctypes
import platform
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import casadi as ca
import numpy as np

from oc_mod.codegen.compiled import cached_library, find_compiler, is_clang
from oc_mod.errors import OcModInputError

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

# element-wise through libm (few in a step: the vector ops dominate)
_LANE1 = {ca.OP_SQRT: "sqrt", ca.OP_TANH: "tanh", ca.OP_SIN: "sin", ca.OP_COS: "cos",
          ca.OP_TAN: "tan", ca.OP_EXP: "exp", ca.OP_LOG: "log", ca.OP_FABS: "fabs",
          ca.OP_ATAN: "atan", ca.OP_ASIN: "asin", ca.OP_ACOS: "acos", ca.OP_SINH: "sinh",
          ca.OP_COSH: "cosh", ca.OP_FLOOR: "floor", ca.OP_CEIL: "ceil", ca.OP_ERF: "erf",
          ca.OP_EXPM1: "expm1", ca.OP_LOG1P: "log1p"}
_LANE2 = {ca.OP_POW: "pow", ca.OP_CONSTPOW: "pow", ca.OP_ATAN2: "atan2", ca.OP_FMOD: "fmod"}
_NZ = "!= splat(0.0)"
#: Vector C of each operation on its arguments {0}, {1} (CasADi's meaning of each).
_TEMPLATES = {
    ca.OP_ADD: "{0} + {1}", ca.OP_SUB: "{0} - {1}", ca.OP_MUL: "{0} * {1}",
    ca.OP_DIV: "{0} / {1}", ca.OP_SQ: "{0} * {0}", ca.OP_NEG: "-{0}", ca.OP_ASSIGN: "{0}",
    ca.OP_INV: "splat(1.0) / {0}", ca.OP_TWICE: "{0} + {0}",
    ca.OP_FMIN: "vmin({0}, {1})", ca.OP_FMAX: "vmax({0}, {1})",
    ca.OP_LT: "truth({0} < {1})", ca.OP_LE: "truth({0} <= {1})",
    ca.OP_EQ: "truth({0} == {1})", ca.OP_NE: "truth({0} != {1})",
    ca.OP_NOT: "truth({0} == splat(0.0))",
    ca.OP_AND: f"truth(({{0}} {_NZ}) & ({{1}} {_NZ}))",
    ca.OP_OR: f"truth(({{0}} {_NZ}) | ({{1}} {_NZ}))",
    ca.OP_IF_ELSE_ZERO: f"sel({{0}} {_NZ}, {{1}}, splat(0.0))",
    **{op: f"v_{fn}({{0}})" for op, fn in _LANE1.items()},
    **{op: f"v_{fn}({{0}}, {{1}})" for op, fn in _LANE2.items()},
}

_PRELUDE = """\
#include <math.h>
#include <string.h>
#define W {width}
typedef double vd __attribute__((vector_size(W * sizeof(double))));
typedef double vu __attribute__((vector_size(W * sizeof(double)), aligned(8)));
typedef long long vm __attribute__((vector_size(W * sizeof(double))));
#define LANE(v, b) (((double*)&(v))[b])
static inline vd splat(double x) {{ vd r; int b; for (b = 0; b < W; ++b) r[b] = x; return r; }}
static inline vd sel(vm m, vd x, vd y) {{ return (vd)((m & (vm)x) | (~m & (vm)y)); }}
static inline vd vmin(vd x, vd y) {{ return sel(x < y, x, y); }}
static inline vd vmax(vd x, vd y) {{ return sel(x > y, x, y); }}
static inline vd truth(vm m) {{ return sel(m, splat(1.0), splat(0.0)); }}
"""

# One run (width 1): plain doubles, which gcc keeps in registers and schedules as scalars
# (a one-lane vector type it does not: 2.0x the hand-written loop's time, measured).
_PRELUDE_SCALAR = """\
#include <math.h>
#include <string.h>
#define W 1
typedef double vd;
typedef double vu;
typedef int vm;
#define LANE(v, b) (((double*)&(v))[b])
static inline vd splat(double x) {{ return x; }}
static inline vd sel(vm m, vd x, vd y) {{ return m ? x : y; }}
static inline vd vmin(vd x, vd y) {{ return x < y ? x : y; }}
static inline vd vmax(vd x, vd y) {{ return x > y ? x : y; }}
static inline vd truth(vm m) {{ return m ? 1.0 : 0.0; }}
"""


def _lane_helper(name: str, nargs: int, width: int) -> str:
    if width == 1:
        args = "vd x" if nargs == 1 else "vd x, vd y"
        call = f"{name}(x)" if nargs == 1 else f"{name}(x, y)"
        return f"static inline vd v_{name}({args}) {{ return {call}; }}\n"
    if nargs == 1:
        return (f"static inline vd v_{name}(vd x) {{ vd r; int b; "
                f"for (b = 0; b < W; ++b) r[b] = {name}(x[b]); return r; }}\n")
    return (f"static inline vd v_{name}(vd x, vd y) {{ vd r; int b; "
            f"for (b = 0; b < W; ++b) r[b] = {name}(x[b], y[b]); return r; }}\n")


def batch_source(step: ca.Function, width: int) -> str:
    """C source advancing ``width`` runs of ``step`` in lock-step.

    Parameters
    ----------
    step : casadi.Function
        An SX Function ``(s, R) -> (s_next, out)`` (dense column vectors), such as
        :attr:`oc_mod.sim.integrate.Horizon.step`.
    width : int
        Runs per vector operation (a power of two).

    Returns
    -------
    str
        C defining ``void run(double* s, double* s2, const double* R, double* out, long
        n, double* stats, double* hist, long H, const long* first, const double* w, long*
        head)``: ``n`` steps from ``s`` (``[element][run]``, overwritten by the final
        state; ``s2`` is scratch of the same size), ``R`` the shared command of each step
        (``[step][element]``), ``out`` the recorded signals (``[run][signal][step]``),
        ``stats`` each signal's peak and sum (see :class:`BatchRun`); ``hist`` the ring of
        the last ``H`` delivered inputs, read through each run's taps ``first``, ``w`` and
        starting at ``*head``, which is left where the run stopped (so a run continues).

    Raises
    ------
    OcModInputError
        ``width`` is not a power of two, or ``step`` is not an SX Function of two
        vector inputs and two vector outputs.
    """
    if not (isinstance(width, int) and width >= 1 and width & (width - 1) == 0):
        raise OcModInputError("width", f"must be a power of two, got {width!r}")
    if not step.is_a("SXFunction") or step.n_in() != 3 or step.n_out() != 3 or any(
            step.size2_in(i) != 1 or step.size2_out(i) != 1 for i in range(3)) \
            or step.size1_out(2) == 0 or step.size1_in(2) % step.size1_out(2):
        raise OcModInputError("step", "must be an SX Function (s, R, D) -> (s_next, out, u) "
                              "of column vectors, D a whole number of inputs u")
    helpers: dict[str, int] = {}
    lines = []
    for k in range(step.n_instructions()):
        op, i, o = step.instruction_id(k), step.instruction_input(k), step.instruction_output(k)
        if op == ca.OP_INPUT:
            src = (f"s[{i[1]}]", f"splat(R[{i[1]}])", f"D[{i[1]}]")[i[0]]
            lines.append(f"a{o[0]} = {src};")
        elif op == ca.OP_OUTPUT:
            dest = ("sn", "out", "uk")[o[0]]
            lines.append(f"{dest}[{o[1]}] = a{i[0]};")
        elif op == ca.OP_CONST:
            lines.append(f"a{o[0]} = splat({float(step.instruction_constant(k))!r});")
        elif op in _TEMPLATES:
            if op in _LANE1 or op in _LANE2:
                helpers[(_LANE1 | _LANE2)[op]] = 1 if op in _LANE1 else 2
            args = [f"a{j}" for j in i]
            lines.append(f"a{o[0]} = {_TEMPLATES[op].format(*args)};")
        else:
            name = next((n for n, v in vars(ca).items() if n.startswith("OP_") and v == op), op)
            raise OcModInputError("step", f"operation {name} has no batch translation")
    ns, nr, no = step.size1_in(0), step.size1_in(1), step.size1_out(1)
    nu, nd = step.size1_out(2), step.size1_in(2)
    nst = nd // nu
    decl = ", ".join(f"a{j}" for j in range(step.sz_w()))
    body = "\n  ".join(lines)
    tile = max(1, 524288 // (8 * width * no))  # 512 KiB: in L2 (measured best here)
    prelude = _PRELUDE_SCALAR.format() if width == 1 else _PRELUDE.format(width=width)
    return (prelude + "".join(_lane_helper(n, a, width) for n, a in helpers.items())
            + f"""
/* {step.name()}: {step.n_instructions()} instructions, {step.sz_w()} work vectors */
static inline void step(const vu* restrict s, const double* restrict R, const vd* restrict D,
                        vu* restrict sn, vd* restrict out, vd* restrict uk) {{
  vd {decl};
  {body}
}}

/* Signals are recorded step-major in a tile that stays in cache, then transposed into
   [run][signal][step]: each run's signals contiguous, as numpy wants them (a direct
   strided store touches a page per signal per step, and costs more than the step).
   The delay: hist is a ring of the last H delivered inputs ([slot][input], a vector of
   runs each), hist[(head + j) % H] = u_(k-1-j); stage i of run b reads taps first[i][b]
   and the next with weights w[i][0][b], w[i][1][b] (each run its own delay). */
#define TILE {tile}
void run(double* s_, double* s2_, const double* R, double* out, long n, double* stats,
         double* hist_, long H, const long* first, const double* w, long* head_io) {{
  static _Thread_local vd tile[TILE * {no}];
  double* peak = stats;             /* [run][signal]: largest |value| (NaN ignored) */
  double* total = stats + W * {no};  /* [run][signal]: sum (NaN or inf: not finite) */
  vu* s = (vu*)s_;
  vu* s2 = (vu*)s2_;
  vu* hist = (vu*)hist_;
  vu* t;
  vd D[{nd}], uk[{nu}];
  long k0, k, kn, j, head = *head_io;  /* a continued run goes on where it stopped */
  int b, i, u;
  for (j = 0; j < 2 * W * {no}; ++j) stats[j] = 0.0;
  for (j = 0; j < {nd}; ++j) D[j] = splat(0.0);
  for (k0 = 0; k0 < n; k0 += TILE) {{
    kn = n - k0 < TILE ? n - k0 : TILE;
    for (k = 0; k < kn; ++k) {{
      if (H > 0) {{
        for (i = 0; i < {nst}; ++i)
          for (b = 0; b < W; ++b) {{
            long j0 = (head + first[i * W + b]) % H, j1 = (j0 + 1) % H;
            double w0 = w[(2 * i) * W + b], w1 = w[(2 * i + 1) * W + b];
            for (u = 0; u < {nu}; ++u)
              LANE(D[i * {nu} + u], b) = w0 * LANE(hist[j0 * {nu} + u], b)
                                         + w1 * LANE(hist[j1 * {nu} + u], b);
          }}
      }}
      step(s, R + (k0 + k) * {nr}, D, s2, tile + k * {no}, uk);
      if (H > 0) {{
        head = (head + H - 1) % H;
        for (u = 0; u < {nu}; ++u) hist[head * {nu} + u] = uk[u];
      }}
      t = s; s = s2; s2 = t;
    }}
    for (j = 0; j < {no}; ++j)
      for (b = 0; b < W; ++b) {{
        /* peak and sum in registers: through the pointers, each step would wait on the
           last one's store (they may alias out); the sum's order is the steps' */
        double pk = peak[b * {no} + j], tot = total[b * {no} + j];
        double* d = out + (b * {no} + j) * n + k0;
        for (k = 0; k < kn; ++k) {{
          double x = LANE(tile[k * {no} + j], b), ax = fabs(x);
          d[k] = x;
          if (ax > pk) pk = ax;
          tot += x;
        }}
        peak[b * {no} + j] = pk;
        total[b * {no} + j] = tot;
      }}
  }}
  if (n % 2) memcpy(s_, s2_, sizeof(vu) * {ns});  /* the final state lands in s_ */
  *head_io = head;
}}

int width(void) {{ return W; }}
""")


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
        past = [hist[order[:lengths[b]], :, b].copy() for b in range(self.width)]
        return BatchRun(s, out, stats[0], stats[1], tuple(past))


def batch_stepper(step: ca.Function, width: int = 8, *, flags: tuple[str, ...] = BATCH_FLAGS,
                  compiler: str | None = None) -> BatchStepper:
    """Compile (once per hash) and load the batch library of ``step``.

    Parameters
    ----------
    step : casadi.Function
        ``(s, R) -> (s_next, out)``, see :func:`batch_source`.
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
    oc_mod.codegen.compiled.CompilerNotFoundError
        No C compiler.
    RuntimeError
        The compiler failed (its messages attached).
    """
    cc = compiler or find_compiler(STEP_COMPILERS)  # a clear error first, even when cached
    flags = step_flags(cc, flags)
    key = (id(step), width, flags, cc)
    hit = _LOADED.get(key)
    if hit is not None:
        return hit[1]
    src = batch_source(step, width)

    def write(folder: Path) -> Path:
        (folder / "batch.c").write_text(src)
        return folder / "batch.c"

    def load(lib: Path) -> BatchStepper:
        return BatchStepper(lib, width, step.size1_in(0), step.size1_in(1),
                            step.size1_out(1), False, step.size1_out(2), step.size1_in(2))

    stepper, _, built = cached_library(f"batch_{step.name()}_w{width}", (src, _processor()),
                                       write, load, compiler=cc, flags=flags)
    stepper.built = built
    if len(_LOADED) > 32:
        _LOADED.pop(next(iter(_LOADED)))
    _LOADED[key] = (step, stepper)  # step kept alive: its id is not reused
    return stepper


_LOADED: dict[tuple, tuple[ca.Function, BatchStepper]] = {}
