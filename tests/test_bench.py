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
    "embed_256_frames_64_fp32_s",
    "embed_256_frames_64_bf16_s",
    "embed_16_frames_256_fp32_s",
    "embed_16_frames_256_bf16_s",
    "serve_file_idle_cpu_percent",
    "bag_import_frames_per_s_ros1",
    "bag_import_frames_per_s_mcap_zstd",
    "live_bag_latency_64_1core_onnx_every_100ms_ms",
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


def test_the_bench_reports_the_training_seconds_the_default_networks_recorded(
    trained, tmp_path, monkeypatch
):
    import shutil

    from garnet_viz.bench.app import recorded_training_check
    from garnet_viz.model.checkpoints import read_checkpoint_meta

    _, checkpoints = trained
    monkeypatch.chdir(tmp_path)
    assert recorded_training_check() is None  # no default database, no networks yet
    (tmp_path / "datasets" / "garnet-sim").mkdir(parents=True)
    (tmp_path / "datasets" / "garnet-sim" / "simulation.json").write_text("{}")
    shutil.copytree(checkpoints, tmp_path / "checkpoints")
    found = recorded_training_check()
    recorded = {
        p.name: read_checkpoint_meta(p).train_seconds
        for p in sorted((tmp_path / "checkpoints").glob("*_cpu_depth.pt"))
    }
    assert found["networks"] == 4 and found["train_seconds"] == recorded
    assert found["total_s"] == pytest.approx(sum(recorded.values())) and found["total_s"] > 0
    assert not found["within_target"]  # four networks are not the eight the target is for
