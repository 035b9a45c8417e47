"""The evaluation report: every table of ``garnet-viz evaluate``, as data and as text."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

import pandas as pd

from garnet_viz.analysis.evaluation import (
    DecisionRules,
    accuracy_table,
    confusion,
    mass_ablation,
    stop_statistics,
)
from garnet_viz.analysis.paper_numbers import paper_table
from garnet_viz.analysis.statistics import (
    LEVEL,
    MIN_GARMENTS,
    RESAMPLES,
    class_garments,
    garment_bootstrap,
    too_few_garments,
    video_wilson,
    wilson,
)
from garnet_viz.data.atomic import write_text_atomic

ABLATION_MASSES = (0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99)
# The paper's test videos behind each row of its tables: 4 folds x 10 videos of one garment
# per shape, 200 in all; its weight bins are per shape (towels light; shirts and t-shirts
# medium; jeans and sweaters heavy), so 40, 80 and 80 videos. Each printed accuracy is then
# a whole number of videos (93.75% of 80 is 75); its averages are shares of the 200 videos.
PAPER_TEST_VIDEOS = {
    "shape": {
        **dict.fromkeys(("jeans", "shirts", "sweaters", "towels", "t-shirts"), 40),
        "average": 200,
    },
    "weight": {"light": 40, "medium": 80, "heavy": 80, "average": 200},
}


def accuracy_intervals(part: pd.DataFrame, rows: Sequence[str]) -> pd.DataFrame:
    """``C low`` and ``C high`` (%) for each accuracy column C of one task's per-video rows
    ``part``, on the table's ``rows``: over one fold, the Wilson interval of its test
    videos; over several, the garment bootstrap, with the Wilson interval of the videos
    beside it as ``C videos low`` and ``C videos high``."""
    columns: dict[str, pd.Series] = {}
    for (modality, method), group in part.groupby(["modality", "method"]):
        name = f"{modality} {method}"
        order = [c for c in rows if c != "average" and (group.truth == c).any()]
        videos = video_wilson(group, order)
        headline = garment_bootstrap(group, order) if group.fold.nunique() > 1 else videos
        columns[f"{name} low"], columns[f"{name} high"] = headline.low, headline.high
        if headline is not videos:
            columns[f"{name} videos low"] = videos.low
            columns[f"{name} videos high"] = videos.high
    return pd.DataFrame(columns).reindex(list(rows)).round(1)


def garment_counts(part: pd.DataFrame, rows: Sequence[str]) -> pd.Series:
    """``garments``: the test garments over the folds of each class row of one task's
    per-video rows ``part``, and (row ``average``) of all of them: what a garment
    interval of the row rests on."""
    classes = [r for r in rows if r != "average"]
    counts = class_garments(part).garments.reindex(classes, fill_value=0)
    if "average" in rows:
        counts["average"] = counts.sum()
    return counts.reindex(list(rows)).astype(int).rename("garments")


def accuracy_with_intervals(
    per_video: pd.DataFrame, task: str, classes: tuple[str, ...]
) -> pd.DataFrame:
    """``accuracy_table`` with its ``garments`` column first (``garment_counts``) and each
    accuracy column's ``C low`` and ``C high`` beside it (``accuracy_intervals``: Wilson
    over one fold's videos, the garment bootstrap over several)."""
    ours = accuracy_table(per_video, task, classes)
    part = per_video[per_video.task == task]
    table = with_intervals(ours, accuracy_intervals(part, list(ours.index)))
    table.insert(0, "garments", garment_counts(part, list(ours.index)))
    return table


def garment_columns(table: pd.DataFrame) -> list[str]:
    """The columns of ``table`` that count test garments: ``garments``, or
    ``before garments`` and the like in a table of two label sets."""
    return [c for c in table.columns if isinstance(c, str) and c.split(" ")[-1] == "garments"]


