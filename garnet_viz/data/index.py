"""Index a GarNet database root: its sequences, garments, extras and every problem found.

Indexing never decodes images and never raises on a bad file: each fault becomes a
:class:`Problem` naming the file. Only a root with no usable sequence is an error.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from garnet_viz.data.atomic import write_text_atomic
from garnet_viz.data.confined import is_inside
from garnet_viz.data.explore_csv import check_explore_csv
from garnet_viz.data.layout import EXTRA_NAME, MODALITIES, SHAPES, parse_frame_name
from garnet_viz.data.png_header import read_png_header
from garnet_viz.data.problems import DatabaseError, Problem
from garnet_viz.errors import UnknownName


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
    # per frame file (modality, name): its size, time and inode when it was indexed
    stamps: dict[tuple[str, str], tuple[int, int, int]] = field(default_factory=dict, repr=False)

    @functools.cached_property
    def fingerprint(self) -> str:
        """A short hash of the file list and sizes: changes when the data changes (computed
        once per index: it hashes every file's name)."""
        digest = hashlib.sha256()
        for row in self.frames.sort_values(["modality", "name"]).itertuples():
            digest.update(f"{row.modality}/{row.name}:{row.bytes}\n".encode())
        return digest.hexdigest()[:16]

    @functools.cached_property
    def digest(self) -> str:
        """The SHA-256 of every frame file's name, size and bytes, in index order: unlike
        the fingerprint, it changes where a frame's pixels do. Kept in the root beside the
        header cache, under the fingerprint and the files' times and inodes, so that a
        second start does not read every frame again; any change of those reads them."""
        key = self._stamps_key()
        cached = read_digest_cache(self.root)
        if cached.get("fingerprint") == self.fingerprint and cached.get("stamps") == key:
            return cached["sha256"]
        value = hash_frame_files(self.frames)
        write_digest_cache(
            self.root, {"fingerprint": self.fingerprint, "stamps": key, "sha256": value}
        )
        return value

    def _stamps_key(self) -> str:
        """A hash of each frame file's time and inode, in index order (from the indexing,
        or read now for an index made without them)."""
        lines = []
        for modality, name, path in _columns(self.frames, "modality", "name", "path"):
            stamp = self.stamps.get((modality, name))
            if stamp is None:
                stat = os.stat(path)
                stamp = (stat.st_size, stat.st_mtime_ns, stat.st_ino)
            lines.append(f"{stamp[1]}:{stamp[2]}\n")
        return hashlib.sha256("".join(lines).encode()).hexdigest()

    def frame_paths(self, sequence: str, modality: str = "depth") -> list[Path]:
        """The paths of one sequence's frames in frame order."""
        rows = self.frames[(self.frames.sequence == sequence) & (self.frames.modality == modality)]
        if rows.empty:
            raise UnknownName(f"no {modality} frames for sequence {sequence!r} in {self.root}")
        return [Path(p) for p in rows.sort_values("frame").path]


# Per frame file: its size, time and inode, and what its header said; read again where any
# of the three changed. Kept in the root beside the labels; a root that cannot be written
# is indexed without it.
HEADER_CACHE = Path(".garnet_viz") / "frame_headers.csv"
_CACHE_COLUMNS = ["modality", "name", "bytes", "mtime_ns", "inode", "width", "height", "bit_depth"]
Headers = dict[tuple[str, str], tuple[int, int, int, int, int, int]]


def read_header_cache(root: Path) -> Headers:
    """The header cache of ``root`` (empty where it is missing or unreadable: it is only
    ever a shortcut, rebuilt from the files)."""
    try:
        table = pd.read_csv(root / HEADER_CACHE, dtype={"modality": str, "name": str})
        if list(table.columns) != _CACHE_COLUMNS:
            return {}
        values = table[_CACHE_COLUMNS[2:]].to_numpy(dtype="int64").tolist()
    except (OSError, ValueError, pd.errors.ParserError):
        return {}
    return {
        k: tuple(v)
        for k, v in zip(zip(table.modality, table.name, strict=True), values, strict=True)
    }


def write_header_cache(root: Path, headers: Headers) -> None:
    """Keep the headers read, atomically; a root that cannot be written is left as it is."""
    rows = [(*key, *value) for key, value in sorted(headers.items())]
    try:
        (root / HEADER_CACHE).parent.mkdir(exist_ok=True)
        write_text_atomic(
            root / HEADER_CACHE, pd.DataFrame(rows, columns=_CACHE_COLUMNS).to_csv(index=False)
        )
    except OSError:
        pass


# The digest of the frames' bytes, under what identifies the files it was taken of.
DIGEST_CACHE = Path(".garnet_viz") / "frame_digest.json"


def hash_frame_files(frames: pd.DataFrame) -> str:
    """The SHA-256 of each frame file's ``modality/name``, size and bytes, in the order of
    ``frames``."""
    digest = hashlib.sha256()
    for modality, name, path in _columns(frames, "modality", "name", "path"):
        data = Path(path).read_bytes()
        digest.update(f"{modality}/{name}\n{len(data)}\n".encode())
        digest.update(data)
    return digest.hexdigest()


def _columns(table: pd.DataFrame, *names: str):
    """Rows of some columns as tuples of plain values (iterating pandas' string columns
    value by value is slow)."""
    return zip(*(table[name].tolist() for name in names), strict=True)


def read_digest_cache(root: Path) -> dict:
    """The digest cache of ``root`` (empty where it is missing or unreadable)."""
    try:
        cached = json.loads((root / DIGEST_CACHE).read_text())
    except (OSError, ValueError):
        return {}
    return cached if isinstance(cached, dict) and isinstance(cached.get("sha256"), str) else {}


def write_digest_cache(root: Path, record: dict) -> None:
    """Keep the digest, atomically; a root that cannot be written is left as it is."""
    try:
        (root / DIGEST_CACHE).parent.mkdir(exist_ok=True)
        write_text_atomic(root / DIGEST_CACHE, json.dumps(record, indent=1))
    except OSError:
        pass


def _header(entry: os.DirEntry, modality: str, known: Headers, seen: Headers):
    """The (width, height, bit depth) of a frame file, from the cache where its size,
    time and inode are those cached, else from the file."""
    stat = entry.stat()
    key, stamp = (modality, entry.name), (stat.st_size, stat.st_mtime_ns, stat.st_ino)
    cached = known.get(key)
    if cached is not None and cached[:3] == stamp:
        dims = cached[3:]
    else:
        header = read_png_header(Path(entry.path))
        dims = (header.width, header.height, header.bit_depth)
    seen[key] = (*stamp, *dims)
    return stat.st_size, dims


OUTSIDE_ROOT = "a link to a file outside the database root: not indexed, never served"


def _entries_inside(root: Path, folder: Path, problems: list[Problem]) -> list[os.DirEntry]:
    """The entries of a modality's folder by name, but the links that lead out of the
    database root, each an ``outside-root`` problem (all of them, where the folder itself
    is a link to a folder elsewhere): links are never followed out of the root."""
    real_root = os.path.realpath(root)
    rel = folder.relative_to(root)
    if not is_inside(real_root, os.path.realpath(folder)):
        detail = f"leads to {os.path.realpath(folder)}, outside the database root: not indexed"
        problems.append(Problem("outside-root", f"{rel}/", detail))
        return []
    inside = []
    for entry in sorted(os.scandir(folder), key=lambda e: e.name):
        if entry.is_symlink() and not is_inside(real_root, os.path.realpath(entry.path)):
            problems.append(Problem("outside-root", f"{rel}/{entry.name}", OUTSIDE_ROOT))
        else:
            inside.append(entry)
    return inside


def _scan_modality(
    root: Path,
    modality: str,
    problems: list[Problem],
    extras: list[str],
    known: Headers,
    *,
    seen: Headers,
):
    rows = []
    folder = root / modality
    if not folder.is_dir():
        return rows
    for entry in _entries_inside(root, folder, problems):
        rel = f"{modality}/{entry.name}"
        if not entry.name.lower().endswith(".png") or not entry.is_file():
            if not entry.name.startswith("."):
                problems.append(Problem("not-a-frame", rel, "not a PNG file; ignored"))
            continue
        if EXTRA_NAME.match(entry.name):
            extras.append(rel)
            continue
        name = parse_frame_name(entry.name)
        if name is None:
            problems.append(
                Problem("bad-name", rel, "name is not {shape}_{garment}_video_{VV}_{FFFF}.png")
            )
            continue
        try:
            size, (width, height, bit_depth) = _header(entry, modality, known, seen)
        except (OSError, ValueError) as err:
            problems.append(Problem("unreadable", rel, str(err)))
            continue
        if bit_depth not in (8, 16):
            problems.append(Problem("unreadable", rel, f"unsupported bit depth {bit_depth}"))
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
                "name": entry.name,
                "path": entry.path,
                "width": width,
                "height": height,
                "bit_depth": bit_depth,
                "bytes": size,
            }
        )
    return rows


