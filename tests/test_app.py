"""app.py end to end on a tiny database: evaluate, log the views, reuse on a second run."""

import json

from rrd_table import read_rrd, recording_names

from garnet_viz.commands.app import main
from garnet_viz.pipeline.page_state import page_json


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
    kept = [line for line in out.splitlines() if "is kept, trained with another cpu recipe" in line]
    assert len(kept) == 2 and all("input_size 32 -> 64" in line for line in kept)  # tiny ones
    assert "accuracy shape" in out and "paper depth DP" in out
    assert "held_out_triplet_accuracy" in out  # each network's cost and generalisation
    import pandas as pd

    training = pd.read_csv(tmp_path / "results" / "training.csv")
    assert sorted(training.task) == ["shape", "weight"] and set(training.fold) == {1}
    for column in ("train", "val", "held_out"):
        assert training[f"{column}_triplet_accuracy"].between(0, 1).all()
    assert (training.train_seconds > 0).all()
    assert training.set_index("task").epochs.to_dict() == {"shape": 2, "weight": 1}  # shared
    from garnet_viz.analysis.label_quality import shape_only_triplet_accuracy
    from garnet_viz.pipeline.database import open_database

    alone = shape_only_triplet_accuracy(
        open_database(root).labels.weight, ("light", "medium", "heavy")
    )
    rows = training.set_index("task").shape_alone_triplet_accuracy
    assert rows["weight"] == round(alone[1], 3) and pd.isna(rows["shape"])  # weight's reference
    maps = training.set_index("task")["map"]  # the cpu config shares the shape map
    assert maps["weight"] == "the shape map" and maps["shape"] == "its own network"
    report = json.loads((tmp_path / "results" / "evaluation.json").read_text())
    names = recording_names(tmp_path / "app.rrd")
    sequences = {r["sequence"] for r in report["per_video"] if r["fold"] == 1}
    assert sorted(names) == sorted({"garnet_viz"} | sequences)  # the overview, every sequence
    one = read_rrd(tmp_path / "app.rrd", sorted(sequences)[0])
    assert len(one["/camera/rgb:EncodedImage:blob"].dropna()) == 24  # the stored PNGs
    overview = read_rrd(tmp_path / "app.rrd", "garnet_viz")
    index = " ".join(map(str, overview["/info/videos:TextDocument:text"].dropna()))
    assert all(s in index for s in sequences) and "wrong predictions first" in index
    texts = " ".join(
        str(v)
        for c in overview.columns
        if c.endswith(":TextDocument:text")
        for v in overview[c].dropna()
    )
    assert "The weight map of each fold is the shape map of that fold" in texts  # said in the view
    assert report["meta"]["simulated"] is False and report["meta"]["mode"] == "exact"
    assert {r["task"] for r in report["per_video"]} == {"shape", "weight"}
    caches = list((tmp_path / "ck" / "embeddings").glob("*.parquet"))
    assert len(caches) == 4  # one per network in the folder (2 tasks x 2 folds)
    cache_mtimes = [c.stat().st_mtime_ns for c in caches]
    assert main(args) == 0  # the second run
    assert [p.stat().st_mtime_ns for p in checkpoints] == mtimes
    assert [c.stat().st_mtime_ns for c in caches] == cache_mtimes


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

    def serve(session, bind, port, grpc_port=0, **options):  # the page itself: test_annotation*.py
        opened.update(session=session, bind=bind, port=port)

    monkeypatch.setattr(annotate, "serve_session", serve)
    args = ["--root", str(root), "--checkpoints", str(checkpoints), "--annotate"]
    assert main([*args, "--results", str(tmp_path / "results"), "--port", "9999"]) == 0
    session = opened["session"]
    assert opened["bind"] == "127.0.0.1" and opened["port"] == 9999
    assert [m.fold for m in session.weight.maps] == [1]  # the folds the app shows (--all-folds)
    assert session.version.number == 1 and (root / "labels" / "v0001.json").is_file()


