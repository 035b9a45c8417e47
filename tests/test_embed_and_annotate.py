"""``garnet-viz embed`` and ``garnet-viz annotate`` run end to end, as a user types them."""

import json
import re
import signal
import sys
import urllib.request

import pandas as pd
from page_config import page_config
from processes import lines_until, port_free, started, stop
from trained_fixture import opened

from garnet_viz.cli import main
from garnet_viz.pipeline.models import load_embeddings
from garnet_viz.viz.sinks import free_port
from garnet_viz.web.server import TOKEN_HEADER


def test_embed_writes_the_point_of_every_frame_of_every_network(trained, tmp_path, capsys):
    root, checkpoints = trained
    out = tmp_path / "points.csv"
    assert main(["embed", str(root), "--checkpoints", str(checkpoints), "--out", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    written = pd.read_csv(out)
    expected = load_embeddings(*opened(root, checkpoints))
    assert len(written) == len(expected) and {"train", "test"} <= set(written.split)
    keys = ["task", "fold", "modality", "sequence", "frame"]
    merged = written.merge(expected, on=keys, suffixes=("", "_expected"))
    assert len(merged) == len(expected)
    assert (merged.x - merged.x_expected).abs().max() < 1e-4


def test_the_annotate_command_serves_the_labels_until_terminated(trained):
    """Started as a background job is (SIGINT ignored), stopped as a service manager
    stops it (SIGTERM): it exits 0, and its page and viewer ports are free again."""
    root, checkpoints = trained
    port, grpc_port = free_port(), free_port()
    argv = [str(root), "--checkpoints", str(checkpoints), "--port", str(port)]
    command = [sys.executable, "-m", "garnet_viz.cli", "annotate", *argv]
    with started([*command, "--grpc-port", str(grpc_port)], ignore_sigint=True) as served:
        lines = lines_until(served, lambda line: line.startswith("annotating"), timeout_s=300)
        link = re.search(r"at (http://127\.0\.0\.1:\d+/)\?token=([\w-]+)", lines[-1])
        assert link, "".join(lines)
        page = urllib.request.urlopen(link.group(0)[3:], timeout=60).read().decode()
        assert page_config(page)["mode"] == "annotate"
        request = urllib.request.Request(
            f"{link.group(1)}api/state", headers={TOKEN_HEADER: link.group(2)}
        )
        state = json.loads(urllib.request.urlopen(request, timeout=60).read())
        assert state["root"] == str(root) and state["task"] == "weight"
        assert {g["garment"] for g in state["garments"]} >= {"jeans_1", "towels_1"}
        assert not port_free(grpc_port)  # its viewer server is up
        assert stop(served, signal.SIGTERM) == 0
    assert port_free(port) and port_free(grpc_port)


def test_a_served_view_stops_on_sigterm_and_frees_its_ports(trained):
    root, checkpoints = trained
    web_port, grpc_port = free_port(), free_port()
    command = [sys.executable, "-m", "garnet_viz.cli", "view", str(root)]
    command += ["--checkpoints", str(checkpoints), "--sequence", "jeans_1_video_01", "--serve"]
    command += ["--web-port", str(web_port), "--grpc-port", str(grpc_port)]
    with started(command, ignore_sigint=True) as served:
        lines_until(served, lambda line: "Ctrl-C to stop" in line, timeout_s=300)
        assert not port_free(web_port)
        assert stop(served, signal.SIGTERM) == 0
    assert port_free(web_port) and port_free(grpc_port)
