"""The ``oc-mod`` command line: argument parsing and printing only; it computes nothing."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Sequence

from oc_mod import cli_commands as c_
from oc_mod.errors import OcModEnvironmentError, OcModInputError

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    """Argument errors as one line and exit status 2, like every input error."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _number(text: str) -> float:
    # only parses: ranges are checked where the value is used, with the parameter's name
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


_LOOP_HELP = ("the loop: gtm (default), scalar (--a --b --theta-star --am), two-state, "
              "wing-rock, or FILE.py:NAME (an AdaptiveLoop, or a function returning one)")


def _loop_args(sp: argparse.ArgumentParser, scalar: bool = True) -> None:
    sp.add_argument("--loop", metavar="SPEC", default=None, help=_LOOP_HELP)
    if scalar:
        sp.add_argument("--a", type=_number, default=None, help="scalar plant a (1)")
        sp.add_argument("--b", type=_number, default=None, help="scalar plant b (1)")
        sp.add_argument("--theta-star", type=_number, default=None,
                        help="scalar plant theta* (0.5)")
        sp.add_argument("--am", type=_number, default=None, help="scalar reference pole (-1)")


def _weight_step_arg(sp: argparse.ArgumentParser) -> None:
    sp.add_argument("--weight-step", choices=["exact", "coupled"], default="exact",
                    help="exact: the weights stepped in closed form (stable at any gain; "
                    "default); coupled: integrated with the plant by --method")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="oc-mod", description="Optimal control modification of MRAC: derivations, "
                "analysis and simulation (Nguyen, Krishnakumar, Boskovic).")
    from oc_mod import __version__

    p.add_argument("--version", action="version", version=f"oc-mod {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    a = sub.add_parser("analyze", help="fast-adaptation analysis of a reference model")
    a.add_argument("--nu", type=_number, default=1.0, help="modification weight nu > 0")
    a.add_argument("--system", metavar="FILE.json",
                   help='{"Am": [[...]], "B": [[...]], "Q": [[...]]}; default: GTM rate loop')
    a.add_argument("--json", action="store_true", help="print one JSON object")
    _loop_args(a)
    a.set_defaults(func=c_._cmd_analyze)

    d = sub.add_parser("derive", help="regenerate the derivation documents")
    d.add_argument("--out", default="derivations", help="folder (default: derivations)")
    d.add_argument("--check", action="store_true",
                   help="regenerate into a temporary folder and compare with --out")
    d.add_argument("--force", action="store_true", help="overwrite files not written by oc-mod")
    d.set_defaults(func=c_._cmd_derive)

    s = sub.add_parser("simulate", help="simulate a loop (the damaged GTM by default) under one "
                       "adaptive law")
    _loop_args(s)
    s.add_argument("--law", choices=["baseline", "mrac", "sigma", "emod", "ocm"], default="ocm")
    s.add_argument("--gamma", type=_number, default=None,
                   help="adaptive gain (default: Section IV's, 60 MRAC and sigma, 800 eps1, "
                   "2580 OCM)")
    s.add_argument("--nu", type=_number, default=None, help="OCM weight (0.1)")
    s.add_argument("--mu", type=_number, default=None, help="eps1-mod. mu (0.1)")
    s.add_argument("--sigma", type=_number, default=None, help="sigma-mod. sigma (0.1)")
    s.add_argument("--delay", type=_number, default=None, help="input delay, s (the loop's, 0)")
    s.add_argument("--tf", type=_number, default=None, help="horizon, s (the loop's; GTM 40)")
    s.add_argument("--dt", type=_number, default=None, help="step, s (the loop's; GTM 0.005)")
    s.add_argument("--method", choices=["rk4", "heun", "euler"], default="rk4")
    s.add_argument("--backend", choices=["auto", "vm", "compiled"], default="vm",
                   help="CasADi's virtual machine (default), compiled C, or compiled when a C "
                   "compiler is present")
    s.add_argument("--x0", metavar="V1,V2,...", help="initial plant state (the loop's)")
    s.add_argument("--out", metavar="FILE.npz", help="save the result")
    s.add_argument("--plot", metavar="DIR", help="write the Figs. 5-15 analogues as PNG")
    s.add_argument("--force", action="store_true", help="overwrite --out / write into --plot")
    s.add_argument("--json", action="store_true", help="print a JSON list of one object")
    _weight_step_arg(s)
    s.set_defaults(func=c_._cmd_simulate)

    g = sub.add_parser("campaign", help="a grid of runs of one law in lock-step batches, "
                       "one row of metrics per run")
    _loop_args(g)
    g.add_argument("--law", choices=["baseline", "mrac", "sigma", "emod", "ocm"], default="ocm")
    g.add_argument("--gamma", help="gains, e.g. 500,1000,...,3000 (Section IV's by default)")
    g.add_argument("--nu", help="OCM weights (0.1)")
    g.add_argument("--mu", help="eps1-mod. mu (0.1)")
    g.add_argument("--sigma", help="sigma-mod. sigma (0.1)")
    g.add_argument("--delay", default="0", help="input delays, s (0)")
    g.add_argument("--tf", type=_number, default=None, help="horizon, s (the loop's)")
    g.add_argument("--dt", type=_number, default=None, help="step, s (the loop's)")
    g.add_argument("--threads", type=int, default=None, help="threads (all cores)")
    g.add_argument("--out", metavar="STEM", help="write STEM.csv and STEM.json")
    g.add_argument("--force", action="store_true", help="overwrite --out files")
    g.add_argument("--json", action="store_true", help="print JSON")
    _weight_step_arg(g)
    g.set_defaults(func=c_._cmd_campaign)

    c = sub.add_parser("compare", help="Section IV's four controllers, figures and table")
    _loop_args(c)
    c.add_argument("--out", default="oc_mod_compare", help="folder (default: oc_mod_compare)")
    c.add_argument("--tf", type=_number, default=None, help="horizon, s (the loop's)")
    c.add_argument("--dt", type=_number, default=None, help="step, s (the loop's)")
    c.add_argument("--force", action="store_true", help="write into a folder not made by oc-mod")
    c.add_argument("--json", action="store_true", help="print a JSON list, one object per run")
    c.set_defaults(func=c_._cmd_compare)

    t = sub.add_parser("tdm", help="time-delay margins by simulation (Fig. 16) or linear "
                       "theory, of any loop")
    _loop_args(t)
    t.add_argument("--law", choices=["baseline", "mrac", "sigma", "emod", "ocm"], default="ocm")
    t.add_argument("--gamma", default=None, help="adaptive gain(s), e.g. 60 or 60,1e3,1e5 (60)")
    t.add_argument("--nu", help="OCM grid, e.g. 0.1,0.2,...,1 (default) or 0.1,0.5")
    t.add_argument("--mu", help="eps1-mod. grid (0.1)")
    t.add_argument("--sigma", help="sigma-mod. grid (0.1)")
    t.add_argument("--linear", action="store_true",
                   help="the Gamma -> inf linear-theory margin instead of simulation")
    t.add_argument("--dt", type=_number, default=None,
                   help="step, s (the loop's margin scenario: GTM 0.005, benchmarks 0.001)")
    t.add_argument("--resolution", type=_number, default=1e-3,
                   help="bisection resolution, s (0.001)")
    t.add_argument("--tau-max", type=_number, default=2.0, help="largest delay, s (2)")
    t.add_argument("--workers", type=int, default=None, help="processes (all cores; 1: serial)")
    t.add_argument("--lockstep", action="store_true",
                   help="advance every search together in compiled lock-step batches "
                        "(--workers threads); same margins, several times faster")
    t.add_argument("--out", metavar="STEM", help="write STEM.csv and STEM.json")
    t.add_argument("--plot", metavar="FILE.png", help="plot the curve")
    t.add_argument("--json", action="store_true", help="print JSON")
    t.add_argument("--force", action="store_true", help="overwrite --out / --plot files")
    _weight_step_arg(t)
    t.set_defaults(func=c_._cmd_tdm)

    g = sub.add_parser("gain-limit", help="largest adaptive gain a law takes on a loop")
    _loop_args(g)
    g.add_argument("--law", choices=["mrac", "sigma", "emod", "ocm"], required=True)
    g.add_argument("--k", type=_number, default=None,
                   help="the law's parameter (nu, mu, sigma; 0.1)")
    g.add_argument("--dt", type=_number, default=None, help="step, s (the loop's; GTM 0.005)")
    g.add_argument("--method", choices=["rk4", "heun", "euler"], default="rk4")
    g.add_argument("--json", action="store_true", help="print JSON")
    _weight_step_arg(g)
    g.set_defaults(func=c_._cmd_gain_limit)

    h = sub.add_parser("theorems", help="Theorems 1-3 against simulation on benchmarks or a "
                       "loop with a known uncertainty")
    _loop_args(h)
    h.add_argument("--problem", action="append",
                   choices=["scalar_linear", "scalar_tanh", "two_state_linear", "two_state_tanh",
                            "wing_rock", "gtm"], help="repeatable; all by default")
    h.add_argument("--gamma", default="10,100,1000", help="grid (10,100,1000)")
    h.add_argument("--nu", default="0.1,0.5,1", help="grid (0.1,0.5,1)")
    h.add_argument("--workers", type=int, default=None, help="processes (1: serial)")
    h.add_argument("--out", metavar="STEM", help="write STEM.csv and STEM.json")
    h.add_argument("--json", action="store_true", help="print JSON")
    h.add_argument("--force", action="store_true", help="overwrite --out files")
    _weight_step_arg(h)
    h.set_defaults(func=c_._cmd_theorems)

    cg = sub.add_parser("codegen", help="the controller as embeddable C99 (CasADi-generated)")
    _loop_args(cg)
    cg.add_argument("--out", required=True, help="folder (must not exist or be empty)")
    cg.add_argument("--law", choices=["baseline", "mrac", "sigma", "emod", "ocm"], default="ocm")
    cg.add_argument("--dt", type=_number, default=None,
                    help="sample time, s (the loop's; GTM 0.005)")
    cg.add_argument("--method", choices=["rk4", "heun", "euler"], default="rk4",
                    help="integrator of the controller state over a sample (rk4)")
    cg.add_argument("--gamma", type=_number, default=None,
                    help="adaptive gain in the parameter header (Section IV's)")
    cg.add_argument("--k", type=_number, default=None,
                    help="nu / mu / sigma in the parameter header (0.1)")
    cg.add_argument("--force", action="store_true", help="write into a non-empty folder")
    cg.add_argument("--temporaries", choices=["stack", "workspace"], default="stack",
                    help="where the step keeps its temporaries: local variables (stack) or the "
                    "caller's workspace")
    _weight_step_arg(cg)
    cg.set_defaults(func=c_._cmd_codegen)

    r = sub.add_parser("reproduce", help="reproduce the paper's analysis into a report folder")
    r.add_argument("--out", default="oc_mod_report", help="report folder (default: oc_mod_report)")
    r.add_argument("--force", action="store_true",
                   help="write into a non-empty folder not made by oc-mod")
    r.set_defaults(func=c_._cmd_reproduce)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0 success, 1 a check failed, 2 bad input, 3 the environment (a
        missing or failing C compiler, an output that cannot be written), 130 interrupted
        (Ctrl-C). Every failure is one line on stderr.
    """
    args = _parser().parse_args(argv)
    name = f"oc-mod {args.command}"
    try:
        return int(args.func(args))
    except OcModInputError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    except OcModEnvironmentError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (| head): nothing more to write, nothing wrong
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # an output that failed while written (disk full, permissions)
        where = exc.filename or "output"
        print(f"{name}: error: {where}: {exc.strerror or exc}", file=sys.stderr)
        return 3


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
