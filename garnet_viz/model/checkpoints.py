"""Checkpoints: weights and their metadata in one file, loaded with ``weights_only=True``.

A checkpoint knows the database and label set it was trained for; using it with others is
refused with a message naming the difference. torch is imported only where weights are
read or written: the metadata is read without it (``model.meta_reader``).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from garnet_viz.data.atomic import write_bytes_atomic, write_text_atomic
from garnet_viz.errors import GarnetVizError, MissingFile, UnreadableFile
from garnet_viz.model.checkpoint_meta import CheckpointMeta
from garnet_viz.model.configs import own_seed
from garnet_viz.model.meta_reader import read_meta_without_torch

if TYPE_CHECKING:
    from garnet_viz.model.network import GarNet

# the memo of checkpoint digests, in each folder of files derived from checkpoints
FILE_DIGESTS = "checkpoint_digests.json"


class CheckpointMismatch(GarnetVizError, ValueError):
    """A checkpoint used with a database or label set it was not trained for."""


def checkpoint_name(
    task: str, fold: int, config: str, modality: str, seed: int | None = None
) -> str:
    """``shape_fold1_cpu_depth.pt`` for the config's own seed (``seed`` None or that one),
    ``shape_fold1_cpu_depth_seed7.pt`` for another: the networks of several seeds share a
    folder, and a folder written before seeds were named keeps its names."""
    tail = "" if seed is None or seed == own_seed(config) else f"_seed{seed}"
    return f"{task}_fold{fold}_{config}_{modality}{tail}.pt"


def save_checkpoint(
    path: str | Path, model: GarNet, meta: CheckpointMeta | dict[str, Any], **extra
) -> None:
    """Write weights, metadata (a record, or the dictionary to store as it is) and any
    extra state (optimiser, for resuming) atomically."""
    import io

    import torch

    if isinstance(meta, CheckpointMeta):
        meta = meta.as_dict()
    buffer = io.BytesIO()
    torch.save({"state_dict": model.state_dict(), "meta": meta, **extra}, buffer)
    write_bytes_atomic(path, buffer.getvalue())


def read_checkpoint(path: str | Path, mmap: bool = False) -> dict[str, Any]:
    """The raw checkpoint dictionary, safely (no pickle of arbitrary objects); ``mmap``
    maps the weights instead of reading them (for a caller that wants the metadata)."""
    path = Path(path)
    if not path.is_file():
        raise MissingFile(f"no checkpoint at {path}")
    import torch

    try:
        return torch.load(path, map_location="cpu", weights_only=True, mmap=mmap)
    except Exception as err:  # torch raises several types for a corrupt file
        raise UnreadableFile(f"{path}: not a readable garnet_viz checkpoint ({err})") from err


_META_MEMO: dict[tuple[str, int, int, int], dict[str, Any]] = {}


def read_checkpoint_meta(path: str | Path) -> CheckpointMeta:
    """A checkpoint's metadata without reading its weights (nor importing torch, where
    ``model.meta_reader`` reads the file), for the start-up checks of which networks are
    usable. Read once per file version in a process (a start asks several times for each
    checkpoint); a rewritten file (another size or time) is read again. The caller gets
    its own copy."""
    path = Path(path)
    if not path.is_file():
        raise MissingFile(f"no checkpoint at {path}")
    stat = path.stat()
    key = (str(path.resolve()), stat.st_ino, stat.st_size, stat.st_mtime_ns)
    if key not in _META_MEMO:
        meta = read_meta_without_torch(path)
        _META_MEMO[key] = meta if meta is not None else read_checkpoint(path, mmap=True)["meta"]
    return CheckpointMeta.from_dict(_META_MEMO[key], source=str(path))


def load_checkpoint(path: str | Path) -> tuple[GarNet, CheckpointMeta]:
    """The network in eval mode, and its metadata."""
    from garnet_viz.model.network import GarNet

    state = read_checkpoint(path)
    meta = CheckpointMeta.from_dict(state["meta"], source=str(path))
    model = GarNet(
        meta.input_size, mirror_average=meta.mirror_average, point_heads=meta.point_heads
    )
    model.load_state_dict(state["state_dict"])
    return model.eval(), meta


def incompatibility(
    meta: CheckpointMeta,
    database_fingerprint: str,
    label_fingerprint: str | None,
    check_labels: bool = True,
) -> str | None:
    """Why a checkpoint cannot be used with this database or label set; None if it can.

    A checkpoint records the label fingerprint only for a task whose labels are versioned, and
    one imported from the authors' files (``garnet_viz.model.authors``) neither.
    """
    name = f"checkpoint {meta.task} fold {meta.fold} ({meta.config}, {meta.modality})"
    # an imported network records no database (None): any database of the layout may use it
    if meta.database_fingerprint not in (None, database_fingerprint):
        return (
            f"{name} was trained on database {meta.database_fingerprint}, "
            f"not this one ({database_fingerprint}): retrain, or point at its database"
        )
    trained_on = meta.label_fingerprint
    if check_labels and trained_on is not None and trained_on != label_fingerprint:
        return (
            f"{name} was trained on {meta.task} labels {trained_on}, "
            f"not the current ones ({label_fingerprint}): retrain with --retrain"
        )
    return None


def check_compatible(
    meta: CheckpointMeta,
    database_fingerprint: str,
    label_fingerprint: str | None,
    check_labels: bool = True,
) -> None:
    """Refuse a checkpoint trained for another database or (versioned task) label set."""
    reason = incompatibility(meta, database_fingerprint, label_fingerprint, check_labels)
    if reason is not None:
        raise CheckpointMismatch(reason)


def file_digest(path: Path, memo: Path) -> str:
    """The SHA-256 of a file's bytes, remembered in ``memo`` (JSON) by its size and
    modification time, so that a start does not hash every checkpoint again. A copied or
    rewritten file changes its time, so its digest is taken again; never trusted
    blindly, a memo that cannot be read is rebuilt."""
    stat = path.stat()
    stamp = [stat.st_size, stat.st_mtime_ns]
    try:
        known = json.loads(memo.read_text())
    except (OSError, ValueError):
        known = {}
    key = str(path.resolve())
    entry = known.get(key)
    if isinstance(entry, dict) and entry.get("stamp") == stamp:
        return entry["sha256"]
    value = hashlib.sha256(path.read_bytes()).hexdigest()
    known[key] = {"stamp": stamp, "sha256": value}
    try:
        memo.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(memo, json.dumps(known, indent=1))
    except OSError:
        pass  # a read-only folder: hashing each time is only slower
    return value
