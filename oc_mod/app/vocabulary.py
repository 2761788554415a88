"""The one table of names the command line and every JSON row use.

Each option of every ``oc-mod`` subcommand is declared here once, with the meaning its help
starts with; :func:`add_option` is the only way the parser adds one, and the JSON rows name
an input by the option's own name (``--nu`` is ``"nu"``, ``--delay`` is ``"delay"``).
``tests/test_vocabulary.py`` checks every ``--help`` and every ``--json`` against it.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass, field

from oc_mod.laws import (
    ALIASES,
    CONTROLLERS,
    DEFAULT_LAW,
    LAWS,
    PARAMETER_MEANING,
    law_parameter_of,
    row_law_parameter,
)

__all__ = [
    "ADAPTING",
    "DEFAULT_LAW",
    "GAIN_DEFAULTS",
    "LAW_CHOICES",
    "OPTIONS",
    "PARAMETER_DEFAULTS",
    "PARAMETER_FLAGS",
    "PARAMETER_NAMES",
    "Option",
    "add_option",
    "law_name",
    "law_parameter_of",
    "row_law_parameter",
]

#: The laws ``--law`` takes (the registry's, the analysis-only fast limit aside).
LAW_CHOICES = CONTROLLERS
#: The laws with weights (``gain-limit``'s choices).
ADAPTING = tuple(n for n in CONTROLLERS if LAWS[n].adapts)
#: The built-in laws' parameters, each law's own name for its own (the paper's law's first,
#: as the registry's meanings list them), and their options.
PARAMETER_NAMES = tuple(k for k in PARAMETER_MEANING if k != "gamma")
PARAMETER_FLAGS = tuple(f"--{k}" for k in PARAMETER_NAMES)
#: Each parameter option's default, one value and a grid, from the law that names it.
PARAMETER_DEFAULTS = {f"--{c.parameter_name}": (f"{getattr(c(), str(c.parameter_name)):g}",
                                                c.parameter_grid)
                      for c in LAWS.values() if c.parameter_name and not c.is_limit}
#: Each law's default gain, as the help says it.
GAIN_DEFAULTS = "Section IV's: " + ", ".join(f"{LAWS[n]().gain:g} {n}" for n in ADAPTING)


def law_name(text: str) -> str:
    """``--law``'s value with its aliases resolved (``emod`` is ``eps1``).

    Parameters
    ----------
    text : str
        As typed.

    Returns
    -------
    str
    """
    if ":" in text and text.rsplit(":", 1)[0].endswith(".py"):
        return text  # a user's law in a file (oc_mod.app.law_options)
    name = ALIASES.get(text, text)
    if name not in LAW_CHOICES:
        raise argparse.ArgumentTypeError(f"must be one of {', '.join(LAW_CHOICES)} or "
                                         f"FILE.py:NAME, "
                                         f"got {text[:80]!r}")
    return name

GRID_NOTE = "one value, or a grid: v1,v2,... or first,second,...,last (evenly spaced)"


@dataclass(frozen=True)
class Option:
    """One command-line option: its flag, the meaning its help starts with, argparse keywords.

    Attributes
    ----------
    flag : str
        ``--name``.
    meaning : str
        The start of its help in every subcommand that has it.
    key : str or None
        The JSON key its value appears under in an output row (None: not echoed).
    kwargs : dict
        Keyword arguments of :meth:`argparse.ArgumentParser.add_argument`.
    """

    flag: str
    meaning: str
    key: str | None = None
    kwargs: dict = field(default_factory=dict)


_LOOP = ("the loop: gtm (default), scalar (--a --b --theta-star --am), two-state, "
         "wing-rock, rohrs (Rohrs' counterexample, the sinusoid; rohrs-step: r = 2), or "
         "FILE.py:NAME (an AdaptiveLoop, or a function returning one)")

OPTIONS: dict[str, Option] = {o.flag: o for o in (
    Option("--loop", _LOOP, "loop", {"metavar": "SPEC"}),
    Option("--a", "scalar plant a (1)"),
    Option("--b", "scalar plant b (1)"),
    Option("--theta-star", "scalar plant theta* (0.5)"),
    Option("--am", "scalar reference pole (-1)"),
    Option("--system", 'reference model {"Am": [[...]], "B": [[...]], "Q": [[...]]}',
           None, {"metavar": "FILE.json"}),
    Option("--problem", "a theorem benchmark, repeatable", "problem"),
    Option("--law", "adaptive law (emod: eps1)", "law", {"type": law_name}),
    *(Option(f"--{name}", meaning, name) for name, meaning in PARAMETER_MEANING.items()),
    Option("--delay", "input delay, s", "delay"),
    Option("--rho", "weight of the adaptation effort in the penalised L2 problem", "rho"),
    Option("--param", "the own parameter of a law from a file", "param"),
    Option("--tf", "horizon, s", "tf"),
    Option("--dt", "step, s", "dt"),
    Option("--method", "integrator over a step (Numerics' default: rk4)", "method",
           {"choices": ["rk4", "heun", "euler"]}),
    Option("--weight-step", "how the weights advance over a step (Numerics' default: exact)",
           "weight_step", {"choices": ["exact", "coupled"]}),
    Option("--backend", "how the step runs", "backend"),
    Option("--x0", "initial plant state", None, {"metavar": "V1,V2,..."}),
    Option("--linear", "the Gamma -> inf linear-theory margin instead of simulation"),
    Option("--resolution", "bisection resolution, s"),
    Option("--criterion", "what a gain must pass: stability (the default; stable without "
           "delay: the margin scenario decays) or oscillation (high-frequency share of the "
           "tracking error at most the loop's hf_ratio, 0.25)", "criterion",
           {"choices": ["stability", "oscillation"]}),  # the library's default: stability
    Option("--tau-max", "largest delay searched, s"),
    Option("--step-command", "the step of the OCM equilibrium rows, in the loop's command "
           "units (one value, or one per command channel)", None, {"metavar": "V1,V2,..."}),
    Option("--lockstep", "advance every search together in compiled lock-step batches"),
    Option("--temporaries", "where the generated step keeps its temporaries"),
    Option("--workers", "parallel workers, all cores by default, 1 runs serially: processes, "
           "or threads where runs advance in compiled lock-step batches (which release the "
           "GIL)", None, {"metavar": "N"}),
    Option("--scheduler", "address of a running dask.distributed scheduler ($DASK_SCHEDULER_"
           "ADDRESS by default): the work goes to its workers, the results equal a local run",
           None, {"metavar": "ADDRESS"}),
    Option("--out", "where to write"),
    Option("--plot", "draw figures"),
    Option("--format", "the figures' file format in a --plot folder", None,
           {"choices": ["png", "svg", "pdf"]}),
    Option("--dpi", "the figures' resolution in dots per inch (raster images, and rasters "
           "inside svg and pdf): 300 for print", None, {"metavar": "N"}),
    Option("--check", "regenerate into a temporary folder and compare"),
    Option("--force", "overwrite or write into outputs oc-mod did not make"),
    Option("--json", "print JSON for machines (tables are for people)"),
)}


def add_option(sp: argparse.ArgumentParser, flag: str, detail: str = "", **kwargs: object
               ) -> None:
    """Add ``flag`` to a subcommand's parser with its shared meaning.

    Parameters
    ----------
    sp : argparse.ArgumentParser
        The subcommand's parser.
    flag : str
        A key of :data:`OPTIONS`.
    detail : str, optional
        What the subcommand adds to the shared meaning (its default, a grid, ...).
    **kwargs
        Keyword arguments of ``add_argument``, over the table's.

    Raises
    ------
    KeyError
        ``flag`` is not in the table (a new option is declared there first).
    """
    opt = OPTIONS[flag]
    help_text = opt.meaning + (f"; {detail}" if detail else "")
    kw = {**opt.kwargs, **kwargs}
    if kw.get("action") is None:  # a value: an empty one means nothing, and is refused
        kw["type"] = _non_empty(kw.get("type") or str)
    sp.add_argument(flag, help=help_text, **kw)


def _non_empty(convert: Callable[[str], object]) -> Callable[[str], object]:
    def parse(text: str) -> object:
        if not text.strip():
            raise argparse.ArgumentTypeError("is empty: give a value, or leave the option out "
                                             "for its default")
        if "," in text and any(not p.strip() for p in text.split(",")):
            raise argparse.ArgumentTypeError(f"has an empty item in {text[:80]!r}")
        return convert(text)
    parse.__name__ = getattr(convert, "__name__", "value")  # argparse names it in messages
    return parse
