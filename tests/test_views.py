"""The Rerun views, read back from the .rrd they write."""

import argparse
import time
from pathlib import Path

import numpy as np
import pytest
from processes import lines_until, started
from rrd_table import read_rrd, values

from garnet_viz.cli import main


def test_sequence_view_logs_frames_maps_decisions_and_votes(trained, tmp_path):
    root, checkpoints = trained
    out = tmp_path / "seq.rrd"
    assert (
        main(
            [
                "view",
                str(root),
                "--checkpoints",
                str(checkpoints),
                "--sequence",
                "towels_2_video_02",
                "--save",
                str(out),
            ]
        )
        == 0
    )
    table = read_rrd(out)
    assert table.frame.tolist() == list(range(1, 25))
    assert len(table["/camera/depth:DepthImage:buffer"].dropna()) == 24
    assert len(table["/camera/rgb:EncodedImage:blob"].dropna()) == 24
    # fold 2 trains on the *_1 garments: jeans_1 heavy, towels_1 and t-shirts_1 light
    for task, classes in (("shape", {0, 3, 4}), ("weight", {0, 2})):
        train_ids = set(np.concatenate(values(table, f"/{task}/map/train:Points2D:class_ids")))
        assert train_ids == classes
        contours = [
            c
            for c in table.columns
            if c.startswith(f"/{task}/map/regions/") and c.endswith(":strips")
        ]
        assert len(contours) == len(classes)
        dps = values(table, f"/{task}/map/sequence/decision_point:Points2D:positions")
        points = values(table, f"/{task}/map/sequence/points:Points2D:positions")
        assert len(dps) == 24 and len(points) == 24
        running_mean = np.concatenate(points).mean(axis=0)
        assert np.allclose(dps[-1][0], running_mean, atol=1e-5)
        shares = [
            c
            for c in table.columns
            if c.startswith(f"/{task}/votes/") and c.endswith(":Scalars:scalars")
        ]
        assert len(shares) >= len(classes) + 1  # every class and the 80% line
    text = " ".join(str(v) for v in table["/info/sequence:TextDocument:text"].dropna())
    assert (
        "towels_2_video_02" in text
        and "**Data: real (not simulated)**" in text
        and "weight bin heavy" in text
    )


def test_fold_grid_logs_each_fold_on_one_recording(trained, tmp_path):
    root, checkpoints = trained
    out = tmp_path / "folds.rrd"
    assert (
        main(
            [
                "folds",
                str(root),
                "--checkpoints",
                str(checkpoints),
                "--task",
                "shape",
                "--save",
                str(out),
            ]
        )
        == 0
    )
    table = read_rrd(out)
    for k in (1, 2):
        positions = values(table, f"/fold{k}/shape/map/test_decision_points:Points2D:positions")
        assert len(positions) == 24
        assert positions[0].shape == (3 * 3, 2)  # 3 test garments x 3 videos
        assert any(c.startswith(f"/fold{k}/shape/map/regions/") for c in table.columns)
        curves = [
            c
            for c in table.columns
            if c.startswith(f"/fold{k}/shape/correct/") and c.endswith(":scalars")
        ]
        assert len(curves) == 3


def test_serve_binds_loopback_by_default():
    from garnet_viz.commands.args import add_output_args, sink_from_args
    from garnet_viz.viz.sinks import viewer_url

    parser = argparse.ArgumentParser()
    add_output_args(parser)
    sink = sink_from_args(parser.parse_args(["--serve"]))
    assert (sink.mode, sink.bind) == ("serve", "127.0.0.1")
    assert viewer_url(sink.bind, 9090, 9876).startswith("http://127.0.0.1:9090/")


def test_serve_beyond_loopback_is_one_port_with_a_token_and_rerun_s_server_on_loopback():
    import urllib.error
    import urllib.request

    import httpx
    from test_server import listening

    from garnet_viz.viz.sinks import Sink, free_port, served_url, serving_line, start_server
    from garnet_viz.web.proxy import READ_MESSAGES

    sink = Sink("serve", bind="0.0.0.0", web_port=free_port(), grpc_port=free_port())
    server = start_server(sink)
    try:
        assert listening(sink.grpc_port) == ["0100007F"]  # Rerun's: this machine alone
        assert listening(sink.web_port) == ["00000000"]  # the page: every address
        page = f"http://127.0.0.1:{sink.web_port}"
        assert serving_line(server) == f"serving the viewer at {page}/?token={server.link[-32:]}"
        with pytest.raises(urllib.error.HTTPError, match="403"):
            urllib.request.urlopen(f"{page}/", timeout=30)
        with urllib.request.urlopen(server.link, timeout=30) as answer:
            assert b"/widget.js" in answer.read()
            cookie = answer.headers["Set-Cookie"].split(";")[0]
        grpc_web = {"Content-Type": "application/grpc-web+proto"}
        empty = b"\0\0\0\0\0"
        assert httpx.post(page + READ_MESSAGES, content=empty, headers=grpc_web).status_code == 403
        with httpx.stream(
            "POST",
            page + READ_MESSAGES,
            content=empty,
            headers={**grpc_web, "Cookie": cookie, "Origin": page},
        ) as stream:
            assert stream.status_code == 200
    finally:
        server.terminate()
        server.wait(10)
    assert served_url(sink) == f"rerun+http://127.0.0.1:{sink.grpc_port}/proxy"


