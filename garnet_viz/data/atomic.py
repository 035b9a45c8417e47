"""Atomic file writes: a reader sees the old file or the new one, never half of either.

Every file the package writes goes through this module (tests/test_atomic.py checks):
an interrupted run leaves the files as they were, never a half-written cache that the
next start would read.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def temporary_beside(path: str | Path) -> Path:
    """A new, empty, hidden file beside ``path`` (``.NAME.XXXX.tmp``) for a writer that
    needs a file name (a figure, a recording, another program), to be renamed over
    ``path`` by :func:`commit_temporary` or removed by :func:`discard_temporary`.

    Hidden, so that a folder's listing (frames, checkpoints) never picks it up; with the
    permissions any new file would have (0666 less the umask), not ``mkstemp``'s 0600, so
    a lab sharing a database can read what is written there.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
    finally:
        os.close(fd)
    return Path(tmp)


def commit_temporary(tmp: str | Path, path: str | Path) -> None:
    """Flush the finished temporary file to disk and rename it over ``path``: a reader
    sees the old file or the whole new one. The temporary file is removed on failure."""
    try:
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        discard_temporary(tmp)
        raise


def discard_temporary(tmp: str | Path) -> None:
    """Remove a temporary file whose writing did not finish (``path`` stays as it was)."""
    Path(tmp).unlink(missing_ok=True)


@contextlib.contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` for the block to write; renamed over ``path``
    when the block ends, removed when it raises (``path`` then stays as it was)."""
    tmp = temporary_beside(path)
    try:
        yield tmp
    except BaseException:
        discard_temporary(tmp)
        raise
    commit_temporary(tmp, path)


def write_with(path: str | Path, writer: Callable[[Path], object]) -> None:
    """Call ``writer`` with a temporary path beside ``path`` and rename the file it wrote
    over ``path`` when it returns; when it raises, ``path`` stays as it was and the
    temporary file is removed (``savefig``, ``to_parquet`` and the like take a path)."""
    with replacing(path) as tmp:
        writer(tmp)


def write_bytes_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to a hidden temporary file beside ``path``, flush it to disk, then
    rename it over ``path`` (see :func:`temporary_beside`)."""
    with replacing(path) as tmp, open(tmp, "wb") as f:
        f.write(data)


def write_text_atomic(path: str | Path, text: str) -> None:
    """:func:`write_bytes_atomic` for UTF-8 text."""
    write_bytes_atomic(path, text.encode("utf-8"))


def copy_file_atomic(source: str | Path, path: str | Path) -> Path:
    """Copy ``source`` to ``path`` (a folder: the same name inside it) by way of a
    temporary file, its modification time kept; usable as ``shutil.copytree``'s
    ``copy_function``. Returns where the copy is."""
    path = Path(path)
    if path.is_dir():
        path = path / Path(source).name
    with replacing(path) as tmp:
        shutil.copyfile(source, tmp)
        shutil.copystat(source, tmp)
    return path


@contextlib.contextmanager
def file_lock(path: str | Path, waiting: Callable[[], None] | None = None) -> Iterator[None]:
    """Hold an exclusive advisory lock on ``path`` (created if missing) while the block
    runs, waiting for another process that holds it (``waiting`` is called first, to say
    so): two writers take turns."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if waiting is not None:
                waiting()
            fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
