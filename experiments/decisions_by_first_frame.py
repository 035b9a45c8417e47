"""Where a database's decisions come from: the 4-fold decision-point accuracy again, with
the same networks, maps and rules, as if each test video began at a later frame.

The early stop decides from frame 20 on, and most videos stop there, so the first frames
weigh most; this shows what the frames before the lift (or before the garment hangs) cost.
An analysis of the evaluation, not a rule of the paper: the reported accuracy is the
first row. docs/research/training.md holds its figures.

python experiments/decisions_by_first_frame.py datasets/garnet-sim --checkpoints checkpoints
"""

import argparse
from pathlib import Path

import pandas as pd

from garnet_viz.analysis.decisions import decide_video
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.pipeline.database import open_database
from garnet_viz.pipeline.evaluation import run_evaluation
from garnet_viz.pipeline.models import open_networks

FIRST_FRAMES = (1, 4, 6, 11, 16)  # 6: the lift's first frame in the simulator


def accuracy_from(result, task: str, first: int) -> dict:
    """Share of the task's test videos decided right when their frames before ``first``
    are left out, and how many stopped at their first allowed frame or never."""
    right = videos = at_first = never = 0
    for (name, _, modality), fold_map in result.maps.items():
        if name != task or modality != "depth":
            continue
        for sequence in sorted(fold_map.test.sequence.unique()):
            points = fold_map.test_points(sequence)[first - 1 :]
            decision = decide_video(fold_map.regions, points, result.rules)
            right += decision.prediction == fold_map.test_label(sequence)
            videos += 1
            at_first += decision.stop_frame == result.rules.min_frame
            never += not decision.stop_frame
    return {
        "task": task,
        "first frame": first,
        "videos": videos,
        "DP right %": round(100 * right / videos, 1),
        "stopped at the first allowed frame": at_first,
        "no stop": never,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("root", type=Path)
    parser.add_argument("--checkpoints", type=Path, default=Path("checkpoints"))
    args = parser.parse_args()
    db = open_database(args.root)
    result = run_evaluation(db, open_networks(db, args.checkpoints), DecisionRules())
    rows = [
        accuracy_from(result, task, first)
        for task in sorted(set(result.embeddings.task))
        for first in FIRST_FRAMES
    ]
    print(pd.DataFrame(rows).to_string(index=False))


if __name__ == "__main__":
    main()