def short_classes(per_video: pd.DataFrame) -> dict[str, dict[str, int]]:
    """Per task, the classes with too few test garments over the folds for a garment
    interval (``too_few_garments``) and how many each has; a task with none left out."""
    short = {
        str(task): too_few_garments(class_garments(part).garments.to_dict())
        for task, part in per_video.groupby("task", sort=True)
    }
    return {task: classes for task, classes in short.items() if classes}


def listed_garments(counts: dict[str, int], *, every_class: bool = True) -> str:
    """``counts`` (class -> test garments) in a few words: ``4 a class`` where they are
    ``every_class`` of a task and each has the same, else ``light 10, medium 5, heavy 2``."""
    if every_class and len(counts) > 1 and len(set(counts.values())) == 1:
        return f"{next(iter(counts.values()))} a class"
    return ", ".join(f"{c} {n}" for c, n in counts.items())


def fold_summary(
    per_video: pd.DataFrame,
    classes_of: Callable[[str], tuple[str, ...]],
    modality: str = "depth",
    method: str = "DP",
) -> pd.DataFrame:
    """One row per task, one column per fold and ``all``: the class-mean accuracy of the
    test videos (the tables' ``average`` row) as a cell ``70.0 (56.2-80.9)``, a fold's
    with the Wilson interval of its videos, ``all`` with the garment bootstrap (or none,
    ``garment_interval_shown``); and ``garments``, the test garments of each class over
    the folds (``listed_garments``)."""
    chosen = per_video[(per_video.modality == modality) & (per_video.method == method)]
    name = f"{modality} {method}"
    rows = {}
    for task, part in chosen.groupby("task", sort=True):
        parts = [*((str(k), g) for k, g in part.groupby("fold", sort=True)), ("all", part)]
        rows[task] = {
            fold: interval_cells(
                accuracy_with_intervals(group, task, classes_of(task))[
                    [name, f"{name} low", f"{name} high"]
                ]
            ).at["average", name]
            for fold, group in parts
        }
        counts = garment_counts(part, [c for c in classes_of(task) if (part.truth == c).any()])
        rows[task]["garments"] = listed_garments(counts.to_dict())
    return pd.DataFrame.from_dict(rows, orient="index").rename_axis("task")


def paper_intervals(task: str, names: Sequence[str]) -> pd.DataFrame:
    """The paper's columns ``names`` for ``task``, each with ``C low`` and ``C high``
    beside it: the Wilson interval of the counts its percentages are of
    (``PAPER_TEST_VIDEOS``)."""
    paper = paper_table(task)
    videos = pd.Series(PAPER_TEST_VIDEOS.get(task, {}), dtype=float).reindex(paper.index)
    columns: dict[str, pd.Series] = {}
    for name in names:
        shown = paper[name] if name in paper else pd.Series(float("nan"), index=paper.index)
        right = (shown * videos / 100).round()
        bounds = [
            wilson(int(k), int(n)) if pd.notna(k) and pd.notna(n) else (float("nan"),) * 2
            for k, n in zip(right, videos, strict=True)
        ]
        columns[name] = shown
        columns[f"{name} low"] = pd.Series([b[0] for b in bounds], index=paper.index).round(1)
        columns[f"{name} high"] = pd.Series([b[1] for b in bounds], index=paper.index).round(1)
    return pd.DataFrame(columns, index=paper.index)


def with_intervals(table: pd.DataFrame, intervals: pd.DataFrame) -> pd.DataFrame:
    """``table``'s columns, each followed by the columns of ``intervals`` it names."""
    order = []
    for name in table.columns:
        order += [name] + [c for c in intervals.columns if c.startswith(f"{name} ")]
    return table.join(intervals)[order]


