"""Output folders that belong to oc_mod, and the rule for writing into them.

A folder written by oc_mod carries a marker file. Such a folder may be rewritten; any
other non-empty folder is the user's and is never written into without ``force``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

from oc_mod.errors import OcModInputError

__all__ = ["MARKER", "check_output_dir", "output_folder", "prepare_output_dir"]

MARKER = ".oc-mod-output"


def check_output_dir(path: str | Path, *, force: bool = False,
                     parameter: str = "out") -> Path:
    """The checks of :func:`prepare_output_dir`, writing nothing.

    Parameters
    ----------
    path : str or pathlib.Path
        The folder.
    force : bool, optional
        Accept a non-empty folder without the marker.
    parameter : str, optional
        Name used in the error message.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    OcModInputError
        A file in the way, or a user's non-empty folder without ``force``.
    OcModEnvironmentError
        A folder that cannot be written.
    """
    from oc_mod.outputs import check_writable

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OcModInputError(parameter, f"{path} exists and is not a folder")
    if path.is_dir() and any(path.iterdir()) and not (path / MARKER).exists() and not force:
        raise OcModInputError(parameter, f"{path} is a non-empty folder not written by oc-mod; "
                              "choose another folder or pass --force to write into it")
    check_writable(path, parameter, folder=True)
    return path


@contextlib.contextmanager
def output_folder(path: str | Path, *, force: bool = False,
                  parameter: str = "out") -> Iterator[Path]:
    """Check ``path`` like :func:`prepare_output_dir`, then build it atomically.

    The files are written into a temporary sibling (with the marker) that replaces
    ``path`` when the block completes; an exception or Ctrl-C leaves ``path`` as it was.

    Parameters
    ----------
    path : str or pathlib.Path
        The folder.
    force : bool, optional
        Write into a non-empty folder without the marker (its other files stay).
    parameter : str, optional
        Name used in error messages.

    Yields
    ------
    pathlib.Path
        The folder to write into.
    """
    from oc_mod.outputs import atomic_folder

    path = check_output_dir(path, force=force, parameter=parameter)
    owned = not path.exists() or (path / MARKER).exists() or not any(path.iterdir())
    with atomic_folder(path, owned=owned) as tmp:
        (tmp / MARKER).write_text("Written by oc-mod; it may overwrite the files in this "
                                  "folder.\n")
        yield tmp


def prepare_output_dir(path: str | Path, *, force: bool = False, parameter: str = "out") -> Path:
    """Create ``path`` for output, refusing to write into a folder oc_mod did not make.

    Parameters
    ----------
    path : str or pathlib.Path
        The folder.
    force : bool, optional
        Write even into a non-empty folder without the marker.
    parameter : str, optional
        Name used in the error message.

    Returns
    -------
    pathlib.Path
        The folder, existing and marked.
    """
    path = check_output_dir(path, force=force, parameter=parameter)
    path.mkdir(parents=True, exist_ok=True)
    (path / MARKER).write_text("Written by oc-mod; it may overwrite the files in this folder.\n")
    return path
