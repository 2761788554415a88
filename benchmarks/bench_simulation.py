"""Benchmark: one 40 s OCM simulation of the damaged GTM loop (Section IV gains).

Side by side in one run: the loop's step on CasADi's virtual machine at dt 0.005 and
0.001, and scipy's solve_ivp (RK45) on the same loop without delay, its right-hand
side the same CasADi Function called from Python. Prints a table with the ratios, the
build time and the resident memory added by building the run (the step is built once per
loop and law; a run at a new step or delay builds only its virtual-machine fold).

    python benchmarks/bench_simulation.py [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from benchmarks_scipy import scipy_run
from timing import best_of

from oc_mod import OCM, gtm_loop, simulate
from oc_mod.numerics import Numerics
from oc_mod.sim.build import build_loop

LAW = OCM(2580.0, 0.1)
TF = 40.0


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    loop = gtm_loop()
    loop.P  # noqa: B018 - derive P once, outside the timings
    build_loop(loop, OCM(), 0.01, 1)  # derive the law Function once

    rows = []
    ref = simulate(loop, LAW, tf=TF, numerics=Numerics(dt=0.001))
    ref_rates = np.vstack([ref["p"], ref["q"], ref["r"]])[:, ::5]  # on the 5 ms grid

    for dt in (0.005, 0.001):
        m0 = rss_mb()
        t0 = time.perf_counter()
        build_loop(loop, OCM(), dt, round(TF / dt))
        build = time.perf_counter() - t0
        mem = rss_mb() - m0
        run, res = best_of(lambda dt=dt: simulate(loop, LAW, tf=TF, numerics=Numerics(dt=dt)),
                           args.repeat)
        rates = np.vstack([res["p"], res["q"], res["r"]])[:, :: round(0.005 / dt)]
        err = float(np.max(np.abs(rates - ref_rates)))
        rows.append((f"CasADi VM, RK4 dt {dt:g}", build, mem, run, round(TF / dt) * 4, err))

    for rtol, atol in ((1e-3, 1e-6), (1e-6, 1e-9)):
        run, sol = best_of(lambda r=rtol, a=atol: scipy_run(loop, rtol=r, atol=a), args.repeat)
        rates = np.degrees(sol.y[:3])
        err = float(np.max(np.abs(rates - ref_rates)))
        rows.append((f"solve_ivp RK45 rtol {rtol:g}", 0.0, 0.0, run, sol.nfev, err))

    base = {r[0]: r[3] for r in rows}
    print(f"40 s OCM simulation (Gamma {LAW.gamma:g}, nu {LAW.nu:g}), best of {args.repeat}; "
          "error = max |p, q, r| difference (deg/s) from RK4 at dt 0.001, on a 5 ms grid\n")
    print(f"| {'method':30} | build s | build MB | run s | rhs evals | error deg/s | "
          "solve_ivp(1e-3) / this |")
    print(f"|{'-' * 32}|---------|----------|-------|-----------|-------------|"
          "------------------------|")
    for name, build, mem, run, nfev, err in rows:
        ratio = base["solve_ivp RK45 rtol 0.001"] / run
        print(f"| {name:30} | {build:7.3f} | {mem:8.1f} | {run:5.3f} | {nfev:9d} | "
              f"{err:11.2e} | {ratio:22.1f} |")


if __name__ == "__main__":
    main()
