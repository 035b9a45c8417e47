"""The paper's reported accuracies (%) on the real database, to print beside ours.

From Duan & Aragon-Camarasa's Tables I and II; the paper calls jeans "pants".
"""

from __future__ import annotations

import pandas as pd

_SHAPE = {
    "depth DP": [97.5, 72.5, 97.5, 92.5, 100, 92],
    "depth GSP": [82.5, 75, 85, 65, 82.5, 78],
    "rgb DP": [97.5, 87.5, 25, 50, 32.5, 53.5],
    "rgb GSP": [87.5, 62.5, 20, 17.5, 22.5, 42],
}
_WEIGHT = {
    "depth DP": [97.5, 93.75, 96.25, 95.5],
    "depth GSP": [50, 87.5, 87.5, 80],
    "rgb DP": [37.5, 72.5, 71.25, 65],
    "rgb GSP": [5, 58.75, 71.25, 53],
}


_TABLES = {
    "shape": pd.DataFrame(
        _SHAPE, index=["jeans", "shirts", "sweaters", "towels", "t-shirts", "average"]
    ),
    "weight": pd.DataFrame(_WEIGHT, index=["light", "medium", "heavy", "average"]),
}


def paper_table(task: str) -> pd.DataFrame:
    """The paper's table for a task, rows as in :func:`accuracy_table` (average last); an
    empty table for a task the paper did not report."""
    return _TABLES.get(task, pd.DataFrame(columns=list(_SHAPE))).copy()
