"""The independent check of the GTM's Fig. 16 margins: each end of every margin run again
over ``factor`` times the scenario's horizon (:func:`oc_mod.analysis.margin_check.check_margin`),
the table of docs/robustness.md.

    python examples/check_fig16_margins.py [--gamma 60] [--factor 3]
"""

from __future__ import annotations

import argparse

import oc_mod
from oc_mod.analysis.delay_margin import FIG16_GAMMA, TDMTask
from oc_mod.analysis.margin_check import check_margin


def main() -> None:
    """Print the check of the Fig. 16 curve at ``--gamma``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gamma", type=float, default=FIG16_GAMMA)
    ap.add_argument("--factor", type=float, default=3.0)
    args = ap.parse_args()
    nus = [round(0.1 * i, 10) for i in range(1, 11)]
    gtm = oc_mod.gtm_loop()  # the figures of docs/robustness.md are the GTM's
    rows = oc_mod.tdm_curve(gtm, oc_mod.OCM(args.gamma), nus, executor="lockstep",
                            progress=False)
    print(f"| nu | status | tdm_s | upper_s | verdict at upper | lower x{args.factor:g} | "
          f"upper x{args.factor:g} | agrees |\n|---|---|---|---|---|---|---|---|")
    for r in rows:
        c = check_margin(TDMTask(gtm, oc_mod.OCM(args.gamma, r["nu"])).probe(), r,
                         factor=args.factor)

        def f(x: object) -> str:
            return "-" if x is None else f"{x:.3g}"

        print(f"| {r['nu']:g} | {r['status']} | {f(r['tdm_s'])} | {f(r['upper_s'])} | "
              f"{r['verdict_at_upper']} | {f(c['lower_ratio'])} | {f(c['upper_ratio'])} | "
              f"{c['agrees']} |")


if __name__ == "__main__":
    main()
