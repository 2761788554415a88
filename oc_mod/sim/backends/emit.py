"""The C of a loop's step with its driver loop, emitted from the step Function's own SX
algorithm (``Function.instruction_*``): one run as plain doubles, or ``width`` runs in
lock-step with every work variable a GCC vector (``__attribute__((vector_size))``,
understood by gcc and clang). :mod:`oc_mod.sim.backends.batch` compiles and loads it."""

from __future__ import annotations

import casadi as ca

from oc_mod.errors import OcModInputError
from oc_mod.sim.backends.c_ops import c_statements
from oc_mod.sim.backends.emit_parts import parts_step
from oc_mod.sim.step_parts import StepParts

__all__ = ["batch_source"]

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


def batch_source(step: ca.Function, width: int, parts: StepParts | None = None) -> str:
    """C source advancing ``width`` runs of ``step`` in lock-step.

    Parameters
    ----------
    step : casadi.Function
        An SX Function ``(s, R) -> (s_next, out)`` (dense column vectors), such as
        :attr:`oc_mod.sim.integrate.Horizon.step`.
    width : int
        Runs per vector operation (a power of two).
    parts : StepParts, optional
        ``step`` in its parts (:func:`oc_mod.sim.step_parts.step_parts`): emit the
        right-hand side once per stage and the stage sums as loops over the state, the
        same arithmetic in the same order. By default the step's own straight-line code.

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
    if parts is not None and width != 1:  # lock-step: Stepper.lockstep_step, straight-line
        raise OcModInputError("parts", f"are emitted for one run, got width {width}")
    if not step.is_a("SXFunction") or step.n_in() != 3 or step.n_out() != 3 or any(
            step.size2_in(i) != 1 or step.size2_out(i) != 1 for i in range(3)) \
            or step.size1_out(2) == 0 or step.size1_in(2) % step.size1_out(2):
        raise OcModInputError("step", "must be an SX Function (s, R, D) -> (s_next, out, u) "
                              "of column vectors, D a whole number of inputs u")
    helpers: dict[str, int] = {}
    if parts is None:
        reads = ("s[{j}]", "splat(R[{j}])", "D[{j}]")
        writes = ("sn[{j}]", "out[{j} * TS]", "uk[{j}]")
        lines, n_w = c_statements(step, reads, writes, helpers)
    ns, nr, no = step.size1_in(0), step.size1_in(1), step.size1_out(1)
    nu, nd = step.size1_out(2), step.size1_in(2)
    nst = nd // nu
    if parts is None:
        decl = ", ".join(f"a{j}" for j in range(n_w))
        body = "\n  ".join(lines)
        step_c = f"""/* {step.name()}: {step.n_instructions()} instructions, {n_w} work vectors */
static inline void step(const vu* restrict s, const double* restrict R, const vd* restrict D,
                        vu* restrict sn, vd* restrict out, vd* restrict uk) {{
  vd {decl};
  {body}
}}
"""
    else:
        step_c = parts_step(parts, ns - 3 - 2 * nst, nr // nst, nu, helpers)
    # steps per tile: the tile in L1 beside the step's work (16 KiB), but at least a cache
    # line of each signal per copy; an odd stride, so that the signals' rows do not fall
    # in the same few cache sets (a power-of-two stride did: 4x the L1 misses, cachegrind)
    tile = max(8, 16384 // (8 * width * no))
    stride = tile | 1
    prelude = _PRELUDE_SCALAR.format() if width == 1 else _PRELUDE.format(width=width)
    return (prelude + "".join(_lane_helper(n, a, width) for n, a in helpers.items())
            + f"""
/* Signals are recorded signal by signal in a tile of TILE steps that stays in L1
   (signal j of step k at tile[j * TS + k]), then copied out into [run][signal][step]:
   each run's signals contiguous, as numpy wants them, each copy a run of TILE doubles
   (a direct store into the record touches a page per signal per step). */
#define TILE {tile}
#define TS {stride}

{step_c}
/* The delay: hist is a ring of the last H delivered inputs ([slot][input], a vector of
   runs each), hist[(head + j) % H] = u_(k-1-j); stage i of run b reads taps first[i][b]
   and the next with weights w[i][0][b], w[i][1][b] (each run its own delay). */
void run(double* s_, double* s2_, const double* R, double* out, long n, double* stats,
         double* hist_, long H, const long* first, const double* w, long* head_io) {{
  static _Thread_local vd tile[TS * {no}];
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
      step(s, R + (k0 + k) * {nr}, D, s2, tile + k, uk);
      if (H > 0) {{
        head = (head + H - 1) % H;
        for (u = 0; u < {nu}; ++u) hist[head * {nu} + u] = uk[u];
      }}
      t = s; s = s2; s2 = t;
    }}
    for (j = 0; j < {no}; ++j)  /* out, with each signal's peak and sum in step order */
      for (b = 0; b < W; ++b) {{
        /* peak and sum in registers: through the pointers, each step would wait on the
           last one's store (they may alias out); the sum's order is the steps' */
        double pk = peak[b * {no} + j], tot = total[b * {no} + j];
        double* d = out + (b * {no} + j) * n + k0;
        for (k = 0; k < kn; ++k) {{
          double x = LANE(tile[j * TS + k], b), ax = fabs(x);
          d[k] = x;
          pk = ax > pk ? ax : pk;  /* NaN never wins: it is not > */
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
