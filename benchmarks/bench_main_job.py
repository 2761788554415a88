"""The main job and the test suite: ``oc-mod reproduce`` with an empty compile cache and
again with the warm one (and, with ``--tests``, the README's test command), for this tree
and, with ``--against REV``, a git revision checked out beside it, one after the other on
the same machine.

    python benchmarks/bench_main_job.py [--against REV] [--tests]

Each tree runs from its own checkout (first on ``sys.path``) with its own empty cache
folder. Prints wall times, s.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
REPRODUCE = "import sys; sys.argv = ['oc-mod', 'reproduce', '--out', sys.argv[1]]; " \
            "from oc_mod.app.cli import main; raise SystemExit(main())"


def _wall(cmd: list[str], cwd: Path, env: dict[str, str], check: bool = True) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                          stderr=subprocess.DEVNULL, check=check)
    if proc.returncode:  # a failing test still times the suite; say so
        print(f"{' '.join(cmd[:4])} in {cwd}: exit status {proc.returncode}")
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", help="a git revision to time beside the working tree")
    ap.add_argument("--tests", action="store_true", help="time the test suite too")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this tree": ROOT}
        if args.against:
            trees[args.against] = Path(tmp) / "old"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q",
                            str(trees[args.against]), args.against], check=True)
        try:
            for name, tree in trees.items():
                env = {**os.environ, "OC_MOD_CACHE": str(Path(tmp) / f"cache-{len(rows)}"),
                       "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"}
                out = str(Path(tmp) / f"report-{len(rows)}")
                cmd = [sys.executable, "-c", REPRODUCE, out]
                cold = _wall(cmd, tree, env)
                warm = _wall(cmd, tree, env)
                suite = (_wall([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"],
                               tree, env, check=False) if args.tests else None)
                rows.append((name, cold, warm, suite))
        finally:
            if args.against:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                str(trees[args.against])], check=False)
    print(f"{'tree':<14} {'reproduce cold s':>17} {'reproduce warm s':>17} {'test suite s':>13}")
    for name, cold, warm, suite in rows:
        print(f"{name:<14} {cold:17.1f} {warm:17.1f} "
              f"{'-' if suite is None else f'{suite:.0f}':>13}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
