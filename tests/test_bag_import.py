"""import-bag: a recorded grasp in, a sequence of the authors' layout out, that every
command opens; a bad bag is one line naming it, exit status 2, and the root as it was."""

import os

import cv2
import numpy as np
import pytest
from fake_bags import (
    colour_frames,
    depth_frames,
    grasp_bag,
    stamps,
)

from garnet_viz.cli import main
from garnet_viz.data.bag_import import BagImport, import_bags
from garnet_viz.data.bag_options import BagOptions
from garnet_viz.data.depth_formats import authors_div3
from garnet_viz.data.frames import depth_to_uint8, read_frame
from garnet_viz.data.index import index_database
from garnet_viz.data.labels import default_label_set
from garnet_viz.data.problems import BagError
from garnet_viz.pipeline.database import open_database

NAME = "jeans_1_video_01"


def png(root, modality, name, frame):
    return cv2.imread(str(root / modality / f"{name}_{frame:04d}.png"), cv2.IMREAD_UNCHANGED)


def import_cli(*args) -> int:
    return main(["import-bag", *map(str, args)])


def everything_under(folder):
    """Every path under ``folder`` with its bytes, hidden ones included."""
    if not folder.exists():
        return None
    return {
        str(p.relative_to(folder)): p.read_bytes() if p.is_file() else None
        for p in sorted(folder.rglob("*"))
    }


@pytest.mark.parametrize(
    ("storage", "compressed"),
    [("ros1", False), ("sqlite3", False), ("mcap", False), ("mcap", True)],
)
def test_a_bag_of_each_storage_becomes_a_sequence_every_command_opens(
    tmp_path, storage, compressed
):
    bag = grasp_bag(
        tmp_path / ("grasp.bag" if storage == "ros1" else "grasp"),
        storage=storage,
        compressed=compressed,
    )
    root = tmp_path / "db"
    assert import_cli(bag, "--out", root, "--sequence", NAME, "--frames", 10, "--grams", 420) == 0
    depth, colour = depth_frames(12), colour_frames(12)
    for k in range(10):
        assert np.array_equal(png(root, "depth", NAME, k + 1), depth[k])  # millimetres, exact
        grey = cv2.cvtColor(colour[k], cv2.COLOR_BGR2GRAY)
        assert np.array_equal(png(root, "rgb", NAME, k + 1), grey)
    index = index_database(root)
    assert index.sequences.loc[NAME, "n_frames"] == 10
    assert index.sequences.loc[NAME, "modalities"] == "depth,rgb"
    assert not index.problems
    labels = default_label_set(root, ["jeans_1"])
    assert labels.weight == {"jeans_1": "heavy"} and labels.grams == {"jeans_1": 420}
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_32fc1_metres_become_millimetres_with_no_return_as_0(tmp_path):
    bag = grasp_bag(tmp_path / "float.bag", encoding="32FC1", metres=True)
    root = tmp_path / "db"
    import_bags([BagImport((bag,), NAME)], root, BagOptions(frames=10), report=lambda _: None)
    for k, depth in enumerate(depth_frames(10)):
        stored = png(root, "depth", NAME, k + 1)
        assert stored.dtype == np.uint16
        assert np.array_equal(stored, depth)  # 0 where the bag held NaN
    assert (png(root, "depth", NAME, 1)[:2] == 0).all()


@pytest.mark.parametrize("metres", [False, True])
def test_compressed_depth_is_decoded_from_its_header_and_png(tmp_path, metres):
    bag = grasp_bag(
        tmp_path / "compressed", storage="mcap", encoding="compressedDepth", metres=metres
    )
    root = tmp_path / "db"
    import_bags([BagImport((bag,), NAME)], root, BagOptions(frames=10), report=lambda _: None)
    for k, depth in enumerate(depth_frames(10)):
        stored = png(root, "depth", NAME, k + 1).astype(int)
        # 16UC1 is stored exactly; 32FC1 as quantised inverse depth, within a millimetre
        tolerance = 1 if metres else 0
        assert np.abs(stored - depth).max() <= tolerance
        assert ((stored == 0) == (depth == 0)).all()


def test_frames_of_depth_times_3_come_back_pixel_for_pixel_with_ros_div3(tmp_path):
    rng = np.random.default_rng(3)
    frames = [rng.integers(0, 256, (30, 40), dtype=np.uint8) for _ in range(12)]
    bag = grasp_bag(tmp_path / "x3.bag", depth=[f.astype(np.uint16) * 3 for f in frames])
    root = tmp_path / "db"
    assert import_cli(bag, "--out", root, "--sequence", NAME, "--frames", 12,
                      "--depth-format", "ros-div3") == 0  # fmt: skip
    for k, frame in enumerate(frames):
        stored = png(root, "depth", NAME, k + 1)
        assert stored.dtype == np.uint8 and np.array_equal(stored, frame)


