"""Two runs side by side in the workbench: each run's maps and database (as ``compare``
opens them), their paired decisions of every test video, and what the page shows of them
(each video's flips, the McNemar summary, both runs' maps of one sequence or their folds).

The runs are fixed when the workbench opens: a label edit in its Annotate tab changes the
session's maps, not the two runs compared.
"""

from __future__ import annotations

from dataclasses import dataclass

from garnet_viz.analysis.evaluation import FoldMap, evaluate_maps
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.analysis.statistics import PairedComparison
from garnet_viz.errors import UnknownName, UsageError
from garnet_viz.pipeline.compare import (
    OpenedRun,
    Run,
    comparison_summary,
    interval_blank_note,
    open_run,
    paired_videos,
)
from garnet_viz.pipeline.database import Database
from garnet_viz.pipeline.evaluation import map_notes
from garnet_viz.pipeline.page_state import Comparison, PairDecision, TaskPairing
from garnet_viz.pipeline.views import folds_view, paired_sequence_view
from garnet_viz.viz.view import View

MODALITY, METHOD = "depth", "DP"  # what the workbench lists: depth maps, decision points


@dataclass(frozen=True)
class ShownRun:
    """One run as the workbench shows it: its name ("A" or "B"), its entities' root in
    the shared recordings, and what ``open_run`` made of it."""

    name: str
    run: Run
    opened: OpenedRun

    @property
    def root(self) -> str:
        return f"/{self.name.lower()}"

    @property
    def title(self) -> str:
        return f"{self.name}: {self.run.describe()}"

    def sequence_maps(self, sequence: str) -> dict[str, FoldMap]:
        """Per task, this run's depth map of the fold testing ``sequence``."""
        return {
            task: m
            for (task, _, modality), m in self.opened.maps.items()
            if modality == MODALITY and m.tests(sequence)
        }


class PairedRuns:
    """Runs A and B over the same test videos, paired video by video."""

    def __init__(self, a: ShownRun, b: ShownRun, rules: DecisionRules) -> None:
        self.a, self.b, self.rules = a, b, rules
        self.pairs = paired_videos(
            evaluate_maps(a.opened.maps, rules),
            evaluate_maps(b.opened.maps, rules),
            modality=MODALITY,
            method=METHOD,
        )
        if self.pairs.empty:
            raise UsageError(
                f"no {MODALITY} test video is decided by both {a.run.describe()} and "
                f"{b.run.describe()}"
            )
        self.summary = comparison_summary(self.pairs)

    @classmethod
    def open(cls, db: Database, a: Run, b: Run, rules: DecisionRules) -> PairedRuns:
        """Both runs' networks, embeddings and maps on the open database, each under its
        labels, as ``garnet-viz compare`` opens them."""
        return cls(
            ShownRun("A", a, open_run(db, a, rules)),
            ShownRun("B", b, open_run(db, b, rules)),
            rules,
        )

    def video_pairs(self) -> dict[tuple[str, int], dict[str, PairDecision]]:
        """Per (sequence, fold), per task both runs decide: A's and B's truth (another
        label version may move a garment), prediction and whether each is right."""
        out: dict[tuple[str, int], dict[str, PairDecision]] = {}
        for r in self.pairs.itertuples(index=False):
            out.setdefault((str(r.sequence), int(r.fold)), {})[str(r.task)] = PairDecision(
                a_prediction=r.a_prediction,
                b_prediction=r.b_prediction,
                a_truth=r.truth,
                b_truth=r.b_truth,
                a_correct=bool(r.a_correct),
                b_correct=bool(r.b_correct),
            )
        return out

    def state(self) -> Comparison:
        """What the Videos tab shows above the list: the two runs and, per task, the
        McNemar counts and p-value and B's accuracy minus A's with its interval (blank
        where NaN, and ``note`` says why)."""
        summary = tuple(
            TaskPairing(str(task), PairedComparison(**row))
            for task, row in self.summary.to_dict("index").items()
        )
        note = interval_blank_note(self.summary)
        return Comparison(self.a.title, self.b.title, summary, note)

    def sequence_view(self, sequence: str) -> View:
        """``sequence`` on both runs' maps side by side, on one time line (A's entities
        under ``/a``, B's under ``/b``; the frames once); KeyError when neither tests it."""
        shown = [(r, r.sequence_maps(sequence)) for r in (self.a, self.b)]
        runs = [(r.opened.db, maps, r.root, r.title) for r, maps in shown if maps]
        if not runs:
            raise UnknownName(f"{sequence} is a test video of neither run's folds")
        return paired_sequence_view(sequence, runs, self.rules)

    def folds_views(self) -> list[View]:
        """Each run's folds of each task, one tab each, under the run's root."""
        views = []
        for run in (self.a, self.b):
            opened = run.opened
            notes = map_notes(opened.networks.checkpoints)
            tasks = sorted({task for task, _, modality in opened.maps if modality == MODALITY})
            views += [
                folds_view(
                    opened.db,
                    opened.embeddings,
                    task,
                    rules=self.rules,
                    made=opened.maps,
                    name=f"{run.title}: {task} folds",
                    root=f"{run.root}/{task}",
                    note=notes.get(task, ""),
                )
                for task in tasks
            ]
        return views
