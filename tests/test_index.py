"""The database index: exact sequences, and each planted fault reported by file name."""

import json

import cv2
import numpy as np
import pytest
from fake_database import make_fake_database

from garnet_viz.cli import main
from garnet_viz.data.frames import (
    garment_window,
    load_frame,
    load_frames,
    load_frames_parallel,
    network_frame,
)
from garnet_viz.data.index import index_database
from garnet_viz.data.layout import parse_frame_name
from garnet_viz.data.problems import DatabaseError


def kinds(index):
    return {(p.kind, p.path) for p in index.problems}


def test_clean_database_has_its_sequences_and_no_problem(tmp_path):
    make_fake_database(tmp_path, shapes=("jeans", "t-shirts"), garments=2, videos=3, frames=4)
    index = index_database(tmp_path)
    assert index.problems == []
    assert len(index.sequences) == 2 * 2 * 3
    assert "t-shirts_2_video_03" in index.sequences.index
    assert set(index.sequences.n_frames) == {4}
    assert set(index.sequences.modalities) == {"depth,rgb"}
    assert list(index.garments.index) == ["jeans_1", "jeans_2", "t-shirts_1", "t-shirts_2"]


def test_a_second_index_reads_only_the_headers_of_frames_that_changed(tmp_path, monkeypatch):
    import garnet_viz.data.index as index_module

    make_fake_database(tmp_path, shapes=("jeans",), garments=1, videos=2, frames=3)
    first = index_database(tmp_path)
    read = []
    real = index_module.read_png_header
    monkeypatch.setattr(index_module, "read_png_header", lambda p: read.append(p.name) or real(p))
    assert index_database(tmp_path).sequences.equals(first.sequences) and read == []
    changed = tmp_path / "depth" / "jeans_1_video_02_0002.png"
    cv2.imwrite(str(changed), np.zeros((8, 12), np.uint8))  # another size: a new file version
    again = index_database(tmp_path)
    assert read == [changed.name]
    assert ("size-mismatch", "depth/jeans_1_video_02_0002.png") in kinds(again)
    (tmp_path / ".garnet_viz" / "frame_headers.csv").write_text("not,a\ncache")
    assert index_database(tmp_path).sequences.equals(again.sequences)  # rebuilt, not trusted


def test_planted_faults_are_each_reported_by_name(tmp_path):
    make_fake_database(tmp_path, shapes=("shirts", "towels"), garments=2, videos=2, frames=5)
    depth = tmp_path / "depth"
    (depth / "shirts_1_video_02_0003.png").unlink()  # missing frame
    truncated = depth / "towels_2_video_01_0002.png"
    truncated.write_bytes(truncated.read_bytes()[:40])  # truncated PNG
    (depth / "robot_laundry_heavy_0001.png").write_bytes(
        (depth / "towels_1_video_01_0001.png").read_bytes()
    )
    (depth / "holiday photo.png").write_bytes(b"not a png")
    for f in depth.glob("towels_1_video_02_*.png"):  # rgb-only sequence
        f.unlink()
    index = index_database(tmp_path)
    found = kinds(index)
    assert ("missing-frame", "depth/shirts_1_video_02_0003.png") in found
    assert ("unreadable", "depth/towels_2_video_01_0002.png") in found
    assert ("bad-name", "depth/holiday photo.png") in found
    assert ("rgb-only", "rgb/towels_1_video_02_*.png") in found
    assert index.extras == ["depth/robot_laundry_heavy_0001.png"]
    assert not any("robot_laundry" in p.path for p in index.problems)
    assert len(index.sequences) == 8  # the rgb-only sequence is still a sequence


def test_sixteen_bit_depth_and_size_mismatch(tmp_path):
    make_fake_database(tmp_path, shapes=("jeans",), garments=2, videos=1, frames=3, bits=16)
    other = make_fake_database(
        tmp_path / "x", shapes=("jeans",), garments=1, videos=1, frames=1, size=(40, 30), bits=16
    )
    odd = tmp_path / "depth" / "jeans_1_video_01_0002.png"
    odd.write_bytes((other / "depth" / "jeans_1_video_01_0001.png").read_bytes())
    index = index_database(tmp_path)
    assert index.frames[index.frames.modality == "depth"].bit_depth.eq(16).all()
    mismatch = [p for p in index.problems if p.kind == "size-mismatch"]
    assert [p.path for p in mismatch] == ["depth/jeans_1_video_01_0002.png"]
    assert "40x30" in mismatch[0].detail
    frame = load_frame(tmp_path / "depth" / "jeans_1_video_01_0001.png")
    assert frame.dtype == np.uint8 and frame.max() == 255 and frame.min() == 0


