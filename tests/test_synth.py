"""The simulator: layout, garments table, determinism, resume, weight physics, bad input."""

import numpy as np
import pandas as pd
import pytest

from garnet_viz.cli import main
from garnet_viz.data.index import index_database
from garnet_viz.data.labels import read_garments_table
from garnet_viz.data.synth.capture import FPS, LIFT_HEIGHT, gripper_height, simulate_capture
from garnet_viz.data.synth.database import (
    SynthConfig,
    is_simulated,
    pending_captures,
    synthesise_database,
)
from garnet_viz.data.synth.garments import make_garments

TINY = SynthConfig(garments_per_shape=2, captures=2, frames=12, size=(32, 24))


@pytest.fixture(scope="module")
def tiny_db(tmp_path_factory):
    return synthesise_database(tmp_path_factory.mktemp("sim"), TINY, workers=1, progress=False)


def test_layout_file_count_and_clean_index(tiny_db):
    assert len(list((tiny_db / "depth").glob("*.png"))) == 5 * 2 * 2 * 12
    assert len(list((tiny_db / "rgb").glob("*.png"))) == 5 * 2 * 2 * 12
    assert (tiny_db / "depth" / "t-shirts_2_video_02_0012.png").is_file()
    index = index_database(tiny_db)
    assert index.problems == []
    assert len(index.sequences) == 20 and set(index.sequences.n_frames) == {12}
    assert set(index.sequences.width) == {32} and set(index.sequences.height) == {24}
    assert is_simulated(tiny_db)


def test_garments_table_has_grams_and_bins_across_shapes(tiny_db):
    table = read_garments_table(tiny_db / "garments.csv")
    assert len(table) == 10
    assert table.grams.gt(0).all()
    assert {"density_gsm", "edge_damping", "thickness_m", "area_m2"} <= set(table.columns)
    full = pd.DataFrame([g.row() for g in make_garments(4)])
    assert full.groupby("shape").grams.nunique().eq(4).all()  # instances differ


def test_default_bins_cut_across_shapes():
    from garnet_viz.data.synth.database import garments_table

    table = garments_table(make_garments(4), "grams")
    shapes_per_bin = table.groupby("weight_bin")["shape"].nunique()
    assert set(shapes_per_bin.index) == {"light", "medium", "heavy"}
    assert shapes_per_bin.min() >= 2  # weight cannot be read off shape
    paper = garments_table(make_garments(4), "paper")
    assert set(paper[paper["shape"] == "towels"].weight_bin) == {"light"}


def test_same_seed_same_bytes_and_resume(tiny_db, tmp_path):
    config = SynthConfig(garments_per_shape=2, captures=1, frames=12, size=(32, 24))
    first = synthesise_database(tmp_path / "a", config, workers=1, progress=False)
    victim = first / "depth" / "jeans_1_video_01_0007.png"
    before = victim.read_bytes()
    victim.unlink()  # as if interrupted in the middle of that capture
    (first / "rgb" / "jeans_1_video_01_0012.png").unlink()
    assert pending_captures(first, config) == 1
    synthesise_database(first, config, workers=1, progress=False)
    assert victim.read_bytes() == before
    assert pending_captures(first, config) == 0
    for name in ("depth/towels_2_video_01_0005.png", "rgb/shirts_1_video_01_0009.png"):
        assert (first / name).read_bytes() == (tiny_db / name).read_bytes()
    assert not list(first.rglob("*.tmp"))


def test_heavier_copy_of_a_garment_falls_faster():
    from dataclasses import replace

    towel = make_garments(4)[12]
    light, heavy = replace(towel, density_gsm=60.0), replace(towel, density_gsm=900.0)
    runs = [simulate_capture(g, np.random.default_rng(3), 60, (32, 24)) for g in (light, heavy)]
    # released at 3.5 s (frame index 35): 0.2-0.4 s later the heavy one is lower
    after = slice(37, 40)
    assert runs[1].mean_z[after].mean() < runs[0].mean_z[after].mean() - 0.05
    assert runs[0].mean_z[30] > 0.3 and runs[1].mean_z[30] > 0.3  # both lifted and hung
    assert np.abs(runs[0].depth - runs[1].depth).max() > 0.05


@pytest.mark.parametrize(
    "args, message",
    [
        (["--frames", "0"], "frames 0"),
        (["--size", "33x24"], "size 33x24"),
        (["--size=-32x24"], "size -32x24"),
        (["--workers", "999"], "workers 999"),
    ],
)
def test_bad_parameters_refused_before_simulating(tmp_path, capsys, args, message):
    assert main(["synth", str(tmp_path / "db"), *args]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "db" / "depth").exists() or not any((tmp_path / "db").rglob("*.png"))


def test_unknown_bins_mode_refused():
    with pytest.raises(ValueError, match="bins 'kilos'"):
        SynthConfig(bins="kilos")


def test_offscreen_backend_prefers_the_users_then_egl_then_osmesa(monkeypatch):
    import ctypes.util

    from garnet_viz.data.synth.gl import offscreen_backend

    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert offscreen_backend() == "osmesa"
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.setattr(ctypes.util, "find_library", lambda name: None)
    assert offscreen_backend() == "osmesa"
    monkeypatch.setattr(ctypes.util, "find_library", lambda name: f"lib{name}.so.1")
    assert offscreen_backend() == "egl"


