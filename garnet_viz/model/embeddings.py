"""Embeddings: the garment similarity point of every frame, batched and cached.

The cache is a table (sequence, frame, fold, task, modality, x, y, split) per network
(its file's digest) and database, so that reopening a view does not run the network again;
each network's points are cached apart, so the networks of two training seeds never share
an entry. The table returned adds each row's network's training ``seed``.
"""

from __future__ import annotations

import hashlib
import warnings
from collections.abc import Sequence
from copy import deepcopy as copy_module
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from garnet_viz.data.atomic import write_bytes_atomic
from garnet_viz.data.frames import load_frames_parallel
from garnet_viz.data.index import DatabaseIndex
from garnet_viz.errors import UsageError
from garnet_viz.model.checkpoints import (
    FILE_DIGESTS,
    check_compatible,
    file_digest,
    load_checkpoint,
    read_checkpoint_meta,
)
from garnet_viz.model.configs import PRECISIONS

if TYPE_CHECKING:
    import torch

    from garnet_viz.model.network import GarNet


def embed_frames(
    model: GarNet,
    frames: np.ndarray,
    mean: float,
    std: float,
    device: str = "cpu",
    *,
    batch: int = 256,
    precision: str = "fp32",
    traced=None,
) -> np.ndarray:
    """Points (N, 2) float32 of uint8 frames (N, H, W) at the network's input size.

    ``fp32`` runs a frozen, inference-optimised trace of the network (the same points to
    float tolerance, faster on CPU). ``bf16`` runs the network under bfloat16 autocast,
    channels-last (fast on CPUs with AMX); its points differ by about 1e-2, so it is used
    only where the decisions were checked to be the same (``docs/research/performance.md``). The
    model passed in is left as it was. ``traced``: the fp32 trace of this model made
    already (``inference_model``), to embed several sets of frames with one trace.
    """
    if precision not in PRECISIONS:
        raise UsageError(f"precision {precision!r}: expected one of {PRECISIONS}")
    import torch  # here, not at the top: a start that reads cached points never needs it

    from garnet_viz.model.inference import inference_model

    with torch.inference_mode():
        if precision == "fp32":
            run = traced if traced is not None else inference_model(model)
        else:
            run = _bf16_runner(model)
        out = np.empty((len(frames), 2), np.float32)
        for start in range(0, len(frames), batch):
            chunk = torch.from_numpy(frames[start : start + batch]).to(device, torch.float32)
            x = (chunk.div_(255).unsqueeze(1) - mean) / std
            out[start : start + batch] = run(x).float().cpu().numpy()
    return out


def cpu_has_bf16() -> bool:
    """Whether this CPU has its own bfloat16 instructions (AMX or AVX512-BF16); without
    them bfloat16 is emulated, and slower than float32 rather than faster (measured on an
    AVX2-only EPYC: 6.5x slower for the 64x64 network)."""
    import torch

    return torch.cpu._is_amx_tile_supported() or torch.cpu._is_avx512_bf16_supported()


def warn_if_bf16_is_emulated(device: str) -> None:
    """Warn where bfloat16 would run emulated (see :func:`cpu_has_bf16`)."""
    import torch

    if torch.device(device).type == "cpu" and not cpu_has_bf16():
        warnings.warn(
            "bf16 on a CPU without AMX or AVX512-BF16 is emulated and slower than fp32 "
            f"(this CPU: {torch.backends.cpu.get_cpu_capability()})",
            RuntimeWarning,
            stacklevel=2,
        )


def _bf16_runner(model: GarNet):
    import torch

    warn_if_bf16_is_emulated(str(next(model.parameters()).device))
    copy = copy_module(model).eval().to(memory_format=torch.channels_last)

    @torch.inference_mode()
    def run(x: torch.Tensor) -> torch.Tensor:
        with torch.autocast(x.device.type, dtype=torch.bfloat16):
            return copy(x.contiguous(memory_format=torch.channels_last))

    return run


def _cache_key(path: Path, database_fingerprint: str, cache_dir: Path) -> str:
    digest = hashlib.sha256(database_fingerprint.encode())
    digest.update(path.name.encode())
    digest.update(bytes.fromhex(file_digest(path, cache_dir / FILE_DIGESTS)))
    return digest.hexdigest()[:16]


