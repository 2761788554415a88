"""Benchmark: issue 5's throughput goal, lock-step batches against one run per call.

One 40 s OCM simulation (dt 0.005, RK4) per run, ``--runs`` runs over a range of adaptive
gains, timed side by side in one process (best of ``--repeat``):

* one run per call on CasADi's virtual machine (``Numerics(backend="vm")``), serially;
* one compiled run per call (``Numerics(backend="compiled")``, the same step library at
  width 1), serially;
* the lock-step library (:mod:`oc_mod.sim.backends.batch`), stepping only, 1 and 2 threads;
* ``simulate_batch`` end to end (results out, divergence checked), 1 and 2 threads, with
  full results and with a ``summarize`` hook;

then one Fig. 16 curve (Gamma = 60, nu = 0.1 .. 1) serially compiled, on a 2-process pool
and in lock-step. Compiling happens before the timing and is reported apart. Each lane
is checked against its single compiled run.

    python benchmarks/bench_batch.py [--runs 64] [--repeat 5] [--width 8] [--march native]

``--march x86-64-v3`` (AVX2) or ``x86-64`` (SSE2) shows what a machine without AVX-512
would get from the stepping rows (``simulate_batch`` rows always use the defaults).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from timing import best_of

from oc_mod import OCM, gtm_loop, simulate, simulate_batch
from oc_mod.analysis.delay_margin import tdm_curve
from oc_mod.numerics import Numerics
from oc_mod.sim.backends.batch import BATCH_FLAGS, batch_stepper
from oc_mod.sim.build import build_loop
from oc_mod.sim.integrate import carried_state
from oc_mod.sim.run import stage_command

GTM = gtm_loop()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=64)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--width", type=int, default=8)
    ap.add_argument("--march", default="native", help="-march of the stepping rows")
    args = ap.parse_args()
    flags = tuple(f"-march={args.march}" if f == "-march=native" else f for f in BATCH_FLAGS)
    n, W, dt, loop = args.runs, args.width, 0.005, gtm_loop()
    laws = [OCM(float(g), 0.1) for g in np.linspace(500.0, 2580.0, n)]
    fns = build_loop(loop, OCM(), dt, round(40.0 / dt))

    t0 = time.perf_counter()
    stepper = batch_stepper(fns.step, W, flags=flags)
    t_batch_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    batch_stepper(fns.step, 1)
    t_single_build = time.perf_counter() - t0

    rows: list[tuple[str, float]] = []  # (what, seconds per run)
    Rst = stage_command(loop, fns, dt)
    S = np.stack([carried_state(fns, np.zeros(fns.n_state), law.gamma, law.parameter)
                  for law in laws], axis=1)
    vm = Numerics(dt=dt, backend="vm")
    t, _ = best_of(lambda: [simulate(loop, law, numerics=vm) for law in laws[:2]],
                   args.repeat)
    rows.append(("one VM run per call, serial", t / 2))
    # one compiled run per call
    cc = Numerics(dt=dt, backend="compiled")
    t, _ = best_of(lambda: [simulate(loop, law, numerics=cc) for law in laws[:8]],
                args.repeat)
    rows.append(("one compiled run per call, serial", t / 8))
    # lock-step stepping only, reused output buffers
    from concurrent.futures import ThreadPoolExecutor

    R = np.ascontiguousarray(Rst.T)
    groups = [S[:, j:j + W] for j in range(0, n - n % W, W)]
    for threads in (1, 2):
        bufs = [np.empty((W, stepper.n_out, R.shape[0])) for _ in range(threads)]

        def step_all(threads=threads, bufs=bufs):
            with ThreadPoolExecutor(threads) as pool:
                list(pool.map(lambda j: stepper.run(groups[j], R, out=bufs[j % threads]),
                              range(len(groups))))

        t, _ = best_of(step_all, args.repeat)
        rows.append((f"lock-step library, width {W}, -march={args.march}, {threads} thread(s)",
                     t / (len(groups) * W)))
    # simulate_batch end to end
    for threads in (1, 2):
        for summ, what in ((None, "full results"), (lambda r: r.stable, "summarize")):
            t, _ = best_of(lambda threads=threads, summ=summ: simulate_batch(
                loop, laws, numerics=Numerics(dt=dt), width=W, workers=threads,
                summarize=summ), args.repeat)
            rows.append((f"simulate_batch, {threads} thread(s), {what}", t / n))

    batch = simulate_batch(loop, laws[:W], numerics=Numerics(dt=dt), width=W)
    cc = Numerics(dt=dt, backend="compiled")
    diff = max(float(np.max(np.abs(simulate(loop, law, numerics=cc)[k] - res[k])))
               for law, res in zip(laws[:W], batch, strict=True) for k in res.signals)

    ref = rows[0][1]
    print(f"one 40 s OCM run, dt {dt}, RK4; {n} runs; best of {args.repeat}\n")
    print(f"| {'':<68} | ms per run | vs one VM run |")
    print(f"|{'-' * 70}|-----------:|--------------:|")
    for what, t in rows:
        print(f"| {what:<68} | {t * 1e3:10.3f} | {ref / t:12.1f}x |")
    print(f"\nbuild: lock-step library {t_batch_build:.2f} s, single-run library "
          f"{t_single_build:.2f} s (0 when cached); max |lane - single compiled run| over "
          f"every signal of {W} runs: {diff:.1e}")

    nus = [round(0.1 * i, 10) for i in range(1, 11)]
    tdm_curve(GTM, OCM(60.0), nus[:1], executor="lockstep", progress=False)  # build outside
    curve = []
    for ex, kw in (("serial", {"numerics": Numerics(backend="compiled")}),
                   ("process", {"workers": 2}),
                   ("lockstep", {"workers": 2})):
        t, r = best_of(lambda ex=ex, kw=kw: tdm_curve(GTM, OCM(60.0), nus, executor=ex,
                                                   progress=False, **kw), max(1, args.repeat // 2))
        curve.append((ex, t, [row["tdm_s"] for row in r], sum(row["evaluations"] for row in r)))
    print(f"\nFig. 16 curve (Gamma 60, nu 0.1..1), best of {max(1, args.repeat // 2)}:")
    print("| executor | s | vs serial | simulations |\n|---|---:|---:|---:|")
    for ex, t, _, ev in curve:
        print(f"| {ex} | {t:.2f} | {curve[0][1] / t:.2f}x | {ev} |")
    same = all(c[2] == curve[0][2] for c in curve)
    print(f"margins identical across executors: {same}")


if __name__ == "__main__":
    main()
