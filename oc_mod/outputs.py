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
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

from oc_mod.errors import OcModEnvironmentError, OcModInputError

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
        raise OcModEnvironmentError(parameter, f"cannot write {path}: {base} does not take "
                                    f"a new file ({exc.strerror or exc})") from None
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
                  stale: Mapping[str, list[str] | None] | Iterable[str] = (),
                  parameter: str = "out") -> Iterator[Path]:
    """Build a folder under a temporary sibling name; swap it in for ``out`` when complete.

    Any exception (``KeyboardInterrupt`` included) removes the temporary folder and leaves
    ``out`` as it was.

    Parameters
    ----------
    out : str or pathlib.Path
        The final folder.
    owned : bool, optional
        ``out``, if it exists, holds only what oc-mod wrote there (it is replaced whole).
        ``False``: entry by entry: a file built replaces a file (never a folder: that is
        refused, nothing replaced); a folder built is merged into the folder there, one
        level down by the same rule; the entries named in ``stale`` and not built again
        are removed only where they are what oc-mod wrote (a regular file; a folder holding
        only the names recorded for it); every other entry in ``out`` stays.
    stale : mapping or iterable of str, optional
        With ``owned=False``, the entries oc-mod wrote there before (plain names), each
        with the names it wrote inside (``None``: a file, or not recorded).
    parameter : str, optional
        The option ``out`` came from, for the message of a refusal.

    Yields
    ------
    pathlib.Path
        The temporary folder to write into.
    """
    out = Path(out)
    if out.is_symlink() and out.resolve().is_dir():
        out = out.resolve()  # the link stays as it is; the folder it names is the output
    out.parent.mkdir(parents=True, exist_ok=True)
    _sweep_partials(out)
    # the pid in the name: a folder left by a killed command is removed by the next one
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-{os.getpid()}-", dir=out.parent))
    os.chmod(tmp, 0o777 & ~_umask())  # a folder as the user's others, not mkdtemp's 0700
    try:
        yield tmp
        if out.exists() and not owned:
            _refuse_clashes(tmp, out, parameter)
    except OSError as exc:  # disk full inside: named by the file asked for, not the temporary
        shutil.rmtree(tmp, ignore_errors=True)
        name = str(exc.filename or "")
        if name.startswith(str(tmp) + os.sep):
            raise OSError(exc.errno, exc.strerror, str(out / name[len(str(tmp)) + 1:])) from None
        raise
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    with _folder_lock(out.parent):  # two commands writing one folder swap in turn
        if out.exists() and not owned:
            recorded = dict(stale) if isinstance(stale, Mapping) else dict.fromkeys(stale)
            _merge(tmp, out, recorded)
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


@contextlib.contextmanager
def _folder_lock(folder: Path) -> Iterator[None]:
    """An exclusive lock on ``folder`` itself (flock on its descriptor: no lock file left
    in the user's folder); where it cannot be had, no lock."""
    import fcntl

    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        yield
        return
    try:
        with contextlib.suppress(OSError):
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def _sweep_partials(out: Path) -> None:
    """Remove the temporary siblings of ``out`` that a killed command left (SIGKILL runs no
    cleanup): those whose process no longer runs."""
    prefix = f".{out.name}.partial-"
    with contextlib.suppress(OSError):
        for entry in out.parent.iterdir():
            pid_text = entry.name[len(prefix):].split("-", 1)[0]
            if not entry.name.startswith(prefix) or not pid_text.isdigit():
                continue
            if entry.is_dir() and not entry.is_symlink() and not _running(int(pid_text)):
                shutil.rmtree(entry, ignore_errors=True)


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's: running
        return True
    return True


def _refuse_clashes(built: Path, dest: Path, parameter: str, depth: int = 0) -> None:
    """A file built where the folder holds a folder (the user's) is refused before anything
    is replaced."""
    for entry in built.iterdir():
        there = dest / entry.name
        if there.is_symlink():  # never written through, nor half-replaced around it
            kind = "folder" if entry.is_dir() else "file"
            raise OcModInputError(parameter, f"{there} is a link where oc-mod writes a {kind}: "
                                  "remove it or choose another output folder")
        if there.is_dir() and not there.is_symlink():
            if not entry.is_dir():
                raise OcModInputError(parameter, f"{there} is a folder where oc-mod writes a "
                                      "file: move it away or choose another output folder")
            if depth == 0:
                _refuse_clashes(entry, there, parameter, 1)


def _merge(built: Path, dest: Path, recorded: dict[str, list[str] | None],
           depth: int = 0) -> None:
    """Move ``built``'s entries into ``dest`` (see :func:`atomic_folder`, ``owned=False``)."""
    names = set()
    for entry in list(built.iterdir()):
        names.add(entry.name)
        there = dest / entry.name
        if entry.is_dir() and there.is_dir() and not there.is_symlink() and depth == 0:
            inside = recorded.get(entry.name)
            _merge(entry, there, dict.fromkeys(inside or ()), 1)  # one level down: same rule
            continue
        if there.is_dir() and not there.is_symlink():  # a deeper folder of oc-mod's own
            shutil.rmtree(there)
        os.replace(entry, there)
    for name in set(recorded) - names:
        there = dest / name
        if there.is_symlink() or not there.exists():
            continue  # oc-mod writes no links: a link there is not its
        if there.is_file():
            with contextlib.suppress(OSError):
                there.unlink()
        elif there.is_dir():
            inside = recorded[name]
            if inside is not None and {c.name for c in there.iterdir()} <= set(inside):
                shutil.rmtree(there, ignore_errors=True)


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
        try:
            self.path(final).write_text(text, encoding="utf-8")
        except OSError as exc:  # disk full: named by the file asked for
            raise OSError(exc.errno, exc.strerror, str(final)) from None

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
    except OSError as exc:  # a write into a staged file: named by its final name
        finals = {str(tmp): str(final) for tmp, final in stage._items}
        stage.discard()
        if exc.filename in finals or (exc.filename is None and len(finals) == 1):
            name = finals.get(exc.filename) or next(iter(finals.values()))
            raise OSError(exc.errno, exc.strerror, name) from None
        raise
    except BaseException:
        stage.discard()
        raise
    try:
        stage.commit()
    except BaseException:
        stage.discard()
        raise