def test_app_shows_the_shape_views_while_the_weight_network_trains(
    trained_copy, tmp_path, monkeypatch
):
    """A fresh clone waits for one network, not two: the shape views go to the viewer
    first, the weight network trains, then the views are sent again with weight."""
    from trained_fixture import tiny_config

    import garnet_viz.pipeline.models as models
    from garnet_viz.viz.sinks import free_port, start_grpc_server
    from garnet_viz.viz.view import ViewerSession

    root, checkpoints = trained_copy
    (weight,) = checkpoints.glob("weight_fold1_*.pt")
    weight.unlink()
    events = []
    train = models.train
    send = ViewerSession.send

    def train_and_note(index, labels, request, *args, **kwargs):
        events.append(("train", request.task))
        return train(index, labels, request, progress=False)

    def send_and_note(self, recordings):
        events.append(("send", [v.name for v in recordings[0].views]))
        return send(self, recordings)

    monkeypatch.setattr(models, "get_config", lambda name, epochs=None: tiny_config())
    monkeypatch.setattr(models, "train", train_and_note)
    monkeypatch.setattr(ViewerSession, "send", send_and_note)
    port = free_port()
    server = start_grpc_server("127.0.0.1", port)  # a real viewer's server takes both sends
    try:
        args = ["--root", str(root), "--checkpoints", str(checkpoints)]
        args += ["--results", str(tmp_path / "results")]
        assert main([*args, "--connect", f"rerun+http://127.0.0.1:{port}/proxy"]) == 0
    finally:
        server.terminate()
    assert events == [
        ("send", ["videos", "shape: folds"]),
        ("train", "weight"),
        ("send", ["videos", "shape: folds", "weight: folds"]),
    ]
    assert weight.is_file()


def test_views_sent_again_name_the_pending_task_and_log_only_the_new_one(trained, tmp_path):
    from rrd_table import read_rrd
    from trained_fixture import opened

    from garnet_viz.analysis.rules import DecisionRules
    from garnet_viz.pipeline.evaluation import run_evaluation
    from garnet_viz.pipeline.views import inspection_recordings
    from garnet_viz.viz.sinks import Sink
    from garnet_viz.viz.view import deliver_recordings

    root, checkpoints = trained
    db, networks = opened(root, checkpoints)
    result = run_evaluation(db, networks, DecisionRules(), tasks=["shape"])
    assert set(result.embeddings.task) == {"shape"}
    first = inspection_recordings(
        result.db, result.embeddings, result.per_video, rules=result.rules, pending=["weight"]
    )
    full = run_evaluation(*opened(root, checkpoints), DecisionRules())
    again = inspection_recordings(
        full.db, full.embeddings, full.per_video, rules=full.rules, only=["weight"]
    )
    for name, recordings in (("first", first), ("again", again)):
        deliver_recordings(recordings[:2], Sink("save", tmp_path / f"{name}.rrd"))
    index = " ".join(
        read_rrd(tmp_path / "first.rrd", "garnet_viz")["/info/videos:TextDocument:text"]
        .dropna()
        .map(str)
    )
    assert "weight: the network is training" in index
    sequence = first[1].name
    shown = read_rrd(tmp_path / "first.rrd", sequence)
    completed = read_rrd(tmp_path / "again.rrd", sequence)
    assert any(c.startswith("/camera/") for c in shown.columns)
    assert not any(c.startswith(("/camera/", "/shape/")) for c in completed.columns)
    assert any(c.startswith("/weight/") for c in completed.columns)
    assert "/shape/map/regions/jeans:LineStrips2D:strips" in shown.columns
    assert not any(c.startswith("/weight/") for c in shown.columns)
    overview = read_rrd(tmp_path / "again.rrd", "garnet_viz").columns
    assert any("weight" in c for c in overview) and not any("shape" in c for c in overview)


