"""``import-bag``: recorded grasps (ROS bags) written as sequences of the authors' layout.

Each bag becomes ``depth/NAME_FFFF.png`` and ``rgb/NAME_FFFF.png`` (NAME is
``{shape}_{garment}_video_{VV}``, frames from 0001): the depth stored as ``--depth-format``
says (:mod:`garnet_viz.data.depth_formats`), the colour as grey. Every bag is read and
every frame written into a hidden folder before any file of the root changes
(:mod:`garnet_viz.data.sequence_staging`); a bad bag stops the import with one BagError
naming it and leaves the root as it was.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from garnet_viz.data.atomic import write_bytes_atomic, write_text_atomic
from garnet_viz.data.bag_frames import BagFrame, Timeline, sampled_frames, too_few_frames
from garnet_viz.data.bag_images import depth_mm, grey
from garnet_viz.data.bag_options import BagOptions
from garnet_viz.data.bag_reader import open_bag
from garnet_viz.data.depth_formats import stored_depth
from garnet_viz.data.garment_rows import (
    check_garments_file,
    commit_versioned_labels,
    garments_text,
    versioned_labels_with,
)
from garnet_viz.data.label_store import LabelStore
from garnet_viz.data.labels import GARMENTS_FILE
from garnet_viz.data.layout import FrameName, parse_frame_name
from garnet_viz.data.sequence_staging import Staging, commit, refuse_existing, staged
from garnet_viz.errors import UsageError

QUEUED = 8  # frames read ahead of the PNG writers


@dataclass(frozen=True)
class BagImport:
    """One sequence to import: its bag (or a split ROS 1 bag's parts), its name, where in
    the bag it starts (None: the options' ``start_s``) and the garment's grams (None:
    unknown)."""

    bags: tuple[Path, ...]
    sequence: str
    start_s: float | None = None
    grams: float | None = None


def parse_sequence_name(name: str) -> FrameName:
    """``shirts_2_video_03`` as its parts; ValueError naming it when it is not one."""
    parsed = parse_frame_name(f"{name}_0001.png")
    if parsed is None or parsed.sequence != name:
        canonical = f" (did you mean {parsed.sequence}?)" if parsed else ""
        raise UsageError(
            f"sequence {name!r} is not {{shape}}_{{garment}}_video_{{VV}} "
            f"(e.g. shirts_2_video_03){canonical}"
        )
    return parsed


def check_requests(requests: Sequence[BagImport]) -> dict[str, float | None]:
    """Each sequence named once and well; the grams of each garment (ValueError where two
    of its sequences disagree)."""
    grams: dict[str, float | None] = {}
    seen: set[str] = set()
    for request in requests:
        name = parse_sequence_name(request.sequence)
        if request.sequence in seen:
            raise UsageError(f"sequence {request.sequence} is asked twice")
        seen.add(request.sequence)
        if request.grams is not None and not request.grams > 0:
            raise UsageError(f"{request.sequence}: grams {request.grams:g} must be above 0")
        before = grams.get(name.garment_id)
        if before is not None and request.grams is not None and before != request.grams:
            raise UsageError(
                f"{name.garment_id}: {before:g} g and {request.grams:g} g given for one garment"
            )
        grams[name.garment_id] = request.grams if before is None else before
    return grams


def _encode(image: np.ndarray, path: Path) -> None:
    """One PNG, encoded as OpenCV's ``imwrite`` does by default (zlib level 1, run-length
    strategy: its fastest), as the authors' capture node wrote theirs."""
    ok, png = cv2.imencode(".png", image)
    if not ok:  # pragma: no cover - OpenCV encodes any 2-D uint8 or uint16 array
        raise ValueError(f"{path}: PNG encoding failed")
    write_bytes_atomic(path, png.tobytes())


def _write_frame(frame: BagFrame, request: BagImport, staging: Staging, options: BagOptions):
    """Decode one chosen pair and write its PNGs into the hidden folder."""
    name = f"{request.sequence}_{frame.frame:04d}.png"
    depth = stored_depth(depth_mm(frame.depth, frame.where), options.depth_format)
    _encode(depth, staging.frame_folder("depth") / name)
    if frame.rgb is not None:
        where = frame.where.replace(options.depth_topic, options.rgb_topic)
        _encode(grey(frame.rgb, where), staging.frame_folder("rgb") / name)


def stage_sequence(
    request: BagImport, options: BagOptions, staging: Staging, pool: ThreadPoolExecutor
) -> str:
    """Read one bag and write its frames into ``staging``; returns what it read, in a line.
    BagError naming the bag when it is bad or holds fewer frames than asked."""
    if request.start_s is not None:
        options = replace(options, start_s=request.start_s)
    timeline = Timeline()
    with open_bag(request.bags) as bag:
        written: list[Future] = []
        missing = []
        for number, frame in sampled_frames(bag, options, timeline):
            if frame is None:
                missing.append(number)
            elif not missing:  # past a gap the import fails: write nothing more
                written.append(pool.submit(_write_frame, frame, request, staging, options))
                if len(written) > QUEUED:  # hold a few frames' messages, not a bag's
                    written[-QUEUED - 1].result()
        for future in written:
            future.result()
        if missing:
            raise too_few_frames(bag, options, missing, timeline)
        types = " (no type definitions: read with ROS 2's standard types)" * bag.standard_types
    staging.sequences.append(request.sequence)
    return (
        f"{request.sequence}: {options.frames} frames at {options.rate:g} Hz from "
        f"{options.start_s:g} s of {bag.name} ({timeline.span()}){types}"
    )


def import_bags(
    requests: Sequence[BagImport],
    root: str | Path,
    options: BagOptions,
    *,
    replace: bool = False,
    report: Callable[[str], None] = print,
    workers: int = 2,
) -> list[str]:
    """Import every request into ``root`` (made if missing): all of them, or, on any
    error, none. Returns the sequences written."""
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise UsageError(f"{root}: not a folder")
    grams = check_requests(requests)
    refuse_existing(root, [r.sequence for r in requests], replace)
    with staged(root) as staging, ThreadPoolExecutor(workers) as pool:
        for request in requests:
            report(stage_sequence(request, options, staging, pool))
        text = garments_text(root, grams)
        if text is not None:
            _check_staged_garments(staging, text)
        versioned = versioned_labels_with(root, grams)
        commit(staging, text, replace=replace)
    if versioned is not None:
        added = sorted(
            set(versioned.weight) - set(LabelStore(root / "labels").current().labels.weight)
        )
        commit_versioned_labels(root, versioned, added)
        report(f"{root / 'labels'}: a new version with {', '.join(added)}")
    return list(staging.sequences)


def _check_staged_garments(staging: Staging, text: str) -> None:
    """Read the new garments table as the database will, from the hidden folder, before
    it replaces the root's (LabelError if it cannot be read)."""
    folder = Path(tempfile.mkdtemp(prefix=".garments-", dir=staging.folder))
    try:
        write_text_atomic(folder / GARMENTS_FILE, text)
        check_garments_file(folder / GARMENTS_FILE)
    finally:
        shutil.rmtree(folder)
