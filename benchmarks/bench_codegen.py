"""Benchmark: scipy solve_ivp, the CasADi virtual machine, compiled C and a hand-written C
loop on one 40 s OCM simulation (dt 0.005 and 0.001), and one Fig. 16 curve on the VM and
compiled C, serial and on a process pool; side by side in one run, with ratios.

    python benchmarks/bench_codegen.py [--repeat N]

solve_ivp runs the same loop without delay (RK45 on the same CasADi right-hand side);
the Fig. 16 curve needs a delay, which solve_ivp has no way to take, so it is left out
there. The hand-written loop (plain_loop.c) does the loop's arithmetic in plain C with the
parameters this script writes to plain_params.h.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from timing import best_of

from oc_mod import OCM, gtm_loop, simulate
from oc_mod.analysis.delay_margin import TDMTask, tdm_task
from oc_mod.analysis.sweep import run_sweep
from oc_mod.laws import MRAC
from oc_mod.loops.params import weight_spectrum
from oc_mod.models.command import PitchDoublets
from oc_mod.models.gtm import SurfaceActuators, Trim, damaged_gtm, symmetric_part
from oc_mod.numerics import Numerics
from oc_mod.sim.backends.compiled import DEFAULT_FLAGS, find_compiler

GTM = gtm_loop()

HERE = Path(__file__).resolve().parent
LAW = OCM(2580.0, 0.1)


def _c(name, M):
    M = np.atleast_2d(M)
    rows = ", ".join("{" + ", ".join(f"{v:.17g}" for v in r) + "}" for r in M)
    return f"static const double {name}[{M.shape[0]}][{M.shape[1]}] = {{{rows}}};\n"


def _v(name, v):
    return f"static const double {name}[{len(v)}] = {{{', '.join(f'{x:.17g}' for x in v)}}};\n"


def build_plain_loop(loop, dt: float, repeat: int, folder: Path, exact: bool = False) -> Path:
    """plain_loop.c with its parameters, compiled into ``folder`` (the executable's path);
    ``exact``: with the closed-form weight step (-DEXACT)."""
    # the GTM's Section IV parts, typed again in plain C by plain_loop.c
    rm, t = loop.reference, damaged_gtm()
    d = symmetric_part(t)
    P = loop.P
    trim_, act = Trim(), SurfaceActuators()
    PB = P @ rm.B
    BPAB = rm.B.T @ P @ np.linalg.inv(rm.Am) @ rm.B
    lo, hi = act.perturbation_limits(trim_)
    tb, vb = PitchDoublets().breakpoints()
    ang = trim_.angles
    trim = [ang["phi"], ang["alpha"], ang["beta"], ang["theta"], trim_.speed,
            trim_.altitude_m, trim_.dynamic_pressure]
    hdr = ("".join(_c(n, M) for n, M in (("A11", t.A11), ("A12", t.A12), ("B1", t.B1),
                                          ("A21", t.A21), ("A22", t.A22), ("B2", t.B2),
                                          ("A11D", d.A11), ("A12D", d.A12),
                                          ("B1DINV", np.linalg.inv(d.B1)), ("PB", PB),
                                          ("BPAB", BPAB)))
           + _v("KP", np.diag(-rm.Am[3:, 3:])) + _v("KI", np.diag(-rm.Am[3:, :3]))
           + _v("LO", lo) + _v("HI", hi) + _v("RATE", act.rate) + _v("TRIM", trim)
           + _v("TB", tb) + _v("VB", vb)
           + f"#define NB {len(tb)}\n#define DT {dt!r}\n#define NSTEPS {round(40.0 / dt)}\n"
           f"#define GAMMA {LAW.gamma!r}\n#define NU {LAW.parameter!r}\n#define REPEAT {repeat}\n")
    lam, R = weight_spectrum(loop, LAW)  # the coupling's eigenvalues and projectors
    if np.any(lam[:, 1]) or np.any(R[:, 9:]):
        raise SystemExit("plain_loop.c's exact step takes real eigenvalues only")
    hdr += _v("LAM", lam[:, 0]) + "static const double RS[3][3][3] = {" + ", ".join(
        "{" + ", ".join("{" + ", ".join(f"{R[i, a + 3 * b]:.17g}" for b in range(3)) + "}"
                        for a in range(3)) + "}" for i in range(3)) + "};\n"
    (folder / "plain_params.h").write_text(hdr)
    exe = folder / "plain_loop"
    flags = [f for f in DEFAULT_FLAGS if f not in ("-shared", "-fPIC")]
    subprocess.run([find_compiler(), *flags, "-std=c99", f"-I{folder}",
                    *(["-DEXACT"] if exact else []),
                    str(HERE / "plain_loop.c"), "-o", str(exe), "-lm"], check=True)
    return exe


def plain_loop(loop, dt: float, repeat: int, exact: bool = False) -> tuple[float, np.ndarray]:
    """plain_loop.c's best time of ``repeat`` runs (s) and its final p, q, r."""
    with tempfile.TemporaryDirectory() as tmp:
        exe = build_plain_loop(loop, dt, repeat, Path(tmp), exact)
        out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    return float(out[0]), np.array([float(v) for v in out[1:4]])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    loop = gtm_loop()
    rows = []
    for dt in (0.005, 0.001):
        # build and compile outside timing
        simulate(loop, LAW, numerics=Numerics(dt=dt, backend="compiled"))
        t_vm, vm = best_of(lambda dt=dt: simulate(loop, LAW, numerics=Numerics(dt=dt)), args.repeat)
        t_c, cres = best_of(lambda dt=dt: simulate(loop, LAW,
                                                   numerics=Numerics(dt=dt, backend="compiled")),
                         args.repeat)
        t_plain, yT = plain_loop(loop, dt, max(args.repeat, 5))
        pqr = np.radians([cres["p"][-1], cres["q"][-1], cres["r"][-1]])
        diff = float(np.max(np.abs(yT - pqr)))
        from benchmarks_scipy import scipy_run
        t_sp, _ = best_of(lambda: scipy_run(loop), 1)
        rows.append((dt, t_sp, t_vm, vm.run_s, t_c, cres.run_s, t_plain, diff))
    print("One 40 s OCM simulation (Gamma 2580, nu 0.1), best of "
          f"{args.repeat}; simulate() wall time (and the whole-horizon call alone)\n")
    print("| dt | solve_ivp RK45 s | VM s (call) | compiled s (call) | plain C s | "
          "solve_ivp / compiled | compiled call / plain C | max |pqr| diff plain vs compiled |")
    print("|---|---|---|---|---|---|---|---|")
    for dt, sp, vm, vmr, c, cr, pl, diff in rows:
        print(f"| {dt:g} | {sp:.3f} | {vm:.3f} ({vmr:.3f}) | {c:.4f} ({cr:.4f}) | {pl:.4f} | "
              f"{sp / c:.0f} | {cr / pl:.2f} | {diff:.1e} |")

    tasks = [TDMTask(GTM, MRAC(60.0))] + [TDMTask(GTM, OCM(60.0, round(0.1 * i, 10)))
                                       for i in range(1, 11)]
    for b in ("vm", "compiled"):  # warm: build and compile every Function once
        run_sweep(tdm_task, [TDMTask(GTM, OCM(60.0, 0.5), numerics=Numerics(backend=b)),
                             TDMTask(GTM, MRAC(60.0), numerics=Numerics(backend=b))],
                  executor="serial", progress=False)
    print(f"\nFig. 16 curve: {len(tasks)} delay margins (RK4, dt 0.005 s, 1 ms bisection), "
          f"{os.cpu_count()} cores, libraries already compiled\n")
    print("| backend | serial s | process pool s | speed-up |")
    print("|---|---|---|---|")
    results = {}
    for b in ("vm", "compiled"):
        tb = [TDMTask(GTM, t.law, numerics=Numerics(backend=b)) for t in tasks]
        t0 = time.perf_counter()
        ser = run_sweep(tdm_task, tb, executor="serial", progress=False)
        t_ser = time.perf_counter() - t0
        t0 = time.perf_counter()
        par = run_sweep(tdm_task, tb, executor="process", progress=False)
        t_par = time.perf_counter() - t0
        assert [r["tdm_s"] for r in ser] == [r["tdm_s"] for r in par]
        results[b] = [r["tdm_s"] for r in ser]
        print(f"| {b} | {t_ser:.2f} | {t_par:.2f} | {t_ser / t_par:.2f} |")
    print("\nsame margins on both backends:", results["vm"] == results["compiled"])


if __name__ == "__main__":
    main()
