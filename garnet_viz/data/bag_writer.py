"""Writing depth (and colour) frames as a ROS bag without ROS, with rosbags' writers: for
the tests, the benchmarks and the guide's example, and for trying ``live --bag`` on a
sequence of a database.

ROS 1 bags take the Noetic types (their header has ``seq``), ROS 2 bags the Humble ones
(a ``.db3`` or an ``.mcap`` in a folder with its ``metadata.yaml``; MCAP may be zstd
compressed). Each message is logged at its header stamp.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.rosbag2 import Writer as Ros2Writer
from rosbags.typesys import Stores, get_typestore

from garnet_viz.data.bag_images import COMPRESSED_DEPTH_HEADER
from garnet_viz.data.bag_options import DEPTH_TOPIC, RGB_TOPIC
from garnet_viz.data.bag_reader import COMPRESSED_IMAGE, IMAGE

STORAGES = ("ros1", "sqlite3", "mcap")


def _header(types, stamp_ns: int):
    time = types["builtin_interfaces/msg/Time"](
        sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000
    )
    header = types["std_msgs/msg/Header"]
    extra = {"seq": 0} if "seq" in header.__dataclass_fields__ else {}
    return header(stamp=time, frame_id="camera", **extra)


def image_message(types, stamp_ns: int, image: np.ndarray, encoding: str):
    """A ``sensor_msgs/Image`` of ``image`` (uint16, float32 or uint8 with 1 or 3 channels)."""
    pixels = np.ascontiguousarray(image)
    channels = 1 if pixels.ndim == 2 else pixels.shape[2]
    return types[IMAGE](
        header=_header(types, stamp_ns),
        height=pixels.shape[0],
        width=pixels.shape[1],
        encoding=encoding,
        is_bigendian=0,
        step=pixels.shape[1] * pixels.itemsize * channels,
        data=pixels.view(np.uint8).reshape(-1),
    )


def compressed_depth_message(types, stamp_ns: int, depth: np.ndarray):
    """A ``compressedDepth`` CompressedImage as image_transport writes one: uint16
    millimetres as they are, float32 metres as quantised inverse depth (its defaults:
    quantisation 100, 10 m)."""
    if depth.dtype == np.uint16:
        header, pixels, encoding = COMPRESSED_DEPTH_HEADER.pack(0, 0.0, 0.0), depth, "16UC1"
    else:
        quant_a = 100.0 * 101.0
        quant_b = 1.0 - quant_a / 10.0
        with np.errstate(divide="ignore", invalid="ignore"):
            inverse = np.where(np.isfinite(depth) & (depth > 0), quant_a / depth + quant_b, 0)
        pixels = np.clip(np.rint(inverse), 0, 65535).astype(np.uint16)
        header, encoding = COMPRESSED_DEPTH_HEADER.pack(0, quant_a, quant_b), "32FC1"
    png = cv2.imencode(".png", pixels)[1].tobytes()
    return types[COMPRESSED_IMAGE](
        header=_header(types, stamp_ns),
        format=f"{encoding}; compressedDepth png",
        data=np.frombuffer(header + png, np.uint8),
    )


def _depth_message(types, stamp_ns: int, depth: np.ndarray, encoding: str):
    if encoding == "compressedDepth":
        return compressed_depth_message(types, stamp_ns, depth)
    return image_message(types, stamp_ns, depth, encoding)


def _open(path: Path, storage: str, compressed: bool):
    """The writer and the typestore of ``storage``."""
    if storage == "ros1":
        return Ros1Writer(path), get_typestore(Stores.ROS1_NOETIC)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    writer = Ros2Writer(path, version=9, storage_plugin=plugin)
    if compressed:
        mode = CompressionMode.STORAGE if storage == "mcap" else CompressionMode.MESSAGE
        writer.set_compression(mode, CompressionFormat.ZSTD)
    return writer, get_typestore(Stores.ROS2_HUMBLE)


def write_bag(
    path: str | Path,
    depth: Sequence[tuple[int, np.ndarray]],
    rgb: Sequence[tuple[int, np.ndarray]] = (),
    *,
    storage: str = "ros1",
    depth_encoding: str = "16UC1",
    compressed: bool = False,
    topics: tuple[str, str] = (DEPTH_TOPIC, RGB_TOPIC),
) -> Path:
    """Write ``(stamp_ns, frame)`` depth frames (uint16 millimetres; float32 metres for
    ``32FC1``; ``compressedDepth`` for image_transport's format of either; any other
    ``sensor_msgs/Image`` encoding as given) and bgr8 colour frames as a bag at ``path`` (a
    ``.bag`` file for ``ros1``, else a folder); returns ``path``. rosbags refuses a path
    that exists."""
    if storage not in STORAGES:
        raise ValueError(f"storage {storage!r}: one of {', '.join(STORAGES)}")
    path = Path(path)
    writer, store = _open(path, storage, compressed)
    serialise = store.serialize_ros1 if storage == "ros1" else store.serialize_cdr
    depth_type = COMPRESSED_IMAGE if depth_encoding == "compressedDepth" else IMAGE
    messages = [(s, 0, _depth_message(store.types, s, f, depth_encoding)) for s, f in depth]
    messages += [(s, 1, image_message(store.types, s, f, "bgr8")) for s, f in rgb]
    with writer:
        connections = [writer.add_connection(topics[0], depth_type, typestore=store)]
        if rgb:
            connections.append(writer.add_connection(topics[1], IMAGE, typestore=store))
        for stamp, index, message in sorted(messages, key=lambda m: m[:2]):
            writer.write(connections[index], stamp, serialise(message, message.__msgtype__))
    return path
