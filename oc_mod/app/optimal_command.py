"""``oc-mod optimal``: Proposition 1 as an optimal control problem, on the command line."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from oc_mod import jsonout
from oc_mod.analysis.optimal_adaptation import optimal_adaptation
from oc_mod.app.front_plot import plot_optimal_front
from oc_mod.app.loopspec import load_loop
from oc_mod.app.plotting import FORMATS
from oc_mod.app.tables import parse_grid, print_rows
from oc_mod.errors import OcModInputError
from oc_mod.outputs import check_writable
from oc_mod.validation import check_positive

__all__ = ["run_optimal"]


def run_optimal(args: argparse.Namespace) -> int:
    """Solve the penalised problem for each ``--rho`` and print the front and the laws.

    Parameters
    ----------
    args : argparse.Namespace
        ``loop`` (and the scalar loop's ``a``, ``b``, ``theta_star``, ``am``), ``rho``,
        ``tf``, ``plot``, ``force``, ``json``.

    Returns
    -------
    int
        0, or 1 when a solve failed (reported, not plotted).
    """
    if args.plot:
        plot = Path(args.plot)
        if plot.suffix.lower().lstrip(".") not in FORMATS:
            raise OcModInputError("plot", f"must name a .png, .svg or .pdf file, got "
                                  f"{args.plot!r}")
        if plot.exists() and not args.force:
            raise OcModInputError("plot", f"{plot} exists; pass --force to overwrite it")
        check_writable(plot, "plot")
    if args.dpi is not None:
        check_positive("dpi", args.dpi)
    loop = load_loop(args.loop, a=args.a, b=args.b, theta_star=args.theta_star, am=args.am)
    rho: dict[str, Any] = {} if args.rho is None else {"rho": tuple(parse_grid(args.rho,
                                                                               "rho"))}
    r = optimal_adaptation(loop, tf=args.tf, **rho)  # the library's grid unless given
    front = [{"rho": p.rho, "J_e": p.J_e, "effort": p.effort, "status": p.status,
              "iterations": p.iterations, "stationarity": p.stationarity,
              "multipliers": p.multipliers} for p in r.front]
    laws = [{**row, "tf": r.tf} for row in r.comparison()]  # beside the optimum and MRAC
    if args.plot:
        plot_optimal_front([(loop.name, r)], args.plot,
                           **({} if args.dpi is None else {"dpi": args.dpi}))
    if args.json:
        print(jsonout.dumps({"loop": loop.name, "tf": r.tf, "intervals": r.intervals,
                             "note": r.note, "front": front, "laws": laws}, indent=2))
    else:
        print(f"penalised L2 optimum on {loop.name} over {r.tf:g} s ({r.note}):")
        print_rows(front, ["rho", "J_e", "effort", "status", "iterations"])
        print("\nthe laws over the same horizon, against the optimum and MRAC at the same "
              "effort (none beyond the front's efforts):")
        print_rows(laws, ["law", "gamma", "nu", "J_e", "effort", "ratio_to_optimum",
                          "mrac_ratio_to_optimum"])
    return 0 if all(p.success for p in r.front) else 1
