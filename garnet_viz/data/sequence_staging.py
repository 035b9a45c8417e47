"""New sequences written out of sight, then moved into a database root all at once.

An import writes every frame into a hidden folder first (``.ROOT.import-XXXX`` beside a
new root, ``ROOT/.import-XXXX`` inside an existing one: indexing reads only ``depth/`` and
``rgb/``), so that a bag found bad half-way, or a run stopped, leaves the root as it was.
Once every frame is written, a new root is the hidden folder renamed; into an existing
root the frames are renamed one by one under a lock, the replaced sequence's frames first
set aside, and put back should a rename fail.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from garnet_viz.data.atomic import file_lock, write_text_atomic
from garnet_viz.data.labels import GARMENTS_FILE
from garnet_viz.data.layout import MODALITIES, parse_frame_name
from garnet_viz.errors import UsageError

LOCK = Path(".garnet_viz") / "import.lock"


@dataclass
class Staging:
    """The hidden folder of an import into ``root``, and the sequences written in it."""

    root: Path
    folder: Path
    sequences: list[str] = field(default_factory=list)

    def frame_folder(self, modality: str) -> Path:
        folder = self.folder / modality
        folder.mkdir(exist_ok=True)
        return folder


def sequence_files(root: Path, sequences: set[str]) -> list[Path]:
    """The frame files of ``sequences`` in ``root/depth`` and ``root/rgb``."""
    found = []
    for modality in MODALITIES:
        folder = root / modality
        if folder.is_dir():
            for entry in os.scandir(folder):
                name = parse_frame_name(entry.name)
                if name is not None and name.sequence in sequences:
                    found.append(Path(entry.path))
    return sorted(found)


def refuse_existing(root: Path, sequences: list[str], replace: bool) -> None:
    """ValueError naming the sequences ``root`` holds already, unless ``replace``."""
    if replace or not root.is_dir():
        return
    there = sorted(
        {parse_frame_name(p.name).sequence for p in sequence_files(root, set(sequences))}
    )
    if there:
        raise UsageError(
            f"{root}: sequence(s) {', '.join(there)} there already; --replace replaces them"
        )


@contextlib.contextmanager
def staged(root: Path) -> Iterator[Staging]:
    """A hidden folder for an import into ``root``; removed when the block ends, whether
    its frames were committed or not."""
    if root.is_dir():
        folder = Path(tempfile.mkdtemp(prefix=".import-", dir=root))
    else:
        root.parent.mkdir(parents=True, exist_ok=True)
        folder = Path(tempfile.mkdtemp(prefix=f".{root.name}.import-", dir=root.parent))
    try:
        yield Staging(root, folder)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def commit(staging: Staging, garments_csv: str | None, *, replace: bool = False) -> None:
    """Move the staged sequences (and the new ``garments.csv`` text, if any) into the root."""
    root = staging.root
    if not root.exists():
        if garments_csv is not None:
            write_text_atomic(staging.folder / GARMENTS_FILE, garments_csv)
        os.chmod(staging.folder, 0o777 & ~_umask())
        os.rename(staging.folder, root)  # fails where another run made the root meanwhile
        staging.folder.mkdir()  # for the cleanup to remove
        return
    with file_lock(root / LOCK):
        refuse_existing(root, staging.sequences, replace)
        _move_into(staging, root)
        if garments_csv is not None:
            write_text_atomic(root / GARMENTS_FILE, garments_csv)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _move_into(staging: Staging, root: Path) -> None:
    """Set the replaced frames aside, rename the new ones in; undo it all on a failure."""
    aside = staging.folder / "replaced"
    moved: list[tuple[Path, Path]] = []
    try:
        for old in sequence_files(root, set(staging.sequences)):
            target = aside / old.parent.name / old.name
            target.parent.mkdir(parents=True, exist_ok=True)
            os.rename(old, target)
            moved.append((old, target))
        for modality in MODALITIES:
            source = staging.folder / modality
            if not source.is_dir():
                continue
            (root / modality).mkdir(exist_ok=True)
            for new in sorted(source.iterdir()):
                os.rename(new, root / modality / new.name)
                moved.append((new, root / modality / new.name))
    except BaseException:
        for before, after in reversed(moved):
            os.rename(after, before)
        raise
