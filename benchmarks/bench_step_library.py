"""Benchmark: one compiled step per loop and law (issue 20, item 7), against a revision.

On the four-state, two-input loop of ``user_loop.py`` (eight basis functions with cross
terms, 1 ms, 35 s), each figure measured in a fresh process with an empty compile cache
unless it says warm:

* compile: the first compiled MRAC run, wall time; the C compiler's peak memory
  (``RUSAGE_CHILDREN``) and the C it was given;
* run: one compiled MRAC run with the library loaded (best of three, the run alone);
* margin: one MRAC delay margin (``tdm_curve``, serial), from an empty cache;
* lock-step and serial: three OCM delay margins (nu 0.2, 0.5, 0.8), cold and warm.

and on the damaged GTM (40 s, OCM Gamma 2580, nu 0.1), the single compiled run at
dt 0.005 of each tree against ``plain_loop.c`` (the same arithmetic by hand), all at ``-O3
-march=native -ffp-contract=off`` (contraction off: the lock-step lanes equal the single
run bit for bit, which the tests check): with RK4 on the weights (the coupled weight step)
and with the closed-form weight step (the default; ``plain_loop.c -DEXACT``), and both with
a matrix gain. The library is loaded from four fresh copies of its file and each kept at its
best, as plain_loop.c is built and run afresh each round, so that neither side is timed at
one lucky or unlucky placement in memory; the spread over the copies is printed.

    python benchmarks/bench_step_library.py [--against REV] [--timeout S] [--gtm] [--rounds N]
    python benchmarks/bench_step_library.py --only-gtm [--against REV] [--rounds N]
    python benchmarks/bench_step_library.py --instructions

``--against REV`` runs the same measurements on ``REV`` (checked out in a temporary git
worktree), side by side; a measurement that exceeds ``--timeout`` seconds is stopped and
reported as more than that. ``--gtm`` also runs each tree's own ``bench_simulation.py``
and ``bench_batch.py`` (the GTM's figures), one after the other in this run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

# One measurement, run as `python -c PROBE kind` with the revision's oc_mod on sys.path.
PROBE = r'''
import json, resource, subprocess, sys, time
sys.path.insert(0, sys.argv[2])
from user_loop import user_loop
from oc_mod import simulate
from oc_mod.analysis.delay_margin import tdm_curve
try:  # the settings object
    from oc_mod.numerics import Numerics
    COMPILED = {"numerics": Numerics(backend="compiled")}
except ImportError:  # revisions before it: loose keywords
    COMPILED = {"backend": "compiled"}
try:  # the law family
    from oc_mod.laws import MRAC, OCM
    def curve(name, gamma, values, **kw):
        return tdm_curve(loop, {"mrac": MRAC, "ocm": OCM}[name](gamma), values, **kw)
except ImportError:  # revisions before it: laws by name, AdaptiveLaw
    from oc_mod import AdaptiveLaw
    MRAC = lambda gamma: AdaptiveLaw("mrac", gamma)
    def curve(name, gamma, values, **kw):
        return tdm_curve(name, gamma, values, loop=loop, **kw)

kind = sys.argv[1]
c_bytes = []
_Popen = subprocess.Popen
class Popen(_Popen):  # the size of the C each compile is given (run() uses Popen too)
    def __init__(self, args, *a, **k):
        import os
        for x in args if isinstance(args, (list, tuple)) else ():
            if isinstance(x, str) and x.endswith(".c"):
                c_bytes.append(os.path.getsize(x))
        super().__init__(args, *a, **k)
subprocess.Popen = Popen
loop, mrac = user_loop(), MRAC(100.0)
t0 = time.perf_counter()
out = {}
if kind == "compile":
    simulate(loop, mrac, **COMPILED)
    out["wall_s"] = time.perf_counter() - t0
elif kind == "run":
    simulate(loop, mrac, **COMPILED)
    out["run_s"] = min(simulate(loop, mrac, **COMPILED).run_s for _ in range(3))
elif kind == "margin":
    r = curve("mrac", 100.0, [0.0], executor="serial", progress=False)
    out["wall_s"] = time.perf_counter() - t0
    out["tdm_s"] = r[0]["tdm_s"]
else:  # lockstep / serial, cold then warm
    nus = [0.2, 0.5, 0.8]
    r = curve("ocm", 100.0, nus, executor=kind, progress=False)
    out["cold_s"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    curve("ocm", 100.0, nus, executor=kind, progress=False)
    out["warm_s"] = time.perf_counter() - t1
    out["tdm_s"] = [row["tdm_s"] for row in r]
ru = resource.getrusage(resource.RUSAGE_CHILDREN)
out["cc_peak_mb"] = ru.ru_maxrss / 1024
out["c_kb"] = sum(c_bytes) / 1024
out["compiles"] = len(c_bytes)
print("RESULT " + json.dumps(out))
'''

KINDS = ("compile", "run", "margin", "lockstep", "serial")


def measure(src: Path, kind: str, timeout: float) -> dict:
    """One measurement in a fresh process and an empty compile cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "OC_MOD_CACHE": cache, "PYTHONPATH": f"{src}{os.pathsep}{HERE}"}
        try:
            proc = subprocess.run([sys.executable, "-c", PROBE, kind, str(src)], env=env,
                                  capture_output=True, text=True, timeout=timeout, cwd=HERE)
        except subprocess.TimeoutExpired:
            return {"timeout": timeout}
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    return {"error": (proc.stderr.strip().splitlines() or ["no output"])[-1]}