def test_ros_div3_wraps_above_765_mm_as_the_authors_cast_does():
    depth = np.array([0, 300, 765, 766, 1500, 3000, 9000], np.uint16)
    assert authors_div3(depth).tolist() == [0, 100, 255, 255, 244, 232, 184]
    every = np.arange(65536, dtype=np.uint16)
    assert np.array_equal(authors_div3(every), np.array(every / 3, dtype=np.uint8))


def test_minmax_stores_what_the_reader_makes_of_millimetres(tmp_path):
    bag = grasp_bag(tmp_path / "g.bag")
    for fmt in ("minmax", "mm16"):
        root = tmp_path / fmt
        options = BagOptions(frames=4, depth_format=fmt)
        import_bags([BagImport((bag,), NAME)], root, options, report=lambda _: None)
    for k, depth in enumerate(depth_frames(4)):
        stored = png(tmp_path / "minmax", "depth", NAME, k + 1)
        assert stored.dtype == np.uint8 and np.array_equal(stored, depth_to_uint8(depth))
        path = tmp_path / "mm16" / "depth" / f"{NAME}_{k + 1:04d}.png"
        assert np.array_equal(read_frame(path), stored)  # the network sees the same frame


@pytest.mark.parametrize(("offset_s", "slop", "pairs"), [(0.009, 0.01, True), (0.011, 0.01, False),
                                                         (0.011, 0.02, True)])  # fmt: skip
def test_a_depth_frame_is_kept_only_with_an_rgb_frame_within_the_slop(
    tmp_path, capsys, offset_s, slop, pairs
):
    bag = grasp_bag(tmp_path / "g.bag", rgb_offset_s=offset_s)
    root = tmp_path / "db"
    rc = import_cli(bag, "--out", root, "--sequence", NAME, "--frames", 10, "--slop", slop)
    assert rc == (0 if pairs else 2)
    if not pairs:
        err = capsys.readouterr().err
        assert str(bag) in err and "0 of the 10 frames" in err and not root.exists()


def test_some_frames_outside_the_slop_give_way_to_the_nearest_paired_one(tmp_path):
    """At 30 Hz with every third colour frame 15 ms late (outside the slop), each 10 Hz
    tick from 10 ms takes the paired frame nearest it: the next one, 23 ms after it, not
    the one 43 ms before."""
    depth = depth_frames(40)
    times = stamps(40, 30.0)
    late = {k for k in range(40) if k % 3 == 0}
    rgb = [(t + (15_000_000 if k in late else 2_000_000), c)
           for k, (t, c) in enumerate(zip(times, colour_frames(40), strict=True))]  # fmt: skip
    from garnet_viz.data.bag_writer import write_bag

    bag = write_bag(tmp_path / "g.bag", list(zip(times, depth, strict=True)), rgb)
    root = tmp_path / "db"
    options = BagOptions(frames=10, start_s=0.01)
    import_bags([BagImport((bag,), NAME)], root, options, report=lambda _: None)
    for k in range(10):
        assert np.array_equal(png(root, "depth", NAME, k + 1), depth[3 * k + 1])


@pytest.mark.parametrize(("start", "first"), [(0.0, 0), (0.5, 15)])
def test_a_30_hz_bag_is_sampled_at_10_hz_from_the_start_asked(tmp_path, start, first):
    depth = depth_frames(60)
    bag = grasp_bag(tmp_path / "g30", storage="sqlite3", rate=30.0, depth=depth)
    root = tmp_path / "db"
    options = BagOptions(frames=12, start_s=start)
    import_bags([BagImport((bag,), NAME)], root, options, report=lambda _: None)
    for k in range(12):
        assert np.array_equal(png(root, "depth", NAME, k + 1), depth[first + 3 * k])


def test_a_manifest_imports_many_bags_with_their_starts_and_grams(tmp_path):
    (tmp_path / "bags").mkdir()
    depth = depth_frames(30)
    grasp_bag(tmp_path / "bags" / "a.bag", depth=depth[:12])
    grasp_bag(tmp_path / "bags" / "b", storage="mcap", depth=depth)
    manifest = tmp_path / "bags" / "grasps.csv"
    manifest.write_text(
        "bag,sequence,start,grams\na.bag,towels_1_video_01,,90\nb,towels_2_video_03,1.0,320\n"
    )
    root = tmp_path / "db"
    assert import_cli("--manifest", manifest, "--out", root, "--frames", 10) == 0
    assert np.array_equal(png(root, "depth", "towels_2_video_03", 1), depth[10])
    labels = default_label_set(root, ["towels_1", "towels_2"])
    assert labels.weight == {"towels_1": "light", "towels_2": "heavy"}