def group_mode(table: pd.DataFrame, keys: list[str], column: str) -> pd.Series:
    """Per row, the most common value of ``column`` in its group of ``keys`` (the smallest
    of the most common, as pandas' ``mode``), in one pass (a ``mode`` per group took
    0.5 s of indexing 24,000 frames)."""
    counts = table.groupby([*keys, column], sort=False).size().reset_index(name="_n")
    order = counts.sort_values([*keys, "_n", column], ascending=[True] * len(keys) + [False, True])
    usual = order.drop_duplicates(keys).set_index(keys)[column]
    at = pd.MultiIndex.from_frame(table[keys]) if len(keys) > 1 else pd.Index(table[keys[0]])
    return pd.Series(usual.reindex(at).to_numpy(), index=table.index, name=column)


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
    usual = group_mode(frames.assign(size=sizes), ["modality", "sequence"], "size")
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
        bit_depth=("bit_depth", "max"),
    )
    for column in ("width", "height"):
        usual = group_mode(frames, ["sequence"], column).groupby(frames.sequence).first()
        table.insert(4 if column == "width" else 5, column, usual.astype(int))
    depth = frames[frames.modality == "depth"].groupby("sequence").frame.count()
    table["n_frames"] = depth.reindex(table.index).fillna(0).astype(int)
    present = frames[["sequence", "modality"]].drop_duplicates().sort_values("modality")
    table["modalities"] = present.groupby("sequence").modality.agg(",".join)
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
    known, seen = read_header_cache(root), {}
    for modality in MODALITIES:
        rows += _scan_modality(root, modality, problems, extras, known, seen=seen)
    if seen != known:
        write_header_cache(root, seen)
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
    stamps = {key: value[:3] for key, value in seen.items()}
    index = DatabaseIndex(root, frames, sequences, garments, extras, problems, stamps)
    index.problems += check_explore_csv(root, sequences)
    return index
