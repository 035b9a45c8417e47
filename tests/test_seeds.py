"""Several training seeds kept apart and summed up; paper mode's resample seeds."""

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest
import torch
from trained_fixture import copy_trained, opened

from garnet_viz.analysis.evaluation import fold_map
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.cli import main
from garnet_viz.data.labels import class_names
from garnet_viz.model.checkpoints import checkpoint_name, read_checkpoint, read_checkpoint_meta
from garnet_viz.pipeline.database import open_database
from garnet_viz.pipeline.evaluation import label_functions, run_evaluation, view_maps
from garnet_viz.pipeline.models import TrainJob, load_embeddings, open_networks, train_many
from garnet_viz.pipeline.spread import resample_accuracies
from garnet_viz.pipeline.views import info_markdown

OTHER = 7  # a seed besides the cpu config's own (42)
# the tiny networks of tests/trained_fixture.py, as settings of the cpu config
TINY = {"steps_per_epoch": "2", "batch": "4", "input_size": "32"}


@pytest.fixture(scope="module")
def two_seeds(trained, tmp_path_factory):
    """(root, checkpoints) of the tiny database with networks of seeds 42 and ``OTHER``."""
    root, checkpoints = copy_trained(trained, tmp_path_factory.mktemp("seeds"))
    job = TrainJob(
        ["shape", "weight"], [1, 2], epochs=2, out=checkpoints, overrides=TINY, seeds=[OTHER]
    )
    train_many(open_database(root), job, progress=False)
    return root, checkpoints


def test_two_seeds_give_two_checkpoints_that_name_their_seed_and_differ(two_seeds):
    _, checkpoints = two_seeds
    own = checkpoints / checkpoint_name("shape", 1, "cpu", "depth")
    other = checkpoints / checkpoint_name("shape", 1, "cpu", "depth", OTHER)
    assert own.name == "shape_fold1_cpu_depth.pt"
    assert other.name == f"shape_fold1_cpu_depth_seed{OTHER}.pt"
    assert read_checkpoint_meta(own).seed == 42
    assert read_checkpoint_meta(other).seed == OTHER
    a, b = (read_checkpoint(p)["state_dict"]["backbone.conv1.weight"] for p in (own, other))
    assert not torch.equal(a, b)


def test_a_seeds_weight_map_is_that_seeds_shape_map(two_seeds):
    _, checkpoints = two_seeds
    meta = read_checkpoint_meta(checkpoints / checkpoint_name("weight", 2, "cpu", "depth", OTHER))
    shape = checkpoints / checkpoint_name("shape", 2, "cpu", "depth", OTHER)
    assert meta.share_map and meta.backbone_from == str(shape)


def test_seeds_and_set_seed_together_are_refused(trained):
    root, checkpoints = trained
    job = TrainJob(["shape"], [1], out=checkpoints, overrides={"seed": "3"}, seeds=[1, 2])
    with pytest.raises(ValueError, match="--seeds or --set seed"):
        job.requests(open_database(root))


def test_a_seed_loads_that_seeds_networks_and_the_view_names_it(two_seeds):
    root, checkpoints = two_seeds
    db = open_database(root)
    own = load_embeddings(db, open_networks(db, checkpoints))
    other = load_embeddings(db, open_networks(db, checkpoints, OTHER))
    assert set(own.seed) == {42} and set(other.seed) == {OTHER}
    assert not np.allclose(own[["x", "y"]].to_numpy(), other[["x", "y"]].to_numpy())
    maps = view_maps(db, other, ["shape"], 1, "depth", rules=DecisionRules())
    sequence = maps["shape"].test_videos[0].sequence
    decisions = {}
    text = info_markdown(db, sequence, decisions, maps, DecisionRules())
    assert f"networks of seed {OTHER}" in text


def test_a_seed_the_folder_lacks_is_refused_naming_its_seeds(two_seeds):
    root, checkpoints = two_seeds
    with pytest.raises(FileNotFoundError, match=f"no networks of seed 5 .*seeds: {OTHER}, 42"):
        opened(root, checkpoints, seed=5)


