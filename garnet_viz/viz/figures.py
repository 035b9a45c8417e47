"""Publication figures (SVG and PNG) with matplotlib: a fold's similarity map with its
confidence contours, the folds side by side, and a sequence's vote curves, in the class
colours of the Rerun views."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display is opened
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from garnet_viz.analysis.decisions import UNKNOWN, VideoDecision  # noqa: E402
from garnet_viz.analysis.evaluation import FoldMap  # noqa: E402
from garnet_viz.analysis.rules import DecisionRules  # noqa: E402
from garnet_viz.data.atomic import write_bytes_atomic  # noqa: E402
from garnet_viz.viz.style import class_colour  # noqa: E402

STYLE = {
    "font.family": "serif",
    "font.size": 8,
    "axes.titlesize": 9,
    "axes.linewidth": 0.6,
    "legend.fontsize": 7,
    "legend.frameon": False,
    "savefig.dpi": 200,
    "svg.hashsalt": "garnet_viz",  # ids from the content, not random: the same bytes each run
}
FORMATS = ("svg", "png")


def colour(k: int) -> tuple[float, float, float]:
    """A class's colour as matplotlib takes it."""
    return tuple(c / 255 for c in class_colour(k))


def draw_map(ax, fold: FoldMap, title: str, legend: bool = True) -> None:
    """One fold's training points by class, each region's contours and its centre."""
    train = fold.train
    for k, name in enumerate(fold.classes):
        points = train.loc[train.label == k, ["x", "y"]].to_numpy()
        if len(points) == 0:
            continue
        ax.scatter(*points.T, s=1.5, color=colour(k), alpha=0.35, linewidths=0, rasterized=True)
        region = fold.regions.regions[k]
        for line in region.contours:
            ax.plot(*np.asarray(line).T, color=colour(k), linewidth=1.0)
        ax.plot(*region.centre, marker="o", markersize=3, color=colour(k), label=name)
    ax.set_title(title)
    ax.set_xlabel("GSP x")
    ax.set_ylabel("GSP y")
    ax.set_aspect("equal", adjustable="datalim")
    if legend:
        ax.legend(loc="best", markerscale=1.5, handlelength=1)


def folds_figure(maps: Sequence[FoldMap], title: str):
    """Every fold's map side by side, each on its own scale (each fold's network has its
    own coordinates)."""
    with plt.rc_context(STYLE):
        figure, axes = plt.subplots(1, len(maps), figsize=(2.6 * len(maps), 2.9), squeeze=False)
        for ax, fold in zip(axes[0], maps, strict=True):
            draw_map(ax, fold, f"fold {fold.fold}", legend=ax is axes[0][-1])
        figure.suptitle(title, fontsize=9)
        figure.tight_layout()
    return figure


def map_figure(fold: FoldMap, title: str):
    """One fold's map on its own."""
    with plt.rc_context(STYLE):
        figure, ax = plt.subplots(figsize=(3.4, 3.4))
        draw_map(ax, fold, title)
        figure.tight_layout()
    return figure


def votes_figure(
    decision: VideoDecision, classes: Sequence[str], truth: int, rules: DecisionRules, title: str
):
    """A video's vote share per class frame by frame, the threshold from the first frame
    that may decide, and where the video was decided."""
    frames = np.arange(1, len(decision.shares) + 1)
    with plt.rc_context(STYLE):
        figure, ax = plt.subplots(figsize=(4.2, 2.4))
        for k, name in enumerate(classes):
            width = 1.6 if k == truth else 0.9
            ax.plot(frames, decision.shares[:, k], color=colour(k), linewidth=width, label=name)
        ax.hlines(
            rules.threshold,
            rules.min_frame,
            frames[-1],
            colors="0.3",
            linestyles="--",
            linewidth=0.7,
            label=f"{rules.threshold:.0%} from frame {rules.min_frame}",
        )
        if decision.stop_frame is not None:
            ax.axvline(decision.stop_frame, color="0.3", linewidth=0.7, linestyle=":")
        decided = classes[decision.prediction] if decision.prediction != UNKNOWN else "unknown"
        ax.set_title(f"{title}: truth {classes[truth]}, decided {decided}")
        ax.set_xlabel("frame")
        ax.set_ylabel("vote share")
        ax.set_ylim(0, 1.02)
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5))
        figure.tight_layout()
    return figure


def save_figure(figure, stem: Path) -> list[Path]:
    """Write a figure as ``stem.svg`` and ``stem.png``; returns the paths."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    paths = [stem.with_suffix(f".{ext}") for ext in FORMATS]
    with plt.rc_context(STYLE):
        for path in paths:  # no date in the files: the same figure gives the same bytes
            metadata = {"Date": None} if path.suffix == ".svg" else {"Software": None}
            buffer = io.BytesIO()
            figure.savefig(buffer, format=path.suffix[1:], bbox_inches="tight", metadata=metadata)
            write_bytes_atomic(path, buffer.getvalue())
    plt.close(figure)
    return paths
