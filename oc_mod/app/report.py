"""Output folders that belong to oc_mod, and the rule for writing into them.

A folder oc_mod created (or found empty) carries a marker file listing the entries oc_mod
wrote there. Such a folder may be rewritten: replaced whole while it holds only those
entries, else entry by entry, removing only oc_mod's old entries, so that a file a user
puts into it later stays. Any other non-empty folder is the user's: it is never written
into without ``force``, and with ``force`` oc_mod's files are written beside the user's
and the folder is never marked (the next run without ``force`` refuses it again).
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Callable, Iterator
from pathlib import Path

from oc_mod.errors import OcModInputError
from oc_mod.outputs import atomic_folder, check_writable

__all__ = ["MARKER", "check_output_dir", "output_folder", "plain_name", "prepare_output_dir",
           "write_marker"]

MARKER = ".oc-mod-output"


def check_output_dir(path: str | Path, *, force: bool = False,
                     parameter: str = "out", owns: Callable[[Path], bool] | None = None
                     ) -> Path:
    """The checks of :func:`prepare_output_dir`, writing nothing: the one rule of every
    output folder (one oc-mod made, or empty, unless ``force``).

    Parameters
    ----------
    path : str or pathlib.Path
        The folder.
    force : bool, optional
        Accept a non-empty folder without the marker.
    parameter : str, optional
        Name used in the error message.
    owns : callable, optional
        Whether an entry is one the command wrote (a folder of only such entries is the
        command's without the marker: the committed derivation documents).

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
    path = Path(path)
    if path.is_symlink():
        try:
            path.resolve(strict=True)
        except (OSError, RuntimeError):  # a loop, or a link to nothing
            raise OcModInputError(parameter, f"{path} is a link that leads nowhere (to itself "
                                  "or a missing target)") from None
    if path.exists() and not path.is_dir():
        raise OcModInputError(parameter, f"{path} exists and is not a folder")
    if path.is_dir() and any(path.iterdir()) and not (path / MARKER).exists() and not force:
        other = next((f for f in path.iterdir() if owns is None or not owns(f)), None)
        if other is not None:
            raise OcModInputError(parameter, f"{path} is a non-empty folder not written by "
                                  f"oc-mod (it holds {other.name}); choose another folder or "
                                  "pass --force to write into it")
    check_writable(path, parameter, folder=True)
    return path


def plain_name(name: object) -> bool:
    """Whether ``name`` names a child of a folder: no separator, not ``.``/``..``, not
    absolute, not empty (a marker's entry must be one, or the marker is refused).

    Parameters
    ----------
    name : object
        An entry of a marker.

    Returns
    -------
    bool
    """
    if not isinstance(name, str) or name in ("", ".", "..") or "\0" in name:
        return False
    seps = {"/", "\\", os.sep, *([os.altsep] if os.altsep else [])}
    return not any(c in name for c in seps) and not Path(name).is_absolute()


def _manifest(path: Path, parameter: str) -> dict[str, list[str] | None] | None:
    """What the marker says oc-mod wrote: each entry and, for a folder, the names it wrote
    inside (``None``: not recorded); ``None`` for a marker that does not say.

    Raises
    ------
    OcModInputError
        An entry that is not a plain name of a child of the folder (``..``, ``.``, an
        absolute path, a path with a separator): nothing is deleted on its word.
    """
    marker = path / MARKER
    try:
        if marker.is_symlink() or not marker.is_file() or marker.stat().st_size > 1 << 20:
            return None
        data = json.loads(marker.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    entries = data.get("entries") if isinstance(data, dict) else None
    if not isinstance(entries, list):
        return None
    contents = data.get("contents") if isinstance(data.get("contents"), dict) else {}
    names = [*entries, *contents, *(n for v in contents.values() if isinstance(v, list)
                                     for n in v)]
    bad = next((n for n in names if not plain_name(n)), None)
    if bad is not None or not all(isinstance(v, list) for v in contents.values()):
        raise OcModInputError(parameter, f"{marker} lists {bad!r}, which is not a plain name "
                              "of an entry of this folder: nothing was deleted; remove the "
                              "marker (or the folder) by hand")
    return {e: (list(contents[e]) if e in contents else None) for e in entries}


def write_marker(folder: Path, entries: list[str] | None) -> None:
    """Mark ``folder`` as oc-mod's, listing the entries it wrote (``None``: not known yet)
    and, for each folder among them, the names it wrote inside.

    Parameters
    ----------
    folder : pathlib.Path
        The folder.
    entries : list of str or None
        Its entries written by oc-mod.
    """
    contents = {e: sorted(c.name for c in (folder / e).iterdir())
                for e in entries or () if (folder / e).is_dir() and not (folder / e).is_symlink()}
    (folder / MARKER).write_text(json.dumps(
        {"written_by": "oc-mod", "note": "oc-mod may rewrite the entries listed here; other "
         "files in this folder are left alone", "entries": entries, "contents": contents},
        indent=1) + "\n", encoding="utf-8")


def _only_ours(path: Path, ours: dict[str, list[str] | None]) -> bool:
    """Whether ``path`` holds only what its marker says oc-mod wrote, one level down too."""
    for e in path.iterdir():
        if e.name == MARKER:
            continue
        if e.name not in ours or e.is_symlink():
            return False
        if e.is_dir():
            inside = ours[e.name]
            if inside is None or not {c.name for c in e.iterdir()} <= set(inside):
                return False
    return True


@contextlib.contextmanager
def output_folder(path: str | Path, *, force: bool = False,
                  parameter: str = "out") -> Iterator[Path]:
    """Check ``path`` like :func:`prepare_output_dir`, then build it atomically.

    The files are written into a temporary sibling that replaces ``path`` when the block
    completes (entry by entry when ``path`` holds files that are not oc-mod's); an
    exception or Ctrl-C leaves ``path`` as it was. See the module text for who owns what.

    Parameters
    ----------
    path : str or pathlib.Path
        The folder.
    force : bool, optional
        Write into a user's non-empty folder (its files stay; it is not marked).
    parameter : str, optional
        Name used in error messages.

    Yields
    ------
    pathlib.Path
        The folder to write into.
    """
    path = check_output_dir(path, force=force, parameter=parameter)
    present = {e.name for e in path.iterdir()} - {MARKER} if path.is_dir() else set()
    marked = (path / MARKER).exists()
    ours = _manifest(path, parameter) if marked else None
    mark = not present or marked  # a folder oc-mod made, or found empty
    # replaced whole only while it holds only what oc-mod wrote, one level down included
    whole = not present or (ours is not None and _only_ours(path, ours))
    with atomic_folder(path, owned=whole, stale=ours or {}, parameter=parameter) as tmp:
        yield tmp
        if mark:
            write_marker(tmp, sorted(e.name for e in tmp.iterdir() if e.name != MARKER))


def prepare_output_dir(path: str | Path, *, force: bool = False, parameter: str = "out") -> Path:
    """Create ``path`` for output, refusing to write into a folder oc_mod did not make.

    Parameters
    ----------
    path : str or pathlib.Path
        The folder.
    force : bool, optional
        Write even into a non-empty folder without the marker (which is then not marked).
    parameter : str, optional
        Name used in the error message.

    Returns
    -------
    pathlib.Path
        The folder, existing (and marked when oc-mod made it or found it empty).
    """
    path = check_output_dir(path, force=force, parameter=parameter)
    foreign = path.is_dir() and any(e.name != MARKER for e in path.iterdir()) and \
        not (path / MARKER).exists()
    path.mkdir(parents=True, exist_ok=True)
    if not foreign:
        write_marker(path, None)
    return path