def test_the_garment_is_held_still_at_the_top_over_the_hanging_frames():
    """Frames 16-35 are the probes' "hanging" window (1.5-3.4 s): the garment must be held
    at the lift height over all of them, lie still on the table before, and fall after."""
    from garnet_viz.data.probes import HANGING

    def phase(frame):  # frame N of a 60-frame capture is at (N-1)/10 s
        return gripper_height((frame - 1) / FPS, 60 / FPS, 0.01)

    assert all(phase(f) == (LIFT_HEIGHT, True) for f in range(HANGING[0], HANGING[1] + 1))
    assert all(phase(f)[0] == 0.01 for f in range(1, 5))  # lying still (grasped at 0.3 s)
    assert 0.01 < phase(10)[0] < LIFT_HEIGHT and phase(10)[1]  # being lifted
    assert not phase(HANGING[1] + 1)[1]  # released


def test_bending_springs_keep_a_hanging_towel_wide():
    from dataclasses import replace

    towel = make_garments(4)[12]
    limp = replace(towel, bending=0.0)

    def width(garment, seed):  # mean silhouette width over its rows, the last 6 frames held
        frames = 36
        held_frames = [
            f
            for f in range(frames)
            if gripper_height(f / FPS, frames / FPS, 0.0) == (LIFT_HEIGHT, True)
        ]
        depth = simulate_capture(garment, np.random.default_rng(seed), frames, (80, 60)).depth
        held = depth[held_frames[-6:]]
        rows = (held > 0).sum(axis=2)
        return rows[rows > 0].mean()

    grasps = (5, 6, 7)  # one grasp can hang either way; three measured 1.2-1.9x, 1.6x in all
    stiff, soft = (sum(width(g, seed) for seed in grasps) for g in (towel, limp))
    assert stiff > 1.3 * soft


def test_a_garment_lying_on_the_table_is_in_the_frame():
    """The early stop decides from frame 20 on, on frames that show the garment lying and
    being lifted: the camera must see the table, not cut its near half off (98% of the
    frames before the lift touched the frame's bottom edge with the camera at 1.0 m)."""
    in_frame = []
    for i, garment in enumerate(make_garments(4)):
        depth = simulate_capture(garment, np.random.default_rng(i), 1, (40, 30)).depth[0]
        assert depth.any(), garment.id  # the garment is visible at all
        edges = np.concatenate([depth[0], depth[-1], depth[:, 0], depth[:, -1]])
        in_frame.append(not edges.any())
    assert np.mean(in_frame) >= 0.7


def test_grasps_land_on_the_front_near_the_garment_centre():
    from garnet_viz.data.synth.capture import grasp_vertex
    from garnet_viz.data.synth.mesh import garment_mesh

    mesh = garment_mesh(make_garments(4)[4])  # a shirt: sleeves far from the centre
    points, front = mesh.points, mesh.front
    distance = np.linalg.norm(points[:, :2] - points[:, :2].mean(0), axis=1)
    rng = np.random.default_rng(0)
    grasped = {grasp_vertex(points, rng, front) for _ in range(300)}
    assert len(grasped) > 10  # random among many vertices
    assert set(grasped) <= set(front)  # never the back layer, under the front
    assert distance[list(grasped)].max() <= np.quantile(distance[front], 0.11)


def test_a_folder_of_another_simulator_version_is_not_resumed(tiny_db, tmp_path):
    import json
    import shutil

    root = shutil.copytree(tiny_db, tmp_path / "db")
    record = json.loads((root / "simulation.json").read_text())
    record["parameters"]["simulator"] = 1
    (root / "simulation.json").write_text(json.dumps(record))
    with pytest.raises(ValueError, match="other parameters"):
        synthesise_database(root, TINY, workers=1, progress=False)


def test_the_database_records_its_mujoco_and_gl_and_index_and_evaluate_name_another(
    tiny_db, tmp_path, trained_copy, capsys
):
    import json
    import shutil

    from garnet_viz.cli import main
    from garnet_viz.data.synth.gl import running_simulator

    record = json.loads((tiny_db / "simulation.json").read_text())
    assert record["made_with"] == running_simulator()
    assert main(["index", str(tiny_db)]) == 0
    assert "note:" not in capsys.readouterr().out  # made here: nothing to say

    root = shutil.copytree(tiny_db, tmp_path / "sim")
    record["made_with"] = {"mujoco": "3.2.7", "gl": "osmesa"}
    (root / "simulation.json").write_text(json.dumps(record))
    assert main(["index", str(root)]) == 0
    assert "made with MuJoCo 3.2.7 with osmesa" in capsys.readouterr().out
    synthesise_database(root, TINY, workers=1, progress=True)  # resumed: the record is kept
    assert "resumed with" in capsys.readouterr().out
    kept = json.loads((root / "simulation.json").read_text())
    assert kept["made_with"] == record["made_with"]
    assert kept["resumed_with"] == [running_simulator()]

    trained_root, checkpoints = trained_copy
    (trained_root / "simulation.json").write_text(json.dumps(record))
    out = tmp_path / "results"
    evaluate = ["evaluate", str(trained_root), "--checkpoints", str(checkpoints), "--out", str(out)]
    assert main(evaluate) == 0
    assert "note: " in capsys.readouterr().out
    meta = json.loads((out / "evaluation.json").read_text())["meta"]
    assert "MuJoCo 3.2.7 with osmesa" in meta["simulator_mismatch"]
