"""The ``oc-mod`` command line: argument parsing and printing only; it computes nothing."""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import sys
import threading
from collections.abc import Sequence
from typing import Any

from oc_mod._version import __version__
from oc_mod.app.vocabulary import (
    ADAPTING,
    DEFAULT_LAW,
    GAIN_DEFAULTS,
    GRID_NOTE,
    LAW_CHOICES,
    PARAMETER_DEFAULTS,
    PARAMETER_FLAGS,
    add_option,
)
from oc_mod.errors import (
    ECHO,
    OcModEnvironmentError,
    OcModInputError,
    Terminated,
    echo,
    raise_on_sigterm,
)

__all__ = ["main"]


#: A value that starts with a minus sign and reads as a number or a list of numbers
#: (``-2e0``, ``-1,0.5``, ``-.5``): argparse's own test takes only ``-2`` and ``-0.5``, and
#: reads the rest as an unknown option ("expected one argument").
_NEGATIVE = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(,.*)?$")
class _Parser(argparse.ArgumentParser):
    """Argument errors as one line and exit status 2, like every input error; negative
    numbers are values whatever their form."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._negative_number_matcher = _NEGATIVE

    def error(self, message: str) -> None:  # type: ignore[override]
        if len(message) > 4 * ECHO:  # an echoed value of any length: one short line
            message = message[:2 * ECHO] + f"... ({len(message)} characters)"
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _number(text: str) -> float:
    # only parses: ranges are checked where the value is used, with the parameter's name
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {echo(text)}") from None


def _loop_args(sp: argparse.ArgumentParser, scalar: bool = True) -> None:
    add_option(sp, "--loop", default=None)
    if scalar:
        for flag in ("--a", "--b", "--theta-star", "--am"):
            add_option(sp, flag, type=_number, default=None)


def _law_args(sp: argparse.ArgumentParser, *, grid: bool,
              gamma: str = GAIN_DEFAULTS) -> None:
    """--law, --gamma and the law's parameter by its own name (--nu, --mu, --sigma), each
    default the registry's law's."""
    add_option(sp, "--law", f"{', '.join(LAW_CHOICES)}, or FILE.py:NAME (a subclass of "
               f"oc_mod.Law in that file); default {DEFAULT_LAW}", default=DEFAULT_LAW)
    kind = {} if grid else {"type": _number}
    note = f"; {GRID_NOTE}" if grid else ""
    add_option(sp, "--gamma", f"default {gamma}{note}", default=None, **kind)
    for flag in PARAMETER_FLAGS:
        one, many = PARAMETER_DEFAULTS[flag]
        add_option(sp, flag, f"default {many if grid else one}{note}", default=None, **kind)
    add_option(sp, "--param", f"with --law FILE.py:NAME{note}", default=None, **kind)


def _workers(sp: argparse.ArgumentParser, detail: str) -> None:
    add_option(sp, "--workers", detail, type=int, default=None)


def _outputs(sp: argparse.ArgumentParser, out: str, force: str, json: str, **out_kw: Any
             ) -> None:
    add_option(sp, "--out", out, **({"metavar": "STEM"} if out.startswith("STEM") else {}),
               **out_kw)
    add_option(sp, "--force", force, action="store_true")
    add_option(sp, "--json", json, action="store_true")


def _weight_step_arg(sp: argparse.ArgumentParser) -> None:
    by = "--method" if any("--method" in a.option_strings for a in sp._actions) else "RK4"
    add_option(sp, "--weight-step", "exact: in closed form (stable at any gain; default); "
               f"coupled: integrated with the plant by {by}")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="oc-mod", description="Optimal control modification of MRAC: derivations, "
                "analysis and simulation (Nguyen, Krishnakumar, Boskovic).")
    p.add_argument("--version", action="version", version=f"oc-mod {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    a = sub.add_parser("analyze", help="fast-adaptation analysis of a reference model")
    add_option(a, "--nu", "default 1", type=_number, default=None)
    add_option(a, "--system", "default: the loop's (GTM rate loop)")
    add_option(a, "--json", "one object", action="store_true")
    _loop_args(a)
    a.set_defaults(func="_cmd_analyze")

    d = sub.add_parser("derive", help="regenerate the derivation documents")
    add_option(d, "--out", "folder (default: derivations)", default="derivations")
    add_option(d, "--check", "with --out", action="store_true")
    add_option(d, "--force", "files not written by oc-mod derive", action="store_true")
    d.set_defaults(func="_cmd_derive")

    s = sub.add_parser("simulate", help="simulate a loop (the damaged GTM by default) under one "
                       "adaptive law")
    _loop_args(s)
    _law_args(s, grid=False)
    add_option(s, "--delay", "the loop's (0)", type=_number, default=None)
    add_option(s, "--tf", "the loop's (GTM 40)", type=_number, default=None)
    add_option(s, "--dt", "the loop's (GTM 0.005)", type=_number, default=None)
    add_option(s, "--method")
    add_option(s, "--backend", "CasADi's virtual machine (default), compiled C, or compiled "
               "when a C compiler is present", choices=["auto", "vm", "compiled"], default=None)
    add_option(s, "--x0", "the loop's")
    add_option(s, "--out", "the result as FILE.npz", metavar="FILE.npz")
    add_option(s, "--plot", "a folder: the Figs. 5-15 analogues and the weights, one file "
               "each, in DIR", metavar="DIR")
    add_option(s, "--format", "default png")
    add_option(s, "--dpi", "default 110", type=_number, default=None)
    add_option(s, "--force", "--out / write into --plot", action="store_true")
    add_option(s, "--json", "a list of one object", action="store_true")
    _weight_step_arg(s)
    s.set_defaults(func="_cmd_simulate")

    g = sub.add_parser("campaign", help="a grid of runs of one law in lock-step batches, "
                       "one row of metrics per run")
    _loop_args(g)
    _law_args(g, grid=True)
    add_option(g, "--delay", f"default 0; {GRID_NOTE}", default=None)
    add_option(g, "--tf", "the loop's", type=_number, default=None)
    add_option(g, "--dt", "the loop's", type=_number, default=None)
    _workers(g, "here threads (every run is in a lock-step batch)")
    add_option(g, "--scheduler", "one lock-step batch a task")
    _outputs(g, "STEM.csv and STEM.json", "the --out files", "one object per run")
    _weight_step_arg(g)
    g.set_defaults(func="_cmd_campaign")

    c = sub.add_parser("compare", help="Section IV's four controllers, figures and table")
    _loop_args(c)
    add_option(c, "--tf", "the loop's", type=_number, default=None)
    add_option(c, "--dt", "the loop's", type=_number, default=None)
    _outputs(c, "folder (default: oc_mod_compare)", "a folder not made by oc-mod",
             "one object per run", default="oc_mod_compare")
    c.set_defaults(func="_cmd_compare")

    t = sub.add_parser("tdm", help="time-delay margins by simulation (Fig. 16) or linear "
                       "theory, of any loop")
    _loop_args(t)
    _law_args(t, grid=True, gamma="60")
    add_option(t, "--linear", "OCM only", action="store_true")
    add_option(t, "--dt", "the loop's margin scenario: GTM 0.005, benchmarks 0.001",
               type=_number, default=None)
    add_option(t, "--resolution", "default 0.001", type=_number, default=None)
    add_option(t, "--tau-max", "default 2", type=_number, default=None)
    _workers(t, "here processes, threads under --lockstep")
    add_option(t, "--scheduler", "one margin a task")
    add_option(t, "--lockstep", "same margins, several times faster", action="store_true")
    add_option(t, "--plot", "one file: the curve, its suffix the format (.png, .svg, .pdf)",
               metavar="FILE.png")
    add_option(t, "--dpi", "default 110", type=_number, default=None)
    _outputs(t, "STEM.csv and STEM.json", "the --out and --plot files", "one object per value")
    _weight_step_arg(t)
    t.set_defaults(func="_cmd_tdm")

    g = sub.add_parser("gain-limit", help="largest adaptive gain a law takes on a loop")
    _loop_args(g)
    add_option(g, "--law", choices=list(ADAPTING), required=True)
    for flag in PARAMETER_FLAGS:
        add_option(g, flag, "default 0.1", type=_number, default=None)
    add_option(g, "--dt", "the loop's (GTM 0.005)", type=_number, default=None)
    add_option(g, "--method")
    add_option(g, "--criterion")
    add_option(g, "--json", "one object", action="store_true")
    add_option(g, "--scheduler", "the search as one task")
    _weight_step_arg(g)
    g.set_defaults(func="_cmd_gain_limit", gamma=None)

    h = sub.add_parser("theorems", help="Theorems 1-3 against simulation on benchmarks or a "
                       "loop with a known uncertainty")
    _loop_args(h)
    add_option(h, "--problem", "all by default", action="append",
               choices=["scalar_linear", "scalar_tanh", "two_state_linear", "two_state_tanh",
                        "wing_rock", "gtm"])
    add_option(h, "--gamma", f"default 10,100,1000; {GRID_NOTE}", default=None)
    add_option(h, "--nu", f"default 0.1,0.5,1; {GRID_NOTE}", default=None)
    add_option(h, "--step-command", "default each channel's peak over the loop's own command",
               default=None)
    _workers(h, "here processes")
    add_option(h, "--scheduler", "one loop and step a task")
    _outputs(h, "STEM.csv and STEM.json", "the --out files", "one object per row")
    _weight_step_arg(h)
    h.set_defaults(func="_cmd_theorems")

    cg = sub.add_parser("codegen", help="the controller as embeddable C99 (CasADi-generated)")
    _loop_args(cg)
    _law_args(cg, grid=False)
    add_option(cg, "--dt", "the sample time (the loop's; GTM 0.005)", type=_number, default=None)
    add_option(cg, "--method", "of the controller state over a sample")
    add_option(cg, "--temporaries", "local variables (stack, the default) or the caller's "
               "workspace", choices=["stack", "workspace"], default=None)
    add_option(cg, "--out", "folder (must not exist or be empty)", required=True)
    add_option(cg, "--force", "a non-empty folder", action="store_true")
    _weight_step_arg(cg)
    cg.set_defaults(func="_cmd_codegen")

    f = sub.add_parser("fmu", help="the controller as an FMI 2.0 co-simulation FMU (sources and "
                       "a linux64 binary) for Simulink, OpenModelica, Dymola, FMPy")
    _loop_args(f)
    _law_args(f, grid=False)
    add_option(f, "--dt", "the sample time and communication step (the loop's; GTM 0.005)",
               type=_number, default=None)
    add_option(f, "--method", "of the controller state over a sample")
    add_option(f, "--out", "the FMU file, e.g. controller.fmu", required=True,
               metavar="FILE.fmu")
    add_option(f, "--force", "an existing --out file", action="store_true")
    _weight_step_arg(f)
    f.set_defaults(func="_cmd_fmu")

    o = sub.add_parser("optimal", help="Proposition 1 as an optimal control problem: the "
                       "penalised L2 optimum of the weights beside MRAC and the OCM")
    _loop_args(o)
    add_option(o, "--rho", f"{GRID_NOTE}; default 1e-6,1e-5,...,1,10", default=None)
    add_option(o, "--tf", "default: the loop's, at most 10 s", type=_number, default=None)
    add_option(o, "--plot", "one file: the front, its suffix the format (.png, .svg, .pdf)",
               metavar="FILE.png")
    add_option(o, "--dpi", "default 110", type=_number, default=None)
    add_option(o, "--force", "overwrite --plot", action="store_true")
    add_option(o, "--json", "one object: front, laws", action="store_true")
    o.set_defaults(func="_cmd_optimal")

    r = sub.add_parser("reproduce", help="reproduce the paper's analysis into a report folder")
    add_option(r, "--out", "report folder (default: oc_mod_report)", default="oc_mod_report")
    add_option(r, "--force", "a non-empty folder not made by oc-mod", action="store_true")
    r.set_defaults(func="_cmd_reproduce")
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
        (Ctrl-C), 143 terminated (SIGTERM). Every failure is one line on stderr.
    """
    args = _parser().parse_args(argv)
    name = f"oc-mod {args.command}"
    if sys.stdout is None:  # closed (>&-): the result could not be written anywhere
        print(f"{name}: error: standard output is closed: the result cannot be written",
              file=sys.stderr)
        return 3
    if threading.current_thread() is threading.main_thread():
        raise_on_sigterm()  # SIGTERM cleans up as Ctrl-C does, and says so
    plain = sys.stdout
    sys.stdout = _NamedStdout(plain)  # a failed write to it says "standard output"
    try:
        # the commands are imported once one is chosen: --help and --version stay fast
        from oc_mod.app import commands

        status = int(getattr(commands, args.func)(args))
        sys.stdout.flush()  # a result that cannot be written is a failure, not exit 0
        return status
    except Terminated:
        print(f"{name}: terminated (SIGTERM)", file=sys.stderr)
        return 143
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
        print(f"{name}: error: {exc.filename or 'output'}: {exc.strerror or exc}",
              file=sys.stderr)
        return 3
    finally:
        sys.stdout = plain


class _NamedStdout:
    """Standard output whose failed writes name it (an OSError without a file name said
    only "output"); a closed pipe stays a BrokenPipeError."""

    def __init__(self, stream: Any) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return int(self._stream.write(text))
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, "standard output") from None

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, "standard output") from None

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
