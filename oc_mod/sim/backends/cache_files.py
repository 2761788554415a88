"""The compile cache's trust rules: a folder others can write is not used, and a library or
record is read only as a regular file of the user, bounded in size, never through a link.

A library in the cache is loaded into the process (its constructors run): whoever can
write the folder can run code as the user. So the folder must be the user's and writable
by nobody else, and every folder on the way to it either the user's or root's, and, where
others can write it, sticky (as ``/tmp`` is: nobody can rename another's entry there).
"""

from __future__ import annotations

import os
import shutil
import stat
from pathlib import Path

__all__ = ["MAX_FILE_BYTES", "clear_non_regular", "folder_problem", "is_users_file",
           "read_users_file"]

#: The largest library or record read (a step library is well under 10 MB; a link to
#: /dev/zero or a planted huge file is refused, not read whole).
MAX_FILE_BYTES = 256 << 20


def folder_problem(path: Path) -> str | None:
    """Why ``path`` may not hold the cache, or ``None`` when it may.

    Parameters
    ----------
    path : pathlib.Path
        An existing folder.

    Returns
    -------
    str or None
    """
    uid = os.getuid()
    real = path.resolve()
    try:
        st = os.stat(real)
    except OSError as exc:
        return f"cannot be examined ({exc.strerror})"
    if not stat.S_ISDIR(st.st_mode):
        return "is not a folder"
    if st.st_uid != uid:
        return f"belongs to user {st.st_uid}, not to you"
    if st.st_mode & 0o022:
        return f"can be written by others (mode {stat.S_IMODE(st.st_mode):o})"
    for parent in real.parents:
        try:
            ps = os.stat(parent)
        except OSError:
            continue
        others_write = ps.st_mode & 0o022
        if ps.st_uid not in (0, uid) or (others_write and not ps.st_mode & stat.S_ISVTX):
            return (f"lies in {parent}, which others can write (mode "
                    f"{stat.S_IMODE(ps.st_mode):o}, owner {ps.st_uid})")
    return None


def is_users_file(path: Path) -> bool:
    """Whether ``path`` is a regular file (not a link) of the user, within the size bound.

    Parameters
    ----------
    path : pathlib.Path

    Returns
    -------
    bool
    """
    try:
        st = os.lstat(path)
    except OSError:
        return False
    return (stat.S_ISREG(st.st_mode) and st.st_uid == os.getuid()
            and st.st_size <= MAX_FILE_BYTES)


def read_users_file(path: Path) -> bytes:
    """The bytes of ``path``, opened without following a link and checked as
    :func:`is_users_file` on the open file.

    Parameters
    ----------
    path : pathlib.Path

    Returns
    -------
    bytes

    Raises
    ------
    OSError
        A link, not a regular file of the user, or larger than :data:`MAX_FILE_BYTES`.
    """
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as fh:
        st = os.fstat(fh.fileno())
        if not stat.S_ISREG(st.st_mode) or st.st_uid != os.getuid() \
                or st.st_size > MAX_FILE_BYTES:
            raise OSError(f"{path} is not a regular file of yours within {MAX_FILE_BYTES} bytes")
        return fh.read(MAX_FILE_BYTES + 1)


def clear_non_regular(path: Path) -> None:
    """Remove what stands at ``path`` in the cache if it is not a regular file (a folder, a
    link, a device node), so that a rebuilt file can take its place.

    Parameters
    ----------
    path : pathlib.Path
    """
    try:
        st = os.lstat(path)
    except OSError:
        return
    if stat.S_ISREG(st.st_mode):
        return
    if stat.S_ISDIR(st.st_mode):
        shutil.rmtree(path, ignore_errors=True)
    else:
        os.unlink(path)