def _splits(garments: pd.Series, train: set, val: set) -> np.ndarray:
    """Each frame's side: the garments the network trained on, the ones held out to choose
    its recipe ("val"), and the fold's test garments."""
    side = np.where(garments.isin(train), "train", "test")
    return np.where(garments.isin(val), "val", side)


def embed_database(
    index: DatabaseIndex,
    checkpoints: Sequence[str | Path],
    label_fingerprint: str | None,
    cache_dir: str | Path | None = None,
    precision: str = "fp32",
) -> pd.DataFrame:
    """Points of every frame of every sequence, for each checkpoint (task, fold, modality).

    Frames are loaded once per modality, input size and garment window. With
    ``cache_dir`` each network's points are read from, or written to, a parquet file named
    by its and the database's hashes, so a network trained later adds its points without
    the others' recomputed.
    ``label_fingerprint=None`` skips the weight-label check: for recomputing clusters of
    new labels on the points of networks trained on old ones, deliberately.
    """
    paths = [Path(p) for p in checkpoints]
    if not paths:
        raise UsageError("no checkpoints given to embed with")
    tables, loaded = [], {}
    for path in paths:
        cache = _cache_file(path, index.fingerprint, cache_dir, precision)
        if cache is not None and cache.is_file():
            tables.append(pd.read_parquet(cache).assign(seed=read_checkpoint_meta(path).seed))
            continue
        model, meta = load_checkpoint(path)
        check_compatible(
            meta, index.fingerprint, label_fingerprint, check_labels=label_fingerprint is not None
        )
        key = (meta.modality, meta.input_size, meta.garment_window)
        if key not in loaded:
            rows = index.frames[index.frames.modality == meta.modality]
            rows = rows.sort_values(["sequence", "frame"]).reset_index(drop=True)
            frames = load_frames_parallel(list(rows.path), key[1], window=key[2])
            loaded[key] = rows, frames
        rows, frames = loaded[key]
        points = embed_frames(model, frames, meta.mean, meta.std, precision=precision)
        train, val = set(meta.train_garments), set(meta.validation_garments)
        tables.append(
            pd.DataFrame(
                {
                    "sequence": rows.sequence,
                    "frame": rows.frame,
                    "garment_id": rows.garment_id,
                    "fold": meta.fold,
                    "task": meta.task,
                    "modality": meta.modality,
                    "x": points[:, 0],
                    "y": points[:, 1],
                    "split": _splits(rows.garment_id, train, val),
                }
            )
        )
        if cache is not None:
            cache.parent.mkdir(parents=True, exist_ok=True)
            write_bytes_atomic(cache, tables[-1].to_parquet(index=False))
        tables[-1] = tables[-1].assign(seed=meta.seed)
    return pd.concat(tables, ignore_index=True)


def cache_mapped_points(
    index: DatabaseIndex,
    path: Path,
    source: pd.DataFrame,
    points: np.ndarray,
    cache_dir: str | Path,
) -> None:
    """Write the fp32 cache entry of the checkpoint at ``path`` from ``points`` (N, 2), its
    map of the rows of ``source``, another network's cached table: for a network whose map is
    computed from that network's points (a point reader, a shared map), so that the views
    read its points at once instead of running the network over every frame again."""
    meta = read_checkpoint_meta(path)
    train, val = set(meta.train_garments), set(meta.validation_garments)
    table = source.drop(columns="seed", errors="ignore").assign(
        task=meta.task,
        fold=meta.fold,
        x=points[:, 0],
        y=points[:, 1],
        split=_splits(source.garment_id, train, val),
    )
    cache = _cache_file(path, index.fingerprint, cache_dir, "fp32")
    cache.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(cache, table.reset_index(drop=True).to_parquet(index=False))


def _cache_file(
    path: Path, database_fingerprint: str, cache_dir: str | Path | None, precision: str
) -> Path | None:
    """Where one network's points on one database are cached (None: no cache)."""
    if cache_dir is None:
        return None
    suffix = "" if precision == "fp32" else f"_{precision}"
    key = _cache_key(path, database_fingerprint, Path(cache_dir))
    return Path(cache_dir) / f"embeddings_{key}{suffix}.parquet"
