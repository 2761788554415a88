"""The law and the numerics a subcommand's options name (``--law``, ``--gamma``, its
parameter by its own name, ``--dt``, ``--method``, ``--weight-step``, ``--backend``)."""

from __future__ import annotations

import argparse
from typing import Any

from oc_mod.app.loopspec import load_law_class
from oc_mod.app.vocabulary import PARAMETER_NAMES
from oc_mod.errors import OcModInputError
from oc_mod.laws import LAWS, Law, law_from_name, law_parameter_of
from oc_mod.memo import cached
from oc_mod.numerics import Numerics

__all__ = ["is_law_file", "law_from_args", "law_named", "law_parameter", "numerics_of"]


def is_law_file(name: str) -> bool:
    """Whether ``--law`` names a law in a file (``FILE.py:NAME``)."""
    return ":" in name and name.rsplit(":", 1)[0].endswith(".py")


@cached
def _file_law(spec: str) -> type[Law]:
    return load_law_class(spec)  # once a process: the file runs in a child process


def law_named(args: argparse.Namespace, gamma: float | None = None,
              parameter: float | None = None) -> Law:
    """The law ``--law`` names, a built-in's name or ``FILE.py:NAME`` (a user's subclass
    of :class:`oc_mod.Law`), with ``gamma`` and its parameter where given.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed subcommand.
    gamma, parameter : float, optional
        Its gain and own parameter (the law's defaults where omitted).

    Returns
    -------
    Law
    """
    if not is_law_file(args.law):
        return law_from_name(args.law, gamma, parameter)
    cls = _file_law(args.law)
    kw: dict[str, Any] = {}
    if gamma is not None:
        kw["gamma"] = gamma
    if parameter is not None:
        if cls.parameter_name is None:
            raise OcModInputError("param", f"{cls.name} has no parameter")
        kw[cls.parameter_name] = parameter
    try:
        return cls(**kw)
    except TypeError as exc:
        raise OcModInputError("law", f"{args.law}: {exc}") from None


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
    if is_law_file(args.law):  # a user's law: its parameter is --param
        for other in PARAMETER_NAMES:
            if getattr(args, other, None) is not None:
                raise OcModInputError(other, f"does not apply to --law {args.law}: give its "
                                      "parameter as --param")
        return _file_law(args.law).parameter_name, getattr(args, "param", None)
    if getattr(args, "param", None) is not None:
        raise OcModInputError("param", f"is for a law from a file; --law {args.law} takes "
                              f"--{law_parameter_of(args.law) or 'gamma'}")
    pname = law_parameter_of(args.law)
    for other in PARAMETER_NAMES:
        if other != pname and getattr(args, other, None) is not None:
            raise OcModInputError(other, f"does not apply to --law {args.law}")
    if not LAWS[args.law].adapts and getattr(args, "gamma", None) is not None:
        raise OcModInputError("gamma", f"does not apply to --law {args.law}")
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
    return law_named(args, args.gamma if gamma else None, law_parameter(args)[1])