def interval_cells(table: pd.DataFrame) -> pd.DataFrame:
    """The table to print: each ``C low``/``C high`` pair folded into C's cell as
    ``68.0 (54.2-79.2)``, and a pair without a column of its own (``C videos``) shown as
    ``(54.2-79.2)`` under that name; a table without such pairs as it is."""
    names = {c for c in table.columns if isinstance(c, str)}
    bounded = {c[:-4] for c in names if c.endswith(" low") and f"{c[:-4]} high" in names}
    if not bounded:
        return table
    shown = pd.DataFrame(index=table.index)
    counts = garment_columns(table)
    for name in table.columns:
        base = name.rsplit(" ", 1)[0] if isinstance(name, str) else None
        if name in counts:  # whole garments, a class missing from one label set blank
            shown[name] = [f"{int(n)}" if pd.notna(n) else "" for n in table[name]]
        elif base in bounded and name.endswith((" low", " high")):
            if name.endswith(" low") and base not in names:
                shown[base] = list(map(_bounds, table[name], table[f"{base} high"]))
        elif name in bounded:
            bounds = map(_bounds, table[f"{name} low"], table[f"{name} high"])
            shown[name] = [
                f"{v:.1f} {b}".rstrip() if pd.notna(v) else ""
                for v, b in zip(table[name], bounds, strict=True)
            ]
        else:
            shown[name] = table[name]
    return shown


def _bounds(low: float, high: float) -> str:
    return f"({low:.1f}-{high:.1f})" if pd.notna(low) and pd.notna(high) else ""


def interval_note(table: pd.DataFrame, task: str, paper: bool = True) -> str:
    """What the brackets of ``task``'s accuracy table are (with ``paper``, the paper's
    columns' too)."""
    level = f"{LEVEL:.0%}"
    if any(isinstance(c, str) and c.endswith(" videos low") for c in table.columns):
        ours = (
            f"{level} garment bootstrap ({RESAMPLES:,} resamples of each class's test "
            "garments, a garment's videos together); 'videos': the Wilson interval over the "
            "test videos, every video one draw"
        )
        ours += "".join(f"; {note}" for note in blank_notes(table))
    else:
        ours = (
            f"{level} Wilson interval over the fold's test videos (one garment per class: "
            "the spread from garment to garment is not in it)"
        )
    if not paper:
        return f"(low-high): {ours}"
    return f"(low-high): {ours}; paper: Wilson over its test videos ({_paper_sizes(task)})"


def blank_notes(table: pd.DataFrame) -> list[str]:
    """Why garment intervals of an accuracy table over several folds are blank: the
    classes of fewer than ``MIN_GARMENTS`` test garments (its ``garments`` columns), and
    any interval left out for a width of zero while the videos disagree."""
    notes = []
    listed = {c: _short_text(table[c]) for c in garment_columns(table)}
    listed = {c: text for c, text in listed.items() if text}
    if listed:
        named = [f"{c.removesuffix('garments')}{text}" for c, text in listed.items()]
        shown = next(iter(listed.values())) if len(set(listed.values())) == 1 else "; ".join(named)
        notes.append(few_garments_sentence(shown, "the 'videos' interval beside it"))
    if _agreeing_blanks(table):
        notes.append(
            "none either where the garments score alike while their videos do not (an "
            "interval of zero width would claim a certainty their few videos cannot give)"
        )
    return notes


def few_garments_sentence(listed: str, beside: str) -> str:
    """The words for garment intervals left blank by too few garments: ``listed``, the
    classes short and their counts; ``beside``, the interval a reader still has."""
    return (
        f"no garment interval for a class of fewer than {MIN_GARMENTS} test garments over the "
        f"folds ({listed}) nor for an average over it: so few cannot show the spread from "
        f"garment to garment, which {beside} leaves out"
    )


def few_garments_note(per_video: pd.DataFrame, beside: str) -> str:
    """``few_garments_sentence`` for the tasks of ``per_video`` whose classes are short
    (``short_classes``: ``shape: 4 a class; weight: heavy 2``), or "" where none is."""
    counts = {t: class_garments(p).garments.to_dict() for t, p in per_video.groupby("task")}
    listed = [
        f"{task}: {listed_garments(short, every_class=len(short) == len(counts[task]))}"
        for task, short in short_classes(per_video).items()
    ]
    return few_garments_sentence("; ".join(listed), beside) if listed else ""