def gtm_scripts(src: Path) -> str:
    """A tree's own GTM benchmarks, run with its oc_mod (warm: each builds first)."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    out = []
    for script in ("bench_simulation.py", "bench_batch.py"):
        proc = subprocess.run([sys.executable, script], env=env, capture_output=True,
                              text=True, cwd=src / "benchmarks", check=False)
        out.append(proc.stdout.strip() or proc.stderr.strip().splitlines()[-1])
    return "\n\n".join(out)


# The GTM's single compiled run in one tree, as `python -c GTM_PROBE ws gain copies rounds`
# with the tree's oc_mod on sys.path: the library built once, then loaded from `copies`
# fresh copies of its file (a copy is a new placement in memory), each run `rounds` times.
GTM_PROBE = r"""
import dataclasses, json, shutil, sys, tempfile, time
from pathlib import Path
import numpy as np
from oc_mod import OCM, gtm_loop
from oc_mod.sim.backends.batch import STEP_COMPILERS, batch_stepper, step_flags
from oc_mod.sim.backends.compiled import find_compiler
from oc_mod.sim.build import build_loop
from oc_mod.sim.integrate import carried_state, delay_taps
from oc_mod.sim.run import initial_state, stage_command
ws, gain, copies, rounds = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
loop, dt = gtm_loop(), 0.005
if gain == "matrix":  # Gamma = 2580 G, G SPD with eigenvalues 0.1 to 1 (a fixed seed)
    rng = np.random.default_rng(7)
    Q = np.linalg.qr(rng.standard_normal((loop.m, loop.m)))[0]
    law = OCM(2580.0 * Q @ np.diag(np.linspace(0.1, 1.0, loop.m)) @ Q.T, 0.1)
else:
    law = OCM(2580.0, 0.1)
h = build_loop(loop, law, dt, round(40.0 / dt), weight_step=ws)
cc = find_compiler(STEP_COMPILERS)
flags = ("-O3", "-march=native", "-ffp-contract=off", "-fPIC", "-shared", "-Wno-psabi")
st = batch_stepper(h.stepper, 1, compiler=cc, flags=step_flags(cc, flags))
S = carried_state(h, initial_state(loop, h), law.gain, law.parameter)[:, None]
R = np.ascontiguousarray(stage_command(loop, h, dt).T)
taps = [delay_taps(0.0, dt, h.stages)[1:]]
best = []
with tempfile.TemporaryDirectory() as tmp:
    for i in range(copies):
        lib = Path(tmp) / f"copy{i}.so"
        shutil.copy(st.library, lib)
        one = dataclasses.replace(st, library=lib)
        b = float("inf")
        for _ in range(rounds):
            t0 = time.perf_counter()
            one.run(S, R, taps=taps)
            b = min(b, time.perf_counter() - t0)
        best.append(b)
res = one.run(S, R[:-1], taps=taps)  # plain_loop.c's 8000 steps (R has the t_N sample too)
print("RESULT " + json.dumps({"best": best, "compiler": Path(cc).name,
                              "pqr": [float(v) for v in res.state[:3, 0]]}))
