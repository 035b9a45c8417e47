"""Every entity path of the recordings, built in one place for loggers and blueprints.

A blueprint's view shows what its logger writes only when both name the same path, so
neither spells one out: both call these functions. ``root`` prefixes a whole view (for
example ``/relabel/before``), so several copies of one view share a recording.
"""

from __future__ import annotations

CAMERA_DEPTH = "/camera/depth"
CAMERA_RGB = "/camera/rgb"
SEQUENCE_INFO = "/info/sequence"
VIDEO_INDEX = "/info/videos"
READ_ONLY_MAPS = "/shape_maps"  # the annotation session's shape folds, beside the weight's


def task_map(task: str, root: str = "") -> str:
    """A task's similarity map: annotation context, training points, regions, centres."""
    return f"{root}/{task}/map"


def map_train(map_path: str) -> str:
    """The training points of a map."""
    return f"{map_path}/train"


def map_region(map_path: str, class_name: str) -> str:
    """One class's region contours on a map."""
    return f"{map_path}/regions/{class_name}"


def map_centre(map_path: str, class_name: str) -> str:
    """One class's centre on a map."""
    return f"{map_path}/centres/{class_name}"


def sequence_points(task: str, root: str = "") -> str:
    """The shown sequence's points, decision point and trail on a task's map."""
    return f"{task_map(task, root)}/sequence"


def sequence_info(root: str = "") -> str:
    """The sequence view's text panel (``SEQUENCE_INFO`` under ``root``)."""
    return f"{root}{SEQUENCE_INFO}"


def live_points(task: str) -> str:
    """The live stream's point and decision point on a task's map."""
    return f"{task_map(task)}/live"


def votes(task: str, root: str = "") -> str:
    """A task's vote-share curves (one child per class), threshold and stop marker."""
    return f"{root}/{task}/votes"


def leading_class(task: str, root: str = "") -> str:
    """The log of which class leads the vote, frame by frame."""
    return f"{votes(task, root)}/leading"


def latency(task: str) -> str:
    """Live: each frame's read-to-vote latency."""
    return f"/{task}/latency_ms"


def fold_map(fold: int, task: str, root: str = "") -> str:
    """One fold's map in the folds grid."""
    return f"{root}/fold{fold}/{task}/map"


def fold_test_decisions(fold: int, task: str, root: str = "") -> str:
    """Every test video's decision point on one fold's map."""
    return f"{fold_map(fold, task, root)}/test_decision_points"


def fold_correct(fold: int, task: str, root: str = "") -> str:
    """Per class, the share of a fold's test videos voting right, frame by frame."""
    return f"{root}/fold{fold}/{task}/correct"


def folds_info(root: str = "") -> str:
    """The folds grid's text panel."""
    return f"{root}/info/folds"


def map_selected(map_path: str) -> str:
    """The selected garment's points, highlighted on a map."""
    return f"{map_path}/selected"