def test_evaluate_reports_each_seed_and_their_mean_and_sd(two_seeds, tmp_path, capsys):
    root, checkpoints = two_seeds
    out = tmp_path / "results"
    argv = ["evaluate", str(root), "--checkpoints", str(checkpoints), "--out", str(out)]
    assert main([*argv, "--seed", str(OTHER)]) == 0
    printed = capsys.readouterr().out
    meta = json.loads((out / "evaluation.json").read_text())["meta"]
    assert meta["seed"] == OTHER
    assert all(f"_seed{OTHER}.pt" in c["path"] for c in meta["checkpoints"])
    seeds = pd.read_csv(out / "seeds.csv", dtype={"fold": str, "seed": str})
    assert list(seeds.columns) == ["task", "modality", "fold", "method", "seed", "accuracy"]
    assert set(seeds.fold) == {"1", "2", "all"}
    for _, group in seeds.groupby(["task", "modality", "fold", "method"]):
        values = group[group.seed.isin([str(OTHER), "42"])].accuracy.to_numpy()
        assert len(values) == 2
        summary = group.set_index("seed").accuracy
        assert summary["mean"] == pytest.approx(np.mean(values), abs=0.005)
        assert summary["sd"] == pytest.approx(np.std(values, ddof=1), abs=0.005)
        if group.fold.iloc[0] == "all":  # two test garments a class: too few for one
            assert np.isnan(summary["mean low"]) and np.isnan(summary["mean high"])
    assert "mean low" in printed and "mean high" in printed  # the blank columns kept
    assert "fewer than 4 test garments over the folds (shape: 2 a class; weight: " in printed


def test_compare_pairs_two_seeds_of_one_folder_video_by_video(two_seeds, tmp_path, capsys):
    root, checkpoints = two_seeds
    argv = ["compare", str(root), "--checkpoints", str(checkpoints), "--out", str(tmp_path)]
    assert main([*argv, "--seed", "42", "--against-seed", str(OTHER)]) == 0
    assert "seed 42" in capsys.readouterr().out
    pairs = pd.read_csv(tmp_path / "compare.csv")
    for seed, column in ((42, "a_correct"), (OTHER, "b_correct")):
        out = tmp_path / f"seed{seed}"
        evaluated = ["evaluate", str(root), "--checkpoints", str(checkpoints), "--out", str(out)]
        assert main([*evaluated, "--seed", str(seed)]) == 0
        videos = pd.read_csv(out / "per_video.csv")
        videos = videos[(videos.method == "DP") & (videos.modality == "depth")]
        own = videos.set_index(["task", "sequence"]).correct.astype(bool)
        paired = pairs.set_index(["task", "sequence"])[column]
        assert paired.sort_index().equals(own.loc[paired.index].sort_index())


def seed_videos(right: dict[str, int]) -> pd.DataFrame:
    """Per-video rows of one seed: garment -> videos right of 10, garment n of each class
    tested in fold 1 + (n - 1) % 2."""
    return pd.DataFrame(
        {
            "task": "shape",
            "modality": "depth",
            "method": "DP",
            "fold": 1 + (int(garment.split("_")[1]) - 1) % 2,
            "sequence": f"{garment}_video_{v:02d}",
            "garment_id": garment,
            "truth": garment.split("_")[0],
            "correct": v <= k,
        }
        for garment, k in right.items()
        for v in range(1, 11)
    )


def test_the_seed_means_interval_is_the_garment_bootstrap_of_each_videos_mean():
    from garnet_viz.analysis.spread import seed_mean_interval
    from garnet_viz.analysis.statistics import garment_bootstrap

    classes = lambda task: ("jeans", "towels")  # noqa: E731
    jeans_a, towels_a, jeans_b, towels_b = (
        [10, 4, 7, 2, 9],
        [8, 0, 5, 6, 3],
        [6, 4, 7, 5, 9],
        [10, 2, 5, 6, 1],
    )
    a = seed_videos(
        {f"jeans_{n}": k for n, k in enumerate(jeans_a, 1)}
        | {f"towels_{n}": k for n, k in enumerate(towels_a, 1)}
    )
    b = seed_videos(
        {f"jeans_{n}": k for n, k in enumerate(jeans_b, 1)}
        | {f"towels_{n}": k for n, k in enumerate(towels_b, 1)}
    )
    same = seed_mean_interval({1: a, 2: a}, classes).set_index("seed").accuracy
    alone = garment_bootstrap(a, ["jeans", "towels"]).loc["average"]
    assert not np.isnan(alone.low)  # five garments a class: an interval is shown
    assert same["mean low"] == round(alone.low, 2) and same["mean high"] == round(alone.high, 2)
    mixed = seed_mean_interval({1: a, 2: b}, classes).set_index("seed").accuracy
    halfway = a.assign(correct=(a.correct.astype(float) + b.correct) / 2)
    expected = garment_bootstrap(halfway, ["jeans", "towels"]).loc["average"]
    assert (mixed["mean low"], mixed["mean high"]) == (
        round(expected.low, 2),
        round(expected.high, 2),
    )
    pooled = sum(jeans_a + towels_a + jeans_b + towels_b) / 200 * 100
    assert mixed["mean low"] < pooled < mixed["mean high"]


