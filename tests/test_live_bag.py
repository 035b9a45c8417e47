"""live --bag: a recorded grasp decided as it plays gives, frame by frame, the rows that
live --sequence gives on the same grasp imported; live --csv writes them for pandas."""

import time

import cv2
import numpy as np
import pandas as pd
from fake_bags import stamps, storage_file, truncate

from garnet_viz.analysis.decisions import decide_video
from garnet_viz.analysis.evaluation import DecisionRules
from garnet_viz.cli import main
from garnet_viz.data.bag_options import BagOptions
from garnet_viz.data.bag_playback import play_bag
from garnet_viz.data.bag_writer import write_bag
from garnet_viz.data.index import index_database
from garnet_viz.pipeline.database import open_database
from garnet_viz.pipeline.evaluation import view_maps
from garnet_viz.pipeline.live import build_perceiver, run_live
from garnet_viz.pipeline.models import load_embeddings, open_networks

SEQUENCE = "towels_1_video_02"  # tested in fold 1
FRAMES = 24


def bag_of_sequence(root, folder, storage="mcap", rate=10.0):
    """The sequence's frames as a recording: depth = frame x 3 (what the authors' node
    divides by 3), its grey frames as bgr8, stamped at ``rate``."""
    names = [f"{SEQUENCE}_{k:04d}.png" for k in range(1, FRAMES + 1)]
    depth = [cv2.imread(str(root / "depth" / n), cv2.IMREAD_UNCHANGED) for n in names]
    grey = [cv2.imread(str(root / "rgb" / n), cv2.IMREAD_UNCHANGED) for n in names]
    times = stamps(FRAMES, rate)
    return write_bag(
        folder / ("grasp.bag" if storage == "ros1" else "grasp"),
        [(t, d.astype(np.uint16) * 3) for t, d in zip(times, depth, strict=True)],
        [
            (t + 2_000_000, cv2.cvtColor(g, cv2.COLOR_GRAY2BGR))
            for t, g in zip(times, grey, strict=True)
        ],
        storage=storage,
    )


def live_csv(root, checkpoints, out, *source) -> pd.DataFrame:
    args = ["live", str(root), "--checkpoints", str(checkpoints), "--keep-observing", "--csv"]
    assert main([*args, str(out), *map(str, source)]) == 0
    return pd.read_csv(out, keep_default_na=False)


def test_live_bag_gives_the_rows_of_live_sequence_on_the_imported_grasp(
    trained_copy, tmp_path, capsys
):
    root, checkpoints = trained_copy
    bag = bag_of_sequence(root, tmp_path)
    before = index_database(root).fingerprint
    # the grasp imported over the sequence it came from: the same PNGs, byte for byte, so
    # the networks trained on this database still apply to it
    assert main(["import-bag", str(bag), "--out", str(root), "--sequence", SEQUENCE, "--frames",
                 str(FRAMES), "--depth-format", "ros-div3", "--replace"]) == 0  # fmt: skip
    assert index_database(root).fingerprint == before
    replayed = live_csv(
        root, checkpoints, tmp_path / "seq.csv", "--sequence", SEQUENCE, "--rate", 0
    )
    played = live_csv(root, checkpoints, tmp_path / "bag.csv", "--bag", bag, "--speed", 0,
                      "--frames", FRAMES, "--depth-format", "ros-div3", "--fold", 1)  # fmt: skip
    assert len(played) == 2 * FRAMES  # a row per frame and task
    columns = [c for c in played.columns if c not in ("stamp_s", "latency_ms")]
    assert list(played.columns) == list(replayed.columns)
    pd.testing.assert_frame_equal(played[columns], replayed[columns])
    assert np.allclose(played.stamp_s[played.task == "shape"], np.arange(FRAMES) / 10, atol=1e-6)
    assert (played.latency_ms > 0).all()
    assert "latency, message due to vote: shape: median" in capsys.readouterr().out


def test_the_csv_holds_each_tasks_shares_and_its_decision_from_its_stop_frame(trained, tmp_path):
    root, checkpoints = trained
    table = live_csv(root, checkpoints, tmp_path / "live.csv", "--sequence", SEQUENCE, "--rate", 0)
    db = open_database(root)
    maps = view_maps(db, load_embeddings(db, open_networks(db, checkpoints)), ["shape", "weight"],
                     1, "depth", rules=DecisionRules())  # fmt: skip
    for task, fold in maps.items():
        rows = table[table.task == task]
        assert rows.frame.tolist() == list(range(1, FRAMES + 1))
        offline = decide_video(fold.regions, fold.test_points(SEQUENCE), DecisionRules())
        assert np.allclose(rows[["x", "y"]].to_numpy(float), fold.test_points(SEQUENCE), atol=1e-4)
        stop = offline.stop_frame or FRAMES + 1
        name = fold.classes[offline.prediction] if offline.stop_frame else ""
        assert rows.decision.tolist() == [""] * (stop - 1) + [name] * (FRAMES + 1 - stop)
        shares = rows[[f"share_{c}" for c in fold.classes]].astype(float).to_numpy()
        assert (shares.sum(axis=1) <= 1 + 1e-9).all()
        other = [c for c in table.columns if c.startswith("share_") and c[6:] not in fold.classes]
        assert other and (rows[other] == "").all().all()  # another task's classes are empty


def test_a_bag_plays_at_its_stamps_pace(trained, tmp_path):
    root, checkpoints = trained
    bag = bag_of_sequence(root, tmp_path, storage="ros1", rate=20.0)
    db = open_database(root)
    perceiver = build_perceiver(
        db, open_networks(db, checkpoints), ["shape"], 1, "depth", rules=DecisionRules()
    )
    options = BagOptions(rate=20.0, frames=8, depth_format="ros-div3")
    arrived = []

    def timed(frames):
        for frame in frames:
            arrived.append(time.perf_counter())
            yield frame

    frames = play_bag([bag], options, speed=2.0)
    run_live(perceiver, timed(frames), keep_observing=True, report=lambda _: None)
    # 8 frames 50 ms apart at twice real time: each is due 25 ms after the one before
    # (the first is delivered once decoded, at once: measured from the second)
    assert len(arrived) == 8 and arrived[-1] - arrived[1] >= 6 * 0.025 - 0.002
    assert perceiver.frame == 8


def test_a_bad_bag_is_refused_before_any_network_is_loaded(trained, tmp_path, capsys):
    root, checkpoints = trained
    bag = bag_of_sequence(root, tmp_path, storage="sqlite3")
    truncate(storage_file(bag))
    live = ["live", str(root), "--checkpoints", str(tmp_path / "no-networks"), "--speed", "0"]
    assert main([*live, "--bag", str(bag)]) == 2  # refused before the missing networks
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(bag) in err and "malformed" in err
    (tmp_path / "more").mkdir()
    other = bag_of_sequence(root, tmp_path / "more", storage="mcap")
    assert main([*live, "--bag", str(other), "--depth-topic", "/depth"]) == 2
    assert "no depth topic /depth; its topics: /camera/depth/image_raw" in capsys.readouterr().err
