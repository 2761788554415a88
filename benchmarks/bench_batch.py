"""Exploration for issue 5's throughput goal: several runs advanced in lock-step.

CasADi's generated C is scalar straight-line code, one run per call. This script emits C
from the *same* step Function's SX algorithm (``Function.instruction_*``), with every
work variable widened to an array of B runs and every operation a loop over them, which
the compiler vectorises; all runs share the pilot command and differ in their gains. It
prints the time per 40 s OCM run (dt 0.005) and checks one run against the compiled
single-run simulation, which it must equal exactly (same operations, same order, no FMA).

    python benchmarks/bench_batch.py [--batch 16]

Measured on this 2-core machine, one process (compile time 29-59 s, not counted):
B = 8: 6.5 ms per run; B = 16: 4.8-6.3 ms per run over three sessions of the script,
against 12.5 ms for one compiled run; differences from the single runs 0.0. Not yet in
the package: the goal is 1.5 ms per run on 2 cores.
"""

from __future__ import annotations

import argparse
import ctypes
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from oc_mod import AdaptiveLaw
from oc_mod.codegen.compiled import find_compiler
from oc_mod.loop import GTMLoop, build_loop
from oc_mod.simulate import simulate

_BIN = {ca.OP_ADD: "+", ca.OP_SUB: "-", ca.OP_MUL: "*", ca.OP_DIV: "/"}
_FUN2 = {ca.OP_FMIN: "fmin", ca.OP_FMAX: "fmax", ca.OP_CONSTPOW: "pow", ca.OP_POW: "pow"}
_FUN1 = {ca.OP_SQRT: "sqrt", ca.OP_TANH: "tanh", ca.OP_SIN: "sin", ca.OP_COS: "cos",
         ca.OP_EXP: "exp", ca.OP_LOG: "log", ca.OP_FABS: "fabs"}


def batched_c(f: ca.Function) -> str:
    """C for ``f(s, R) -> (s_next, out)`` over B runs: ``s``, ``s_next``, ``out`` are
    ``[element][run]``; ``R`` (the command) is shared by every run."""
    lines = []
    for k in range(f.n_instructions()):
        op, i, o = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        loop = "for (b = 0; b < B; ++b) "
        if op == ca.OP_INPUT:
            src = f"s[{i[1]} * B + b]" if i[0] == 0 else f"R[{i[1]}]"
            lines.append(f"{loop}w[{o[0]}][b] = {src};")
        elif op == ca.OP_OUTPUT:
            dst = f"sn[{o[1]} * B + b]" if o[0] == 0 else f"out[{o[1]} * B + b]"
            lines.append(f"{loop}{dst} = w[{i[0]}][b];")
        elif op == ca.OP_CONST:
            lines.append(f"{loop}w[{o[0]}][b] = {f.instruction_constant(k)!r};")
        elif op in _BIN:
            lines.append(f"{loop}w[{o[0]}][b] = w[{i[0]}][b] {_BIN[op]} w[{i[1]}][b];")
        elif op in _FUN2:
            lines.append(f"{loop}w[{o[0]}][b] = {_FUN2[op]}(w[{i[0]}][b], w[{i[1]}][b]);")
        elif op == ca.OP_SQ:
            lines.append(f"{loop}w[{o[0]}][b] = w[{i[0]}][b] * w[{i[0]}][b];")
        elif op == ca.OP_NEG:
            lines.append(f"{loop}w[{o[0]}][b] = -w[{i[0]}][b];")
        elif op in _FUN1:
            lines.append(f"{loop}w[{o[0]}][b] = {_FUN1[op]}(w[{i[0]}][b]);")
        else:
            raise NotImplementedError(f"operation {op}")
    ns, nr, no = f.size1_in(0), f.size1_in(1), f.size1_out(1)
    body = "\n  ".join(lines)
    return f"""#include <math.h>
static void step(const double* s, const double* R, double* sn, double* out) {{
  static double w[{f.sz_w()}][B];
  int b;
  {body}
}}
void run(double* s, double* s2, const double* Rall, double* outall, long n) {{
  long k, i;
  for (k = 0; k < n; ++k) {{
    step(s, Rall + k * {nr}, s2, outall + k * {no} * B);
    for (i = 0; i < {ns} * B; ++i) s[i] = s2[i];
  }}
}}
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=16)
    args = ap.parse_args()
    B, dt, loop = args.batch, 0.005, GTMLoop()
    fl = build_loop(loop, "ocm", dt, round(40.0 / dt))
    f = fl.step
    with tempfile.TemporaryDirectory() as tmp:
        src, lib = Path(tmp) / "batch.c", Path(tmp) / "batch.so"
        src.write_text(batched_c(f))
        t0 = time.perf_counter()
        subprocess.run([find_compiler(), f"-DB={B}", "-O3", "-march=native", "-ffp-contract=off",
                        "-fPIC", "-shared", str(src), "-o", str(lib), "-lm"], check=True)
        t_compile = time.perf_counter() - t0
        so = ctypes.CDLL(str(lib))
        gammas = np.linspace(500.0, 2580.0, B)
        S = np.zeros((f.size1_in(0), B))
        S[-2], S[-1] = gammas, 0.1
        tk = dt * np.arange(fl.n_padded)
        R = np.ascontiguousarray(np.concatenate([loop.command(tk + c * dt) for c in fl.stages]).T)
        out = np.zeros((fl.n_padded, f.size1_out(1), B))
        ptr = ctypes.POINTER(ctypes.c_double)
        best = np.inf
        for _ in range(3):
            s0, s2 = S.copy(), np.zeros_like(S)
            t0 = time.perf_counter()
            so.run(s0.ctypes.data_as(ptr), s2.ctypes.data_as(ptr), R.ctypes.data_as(ptr),
                   out.ctypes.data_as(ptr), ctypes.c_long(fl.n_padded))
            best = min(best, time.perf_counter() - t0)
    law = AdaptiveLaw("ocm", float(gammas[3]), 0.1)
    simulate(law, dt=dt, backend="compiled")  # compile and load outside the timing
    single = simulate(law, dt=dt, backend="compiled")
    diff = float(np.max(np.abs(np.degrees(out[: single.t.size, 0, 3]) - single["p"])))
    print(f"B = {B}: {best * 1e3 / B:.2f} ms per 40 s run (batch {best:.3f} s, one process; "
          f"compile {t_compile:.0f} s); one compiled single run {single.run_s * 1e3:.1f} ms; "
          f"max |p| difference from the single run {diff:.1e} deg/s")


if __name__ == "__main__":
    main()