def test_explore_csv_rows_and_sequences_are_checked(tmp_path):
    make_fake_database(tmp_path, shapes=("jeans",), garments=2, videos=1, frames=2, rgb=False)
    (tmp_path / "explore.csv").write_text(
        "name,shape,weight,video_no\n"
        "jeans_1_video_01_0001.png,1,3,1\n"
        "jeans_7_video_01_0001.png,1,3,1\n"
    )
    found = kinds(index_database(tmp_path))
    assert ("explore-row-no-file", "explore.csv line 3") in found
    assert ("explore-no-row", "jeans_2_video_01") in found
    assert ("explore-no-row", "jeans_1_video_01") not in found


def test_empty_root_is_a_clear_error(tmp_path):
    (tmp_path / "depth").mkdir()
    with pytest.raises(DatabaseError, match="holds no frame"):
        index_database(tmp_path)
    with pytest.raises(DatabaseError, match="does not exist"):
        index_database(tmp_path / "nowhere")


def test_frames_load_resized_in_order(tmp_path):
    make_fake_database(tmp_path, shapes=("towels",), garments=1, videos=1, frames=6)
    index = index_database(tmp_path)
    paths = index.frame_paths("towels_1_video_01")
    assert [parse_frame_name(p.name).frame for p in paths] == [1, 2, 3, 4, 5, 6]
    stack = load_frames(paths, 16)
    assert stack.shape == (6, 16, 16) and stack.dtype == np.uint8 and stack.any()


def test_index_command_prints_and_writes_json(tmp_path, capsys):
    make_fake_database(tmp_path, shapes=("jeans",), garments=2, videos=1, frames=2)
    (tmp_path / "depth" / "jeans_2_video_01_0001.png").write_bytes(b"\x89PNG")
    assert main(["index", str(tmp_path), "--json", str(tmp_path / "r.json")]) == 0
    out = capsys.readouterr().out
    assert "unreadable: depth/jeans_2_video_01_0001.png" in out
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["n_sequences"] == 2
    assert report["problems"][0]["path"] == "depth/jeans_2_video_01_0001.png"
    assert main(["index", str(tmp_path / "missing")]) == 2


def _garment_at(top: int, left: int, height=120, width=160, size=(10, 30)) -> np.ndarray:
    """A masked frame with one rectangular garment (values 1..255) at (top, left)."""
    frame = np.zeros((height, width), np.uint8)
    rows, cols = size
    frame[top : top + rows, left : left + cols] = (
        np.arange(1, rows * cols + 1).reshape(rows, cols) % 255 + 1
    )
    return frame


def test_garment_window_is_centred_on_the_garment_and_keeps_its_size():
    frame = _garment_at(90, 20)
    window = garment_window(frame, 2 / 3)
    assert window.shape == (80, 80)
    rows, cols = np.nonzero(window)
    assert (rows.max() - rows.min() + 1, cols.max() - cols.min() + 1) == (10, 30)
    assert (rows.min() + rows.max() + 1) / 2 == 40 and (cols.min() + cols.max() + 1) / 2 == 40
    assert sorted(window[window > 0]) == sorted(frame[frame > 0])  # nothing of it lost


def test_garment_window_at_the_frame_edge_is_padded_and_resolution_free():
    frame = _garment_at(0, 150, size=(12, 10))  # in the top-right corner
    window = garment_window(frame, 0.5)
    assert window.shape == (60, 60) and np.count_nonzero(window) == 120
    big = cv2.resize(frame, (640, 480), interpolation=cv2.INTER_NEAREST)
    small, large = network_frame(frame, 32, 0.5), network_frame(big, 32, 0.5)
    assert np.abs(small.astype(int) - large.astype(int)).mean() < 2
    with pytest.raises(ValueError, match="garment window 1.5"):
        garment_window(frame, 1.5)


def test_network_frames_load_windowed_only_when_asked(tmp_path):
    make_fake_database(tmp_path, shapes=("towels",), garments=1, videos=1, frames=3)
    paths = index_database(tmp_path).frame_paths("towels_1_video_01")
    whole, windowed = load_frames_parallel(paths, 16), load_frames_parallel(paths, 16, window=0.5)
    assert np.array_equal(whole, load_frames(paths, 16))
    assert np.array_equal(windowed[0], network_frame(load_frame(paths[0]), 16, 0.5))
    assert not np.array_equal(whole, windowed)