def test_a_second_import_adds_refuses_a_name_there_and_replaces_when_asked(tmp_path, capsys):
    root = tmp_path / "db"
    first = grasp_bag(tmp_path / "a.bag")
    other = grasp_bag(tmp_path / "b.bag", depth=depth_frames(12, seed=9))
    assert import_cli(first, "--out", root, "--sequence", NAME, "--frames", 10) == 0
    assert import_cli(other, "--out", root, "--sequence", "shirts_2_video_01", "--frames", 10) == 0
    before = everything_under(root)
    assert import_cli(other, "--out", root, "--sequence", NAME, "--frames", 10) == 2
    assert "there already; --replace" in capsys.readouterr().err
    assert everything_under(root) == before
    assert import_cli(other, "--out", root, "--sequence", NAME, "--frames", 8, "--replace") == 0
    db = open_database(root)
    assert set(db.index.sequences.index) == {NAME, "shirts_2_video_01"}
    assert db.index.sequences.loc[NAME, "n_frames"] == 8
    assert np.array_equal(png(root, "depth", NAME, 1), depth_frames(12, seed=9)[0])
    assert not [p for p in os.listdir(root) if p.startswith(".import")]


def test_a_sequence_name_outside_the_layout_is_refused_before_any_bag_is_read(tmp_path, capsys):
    assert import_cli(tmp_path / "absent.bag", "--out", tmp_path / "db", "--sequence",
                      "jeans_1_video_1") == 2  # fmt: skip
    assert "did you mean jeans_1_video_01" in capsys.readouterr().err


def test_grams_for_some_garments_and_not_others_are_refused_and_nothing_is_written(tmp_path):
    root = tmp_path / "db"
    bag = grasp_bag(tmp_path / "a.bag")
    import_bags([BagImport((bag,), NAME)], root, BagOptions(frames=5), report=lambda _: None)
    before = everything_under(root)
    with pytest.raises(ValueError, match="no weight_bin and no grams for jeans_1"):
        import_bags(
            [BagImport((bag,), "towels_1_video_01", grams=80.0)],
            root,
            BagOptions(frames=5),
            report=lambda _: None,
        )
    assert everything_under(root) == before


def test_a_bag_without_type_definitions_is_read_with_the_standard_ones(tmp_path):
    from fake_bags import storage_file, strip_definitions

    bag = grasp_bag(tmp_path / "humble", storage="sqlite3")
    strip_definitions(storage_file(bag))
    lines = []
    import_bags(
        [BagImport((bag,), NAME)], tmp_path / "db", BagOptions(frames=4), report=lines.append
    )
    assert "no type definitions" in lines[0]
    assert np.array_equal(png(tmp_path / "db", "depth", NAME, 4), depth_frames(4)[3])


def test_too_few_frames_name_the_bag_and_what_it_holds(tmp_path):
    bag = grasp_bag(tmp_path / "short.bag", count=12)
    with pytest.raises(BagError) as raised:
        import_bags([BagImport((bag,), NAME)], tmp_path / "db", BagOptions(frames=20))
    text = str(raised.value)
    assert str(bag) in text and "12 of the 20 frames" in text and "1.20 s" in text
    assert "\n" not in text and not (tmp_path / "db").exists()


def test_a_root_with_versioned_labels_gets_a_version_with_the_new_garments(tmp_path):
    from garnet_viz.data.label_store import LabelStore
    from garnet_viz.data.labels import grams_label_set

    root = tmp_path / "db"
    bag = grasp_bag(tmp_path / "a.bag")
    quiet = {"report": lambda _: None}
    first = {"jeans_2": 400.0, "towels_2": 90.0, "shirts_2": 200.0}
    requests = [BagImport((bag,), f"{g}_video_01", grams=v) for g, v in first.items()]
    import_bags(requests, root, BagOptions(frames=5), **quiet)
    store = LabelStore(root / "labels")
    store.commit(grams_label_set(first, (100, 350)), "the lab's thresholds")
    more = [BagImport((bag,), "towels_1_video_01", grams=120.0),
            BagImport((bag,), "shirts_1_video_01", grams=380.0)]  # fmt: skip
    import_bags(more, root, BagOptions(frames=5), **quiet)
    assert store.numbers() == [1, 2]
    version = store.current()
    assert version.labels.weight == {"jeans_2": "heavy", "towels_2": "light",
        "shirts_2": "medium", "towels_1": "medium", "shirts_1": "heavy"}  # fmt: skip
    assert version.labels.thresholds == (100, 350) and "towels_1" in version.note


def test_the_parts_of_a_split_ros1_bag_import_as_one_recording(tmp_path):
    from garnet_viz.data.bag_writer import write_bag

    depth, colour, times = depth_frames(12), colour_frames(12), stamps(12, 10.0)
    parts = []
    for k, part in enumerate((slice(0, 6), slice(6, 12))):
        pairs = list(zip(times[part], depth[part], strict=True))
        rgb = [(t + 3_000_000, c) for t, c in zip(times[part], colour[part], strict=True)]
        parts.append(write_bag(tmp_path / f"grasp_{k}.bag", pairs, rgb))
    root = tmp_path / "db"
    assert import_cli(*parts, "--out", root, "--sequence", NAME, "--frames", 12) == 0
    for k in range(12):
        assert np.array_equal(png(root, "depth", NAME, k + 1), depth[k])
