"""Reading a recorded ROS bag: a ROS 1 ``.bag`` (or the parts of a split one), a ROS 2
folder, or a bare ``.db3`` / ``.mcap`` file, through rosbags' ``AnyReader``.

rosbags raises a different exception for each way a bag can be damaged, some while it opens
and some only while its messages are read: ``AnyReaderError``, its storages' own
``ReaderError``, apsw's or sqlite3's errors for a damaged ``.db3``, an ``OverflowError``
from a damaged ``.mcap``, a ``UnicodeDecodeError`` from a file that is not a bag, a
``FileNotFoundError`` for a ROS 2 folder without ``metadata.yaml``. Each becomes one
:class:`BagError` naming the file, caught here around rosbags' own calls only, so that a
fault of this package keeps its traceback.
"""

from __future__ import annotations

import contextlib
import sqlite3
import struct
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import apsw
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import Connection, MessageDefinitionFormat
from rosbags.rosbag1 import ReaderError as Ros1ReaderError
from rosbags.rosbag2 import ReaderError as Ros2ReaderError
from rosbags.typesys import Stores, get_typestore

from garnet_viz.data.problems import BagError

try:  # rosbags decompresses MCAP chunks with the standard library's zstd where there is one
    from compression import zstd
except ImportError:
    from backports import zstd

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
IMAGE_TYPES = (IMAGE, COMPRESSED_IMAGE)
ROS2_SUFFIXES = (".db3", ".mcap")

# What rosbags' readers and deserialisers were seen to raise on damaged input (the lz4
# decompressor raises RuntimeError; a damaged message's fields IndexError, ValueError or
# struct.error; a type the bag does not define KeyError).
READ_ERRORS = (
    AnyReaderError,
    Ros1ReaderError,
    Ros2ReaderError,
    apsw.Error,
    sqlite3.Error,
    OverflowError,
    UnicodeDecodeError,
    zstd.ZstdError,
    struct.error,
    EOFError,
    RuntimeError,
    IndexError,
    KeyError,
    ValueError,
)


@dataclass
class Bag:
    """An open bag: rosbags' reader, the name every error gives, and whether the bag had
    to be read with the standard ROS 2 types (it holds no type definitions of its own)."""

    reader: AnyReader
    name: str
    standard_types: bool = False

    def topics(self) -> str:
        """The bag's topics and their types, as an error lists them."""
        found = sorted((c.topic, c.msgtype) for c in self.reader.connections)
        listed = ", ".join(f"{topic} ({msgtype})" for topic, msgtype in dict(found).items())
        return listed or "none"


def bag_name(paths: Sequence[Path]) -> str:
    """How errors name a bag: its path, or its first part and how many there are."""
    return str(paths[0]) if len(paths) == 1 else f"{paths[0]} (+{len(paths) - 1} parts)"


def describe_read_error(err: BaseException) -> str:
    """What a rosbags failure means for a user, in a few words."""
    text = str(err).strip() or type(err).__name__
    if "not indexed" in text:
        return (
            "not indexed: a ROS 1 recording stopped before it closed the file "
            "('rosbag reindex FILE' mends it)"
        )
    if "index looks damaged" in text:
        return "damaged or truncated: its index cannot be read"
    if isinstance(err, UnicodeDecodeError) or "magic is invalid" in text.lower():
        return "not a ROS bag: its first bytes are not a bag's header"
    if "Unrecognized storage format" in text:
        return "not a ROS bag: expected a ROS 1 .bag, a ROS 2 folder, or a .db3 or .mcap file"
    if isinstance(err, apsw.Error | sqlite3.Error) or "malformed" in text:
        return f"damaged .db3 ({text})"
    if isinstance(err, OverflowError):
        return f"damaged: a record's length cannot be right ({text})"
    return f"damaged or unreadable ({type(err).__name__}: {text})"


@contextlib.contextmanager
def read_errors(name: str) -> Iterator[None]:
    """Turn whatever rosbags raises on a damaged bag into one BagError naming it."""
    try:
        yield
    except READ_ERRORS as err:
        raise BagError(f"{name}: {describe_read_error(err)}") from err


def check_bag_paths(paths: Sequence[Path]) -> None:
    """Every path exists, and a ROS 2 folder has the ``metadata.yaml`` rosbags needs."""
    if not paths:
        raise BagError("no bag given")
    for path in paths:
        if not path.exists():
            raise BagError(f"{path}: no such bag")
        if path.is_dir() and not (path / "metadata.yaml").is_file():
            inside = sorted(p.name for p in path.iterdir() if p.suffix in ROS2_SUFFIXES)
            hint = f"; give the file inside instead: {path / inside[0]}" if inside else ""
            raise BagError(f"{path}: a ROS 2 bag folder without metadata.yaml{hint}")


@contextlib.contextmanager
def open_bag(paths: Sequence[str | Path]) -> Iterator[Bag]:
    """The open bag of ``paths`` (one ROS 2 bag, or one or more parts of a ROS 1 one).

    A ROS 2 ``.db3`` written before ROS 2 Iron holds no type definitions: it is read with
    ROS 2 Humble's standard ones (``sensor_msgs/Image`` is the same in every ROS 2 release),
    and ``standard_types`` says so.
    """
    paths = [Path(p) for p in paths]
    check_bag_paths(paths)
    name = bag_name(paths)
    ros2 = any(p.suffix != ".bag" for p in paths)
    with read_errors(name):
        reader = AnyReader(paths, default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    try:
        standard = ros2 and all(
            c.msgdef.format == MessageDefinitionFormat.NONE for c in reader.connections
        )
        yield Bag(reader, name, standard)
    finally:
        with contextlib.suppress(*READ_ERRORS):
            reader.close()


def image_connections(bag: Bag, topic: str, role: str) -> list[Connection]:
    """The connections of ``topic``; BagError listing the bag's topics where it has none,
    or naming the type where it is not an image."""
    found = [c for c in bag.reader.connections if c.topic == topic]
    if not found:
        raise BagError(f"{bag.name}: no {role} topic {topic}; its topics: {bag.topics()}")
    odd = sorted({c.msgtype for c in found} - set(IMAGE_TYPES))
    if odd:
        raise BagError(
            f"{bag.name}: {role} topic {topic} is {', '.join(odd)}, "
            "not sensor_msgs/Image or sensor_msgs/CompressedImage"
        )
    return found


def header_stamp_ns(message) -> int:
    """A message's header stamp in nanoseconds."""
    stamp = message.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def bag_messages(bag: Bag, connections: Sequence[Connection]) -> Iterator[tuple[str, int, object]]:
    """(topic, header stamp in ns, message) of ``connections`` in the bag's order, each
    deserialised; a damaged bag's error is raised at the message where it shows."""
    if not connections:  # rosbags reads every topic when given none
        raise ValueError("bag_messages needs at least one connection")
    with read_errors(bag.name):
        messages = bag.reader.messages(connections=list(connections))
    while True:
        with read_errors(bag.name):
            try:
                connection, _, raw = next(messages)
            except StopIteration:
                return
            message = bag.reader.deserialize(raw, connection.msgtype)
            stamp = header_stamp_ns(message)
        yield connection.topic, stamp, message
