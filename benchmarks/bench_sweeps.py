"""Benchmark: the Fig. 16 curve (11 delay margins by simulation), serial against a process
pool on this machine, side by side in one run.

Eleven values: MRAC (the nu -> 0 end) and OCM at nu = 0.1, 0.2, ..., 1, all at Gamma = 60,
RK4 at dt = 0.005 s, bisection to 1 ms.

    python benchmarks/bench_sweeps.py [--workers N]
"""

from __future__ import annotations

import argparse
import os
import time

from oc_mod.analysis.delay_margin import TDMTask, tdm_task
from oc_mod.analysis.sweep import run_sweep
from oc_mod.laws import MRAC, OCM
from oc_mod.models import gtm_loop

GTM = gtm_loop()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    args = ap.parse_args()
    tasks = [TDMTask(GTM, MRAC(60.0))] + [TDMTask(GTM, OCM(60.0, round(0.1 * i, 10)))
                                       for i in range(1, 11)]
    t0 = time.perf_counter()
    serial = run_sweep(tdm_task, tasks, executor="serial", progress=False)
    t_serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    pool = run_sweep(tdm_task, tasks, executor="process", workers=args.workers, progress=False)
    t_pool = time.perf_counter() - t0
    assert serial == pool, "the executors disagree"
    sims = sum(r["evaluations"] for r in serial)
    print(f"Fig. 16 curve: {len(tasks)} delay margins, {sims} delays judged (each a run of "
          f"35 s, extended up to 90 s while undecided; RK4, dt 0.005 s), {os.cpu_count()} "
          "cores\n")
    print("| executor | wall s | speed-up |")
    print("|---|---|---|")
    print(f"| serial | {t_serial:.2f} | 1.00 |")
    print(f"| process pool, {args.workers} workers | {t_pool:.2f} | {t_serial / t_pool:.2f} |")
    print("\nnu  tdm_s")
    for r in serial:
        print(f"{r.get('nu', 0.0):4.1f}  {r['tdm_s']:.5f}  ({r['law']})")


if __name__ == "__main__":
    main()