def test_evaluate_records_the_stop_rule_and_grid_and_decides_at_the_last_frame(
    trained, tmp_path, capsys
):
    import json

    root, checkpoints = trained
    out = tmp_path / "results"
    command = ["evaluate", str(root), "--checkpoints", str(checkpoints), "--mode", "paper"]
    assert (
        main([*command, "--stop-rule", "final", "--paper-grid", "authors", "--out", str(out)]) == 0
    )
    report = json.loads((out / "evaluation.json").read_text())
    meta = report["meta"]
    assert (meta["mode"], meta["stop_rule"], meta["grid"]) == ("paper", "final", "authors")
    assert isinstance(meta["warnings"], list)
    stops = {(r["stop_frame"], r["n_frames"]) for r in report["per_video"]}
    assert all(stop in (None, n) for stop, n in stops)  # decided at the last frame or not at all
    assert "stop rule final" in capsys.readouterr().out
    assert main([*command, "--paper-grid", "authors", "--mode", "exact"]) == 2  # refused
    assert "paper-mode" in capsys.readouterr().err


def test_view_all_saves_every_test_sequence_as_a_named_recording(trained, tmp_path):
    from rrd_table import recording_names

    from garnet_viz.pipeline.database import open_database

    root, checkpoints = trained
    out = tmp_path / "all.rrd"
    assert (
        main(["view", str(root), "--checkpoints", str(checkpoints), "--all", "--save", str(out)])
        == 0
    )
    db = open_database(root)
    tested = {
        s for s, row in db.index.sequences.iterrows() if row.garment_id.endswith(("_1", "_2"))
    }
    names = recording_names(out)
    assert sorted(names) == sorted({"garnet_viz"} | tested)
    one = read_rrd(out, "towels_2_video_02")  # tested by fold 2, on fold 2's maps
    assert "/weight/map/regions/heavy:LineStrips2D:strips" in one.columns


def _touch(folder, item):
    (folder / f"{item}.done").write_text(str(item))


def test_workers_do_every_item_once(tmp_path):
    from functools import partial

    from garnet_viz.viz.view import in_workers

    in_workers(list(range(7)), partial(_touch, tmp_path), workers=2)
    assert sorted(int(p.stem) for p in tmp_path.glob("*.done")) == list(range(7))


def _fail_on_three(item):
    if item == 3:
        raise ValueError("item 3 is bad")


def test_a_failing_worker_is_reported():
    import pytest

    from garnet_viz.viz.view import in_workers

    with pytest.raises(RuntimeError, match="1 of 2 worker processes failed"):
        in_workers(list(range(6)), _fail_on_three, workers=2)


def test_a_viewer_server_does_not_outlive_a_killed_app():
    import os
    import sys

    import pytest

    if sys.platform != "linux":
        pytest.skip("the parent-death signal is Linux's")
    code = (
        "from garnet_viz.viz.sinks import free_port, start_grpc_server\n"
        "server = start_grpc_server('127.0.0.1', free_port())\n"
        "print(server.pid, flush=True)\n"
        "import time; time.sleep(60)\n"
    )
    with started([sys.executable, "-c", code]) as app:
        server = int(lines_until(app, str.strip, timeout_s=120)[-1])
        app.kill()  # no handler runs: only the kernel can stop the server now
        app.wait(timeout=30)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            stat = Path(f"/proc/{server}/stat").read_text()
            state = stat.rsplit(")", 1)[1].split()[0]
        except FileNotFoundError:
            return
        if state in ("Z", "X"):
            return
        time.sleep(0.1)
    os.kill(server, 9)
    raise AssertionError("the viewer server outlived the app that started it")


def test_a_port_in_use_is_named_with_its_option_before_any_server_starts():
    import socket

    from garnet_viz.viz.sinks import Sink, check_ports_free, start_server

    with socket.socket() as held:
        held.bind(("127.0.0.1", 0))
        held.listen()
        port = held.getsockname()[1]
        with pytest.raises(ValueError, match=f"port {port} on 127.0.0.1 is in use.*--web-port"):
            start_server(Sink("serve", web_port=port, grpc_port=0))
        with pytest.raises(ValueError, match="--port"):
            check_ports_free("127.0.0.1", {"--port": port})
    check_ports_free("127.0.0.1", {"--port": port, "--grpc-port": 0})  # free again
