"""The training frames nearest a place on one fold's map of a task, in the session's current
labels: what the workbench's panel shows beside a clicked point or the time cursor."""

from __future__ import annotations

import threading
from pathlib import Path

from garnet_viz.analysis.evaluation import FoldMap
from garnet_viz.analysis.nearest import MapNeighbours, check_query
from garnet_viz.data.confined import read_confined
from garnet_viz.errors import UsageError
from garnet_viz.pipeline.annotation import AnnotationSession


class NearestFrames:
    """A session's maps, each with a KD-tree of its training points built on its first
    question; the frames' classes are read from the maps as they are now, so a relabel
    changes the answer's classes without a rebuild (the points do not move)."""

    def __init__(self, session: AnnotationSession) -> None:
        self.session = session
        self._trees: dict[tuple[str, int], MapNeighbours] = {}
        self._files: dict[tuple[str, str, int], Path] | None = None
        self._lock = threading.Lock()

    def fold_map(self, task: str, fold: int) -> FoldMap:
        """The session's map of ``task`` on ``fold``, or ValueError naming what exists."""
        maps = {"shape": self.session.shape, "weight": self.session.weight}.get(task)
        if maps is None:
            raise UsageError(f"task={task!r}: expected one of shape, weight")
        for m in maps.maps:
            if m.fold == fold:
                return m
        folds = ", ".join(str(m.fold) for m in maps.maps) or "none"
        raise UsageError(f"fold={fold!r}: the {task} maps have folds {folds}")

    def nearest(self, task: str, fold: int, x: float, y: float, k: int) -> list[dict]:
        """The ``k`` training frames nearest (x, y), nearest first: sequence, frame, garment,
        class, position and distance, and ``file``, the frame's depth PNG."""
        check_query(x, y, k)
        m = self.fold_map(task, fold)
        distances, rows = self._tree(m).nearest(x, y, k)
        train = m.train.iloc[rows]
        return [
            {
                "sequence": str(row.sequence),
                "frame": int(row.frame),
                "garment": str(row.garment_id),
                "class": m.classes[int(row.label)],
                "x": float(row.x),
                "y": float(row.y),
                "distance": float(d),
                "file": self.frame_file("depth", str(row.sequence), int(row.frame)),
            }
            for row, d in zip(train.itertuples(), distances, strict=True)
        ]

    def frame_file(self, modality: str, sequence: str, frame: int) -> Path | None:
        """The database's PNG of one frame in ``modality`` (``depth``, ``rgb``: the grey
        frames), or None where the index has none: only files of the index are named."""
        with self._lock:
            if self._files is None:
                frames = self.session.db.index.frames
                keys = zip(
                    frames.modality.astype(str),
                    frames.sequence.astype(str),
                    frames.frame.astype(int),
                    strict=True,
                )
                self._files = dict(zip(keys, map(Path, frames.path), strict=True))
            return self._files.get((modality, sequence, int(frame)))

    def frame_bytes(self, modality: str, sequence: str, frame: int) -> bytes | None:
        """The bytes of one frame's PNG in the database's index, or None where the index
        has none or the file is no longer a regular file inside the database root (a
        frame replaced by a link to a file elsewhere is not read: ``read_confined``)."""
        file = self.frame_file(modality, sequence, frame)
        if file is None:
            return None
        try:
            return read_confined(self.session.db.index.root, file)
        except FileNotFoundError:
            return None

    def _tree(self, m: FoldMap) -> MapNeighbours:
        key = (m.task, m.fold)
        with self._lock:
            tree = self._trees.get(key)
            if tree is None or len(tree) != len(m.train):
                tree = self._trees[key] = MapNeighbours(m.train[["x", "y"]].to_numpy())
            return tree
