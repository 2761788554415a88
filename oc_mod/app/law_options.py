"""The law and the numerics a subcommand's options name (``--law``, ``--gamma``, its
parameter by its own name, ``--dt``, ``--method``, ``--weight-step``, ``--backend``)."""

from __future__ import annotations

import argparse
from typing import Any

from oc_mod.errors import OcModInputError
from oc_mod.laws import Law, law_from_name, law_parameter_of
from oc_mod.numerics import Numerics

__all__ = ["law_from_args", "law_parameter", "numerics_of"]


def law_parameter(args: argparse.Namespace) -> tuple[str | None, Any]:
    """The law's parameter by its own name (--nu, --mu, --sigma); the others are refused.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed subcommand.

    Returns
    -------
    (str or None, float or str or None)
        The parameter's name and its value as given: a number, or a grid's text where the
        subcommand sweeps it (None: not given).
    """
    pname = law_parameter_of(args.law)
    for other in ("nu", "mu", "sigma"):
        if other != pname and getattr(args, other, None) is not None:
            raise OcModInputError(other, f"does not apply to --law {args.law}")
    if args.law == "baseline" and getattr(args, "gamma", None) is not None:
        raise OcModInputError("gamma", "does not apply to --law baseline")
    return pname, getattr(args, pname) if pname else None


def numerics_of(args: argparse.Namespace) -> Numerics:
    """The subcommand's --dt, --method, --weight-step and --backend as one settings object
    (an option the subcommand does not have keeps its default).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed subcommand.

    Returns
    -------
    Numerics
    """
    kw = {k: getattr(args, k) for k in ("dt", "method", "weight_step", "backend")
          if getattr(args, k, None) is not None}
    return Numerics(**kw)


def law_from_args(args: argparse.Namespace, gamma: bool = True) -> Law:
    """The law object of ``--law``, ``--gamma`` (unless searched for) and its parameter.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed subcommand.
    gamma : bool, optional
        Read ``--gamma`` (False where the gain is searched for).

    Returns
    -------
    Law
    """
    return law_from_name(args.law, args.gamma if gamma else None, law_parameter(args)[1])