def test_the_seed_means_interval_is_blank_for_a_class_of_too_few_garments():
    from garnet_viz.analysis.spread import seed_mean_interval

    classes = lambda task: ("jeans", "towels")  # noqa: E731
    a = seed_videos({"jeans_1": 10, "jeans_2": 4, "towels_1": 8, "towels_2": 0})
    b = seed_videos({"jeans_1": 6, "jeans_2": 4, "towels_1": 10, "towels_2": 2})
    mixed = seed_mean_interval({1: a, 2: b}, classes).set_index("seed").accuracy
    assert list(mixed.index) == ["mean low", "mean high"]
    assert mixed.isna().all()  # two garments a class
    five = {f"jeans_{n}": 7 for n in range(1, 6)} | {f"towels_{n}": 3 for n in range(1, 6)}
    alike = seed_mean_interval({1: seed_videos(five), 2: seed_videos(five)}, classes)
    assert alike.accuracy.isna().all()  # garments alike, videos not: zero width left out


def test_the_seed_summary_is_the_mean_and_sample_sd_of_each_groups_seeds():
    from garnet_viz.analysis.spread import with_seed_summary

    keys = {"task": "shape", "modality": "depth", "method": "DP"}
    rows = [
        {**keys, "fold": fold, "seed": seed, "accuracy": value}
        for fold, values in ((1, (80.0, 90.0, 97.5)), ("all", (70.0, 85.0, 88.0)))
        for seed, value in zip((0, 1, 2), values, strict=True)
    ]
    table = with_seed_summary(pd.DataFrame(rows)).set_index(["fold", "seed"]).accuracy
    for fold, values in ((1, (80.0, 90.0, 97.5)), ("all", (70.0, 85.0, 88.0))):
        assert table[(fold, "mean")] == pytest.approx(np.mean(values), abs=0.005)
        assert table[(fold, "sd")] == pytest.approx(np.std(values, ddof=1), abs=0.005)
        assert [table[(fold, s)] for s in (0, 1, 2)] == list(values)


def test_another_resample_seed_draws_other_region_levels(trained):
    root, checkpoints = trained
    db, networks = opened(root, checkpoints)
    part = load_embeddings(db, networks)
    part = part[(part.task == "shape") & (part.fold == 1)]
    _, label_of = label_functions(db)
    levels = [
        [
            r.level
            for r in fold_map(part, class_names("shape"), label_of("shape"), rules).regions.regions
        ]
        for rules in (DecisionRules("paper"), DecisionRules("paper", resample_seed=1))
    ]
    assert not np.allclose(levels[0], levels[1])


def test_resample_seeds_give_one_row_per_seed_and_fold(trained, tmp_path):
    root, checkpoints = trained
    out = tmp_path / "results"
    argv = ["evaluate", str(root), "--checkpoints", str(checkpoints), "--out", str(out)]
    assert main([*argv, "--mode", "paper", "--resample-seeds", "3"]) == 0
    table = pd.read_csv(out / "resample_seeds.csv", dtype={"fold": str})
    assert list(table.columns) == ["task", "modality", "fold", "resample_seed", "accuracy"]
    counts = table.groupby(["task", "modality", "fold"]).resample_seed.apply(sorted)
    assert all(seeds == [0, 1, 2] for seeds in counts)
    meta = json.loads((out / "evaluation.json").read_text())["meta"]
    assert meta["resample_seed"] == 0 and meta["resample_seeds"] == [0, 1, 2]
    assert not (out / "seeds.csv").exists()  # one training seed: no seeds table


def test_a_resample_seeds_accuracy_is_that_seeds_own_evaluation(trained):
    root, checkpoints = trained
    db, networks = opened(root, checkpoints)
    evaluation = run_evaluation(db, networks, DecisionRules("paper"), tasks=["shape"])
    table = resample_accuracies(evaluation, 2)
    again = run_evaluation(db, networks, DecisionRules("paper", resample_seed=1), tasks=["shape"])
    dp = again.per_video[(again.per_video.method == "DP") & (again.per_video.fold == 1)]
    expected = dp.groupby("truth").correct.mean().mean() * 100
    row = table[(table.resample_seed == 1) & (table.fold == 1)]
    assert row.accuracy.item() == pytest.approx(expected, abs=0.05)


def test_exact_mode_refuses_several_resample_seeds(trained, tmp_path, capsys):
    root, checkpoints = trained
    argv = ["evaluate", str(root), "--checkpoints", str(checkpoints), "--out", str(tmp_path)]
    assert main([*argv, "--resample-seeds", "2"]) == 2
    assert "only paper mode resamples" in capsys.readouterr().err
    with pytest.raises(ValueError, match="paper-mode option"):
        dataclasses.replace(DecisionRules(), resample_seed=1)
