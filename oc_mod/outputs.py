"""Writing what the user asked for, and nothing half-written.

* :func:`check_writable` - before any computation, that an output's folder can be written
  (an :class:`~oc_mod.errors.OcModEnvironmentError` naming the parameter otherwise);
* :func:`atomic_write_text` / :func:`atomic_write_bytes` - a temporary file beside the
  target, renamed over it when complete: an interrupted write leaves the old file or none;
* :func:`atomic_folder` - a folder built under a temporary sibling name and swapped in when
  complete: an interrupted report leaves the previous one intact;
* :func:`staged_outputs` - a command's several files (a table's ``.csv`` and ``.json``, a
  plot) written to temporary names and renamed into place together, Ctrl-C and SIGTERM
  held off while they are: all of them appear, or none.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from oc_mod.errors import OcModEnvironmentError

__all__ = ["Staged", "atomic_folder", "atomic_write_bytes", "atomic_write_text",
           "check_writable", "staged_outputs"]


def _existing_parent(path: Path) -> Path:
    p = path
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    return p


def check_writable(path: str | Path, parameter: str, *, folder: bool = False) -> None:
    """Check that ``path`` (a file, or with ``folder`` a folder) can be written.

    The nearest existing folder on the way must accept a new file; nothing is left behind.

    Parameters
    ----------
    path : str or pathlib.Path
        The output.
    parameter : str
        Its option's name, for the message.
    folder : bool, optional
        ``path`` is a folder (it or its nearest existing parent must be writable).

    Raises
    ------
    OcModEnvironmentError
        If it cannot be written.
    """
    path = Path(path)
    target = path if folder else path.parent
    if path.exists() and not (path.is_file() or path.is_dir()):
        raise OcModEnvironmentError(parameter, f"{path} is not a regular file or folder (a "
                                    "device or a pipe): name a file to write")
    base = _existing_parent(target)
    if not base.is_dir():
        raise OcModEnvironmentError(parameter, f"cannot write {path}: {base} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".oc-mod-probe-", dir=base)
    except OSError as exc:
        raise OcModEnvironmentError(parameter, f"cannot write {path}: {base}: "
                                    f"{exc.strerror or exc}") from None
    os.close(fd)
    os.unlink(probe)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder.

    Parameters
    ----------
    path : str or pathlib.Path
        Destination (its missing folders are created).
    data : bytes
        Content.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)  # as check_writable allowed
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    except OSError as exc:  # named by the file asked for, not the temporary one
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # readable as the user's other files, not 0600
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (see :func:`atomic_write_bytes`).

    Parameters
    ----------
    path : str or pathlib.Path
        Destination.
    text : str
        Content.
    """
    atomic_write_bytes(path, text.encode("utf-8"))


@contextlib.contextmanager
def atomic_folder(out: str | Path, *, owned: bool = True,
                  stale: Iterable[str] = ()) -> Iterator[Path]:
    """Build a folder under a temporary sibling name; swap it in for ``out`` when complete.

    Any exception (``KeyboardInterrupt`` included) removes the temporary folder and leaves
    ``out`` as it was.

    Parameters
    ----------
    out : str or pathlib.Path
        The final folder.
    owned : bool, optional
        ``out``, if it exists, holds only what oc-mod wrote there (it is replaced whole).
        ``False``: only the entries built replace theirs, the entries named in ``stale``
        are removed, and every other file in ``out`` stays.
    stale : iterable of str, optional
        With ``owned=False``, entries oc-mod wrote there before and writes no more.

    Yields
    ------
    pathlib.Path
        The temporary folder to write into.
    """
    out = Path(out)
    if out.is_symlink() and out.resolve().is_dir():
        out = out.resolve()  # the link stays as it is; the folder it names is the output
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))
    os.chmod(tmp, 0o777 & ~_umask())  # a folder as the user's others, not mkdtemp's 0700
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out.exists() and not owned:
        built = {entry.name for entry in tmp.iterdir()}
        for entry in tmp.iterdir():
            dest = out / entry.name
            if dest.is_dir() and not dest.is_symlink():
                shutil.rmtree(dest)
            os.replace(entry, dest)
        for name in set(stale) - built:
            dest = out / name
            if dest.is_dir() and not dest.is_symlink():
                shutil.rmtree(dest, ignore_errors=True)
            elif dest.exists() or dest.is_symlink():
                with contextlib.suppress(OSError):
                    dest.unlink()
        shutil.rmtree(tmp, ignore_errors=True)
        return
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old-{os.getpid()}")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(out, old)
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


class Staged:
    """Files to be renamed into place together (see :func:`staged_outputs`)."""

    def __init__(self) -> None:
        self._items: list[tuple[Path, Path]] = []

    def path(self, final: str | Path) -> Path:
        """A temporary file beside ``final``, of the same extension, to write ``final``'s
        content into (e.g. ``savefig(stage.path("t.png"))``).

        Parameters
        ----------
        final : str or pathlib.Path
            Where the file goes.

        Returns
        -------
        pathlib.Path
        """
        final = Path(final)
        fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", suffix=f".partial{final.suffix}",
                                   dir=final.parent if str(final.parent) else ".")
        os.fchmod(fd, 0o666 & ~_umask())
        os.close(fd)
        self._items.append((Path(tmp), final))
        return Path(tmp)

    def write_text(self, final: str | Path, text: str) -> None:
        """Stage ``text`` (UTF-8) for ``final``.

        Parameters
        ----------
        final : str or pathlib.Path
            Where it goes.
        text : str
            Content.
        """
        self.path(final).write_text(text, encoding="utf-8")

    def commit(self) -> None:
        """Rename every staged file into place, with Ctrl-C and SIGTERM held off."""
        import signal

        held = {signal.SIGINT, signal.SIGTERM}
        old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
        try:
            for tmp, final in self._items:
                os.replace(tmp, final)
            self._items.clear()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)

    def discard(self) -> None:
        """Remove every staged file."""
        for tmp, _ in self._items:
            with contextlib.suppress(OSError):
                tmp.unlink()
        self._items.clear()


@contextlib.contextmanager
def staged_outputs() -> Iterator[Staged]:
    """Stage a command's output files; they appear together when the block completes.

    Yields
    ------
    Staged
        Write each file through :meth:`Staged.path` or :meth:`Staged.write_text`.
    """
    stage = Staged()
    try:
        yield stage
    except BaseException:
        stage.discard()
        raise
    try:
        stage.commit()
    except BaseException:
        stage.discard()
        raise