"""


def gtm_library(src: Path, weight_step: str, gain: str = "scalar", copies: int = 4,
                rounds: int = 9) -> dict:
    """One tree's GTM single compiled run (40 s at 5 ms, OCM at Gamma 2580, nu 0.1), in a
    fresh process: the best of ``rounds`` runs from each of ``copies`` fresh copies of the
    library; ``gain="matrix"``: ``Gamma = 2580 G`` with a fixed SPD ``G``."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    proc = subprocess.run([sys.executable, "-c", GTM_PROBE, weight_step, gain, str(copies),
                           str(rounds)], env=env, capture_output=True, text=True, cwd=HERE)
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    return {"error": (proc.stderr.strip().splitlines() or ["no output"])[-1]}


def gtm_against_plain(trees: dict[str, Path], rounds: int = 3) -> str:
    """The GTM's single compiled run of each tree against plain_loop.c's best of gcc's and
    clang's builds, the coupled and the exact weight step (plain_loop.c with -DEXACT), and
    the matrix gain; interleaved rounds, each a fresh process and fresh library copies,
    the best kept and the spread over the copies reported. A table."""
    import shutil

    import bench_codegen
    import numpy as np

    from oc_mod import gtm_loop

    bench_codegen.DEFAULT_FLAGS = ("-O3", "-march=native", "-ffp-contract=off")
    loop = gtm_loop()
    compilers = [c for c in ("gcc", "clang") if shutil.which(c)]
    cases = [("coupled", "scalar"), ("exact", "scalar"), ("coupled", "matrix"),
             ("exact", "matrix")]
    lib: dict = {}
    plain: dict = {}
    for _ in range(rounds):  # interleaved: a neighbour's load hits every column alike
        for ws, gain in cases:
            for name, src in trees.items():
                r = gtm_library(src, ws, gain)
                got = lib.setdefault((name, ws, gain), {"best": [], "copies": []})
                if "error" in r:
                    got["error"] = r["error"]
                    continue
                got["best"].append(min(r["best"]))
                got["copies"] += r["best"]
                got["compiler"], got["pqr"] = r["compiler"], r["pqr"]
        for ws in ("coupled", "exact"):
            for c in compilers:
                bench_codegen.find_compiler = lambda c=c: c
                t, pqr = bench_codegen.plain_loop(loop, 0.005, 9, exact=ws == "exact")
                old = plain.get((ws, c), (float("inf"), None))
                plain[(ws, c)] = (min(old[0], t), pqr)
    out = ["GTM, one run of 40 s at dt 0.005, OCM Gamma 2580, nu 0.1, -O3 -march=native "
           f"-ffp-contract=off; best of {rounds} interleaved rounds, each 9 runs from each of "
           "4 fresh copies of the library (spread: slowest copy's best over the fastest's); "
           "plain_loop.c built afresh by each compiler each round\n",
           "| weight step | gain | " + " | ".join(f"{n}, ms (spread)" for n in trees)
           + " | plain_loop.c, ms | " + " | ".join(f"{n} / plain" for n in trees) + " |",
           "|---|---|" + "---:|" * (2 * len(trees) + 1)]
    for ws, gain in cases:
        ref = min(plain[(ws, c)][0] for c in compilers)
        ref_txt = ", ".join(f"{c} {plain[(ws, c)][0] * 1e3:.2f}" for c in compilers)
        cells, ratios = [], []
        for name in trees:
            got = lib[(name, ws, gain)]
            if "error" in got or not got["best"]:
                cells.append("error: " + got.get("error", "")[:50])
                ratios.append("-")
                continue
            t = min(got["best"])
            spread = max(got["copies"]) / min(got["copies"])
            cells.append(f"{t * 1e3:.2f} ({got['compiler']}, {spread:.2f})")
            ratios.append(f"{t / ref:.2f}" if gain == "scalar" else "-")
        out.append(f"| {ws} | {gain} | " + " | ".join(cells) + f" | {ref_txt} | "
                   + " | ".join(ratios) + " |")
    diffs = []
    for ws in ("coupled", "exact"):
        for name in trees:
            got = lib[(name, ws, "scalar")]
            if "pqr" in got:
                d = np.max(np.abs(np.asarray(got["pqr"])
                                  - plain[(ws, compilers[0])][1]))
                diffs.append(f"{ws} {name}: {d:.1e}")
    out.append("\nthe matrix gain has no hand-written loop (its ratio: '-'); final p, q, r "
               "(rad/s) against plain_loop.c's, largest difference: " + "; ".join(diffs))
    return "\n".join(out)


