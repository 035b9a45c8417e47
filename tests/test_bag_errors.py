"""A bad bag is one line naming its file, exit status 2, and nothing written: truncated,
unindexed, damaged, not a bag, a folder without its metadata, a topic or an encoding it
lacks, too few frames."""

import shutil

import apsw
import numpy as np
import pytest
from fake_bags import (
    damage,
    grasp_bag,
    overflow_mcap,
    stamps,
    storage_file,
    truncate,
    unindex,
)

from garnet_viz.cli import main
from garnet_viz.data.bag_import import BagImport, import_bags
from garnet_viz.data.bag_options import BagOptions
from garnet_viz.data.bag_writer import write_bag
from garnet_viz.data.problems import BagError

NAME = "jeans_1_video_01"


def listing(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def refused(capsys, bag, root, *extra) -> str:
    """Run import-bag on ``bag``; the one line it printed, once exit status 2 and an
    unchanged ``root`` (and its parent: no hidden folder left) are checked."""
    before = listing(root.parent)
    rc = main(["import-bag", str(bag), "--out", str(root), "--sequence", NAME, *map(str, extra)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and err.startswith("garnet-viz import-bag: error: ")
    assert listing(root.parent) == before
    return err


@pytest.fixture
def root(tmp_path):
    """An existing database with one sequence, which a failed import must leave alone."""
    bag = grasp_bag(tmp_path / "good.bag")
    root = tmp_path / "db"
    import_bags([BagImport((bag,), "towels_2_video_01")], root, BagOptions(frames=10),
                report=lambda _: None)  # fmt: skip
    return root


def test_a_truncated_ros1_bag(tmp_path, capsys, root):
    bag = truncate(grasp_bag(tmp_path / "cut.bag"))
    err = refused(capsys, bag, root)
    assert str(bag) in err and "damaged or truncated" in err


def test_an_unindexed_ros1_bag_says_that_rosbag_reindex_mends_it(tmp_path, capsys, root):
    bag = unindex(grasp_bag(tmp_path / "recording.bag"))
    err = refused(capsys, bag, root)
    assert str(bag) in err and "not indexed" in err and "rosbag reindex" in err


def test_a_db3_damaged_mid_file_fails_while_its_messages_are_read(tmp_path, capsys, root):
    frames = [np.full((120, 160), 700 + k, np.uint16) for k in range(10)]
    bag = write_bag(tmp_path / "sq", list(zip(stamps(10, 10.0), frames, strict=True)),
                    storage="sqlite3")  # fmt: skip
    damage(storage_file(bag), at=0.5)
    with pytest.raises(BagError) as raised:
        import_bags([BagImport((bag,), NAME)], root, BagOptions(frames=10, rgb_topic=None))
    assert isinstance(raised.value.__cause__, apsw.CorruptError)  # rosbags' own, unwrapped
    err = refused(capsys, bag, root, "--frames", 10, "--rgb-topic", "none")
    assert str(bag) in err and "damaged .db3" in err


def test_a_truncated_db3(tmp_path, capsys, root):
    bag = grasp_bag(tmp_path / "sq", storage="sqlite3")
    truncate(storage_file(bag))
    err = refused(capsys, bag, root)
    assert str(bag) in err and "malformed" in err


def test_a_damaged_mcap_whose_reader_overflows(tmp_path, capsys, root):
    bag = grasp_bag(tmp_path / "mc", storage="mcap")
    overflow_mcap(storage_file(bag))
    with pytest.raises(BagError) as raised:
        import_bags([BagImport((bag,), NAME)], root, BagOptions(frames=10))
    assert isinstance(raised.value.__cause__, OverflowError)
    assert str(bag) in refused(capsys, bag, root)


def test_a_truncated_mcap(tmp_path, capsys, root):
    bag = grasp_bag(tmp_path / "mc", storage="mcap")
    truncate(storage_file(bag))
    assert str(bag) in refused(capsys, bag, root)


def test_a_file_that_is_not_a_bag(tmp_path, capsys, root):
    bag = tmp_path / "photo.bag"
    bag.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 8)
    with pytest.raises(BagError) as raised:
        import_bags([BagImport((bag,), NAME)], root, BagOptions())
    assert isinstance(raised.value.__cause__, UnicodeDecodeError)
    assert "not a ROS bag" in refused(capsys, bag, root)


def test_a_ros2_folder_without_metadata_names_the_file_inside(tmp_path, capsys, root):
    bag = grasp_bag(tmp_path / "ros2", storage="sqlite3")
    (bag / "metadata.yaml").unlink()
    err = refused(capsys, bag, root)
    assert "without metadata.yaml" in err and str(storage_file(bag)) in err
    # the bare file inside still reads
    shutil.copy(storage_file(bag), tmp_path / "bare.db3")
    assert main(["import-bag", str(tmp_path / "bare.db3"), "--out", str(root), "--sequence",
                 NAME, "--frames", "10"]) == 0  # fmt: skip


def test_a_topic_the_bag_lacks_lists_the_topics_it_has(tmp_path, capsys, root):
    bag = grasp_bag(tmp_path / "g.bag")
    err = refused(capsys, bag, root, "--depth-topic", "/camera/aligned_depth/image_raw")
    assert "no depth topic /camera/aligned_depth/image_raw" in err
    assert "/camera/depth/image_raw (sensor_msgs/msg/Image)" in err
    assert "/camera/rgb/image_raw (sensor_msgs/msg/Image)" in err
    err = refused(capsys, grasp_bag(tmp_path / "d.bag", rgb_offset_s=None), root)
    assert "no rgb topic /camera/rgb/image_raw" in err  # --rgb-topic none reads depth alone


def test_a_depth_encoding_not_handled(tmp_path, capsys, root):
    frames = [np.full((30, 40), 7, np.uint8) for _ in range(10)]
    bag = write_bag(tmp_path / "mono8.bag", list(zip(stamps(10, 10.0), frames, strict=True)),
                    depth_encoding="mono8")  # fmt: skip
    err = refused(capsys, bag, root, "--rgb-topic", "none", "--frames", 10)
    assert str(bag) in err and "depth encoding 'mono8' not handled" in err


def test_a_bag_with_too_few_frames(tmp_path, capsys, root):
    bag = grasp_bag(tmp_path / "short.bag", count=30)
    err = refused(capsys, bag, root, "--start", 1.0, "--frames", 25)
    assert str(bag) in err and "20 of the 25 frames" in err


def test_bad_options_are_refused_before_any_bag_is_read(tmp_path, capsys, root):
    bag = grasp_bag(tmp_path / "g.bag")
    assert "--rate 0" in refused(capsys, bag, root, "--rate", 0)
    assert "--frames 0" in refused(capsys, bag, root, "--frames", 0)
