"""``garnet-viz embed`` and ``garnet-viz annotate`` run end to end, as a user types them."""

import json
import re
import signal
import subprocess
import sys
import urllib.request

import pandas as pd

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
    expected = load_embeddings(root, checkpoints)
    assert len(written) == len(expected) and {"train", "test"} <= set(written.split)
    keys = ["task", "fold", "modality", "sequence", "frame"]
    merged = written.merge(expected, on=keys, suffixes=("", "_expected"))
    assert len(merged) == len(expected)
    assert (merged.x - merged.x_expected).abs().max() < 1e-4


def test_the_annotate_command_serves_the_labels_until_interrupted(trained):
    root, checkpoints = trained
    port, grpc_port = free_port(), free_port()
    argv = [str(root), "--checkpoints", str(checkpoints), "--port", str(port)]
    command = [sys.executable, "-m", "garnet_viz.cli", "annotate", *argv]
    with subprocess.Popen(
        [*command, "--grpc-port", str(grpc_port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    ) as served:
        try:
            lines = []
            for line in served.stdout:  # until the page's address is printed
                lines.append(line)
                if line.startswith("annotating"):
                    break
            link = re.search(r"at (http://127\.0\.0\.1:\d+/)\?token=([\w-]+)", lines[-1])
            assert link, "".join(lines)
            page = urllib.request.urlopen(link.group(0)[3:], timeout=60).read().decode()
            assert "const MODE" in page
            request = urllib.request.Request(
                f"{link.group(1)}api/state", headers={TOKEN_HEADER: link.group(2)}
            )
            state = json.loads(urllib.request.urlopen(request, timeout=60).read())
            assert state["root"] == str(root) and state["task"] == "weight"
            assert {g["garment"] for g in state["garments"]} >= {"jeans_1", "towels_1"}
        finally:
            served.send_signal(signal.SIGINT)
        assert served.wait(timeout=120) == 0