# a driver for the step library alone: the command from a file, one run of n steps
_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
void run(double*, double*, const double*, double*, long, double*, double*, long, const long*,
         const double*, long*);
int main(int argc, char** argv) {
  long ns = atol(argv[3]), nr = atol(argv[4]), no = atol(argv[5]), n = atol(argv[6]), head = 0;
  double *s = malloc(8 * ns), *s2 = malloc(8 * ns), *R = malloc(8 * nr * n);
  double *out = malloc(8 * no * n), *stats = malloc(16 * no), hist[1] = {0}, w[1] = {0};
  long first[1] = {0};
  FILE* f = fopen(argv[1], "rb");
  if (!f || fread(s, 8, ns, f) != (size_t)ns) return 1;
  fclose(f);
  f = fopen(argv[2], "rb");
  if (!f || fread(R, 8, nr * n, f) != (size_t)(nr * n)) return 1;
  fclose(f);
  run(s, s2, R, out, n, stats, hist, 0, first, w, &head);
  printf("%.17g\n", s[0]);
  return 0;
}
"""


def gtm_instructions() -> tuple[int, dict[str, int], str]:
    """Instructions executed (``valgrind --tool=callgrind``: they do not depend on the
    machine's speed or load) by the GTM's single run in the step library as the compiled
    run builds it (its ``run`` alone, RK4 on the weights) and by plain_loop.c (its
    ``main``, one run), each built by the step libraries' compiler at -O3 -march=native
    -ffp-contract=off; plain_loop.c also by every other compiler present."""
    import re
    import shutil

    import numpy as np

    sys.path.insert(0, str(HERE))
    import bench_codegen

    from oc_mod import OCM, gtm_loop
    from oc_mod.sim.backends.batch import STEP_COMPILERS
    from oc_mod.sim.backends.compiled import find_compiler
    from oc_mod.sim.backends.emit import batch_source
    from oc_mod.sim.build import build_loop
    from oc_mod.sim.integrate import carried_state
    from oc_mod.sim.run import initial_state, stage_command

    if not shutil.which("valgrind"):
        raise SystemExit("--instructions needs valgrind")
    flags = ["-O3", "-march=native", "-ffp-contract=off"]
    bench_codegen.DEFAULT_FLAGS = tuple(flags)
    loop, law, dt = gtm_loop(), bench_codegen.LAW, 0.005
    h = build_loop(loop, OCM(), dt, round(40.0 / dt), weight_step="coupled")
    S = carried_state(h, initial_state(loop, h), law.gain, law.parameter)
    R = np.ascontiguousarray(stage_command(loop, h, dt).T)
    cc = Path(find_compiler(STEP_COMPILERS)).name

    def count(cmd: list[str], fn: str) -> int:
        err = subprocess.run(["valgrind", "--tool=callgrind", f"--toggle-collect={fn}",
                              "--callgrind-out-file=/dev/null", *cmd], capture_output=True,
                             text=True, check=True).stderr
        return int(re.search(r"Collected : (\d+)", err).group(1))

    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        # what the compiled run builds: the step from its parts
        (d / "step.c").write_text(batch_source(h.step, 1, h.stepper.parts))
        (d / "driver.c").write_text(_DRIVER)
        np.asarray(S, dtype=float).tofile(d / "S.bin")
        R.tofile(d / "R.bin")
        exe = d / "step_run"
        subprocess.run([cc, *flags, str(d / "step.c"), str(d / "driver.c"), "-o", str(exe),
                        "-lm"], check=True)
        step = count([str(exe), str(d / "S.bin"), str(d / "R.bin"), str(S.size),
                      str(R.shape[1]), str(h.step.size1_out(1)), str(R.shape[0])], "run")
        plain = {}
        for name in dict.fromkeys([cc, "gcc", "clang"]):
            if shutil.which(name):
                bench_codegen.find_compiler = lambda name=name: name
                folder = d / name
                folder.mkdir()
                plain[name] = count([str(bench_codegen.build_plain_loop(loop, dt, 1, folder))],
                                    "main")
    return step, plain, cc


def print_tables(res: dict, cols: dict, gtm: dict) -> None:
    """The four-state loop's table (and each tree's GTM scripts' output)."""

    def cell(d: dict, key: str, fmt: str = "{:.1f}") -> str:
        if "timeout" in d:
            return f"> {d['timeout']:.0f} s (stopped)"
        if "error" in d:
            return "error: " + d["error"][:60]
        return fmt.format(d[key])

    print("Four states, two inputs, eight basis functions, 1 ms, 35 s; each figure from an "
          "empty compile cache in a fresh process\n")
    print("| measurement | " + " | ".join(cols) + " |")
    print("|---|" + "---:|" * len(cols))
    lines = [("first compiled MRAC run, s", "compile", "wall_s", "{:.1f}"),
             ("  C given to the compiler, kB", "compile", "c_kb", "{:.0f}"),
             ("  compiler's peak memory, MB", "compile", "cc_peak_mb", "{:.0f}"),
             ("one compiled MRAC run, warm, s", "run", "run_s", "{:.3f}"),
             ("one MRAC delay margin, s", "margin", "wall_s", "{:.1f}"),
             ("  its margin, s", "margin", "tdm_s", "{:.4f}"),
             ("  libraries compiled", "margin", "compiles", "{:d}"),
             ("three OCM margins, lock-step, cold, s", "lockstep", "cold_s", "{:.1f}"),
             ("three OCM margins, lock-step, warm, s", "lockstep", "warm_s", "{:.2f}"),
             ("three OCM margins, serial, cold, s", "serial", "cold_s", "{:.1f}"),
             ("three OCM margins, serial, warm, s", "serial", "warm_s", "{:.2f}")]
    for label, kind, key, fmt in lines:
        print(f"| {label} | " + " | ".join(cell(res[c][kind], key, fmt) for c in cols) + " |")
    same = {c: res[c]["lockstep"].get("tdm_s") == res[c]["serial"].get("tdm_s") for c in cols}
    print("\nlock-step margins equal serial ones: "
          + ", ".join(f"{c}: {v}" for c, v in same.items()))
    for name, text in gtm.items():
        print(f"\n### {name}: bench_simulation.py, bench_batch.py\n\n{text}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--against", help="a git revision to measure beside this tree")
    ap.add_argument("--timeout", type=float, default=900.0)
    ap.add_argument("--gtm", action="store_true", help="also each tree's GTM benchmarks")
    ap.add_argument("--instructions", action="store_true",
                    help="only the GTM's instruction counts against plain_loop.c (valgrind)")
    ap.add_argument("--rounds", type=int, default=3,
                    help="interleaved rounds of the GTM's single run against plain_loop.c")
    ap.add_argument("--only-gtm", action="store_true",
                    help="only the GTM's single run against plain_loop.c")
    args = ap.parse_args()
    if args.instructions:
        step, plain, cc = gtm_instructions()
        print(f"GTM, 40 s at dt 0.005, one run, -O3 -march=native -ffp-contract=off, "
              f"instructions (callgrind): compiled step library ({cc}) {step / 1e6:.2f} M "
              f"with RK4 on the weights; plain_loop.c "
              + ", ".join(f"{c} {n / 1e6:.2f} M" for c, n in plain.items())
              + f": ratio {step / plain[cc]:.3f} to the same compiler's, "
              f"{step / min(plain.values()):.3f} to the fewest")
        return
    cols = {"this tree": ROOT}
    tmp = None
    if args.against:
        tmp = tempfile.mkdtemp(prefix="oc-mod-rev-")
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", tmp,
                        args.against], check=True, capture_output=True)
        cols = {args.against: Path(tmp), **cols}
    try:
        kinds = () if args.only_gtm else KINDS
        res = {name: {k: measure(src, k, args.timeout) for k in kinds}
               for name, src in cols.items()}
        gtm = {name: gtm_scripts(src) for name, src in cols.items()} if args.gtm else {}
        if not args.only_gtm:  # printed now: the GTM's rounds take minutes more
            print_tables(res, cols, gtm)
        print()
        print(gtm_against_plain(cols, rounds=args.rounds), flush=True)
    finally:
        if tmp:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", tmp],
                           check=False, capture_output=True)

if __name__ == "__main__":
    main()
