"""app.py end to end on a tiny database: evaluate, log the views, reuse on a second run."""

import json

from rrd_table import read_rrd, recording_names

from garnet_viz.commands.app import main


def test_app_runs_end_to_end_and_reuses_everything(trained_copy, tmp_path, capsys):
    root, _ = trained_copy
    checkpoints = sorted((tmp_path / "ck").glob("*.pt"))
    mtimes = [p.stat().st_mtime_ns for p in checkpoints]
    args = [
        "--root",
        str(root),
        "--checkpoints",
        str(tmp_path / "ck"),
        "--results",
        str(tmp_path / "results"),
        "--save",
        str(tmp_path / "app.rrd"),
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "data: real (not simulated)" in out
    assert "[2/4] training" not in out  # the fold's checkpoints were reused
    assert "accuracy shape" in out and "paper depth DP" in out
    assert "held_out_triplet_accuracy" in out  # each network's cost and generalisation
    import pandas as pd

    training = pd.read_csv(tmp_path / "results" / "training.csv")
    assert sorted(training.task) == ["shape", "weight"] and set(training.fold) == {1}
    for column in ("train", "val", "held_out"):
        assert training[f"{column}_triplet_accuracy"].between(0, 1).all()
    assert (training.train_seconds > 0).all() and (training.epochs == 2).all()
    report = json.loads((tmp_path / "results" / "evaluation.json").read_text())
    names = recording_names(tmp_path / "app.rrd")
    sequences = {r["sequence"] for r in report["per_video"] if r["fold"] == 1}
    assert sorted(names) == sorted({"garnet_viz"} | sequences)  # the overview, every sequence
    one = read_rrd(tmp_path / "app.rrd", sorted(sequences)[0])
    assert len(one["/camera/rgb:EncodedImage:blob"].dropna()) == 24  # the stored PNGs
    overview = read_rrd(tmp_path / "app.rrd", "garnet_viz")
    index = " ".join(map(str, overview["/info/videos:TextDocument:text"].dropna()))
    assert all(s in index for s in sequences) and "wrong predictions first" in index
    assert report["meta"]["simulated"] is False and report["meta"]["mode"] == "exact"
    assert {r["task"] for r in report["per_video"]} == {"shape", "weight"}
    caches = list((tmp_path / "ck" / "embeddings").glob("*.parquet"))
    assert len(caches) == 1
    cache_mtime = caches[0].stat().st_mtime_ns
    assert main(args) == 0  # the second run
    assert [p.stat().st_mtime_ns for p in checkpoints] == mtimes
    assert caches[0].stat().st_mtime_ns == cache_mtime


def test_app_help_names_the_real_database_option(capsys):
    import pytest

    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "--root" in text and "real Database" in text and "--all-folds" in text


def test_app_annotate_opens_the_session_on_the_evaluated_database(
    trained_copy, tmp_path, monkeypatch
):
    import garnet_viz.commands.annotate as annotate

    root, checkpoints = trained_copy
    opened = {}

    def serve(session, bind, port, grpc_port=0):  # the page itself: test_annotation*.py
        opened.update(session=session, bind=bind, port=port)

    monkeypatch.setattr(annotate, "serve_session", serve)
    args = ["--root", str(root), "--checkpoints", str(checkpoints), "--annotate"]
    assert main([*args, "--results", str(tmp_path / "results"), "--port", "9999"]) == 0
    session = opened["session"]
    assert opened["bind"] == "127.0.0.1" and opened["port"] == 9999
    assert [m.fold for m in session.weight.maps] == [1]  # the folds the app shows (--all-folds)
    assert session.version.number == 1 and (root / "labels" / "v0001.json").is_file()
