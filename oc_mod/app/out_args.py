"""The command line's output arguments, checked before any computation: table stems,
files not overwritten unasked, plot formats."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from oc_mod.errors import OcModInputError
from oc_mod.outputs import check_writable

__all__ = ["check_plot_format", "refuse_overwrite", "table_stems"]


def table_stems(args: argparse.Namespace) -> list[Path]:
    """``--out STEM``'s ``.csv`` and ``.json``, refused before any run when the stem is a
    folder (``d/`` wrote ``d/.csv``, or ``d.csv`` beside ``d``) or a file is in the way.

    Parameters
    ----------
    args : argparse.Namespace
        With ``out`` and ``force``.

    Returns
    -------
    list of pathlib.Path
        Empty without ``--out``.
    """
    if not args.out:
        return []
    if args.out.endswith(("/", os.sep)) or Path(args.out).is_dir():
        raise OcModInputError("out", f"{args.out} is a folder; --out takes a file stem, e.g. "
                              f"{Path(args.out) / 'rows'} (writes rows.csv and rows.json)")
    stems = [Path(args.out + x) for x in (".csv", ".json")]
    refuse_overwrite(args, *stems)
    return stems


def refuse_overwrite(args: argparse.Namespace, *paths: Path, parameter: str = "out") -> None:
    """Before any computation: no output overwritten unasked, every output writable.

    Parameters
    ----------
    args : argparse.Namespace
        With ``force``.
    *paths : pathlib.Path
        The outputs.
    parameter : str, optional
        The option they come from.
    """
    for path in paths:
        if path.exists() and not path.is_file():  # a device, a pipe or a folder: not --force
            raise OcModInputError(parameter, f"{path} is not a regular file (a device, a pipe "
                                  "or a folder): name a file to write")
        if path.exists() and not args.force:
            raise OcModInputError(parameter, f"{path} exists; pass --force to overwrite it")
        check_writable(path, parameter)


def check_plot_format(path: str) -> None:
    """``--plot FILE``'s extension is one matplotlib writes, or a one-line refusal.

    Parameters
    ----------
    path : str
        The file.
    """
    # matplotlib on the first figure only: the command line starts without it
    from matplotlib.backend_bases import FigureCanvasBase

    fmt = Path(path).suffix.lstrip(".").lower()
    supported = FigureCanvasBase.get_supported_filetypes()
    if fmt not in supported:  # matplotlib writes more than the three the help names
        raise OcModInputError("plot", f"{path}: the extension must be one of "
                              f"{', '.join(sorted(supported))}")