def test_app_without_a_display_opens_the_workbench_on_every_fold_with_networks(
    trained_copy, tmp_path, monkeypatch
):
    import garnet_viz.commands.annotate as annotate
    from garnet_viz.viz import sinks

    root, checkpoints = trained_copy
    opened = {}

    # the page itself: test_workbench*.py
    def serve(session, bind, port, grpc_port=0, workbench=None, **options):
        opened.update(session=session, workbench=workbench, bind=bind, port=port)

    monkeypatch.setattr(annotate, "serve_session", serve)
    monkeypatch.setattr(sinks, "has_display", lambda: False)
    args = ["--root", str(root), "--checkpoints", str(checkpoints), "--port", "9998"]
    assert main([*args, "--results", str(tmp_path / "results")]) == 0
    assert opened["bind"] == "127.0.0.1" and opened["port"] == 9998
    assert opened["workbench"] is not None
    assert [m.fold for m in opened["session"].weight.maps] == [1, 2]  # not only fold 1
    folds = {row["fold"] for row in page_json(opened["workbench"].videos())}
    assert folds == {1, 2}


class CountedReads(dict):
    """The checkpoint-metadata memo, counting the files read into it (by path)."""

    def __init__(self) -> None:
        super().__init__()
        self.reads: dict[str, int] = {}

    def __setitem__(self, key, value) -> None:
        self.reads[key[0]] = self.reads.get(key[0], 0) + 1
        super().__setitem__(key, value)


def test_one_app_run_indexes_the_database_once_and_reads_each_network_once(
    trained_copy, tmp_path, monkeypatch
):
    """Below the command, nothing opens the database or the checkpoint folder again, and
    no map is made twice: the workbench and its session take what the evaluation read
    and made."""
    import garnet_viz.analysis.evaluation as evaluation
    import garnet_viz.commands.annotate as annotate
    import garnet_viz.model.checkpoints as checkpoint_files
    import garnet_viz.pipeline.annotation_maps as annotation_maps
    import garnet_viz.pipeline.database as database
    import garnet_viz.pipeline.models as models
    from garnet_viz.viz import sinks

    root, checkpoints = trained_copy
    calls = {"index": 0, "listing": 0, "points": 0, "maps": 0}

    def counted(name, function):
        def wrapper(*args, **kwargs):
            calls[name] += 1
            return function(*args, **kwargs)

        return wrapper

    memo = CountedReads()
    monkeypatch.setattr(checkpoint_files, "_META_MEMO", memo)
    monkeypatch.setattr(database, "index_database", counted("index", database.index_database))
    monkeypatch.setattr(models, "checkpoint_paths", counted("listing", models.checkpoint_paths))
    monkeypatch.setattr(models, "embed_database", counted("points", models.embed_database))
    made = counted("maps", evaluation.fold_map)  # the evaluation's, and the session's own
    monkeypatch.setattr(evaluation, "fold_map", made)
    monkeypatch.setattr(annotation_maps, "fold_map", made)
    opened = {}

    def serve(session, bind, port, grpc_port=0, workbench=None, **options):  # the page: not here
        opened.update(workbench=workbench)

    monkeypatch.setattr(annotate, "serve_session", serve)
    monkeypatch.setattr(sinks, "has_display", lambda: False)
    args = ["--root", str(root), "--checkpoints", str(checkpoints), "--port", "9997"]
    assert main([*args, "--results", str(tmp_path / "results")]) == 0
    assert opened["workbench"] is not None  # the whole path ran: evaluation, session, workbench
    session = opened["workbench"].session
    shown = len(session.weight.maps) + len(session.shape.maps)  # each map made once
    assert calls == {"index": 1, "listing": 1, "points": 1, "maps": shown} and shown == 4
    networks = sorted(str(p.resolve()) for p in checkpoints.glob("*.pt"))
    assert sorted(memo.reads) == networks and set(memo.reads.values()) == {1}
