"""Reading a file only where it is a regular file inside a folder, checked on the file as
opened: a frame replaced by a link to ``/etc/passwd`` after the server started is refused,
not served.

The check is made on the open file, not on its name beforehand (a name checked, then
opened, can be swapped for a link in between): the file is opened without blocking (a
FIFO put in a frame's place does not hold the reader), its kind is read from the open
descriptor, and its real path from ``/proc/self/fd`` where the system has one (Linux), so
a link anywhere on the way, a folder of the path swapped for one included, is seen as
what it leads to. Without ``/proc`` the file is opened with ``O_NOFOLLOW`` (a link as its
last part is refused) and its real path taken from its name.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from garnet_viz.errors import MissingFile

PROC_FD = Path("/proc/self/fd")
READ_CHUNK = 1 << 20


def is_inside(real_root: str, real: str) -> bool:
    """Whether the real path ``real`` is ``real_root`` or lies under it (both resolved)."""
    return os.path.commonpath([real_root, real]) == real_root


def resolves_inside(root: str | Path, path: str | Path) -> bool:
    """Whether ``path``, every link on its way followed, lies inside ``root`` (resolved)."""
    return is_inside(os.path.realpath(root), os.path.realpath(path))


def read_confined(root: str | Path, path: str | Path) -> bytes:
    """The bytes of ``path``, where it is a regular file whose real path lies inside the
    real path of ``root``, as it is when opened; FileNotFoundError naming the file and
    why otherwise (it is missing, a folder, a FIFO or a device, or it leads outside)."""
    real_root = os.path.realpath(root)
    has_proc = PROC_FD.is_dir()
    flags = os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
    if not has_proc:
        flags |= os.O_NOFOLLOW
    try:
        fd = os.open(path, flags)
    except OSError as err:
        raise MissingFile(f"{path}: cannot be opened ({err.strerror})") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise MissingFile(f"{path}: not a regular file")
        real = os.readlink(PROC_FD / str(fd)) if has_proc else os.path.realpath(path)
        if not is_inside(real_root, real):
            raise MissingFile(f"{path}: leads to {real}, outside {real_root}")
        chunks = []
        while chunk := os.read(fd, READ_CHUNK):
            chunks.append(chunk)
        return b"".join(chunks)
    finally:
        os.close(fd)
