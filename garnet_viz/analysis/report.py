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

ABLATION_MASSES = (0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.99)


def evaluation_report(
    per_video: pd.DataFrame,
    embeddings: pd.DataFrame,
    classes_of: Callable,
    label_of: Callable,
    rules: DecisionRules,
    masses: Sequence[float] = ABLATION_MASSES,
) -> dict[str, pd.DataFrame]:
    """Accuracy tables per task (ours beside the paper's), confusions, stops, ablation."""
    tables: dict[str, pd.DataFrame] = {}
    for task in sorted(per_video.task.unique()):
        classes = classes_of(task)
        ours = accuracy_table(per_video, task, classes)
        paper = paper_table(task).add_prefix("paper ")
        tables[f"accuracy_{task}"] = ours.join(paper[[f"paper {c}" for c in ours.columns]])
        part = per_video[per_video.task == task]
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
        parts.append(f"\n== {name.replace('_', ' ')} ==\n{table.to_string()}")
    return "\n".join(parts)


def write_report(
    tables: dict[str, pd.DataFrame], per_video: pd.DataFrame, meta: dict, out: str | Path
) -> Path:
    """CSV per table, per-video CSV, and one JSON document with everything."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for name, table in tables.items():
        table.to_csv(out / f"{name}.csv")
    per_video.to_csv(out / "per_video.csv", index=False)
    document = {
        "meta": meta,
        "tables": {
            n: json.loads(t.reset_index().to_json(orient="records")) for n, t in tables.items()
        },
        "per_video": json.loads(per_video.to_json(orient="records")),
    }
    (out / "evaluation.json").write_text(json.dumps(document, indent=1))
    return out
