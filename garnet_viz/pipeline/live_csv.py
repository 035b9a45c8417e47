"""``live --csv FILE``: one row per frame and task, for pandas.

Columns: ``task, frame, stamp_s`` (the frame's time in the stream: a bag's header stamp in
seconds after its first depth message; a replayed or watched file's arrival in seconds
after the first), ``x, y`` (the frame's point), ``dp_x, dp_y`` (the decision point),
``share_<class>`` (each class's share of the votes so far, for every task's classes; empty
for another task's), ``decision`` (the class decided so far, empty until one) and
``latency_ms``. The file is written whole when the run ends, stopped or not.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from garnet_viz.analysis.decisions import UNKNOWN
from garnet_viz.data.atomic import write_text_atomic
from garnet_viz.data.live_frames import LiveFrame


class LiveCsv:
    """The rows of a live run, gathered frame by frame and written at the end."""

    def __init__(self, path: Path, perceiver) -> None:
        self.path = Path(path)
        self.perceiver = perceiver
        self.rows: list[dict] = []

    def columns(self) -> list[str]:
        shares = []
        for state in self.perceiver.tasks.values():
            shares += [
                f"share_{name}" for name in state.map.classes if f"share_{name}" not in shares
            ]
        return ["task", "frame", "stamp_s", "x", "y", "dp_x", "dp_y", *shares, "decision",
                "latency_ms"]  # fmt: skip

    def add(self, frame: LiveFrame, steps: dict) -> None:
        """The rows of one frame, one per task, with each task's decision so far."""
        for task, step in steps.items():
            state = self.perceiver.tasks[task]
            prediction = state.decider.prediction
            row = {
                "task": task,
                "frame": step.frame,
                "stamp_s": frame.stamp_s,
                "x": step.point[0],
                "y": step.point[1],
                "dp_x": step.decision_point[0],
                "dp_y": step.decision_point[1],
                "decision": "" if prediction == UNKNOWN else state.map.classes[prediction],
                "latency_ms": step.latency_ms,
            }
            row.update(
                {
                    f"share_{n}": float(v)
                    for n, v in zip(state.map.classes, step.shares, strict=True)
                }
            )
            self.rows.append(row)

    def write(self) -> None:
        """The table, written atomically (every frame decided so far)."""
        table = pd.DataFrame(self.rows, columns=self.columns())
        write_text_atomic(self.path, table.to_csv(index=False))
