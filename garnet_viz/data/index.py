"""Index a GarNet database root: its sequences, garments, extras and every problem found.

Indexing never decodes images and never raises on a bad file: each fault becomes a
:class:`Problem` naming the file. Only a root with no usable sequence is an error.
"""

from __future__ import annotations

import functools
import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from garnet_viz.data.explore_csv import check_explore_csv
from garnet_viz.data.layout import EXTRA_NAME, MODALITIES, SHAPES, parse_frame_name
from garnet_viz.data.png_header import read_png_header
from garnet_viz.data.problems import DatabaseError, Problem


@dataclass
class DatabaseIndex:
    """What a database root holds.

    ``frames`` has one row per readable labelled frame (sequence, modality, frame, path,
    width, height, bit_depth); ``sequences`` one row per sequence key; ``garments`` one
    row per physical garment; ``extras`` the unlabelled demo frames.
    """

    root: Path
    frames: pd.DataFrame
    sequences: pd.DataFrame
    garments: pd.DataFrame
    extras: list[str] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)

    @functools.cached_property
    def fingerprint(self) -> str:
        """A short hash of the file list and sizes: changes when the data changes (computed
        once per index: it hashes every file's name)."""
        digest = hashlib.sha256()
        for row in self.frames.sort_values(["modality", "name"]).itertuples():
            digest.update(f"{row.modality}/{row.name}:{row.bytes}\n".encode())
        return digest.hexdigest()[:16]

    def frame_paths(self, sequence: str, modality: str = "depth") -> list[Path]:
        """The paths of one sequence's frames in frame order."""
        rows = self.frames[(self.frames.sequence == sequence) & (self.frames.modality == modality)]
        if rows.empty:
            raise KeyError(f"no {modality} frames for sequence {sequence!r} in {self.root}")
        return [Path(p) for p in rows.sort_values("frame").path]


def _scan_modality(root: Path, modality: str, problems: list[Problem], extras: list[str]):
    rows = []
    folder = root / modality
    if not folder.is_dir():
        return rows
    for entry in sorted(os.scandir(folder), key=lambda e: e.name):
        path = Path(entry.path)
        rel = f"{modality}/{path.name}"
        if path.suffix.lower() != ".png" or not entry.is_file():
            if not path.name.startswith("."):
                problems.append(Problem("not-a-frame", rel, "not a PNG file; ignored"))
            continue
        if EXTRA_NAME.match(path.name):
            extras.append(rel)
            continue
        name = parse_frame_name(path.name)
        if name is None:
            problems.append(
                Problem("bad-name", rel, "name is not {shape}_{garment}_video_{VV}_{FFFF}.png")
            )
            continue
        try:
            header = read_png_header(path)
        except (OSError, ValueError) as err:
            problems.append(Problem("unreadable", rel, str(err)))
            continue
        if header.bit_depth not in (8, 16):
            problems.append(Problem("unreadable", rel, f"unsupported bit depth {header.bit_depth}"))
            continue
        rows.append(
            {
                "sequence": name.sequence,
                "shape": name.shape,
                "garment": name.garment,
                "garment_id": name.garment_id,
                "video": name.video,
                "frame": name.frame,
                "modality": modality,
                "name": path.name,
                "path": str(path),
                "width": header.width,
                "height": header.height,
                "bit_depth": header.bit_depth,
                "bytes": entry.stat().st_size,
            }
        )
    return rows


def _check_frames(frames: pd.DataFrame, problems: list[Problem]) -> None:
    """Missing frames inside a sequence and frames whose size differs from their sequence's."""
    if frames.empty:
        return
    keys = [frames.modality, frames.sequence]
    typical_length = int(frames.groupby(keys).frame.max().mode().iloc[0])
    for (modality, seq), numbers in frames.groupby(keys, sort=True).frame:
        expected = set(range(1, max(typical_length, int(numbers.max())) + 1))
        for number in sorted(expected - set(numbers)):
            problems.append(
                Problem("missing-frame", f"{modality}/{seq}_{number:04d}.png", "frame absent")
            )
    sizes = frames.width.astype(str) + "x" + frames.height.astype(str)
    usual = sizes.groupby(keys).transform(lambda group: group.mode().iloc[0])
    odd = frames[sizes != usual].sort_values(["modality", "sequence", "frame"])
    for row in odd.itertuples():
        problems.append(
            Problem(
                "size-mismatch",
                f"{row.modality}/{row.name}",
                f"{sizes[row.Index]}, the rest of {row.sequence} is {usual[row.Index]}",
            )
        )


def _check_modalities(sequences: pd.DataFrame, problems: list[Problem]) -> None:
    if "rgb" not in set(",".join(sequences.modalities).split(",")):
        return  # a depth-only database is normal
    for seq, mods in sequences.modalities.items():
        present = set(mods.split(","))
        for missing in set(MODALITIES) - present:
            other = (present - {missing}).pop()
            problems.append(
                Problem(f"{other}-only", f"{other}/{seq}_*.png", f"sequence has no {missing}/")
            )


def _sequence_table(frames: pd.DataFrame) -> pd.DataFrame:
    grouped = frames.groupby("sequence", sort=True)
    table = grouped.agg(
        shape=("shape", "first"),
        garment=("garment", "first"),
        garment_id=("garment_id", "first"),
        video=("video", "first"),
        width=("width", lambda s: int(s.mode().iloc[0])),
        height=("height", lambda s: int(s.mode().iloc[0])),
        bit_depth=("bit_depth", "max"),
    )
    depth = frames[frames.modality == "depth"].groupby("sequence").frame.count()
    table["n_frames"] = depth.reindex(table.index).fillna(0).astype(int)
    table["modalities"] = grouped.modality.agg(lambda m: ",".join(sorted(set(m))))
    shape_order = {s: i for i, s in enumerate(SHAPES)}
    order = table.assign(_s=table["shape"].map(shape_order)).sort_values(["_s", "garment", "video"])
    return order.drop(columns="_s")


def _garment_table(sequences: pd.DataFrame) -> pd.DataFrame:
    garments = sequences.groupby("garment_id", sort=False).agg(
        shape=("shape", "first"),
        garment=("garment", "first"),
        n_sequences=("video", "count"),
        n_frames=("n_frames", "sum"),
    )
    return garments


def index_database(root: str | Path) -> DatabaseIndex:
    """Scan ``root/depth`` and ``root/rgb`` and return the index with every problem found.

    Raises DatabaseError only when the root is missing or holds no labelled sequence.
    """
    root = Path(root)
    if not root.is_dir():
        raise DatabaseError(f"database root {root} does not exist or is not a folder")
    problems: list[Problem] = []
    extras: list[str] = []
    rows = []
    for modality in MODALITIES:
        rows += _scan_modality(root, modality, problems, extras)
    if not (root / "depth").is_dir() and not (root / "rgb").is_dir():
        raise DatabaseError(f"{root} has neither depth/ nor rgb/: not a GarNet database root")
    frames = pd.DataFrame(rows)
    if frames.empty:
        raise DatabaseError(
            f"{root} holds no frame named {{shape}}_{{garment}}_video_{{VV}}_{{FFFF}}.png "
            f"in depth/ or rgb/ ({len(problems)} problem(s), {len(extras)} extra(s))"
        )
    _check_frames(frames, problems)
    sequences = _sequence_table(frames)
    _check_modalities(sequences, problems)
    garments = _garment_table(sequences)
    index = DatabaseIndex(root, frames, sequences, garments, extras, problems)
    index.problems += check_explore_csv(root, sequences)
    return index
