"""``bench --quick`` writes a JSON document of the right shape (its times are not checked)."""

import json

import pytest

from garnet_viz.cli import main

FIGURES = {
    "synth_frames_per_s",
    "inference_64_batch_frames_per_s",
    "inference_64_single_frame_ms",
    "inference_256_batch_frames_per_s",
    "inference_256_single_frame_ms",
    "training_cpu_frames_per_s",
    "training_paper_frames_per_s",
    "regions_contours_one_fold_s",
    "decisions_50_videos_s",
    "online_step_us",
    "log_fold_to_rrd_s",
    "relabel_recompute_relog_s",
    "live_latency_64_1core_onnx_ms",
    "live_latency_256_2core_onnx_ms",
    "live_latency_64_1core_torchscript_ms",
    "live_latency_256_2core_torchscript_ms",
    "live_latency_64_1core_onnx_every_100ms_ms",
    "live_latency_256_2core_onnx_every_100ms_ms",
    "serve_idle_cpu_percent",
    "embed_1024_frames_64_fp32_s",
    "embed_1024_frames_64_bf16_s",
    "embed_64_frames_256_fp32_s",
    "embed_64_frames_256_bf16_s",
    "serve_file_idle_cpu_percent",
}


@pytest.mark.slow
def test_bench_quick_writes_every_figure(tmp_path):
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--out", str(out)]) == 0
    document = json.loads(out.read_text())
    assert {"date", "machine", "figures"} <= set(document)
    assert {"cpu", "cores", "torch", "rerun"} <= set(document["machine"])
    names = {f["name"] for f in document["figures"]}
    # the annotation page's figure needs the default database (``python app.py`` makes it)
    assert FIGURES <= names <= FIGURES | {"annotate_click_to_map_s"}
    for f in document["figures"]:
        assert f["min"] <= f["median"] <= f["max"] and f["repeats"] >= 1 and f["unit"]
