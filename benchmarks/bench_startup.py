"""Start-up: ``import oc_mod``, ``oc-mod --version`` and ``oc-mod --help`` against
``import casadi, numpy``, each a fresh interpreter, interleaved so that every row sees the
same machine load.

    python benchmarks/bench_startup.py [--against REV] [--repeat N]

``--against REV`` checks REV out into a temporary worktree and times its tree beside this
one (the same interpreter, each tree first on ``sys.path``). Prints best and median wall
times and the ratios the issue on start-up asks for (import within 3x of casadi + numpy,
``--version`` and ``--help`` within 2x). ``import oc_mod`` loads its names on first use;
the row ``oc_mod.simulate`` is what a script that uses the API pays.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_ENTRY = "from {entry} import main; raise SystemExit(main())"
CASES = {
    "import casadi, numpy": "import casadi, numpy",
    "import oc_mod": "import oc_mod",
    # the names load on first use: this row is what a script using the API pays
    "import oc_mod; oc_mod.simulate": "import oc_mod; oc_mod.simulate",
    # the executable's entry point, wherever the tree has it (oc_mod.cli before 0.4)
    "oc-mod --version": "import sys; sys.argv = ['oc-mod', '--version']; " + _ENTRY,
    "oc-mod --help": "import sys; sys.argv = ['oc-mod', '--help']; " + _ENTRY,
}


def _time(code: str, tree: Path) -> float:
    entry = "oc_mod.app.entry" if (tree / "oc_mod" / "app" / "entry.py").exists() else \
        "oc_mod.cli"
    code = code.replace("{entry}", entry)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", f"import sys; sys.path.insert(0, {str(tree)!r}); "
                    + code], cwd=tree, stdout=subprocess.DEVNULL, check=True)
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", help="a git revision to time beside the working tree")
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this tree": ROOT}
        if args.against:
            old = Path(tmp) / "old"
            subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q",
                            str(old), args.against], check=True)
            trees[args.against] = old
        try:
            times = {(t, c): [] for t in trees for c in CASES}
            for _ in range(args.repeat):
                for t, tree in trees.items():
                    for c, code in CASES.items():
                        times[t, c].append(_time(code, tree))
        finally:
            if args.against:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force",
                                str(trees[args.against])], check=False)
    print(f"{'tree':<14} {'case':<32} {'best s':>8} {'median s':>9} {'/ casadi+numpy':>15}")
    for t in trees:
        base = min(times[t, "import casadi, numpy"])
        for c in CASES:
            best = min(times[t, c])
            print(f"{t:<14} {c:<32} {best:8.3f} {statistics.median(times[t, c]):9.3f} "
                  f"{best / base:15.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
