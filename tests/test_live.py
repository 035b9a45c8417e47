"""Live perception: replay equals the offline decisions; watch picks up finished files."""

import shutil
import threading
import time

import numpy as np
import pytest
import torch
from rrd_table import read_rrd

from garnet_viz.analysis.decisions import decide_video
from garnet_viz.analysis.evaluation import DecisionRules
from garnet_viz.cli import main
from garnet_viz.model.checkpoints import load_checkpoint, save_checkpoint
from garnet_viz.pipeline.database import open_database
from garnet_viz.pipeline.evaluation import view_maps
from garnet_viz.pipeline.live import (
    build_perceiver,
    frames_in_folder,
    frames_of_sequence,
    live_agreement,
    run_live,
)
from garnet_viz.pipeline.models import load_embeddings, open_networks

SEQUENCE = "towels_1_video_02"  # tested in fold 1


@pytest.mark.parametrize(
    ("runtime", "rules"),
    [
        ("onnx", DecisionRules()),
        ("torchscript", DecisionRules()),
        ("onnx", DecisionRules(min_frame=3, threshold=0.5)),  # the user's rules reach live
        ("onnx", DecisionRules(mode="paper", stop_rule="final")),
    ],
)
def test_replay_gives_the_offline_decisions(trained, runtime, rules):
    root, checkpoints = trained
    db = open_database(root)
    networks = open_networks(db, checkpoints)
    maps = view_maps(
        db, load_embeddings(db, networks), ["shape", "weight"], 1, "depth", rules=rules
    )
    perceiver = build_perceiver(
        db, networks, ["shape", "weight"], 1, "depth", rules=rules, runtime=runtime
    )
    votes = {"shape": [], "weight": []}
    for path in frames_of_sequence(db.index.frame_paths(SEQUENCE), rate=0):
        for task, step in perceiver.step(path).items():
            votes[task].append(step.vote)
            assert step.latency_ms > 0
    for task, fold in maps.items():
        points = fold.test_points(SEQUENCE)
        offline = decide_video(fold.regions, points, rules)
        assert votes[task] == offline.votes.tolist()
        decider = perceiver.tasks[task].decider
        assert (decider.prediction, decider.stop_frame) == (offline.prediction, offline.stop_frame)


def test_a_second_live_start_reuses_the_onnx_export_and_a_new_checkpoint_does_not(
    trained_copy, monkeypatch
):
    import garnet_viz.model.inference as inference

    root, checkpoints = trained_copy
    db = open_database(root)
    first = build_perceiver(
        db, open_networks(db, checkpoints), ["shape"], 1, "depth", rules=DecisionRules()
    )
    assert len(list((checkpoints / "onnx").glob("shape_fold1_*.onnx"))) == 1
    frame = db.index.frame_paths(SEQUENCE)[0]
    point = first.step(frame)["shape"].point

    def no_export(model):
        raise AssertionError("exported again")

    monkeypatch.setattr(inference, "export_onnx", no_export)
    again = build_perceiver(
        db, open_networks(db, checkpoints), ["shape"], 1, "depth", rules=DecisionRules()
    )
    assert np.array_equal(again.step(frame)["shape"].point, point)
    monkeypatch.undo()
    # another network under the same name is exported anew, not served the old graph
    checkpoint = checkpoints / "shape_fold1_cpu_depth.pt"
    model, meta = load_checkpoint(checkpoint)
    with torch.no_grad():
        for parameter in model.parameters():
            parameter.mul_(1.5)
    save_checkpoint(checkpoint, model, meta)
    other = build_perceiver(
        db, open_networks(db, checkpoints), ["shape"], 1, "depth", rules=DecisionRules()
    )
    assert len(list((checkpoints / "onnx").glob("shape_fold1_*.onnx"))) == 2
    assert not np.allclose(other.step(frame)["shape"].point, point)


def test_live_agreement_replays_every_test_video(trained):
    root, checkpoints = trained
    db = open_database(root)
    agreement = live_agreement(
        db, open_networks(db, checkpoints), DecisionRules(), "onnx", folds=(1,)
    )
    assert set(agreement) == {"shape", "weight"}
    for found in agreement.values():
        assert found.videos == 3 * 3  # three test garments, three videos each
        assert found.same_decisions == found.videos and not found.differing
        assert found.max_point_difference < 1e-4


