"""Benchmark: what checking every margin at half its step costs, against a revision.

Two workloads, each in a fresh process with the tree's oc_mod first on ``sys.path``, its
compile cache warm (a first pass builds the libraries; the second is timed), the trees
interleaved ``--rounds`` times so that each sees the same machine load:

* the Fig. 16 grid: OCM at Gamma = 60, 1e3 and 1e5, nu = 0.1 ... 1 (30 margins), lock-step,
  RK4 at 5 ms, bisection to 1 ms;
* the four-state user loop (``user_loop.py``): three OCM margins (Gamma = 100, nu = 0.2,
  0.5, 0.8), lock-step.

    python benchmarks/bench_step_convergence.py --against REV [--rounds N]

Prints each workload's best wall time per tree, the ratio, and the margins each tree
reports (with the step each answer was found at, where the tree says).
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

PROBE = r'''
import json, sys, time
sys.path.insert(0, sys.argv[2])
from user_loop import user_loop
import oc_mod
from oc_mod.analysis.delay_margin import tdm_curve
from oc_mod.laws import OCM
kind = sys.argv[1]
NUS = [round(0.1 * i, 10) for i in range(1, 11)]
def work():
    if kind == "fig16":
        gtm = oc_mod.gtm_loop()
        return [r for g in (60.0, 1e3, 1e5)
                for r in tdm_curve(gtm, OCM(g), NUS, executor="lockstep", progress=False)]
    return tdm_curve(user_loop(), OCM(100.0), [0.2, 0.5, 0.8], executor="lockstep",
                     progress=False)
work()  # builds (or loads) the libraries
t0 = time.perf_counter()
rows = work()
out = {"wall_s": time.perf_counter() - t0,
       "tdm_s": [r["tdm_s"] for r in rows], "dt": [r.get("dt") for r in rows],
       "evaluations": sum(r["evaluations"] for r in rows)}
print("RESULT " + json.dumps(out))
'''


def measure(src: Path, kind: str, cache: str) -> dict:
    env = {**os.environ, "OC_MOD_CACHE": cache, "PYTHONPATH": f"{src}{os.pathsep}{HERE}"}
    proc = subprocess.run([sys.executable, "-c", PROBE, kind, str(src)], env=env,
                          capture_output=True, text=True, cwd=HERE, check=False)
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    return {"error": (proc.stderr.strip().splitlines() or ["no output"])[-1]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", required=True, help="a git revision to time beside this tree")
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "old"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(old),
                        args.against], check=True)
        trees = {args.against: old, "this tree": ROOT}
        caches = {t: tempfile.mkdtemp(dir=tmp) for t in trees}
        best: dict[tuple[str, str], dict] = {}
        try:
            for _ in range(args.rounds):
                for kind in ("fig16", "user_loop"):
                    for t, src in trees.items():
                        r = measure(src, kind, caches[t])
                        prev = best.get((t, kind))
                        if "error" in r or prev is None or r["wall_s"] < prev["wall_s"]:
                            best[t, kind] = r
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old)],
                           check=False)
    print(f"{os.cpu_count()} cores; best of {args.rounds} warm runs per tree, interleaved\n")
    head = "/ " + args.against
    print(f"{'workload':<12} {'tree':<14} {'wall s':>8} {'runs judged':>12} {head:>14}")
    for kind in ("fig16", "user_loop"):
        base = best[args.against, kind]
        for t in trees:
            r = best[t, kind]
            if "error" in r:
                print(f"{kind:<12} {t:<14} error: {r['error']}")
                continue
            ratio = r["wall_s"] / base["wall_s"] if "wall_s" in base else float("nan")
            print(f"{kind:<12} {t:<14} {r['wall_s']:8.2f} {r['evaluations']:12d} {ratio:14.2f}")
    print()
    for kind in ("fig16", "user_loop"):
        for t in trees:
            r = best[t, kind]
            if "tdm_s" in r:
                pairs = ", ".join(f"{m:.4f}" + (f"@{1e3 * d:g}ms" if d else "")
                                  for m, d in zip(r["tdm_s"], r["dt"], strict=True)
                                  if m is not None)
                print(f"{kind} {t}: {pairs}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
