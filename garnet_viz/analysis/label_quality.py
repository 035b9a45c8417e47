"""Which garments' weight labels the tool's own out-of-fold votes disagree with most.

In the spirit of cleanlab's self-confidence ranking: for each garment, the mean vote share
its current bin got at the decision of its held-out videos, against the best other bin.
A large margin for another bin marks a label worth a look, not a verdict.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import pandas as pd

from garnet_viz.data.tasks import versioned_task


def relabel_suggestions(
    per_video: pd.DataFrame,
    bins: Mapping[str, str],
    classes: Sequence[str],
    method: str = "DP",
) -> pd.DataFrame:
    """One row per garment with held-out results, most doubtful first."""
    task = versioned_task().name
    part = per_video[(per_video.task == task) & (per_video.method == method)]
    if part.empty:
        raise ValueError(f"no {task} results to suggest from: train and evaluate {task} first")
    shares = part.groupby("garment_id")[[f"share_{c}" for c in classes]].mean()
    shares.columns = list(classes)
    rows = []
    for gid, row in shares.iterrows():
        current = bins[gid]
        others = row.drop(current)
        rows.append(
            {
                "garment": gid,
                "current": current,
                "current_share": row[current],
                "suggested": others.idxmax(),
                "suggested_share": others.max(),
                "margin": others.max() - row[current],
                "videos": int((part.garment_id == gid).sum()),
                "videos_predicting_other": int(
                    (
                        (part.garment_id == gid)
                        & (part.prediction != current)
                        & (part.prediction != "unknown")
                    ).sum()
                ),
            }
        )
    table = pd.DataFrame(rows).sort_values("margin", ascending=False)
    return table.reset_index(drop=True).round(3)