def _short_text(counts: pd.Series) -> str:
    """The class rows of a ``garments`` column with too few test garments, in words
    (``listed_garments``); "" where none is short."""
    classes = counts.drop("average", errors="ignore").dropna().astype(int).to_dict()
    short = too_few_garments(classes)
    return listed_garments(short, every_class=len(short) == len(classes))


def _agreeing_blanks(table: pd.DataFrame) -> bool:
    """Whether a garment bootstrap column of ``table`` is blank on a row with garments
    enough: an interval of zero width that ``garment_interval_shown`` left out."""
    for column in garment_columns(table):
        prefix = column.removesuffix("garments")
        enough = table[column].drop("average", errors="ignore") >= MIN_GARMENTS
        if "average" in table.index:
            enough.loc["average"] = bool(enough.all())
        enough = enough.reindex(table.index, fill_value=False)
        for name in table.columns:
            if not (isinstance(name, str) and name.startswith(prefix)):
                continue
            if f"{name} videos low" not in table.columns:
                continue
            blank = table[f"{name} low"].isna() & table[name].notna() & enough
            if blank.any():
                return True
    return False


def _paper_sizes(task: str) -> str:
    """The paper's test videos per class, in words: "40 a class, 200 in all"."""
    sizes = dict(PAPER_TEST_VIDEOS.get(task, {}))
    if not sizes:
        return "none reported"
    total = sizes.pop("average")
    if len(set(sizes.values())) == 1:
        return f"{next(iter(sizes.values()))} a class, {total} in all"
    return ", ".join(f"{n} {c}" for c, n in sizes.items()) + f", {total} in all"


def evaluation_report(
    per_video: pd.DataFrame,
    embeddings: pd.DataFrame,
    classes_of: Callable,
    label_of: Callable,
    rules: DecisionRules,
    *,
    masses: Sequence[float] = ABLATION_MASSES,
) -> dict[str, pd.DataFrame]:
    """Accuracy tables per task (ours beside the paper's), confusions, stops, ablation."""
    tables: dict[str, pd.DataFrame] = {}
    for task in sorted(per_video.task.unique()):
        classes = classes_of(task)
        part = per_video[per_video.task == task]
        ours = accuracy_with_intervals(per_video, task, classes)
        names = [c for c in ours.columns if c != "garments" and not c.endswith((" low", " high"))]
        paper = paper_intervals(task, names).add_prefix("paper ")
        tables[f"accuracy_{task}"] = ours.join(paper)
        for (modality, method), _ in part.groupby(["modality", "method"]):
            tables[f"confusion_{task}_{modality}_{method}"] = confusion(
                per_video, task, modality, method, classes
            )
    tables["early_stop"] = stop_statistics(per_video)
    if masses:
        tables["mass_ablation"] = mass_ablation(
            embeddings, classes_of, label_of, masses, rules
        ).pivot_table(index=["task", "column"], columns="mass", values="accuracy")
    return tables


def format_report(tables: dict[str, pd.DataFrame], header: str) -> str:
    """The report's tables as text."""
    parts = [header]
    for name, table in tables.items():
        shown = interval_cells(table).to_string()
        if name.startswith("accuracy_"):
            shown += f"\n{interval_note(table, name.removeprefix('accuracy_'))}"
        parts.append(f"\n== {name.replace('_', ' ')} ==\n{shown}")
    return "\n".join(parts)


def write_report(
    tables: dict[str, pd.DataFrame], per_video: pd.DataFrame, meta: dict, out: str | Path
) -> Path:
    """CSV per table, per-video CSV, and one JSON document with everything."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for name, table in tables.items():
        write_text_atomic(out / f"{name}.csv", table.to_csv())
    write_text_atomic(out / "per_video.csv", per_video.to_csv(index=False))
    document = {
        "meta": meta,
        "tables": {
            n: json.loads(t.reset_index().to_json(orient="records")) for n, t in tables.items()
        },
        "per_video": json.loads(per_video.to_json(orient="records")),
    }
    write_text_atomic(out / "evaluation.json", json.dumps(document, indent=1))
    return out
