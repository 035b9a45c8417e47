"""The figures of a database with its networks, or of imported maps, written as files."""

from __future__ import annotations

from pathlib import Path

from garnet_viz.analysis.decisions import decide_video
from garnet_viz.analysis.evaluation import fold_maps
from garnet_viz.analysis.leave_one_video_out import decide_left_out
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.data.synth.database import is_simulated
from garnet_viz.errors import UnknownName
from garnet_viz.pipeline.database import Database, fold_of_sequence
from garnet_viz.pipeline.evaluation import label_functions
from garnet_viz.pipeline.maps import MapDatabase
from garnet_viz.pipeline.models import Networks, load_embeddings
from garnet_viz.viz.figures import folds_figure, map_figure, save_figure, votes_figure


def database_figures(
    db: Database,
    networks: Networks,
    out: str | Path,
    rules: DecisionRules,
    sequence: str | None = None,
    *,
    modality: str = "depth",
) -> list[Path]:
    """Per task: the folds side by side and each fold's map; and ``sequence``'s vote curves
    (default: the first test sequence of the first fold) for every task; of the open
    database's ``networks``."""
    out, root = Path(out), db.index.root
    embeddings = load_embeddings(db, networks)
    maps = fold_maps(embeddings[embeddings.modality == modality], *label_functions(db), rules)
    written = []
    for task in sorted({key[0] for key in maps}):
        shown = [m for key, m in sorted(maps.items()) if key[0] == task]
        kind = "simulated (MuJoCo cloth)" if is_simulated(root) else "real"
        title = f"{task} maps on {kind} data ({root.name}), {rules.describe()}"
        written += save_figure(folds_figure(shown, title), out / f"{task}_folds")
        for m in shown:
            written += save_figure(
                map_figure(m, f"{task}, fold {m.fold}"), out / f"{task}_fold{m.fold}"
            )
    first = min(maps.values(), key=lambda m: m.fold)
    sequence = sequence or sorted(first.test.sequence.unique())[0]
    fold = fold_of_sequence(db, sequence)
    for (task, k, _), m in sorted(maps.items()):
        if k == fold:
            decision = decide_video(m.regions, m.test_points(sequence), rules)
            figure = votes_figure(
                decision, m.classes, m.test_label(sequence), rules, f"{sequence} ({task})"
            )
            written += save_figure(figure, out / f"{sequence}_{task}_votes")
    return written


def published_figures(
    maps: MapDatabase, out: str | Path, rules: DecisionRules, sequence: str | None = None
) -> list[Path]:
    """The imported maps side by side and fold by fold, and one video's vote curves against
    the regions of all the other videos (default: the first video of the first fold)."""
    out = Path(out)
    shown = [maps.fold_map(k, rules) for k in maps.folds]
    title = f"shape maps published by the authors (seen garments), {rules.describe()}"
    written = save_figure(folds_figure(shown, title), out / "published_shape_folds")
    for m in shown:
        written += save_figure(
            map_figure(m, f"published shape map, fold {m.fold}"),
            out / f"published_shape_fold{m.fold}",
        )
    first = shown[0]
    sequence = sequence or sorted(first.train.sequence.unique())[0]
    frames = first.train[first.train.sequence == sequence]
    if frames.empty:
        raise UnknownName(f"no video {sequence!r} in fold {first.fold} of {maps.root}")
    truth, decision = decide_left_out(first, sequence, frames, rules)
    title = f"{sequence}, fold {first.fold} (left out)"
    written += save_figure(
        votes_figure(decision, first.classes, truth, rules, title),
        out / f"published_{sequence}_votes",
    )
    return written