def test_watch_picks_up_finished_files_and_skips_bad_ones(trained, tmp_path):
    root, checkpoints = trained
    db = open_database(root)
    networks = open_networks(db, checkpoints)
    source = db.index.frame_paths(SEQUENCE)
    watched = tmp_path / "incoming"
    watched.mkdir()
    (watched / ".frame_0099.png.tmp").write_bytes(b"half a png")  # still being written

    def camera():
        for i, path in enumerate(source[:6]):
            time.sleep(0.05)
            tmp = watched / f".frame_{i:04d}.png.tmp"
            shutil.copy(path, tmp)
            tmp.rename(watched / f"frame_{i:04d}.png")
        (watched / "frame_0006.png").write_bytes(b"not a png at all")

    writer = threading.Thread(target=camera)
    perceiver = build_perceiver(db, networks, ["shape"], 1, "depth", rules=DecisionRules())
    reports = []
    started = time.perf_counter()
    writer.start()
    run_live(
        perceiver,
        frames_in_folder(watched, timeout_s=1.0),
        keep_observing=True,
        report=reports.append,
    )
    writer.join()
    assert perceiver.frame == 6  # every finished frame, none of the others
    assert any("frame_0006.png" in r and "skipped" in r for r in reports)
    assert time.perf_counter() - started < 10  # stopped by itself after the quiet second


def test_watch_missing_folder_is_a_clear_error(trained, tmp_path, capsys):
    root, checkpoints = trained
    assert (
        main(
            [
                "live",
                str(root),
                "--checkpoints",
                str(checkpoints),
                "--watch",
                str(tmp_path / "nowhere"),
            ]
        )
        == 2
    )
    assert "no such folder" in capsys.readouterr().err


def test_live_command_replays_and_logs(trained, tmp_path, capsys):
    root, checkpoints = trained
    out = tmp_path / "live.rrd"
    assert (
        main(
            [
                "live",
                str(root),
                "--checkpoints",
                str(checkpoints),
                "--sequence",
                SEQUENCE,
                "--rate",
                "0",
                "--keep-observing",
                "--save",
                str(out),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "shape:" in text and "weight:" in text
    assert "latency, frame read to vote: shape: median" in text and "p99" in text
    table = read_rrd(out)
    assert len(table["/shape/latency_ms:Scalars:scalars"].dropna()) == 24
    dps = table["/shape/map/live/decision_point:Points2D:positions"].dropna()
    assert len(dps) == 24 and np.isfinite(np.asarray(dps.iloc[-1][0])).all()


def test_a_served_live_run_streams_through_one_port_and_stops_on_sigterm(trained):
    """``live --serve``: Rerun's server on 127.0.0.1 takes the frames as they are decided,
    the page's one port forwards them to a client with the link's token, and SIGTERM (the
    run started with SIGINT ignored, as a background job is) stops both, ports freed."""
    import re
    import signal
    import sys

    import httpx
    from processes import lines_until, port_free, started, stop
    from test_viewer_proxy import EMPTY_FRAME, GRPC_WEB, read_frames

    from garnet_viz.viz.sinks import free_port
    from garnet_viz.web.proxy import READ_MESSAGES
    from garnet_viz.web.server import TOKEN_HEADER

    root, checkpoints = trained
    web_port, grpc_port = free_port(), free_port()
    command = [sys.executable, "-m", "garnet_viz.cli", "live", str(root)]
    command += ["--checkpoints", str(checkpoints), "--sequence", "jeans_1_video_01"]
    command += ["--rate", "0", "--serve", "--web-port", str(web_port)]
    with started([*command, "--grpc-port", str(grpc_port)], ignore_sigint=True) as served:
        lines = lines_until(served, lambda line: "Ctrl-C to stop" in line, timeout_s=300)
        assert any(line.startswith("latency, frame read to vote") for line in lines), lines
        token = re.search(r"\?token=([\w-]+)", lines[-1]).group(1)
        headers = {**GRPC_WEB, TOKEN_HEADER: token}
        url = f"http://127.0.0.1:{web_port}{READ_MESSAGES}"
        with httpx.stream("POST", url, content=EMPTY_FRAME, headers=headers, timeout=60) as got:
            assert got.status_code == 200
            assert sum(map(len, read_frames(got, size=10_000))) >= 10_000  # the run's data
        assert stop(served, signal.SIGTERM) == 0
    assert port_free(web_port) and port_free(grpc_port)
