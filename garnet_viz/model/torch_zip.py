"""A ``torch.save`` file read as data, within size limits, without ``torch.load``.

torch's own loader trusts a file's records: it inflates a zip entry whatever its size, its
weights-only unpickler calls an allowed class with whatever arguments the pickle gives
(``Linear(65536, 65536)`` asks for 16 GiB), and it builds a tensor of any shape over a
storage of one element (a stride of 0). Here every size is checked before anything is
allocated: the entries' sizes from the zip directory, each storage's size from the
pickle's reference to it (before its bytes are read), each tensor's extent against its
storage. The zip's end record is read first, by this module: a directory of more entries
or bytes than a model file holds is refused before ``zipfile`` reads it. The pickle is then
scanned opcode by opcode (without building anything: its opcodes counted and the nesting of
its containers followed, so that nothing it builds is deep enough to overflow the C stack
when hashed), then unpickled with only:

- the module classes the caller names, rebuilt as :class:`ModuleRecord` only the way
  ``torch.save`` writes a module: NEWOBJ with no arguments, then BUILD of its ``__dict__``;
  a call of one (REDUCE), or NEWOBJ with arguments, is refused;
- tensors and parameters, as :class:`TensorRecord` (shape, dtype, place in a storage),
  whose bytes :meth:`TorchZip.tensor` reads on demand;
- plain containers (``OrderedDict``, ``set``, ...).

Only the zip format (``torch.save``'s since torch 1.6) is read.
"""

from __future__ import annotations

import collections
import io
import math
import pickle
import pickletools
import reprlib
import struct
import zipfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import torch

from garnet_viz.errors import GarnetVizError, MissingFile

MAX_PICKLE_BYTES = 8 << 20  # a whole pickled ResNet-18 model is about 30 kB
# a whole pickled ResNet-18 model is about 12,000 opcodes; each may make an object of a
# few hundred bytes (an empty set), so this bounds what unpickling holds to tens of MB
MAX_PICKLE_OPS = 200_000
# containers inside containers: torch.save's are a few levels deep (a module's attributes,
# its submodules, a tensor's arguments); hashing a tuple recurses in C without a check
MAX_NESTING = 100
MAX_ENTRIES = 4096  # a ResNet-18 state dict has about 130 storages
# the zip directory's bytes, which zipfile reads whole: torch.save writes about 60 per entry
MAX_DIRECTORY_BYTES = MAX_ENTRIES * 1024
MAX_DIMS = 8
INT64_MAX = 2**63 - 1  # a tensor's sizes, strides and offset are int64 in torch
READ_CHUNK = 1 << 20
STORAGE_DTYPES = {
    f"torch.{name}Storage": dtype
    for name, dtype in (
        ("Float", torch.float32),
        ("Double", torch.float64),
        ("Half", torch.float16),
        ("BFloat16", torch.bfloat16),
        ("Long", torch.int64),
        ("Int", torch.int32),
        ("Short", torch.int16),
        ("Char", torch.int8),
        ("Byte", torch.uint8),
        ("Bool", torch.bool),
    )
}
CONTAINERS = {
    "collections.OrderedDict": collections.OrderedDict,
    "builtins.set": set,
    "builtins.frozenset": frozenset,
    "builtins.list": list,
    "builtins.tuple": tuple,
    "builtins.dict": dict,
}
TENSOR_FUNCTIONS = (
    "torch._utils._rebuild_tensor_v2",
    "torch._utils._rebuild_parameter",
    "torch._utils._rebuild_parameter_with_state",
)
# every global this reader rebuilds by itself, besides the caller's module classes
DATA_GLOBALS = frozenset([*STORAGE_DTYPES, *CONTAINERS, *TENSOR_FUNCTIONS])
# the opcodes of protocols 2-4 that torch.save and its containers need: no calls by INST or
# OBJ, no copyreg extension registry (EXT*), no text forms, no out-of-band buffers
_OPCODES = (
    "PROTO FRAME STOP MARK POP POP_MARK DUP NONE NEWTRUE NEWFALSE BININT BININT1 BININT2 "
    "LONG1 BINFLOAT SHORT_BINUNICODE BINUNICODE SHORT_BINBYTES BINBYTES SHORT_BINSTRING "
    "BINSTRING EMPTY_TUPLE TUPLE TUPLE1 TUPLE2 TUPLE3 EMPTY_LIST APPEND APPENDS EMPTY_DICT "
    "SETITEM SETITEMS EMPTY_SET ADDITEMS FROZENSET GLOBAL STACK_GLOBAL REDUCE NEWOBJ BUILD "
    "BINPERSID BINPUT LONG_BINPUT MEMOIZE BINGET LONG_BINGET"
)
PICKLE_OPS = frozenset(_OPCODES.split())
PYTHON2_MODULES = {"__builtin__": "builtins"}
_SHORT = reprlib.Repr()
_SHORT.maxstring, _SHORT.maxother, _SHORT.maxlevel = 40, 40, 3


class TorchFileError(GarnetVizError, ValueError):
    """A torch file refused or unreadable; the message is one line naming the file."""

    def __init__(self, path: Path, detail: object) -> None:
        text = " ".join(str(detail).split())
        super().__init__(f"{path}: {text[:400]}")


class Refused(Exception):
    """What a file asks for that the reader does not do; the caller adds the file's name."""


@dataclass(frozen=True)
class Limits:
    """The most one file may make this process hold: ``elements`` over its storages (and
    over its tensors), ``bytes`` over its zip entries inflated."""

    elements: int
    bytes: int


class _Frozen:
    """An object the reader rebuilds and hands out: a pickle may not change it afterwards
    (BUILD or an attribute set), so what was checked stays what is used."""

    __slots__ = ()

    def __init__(self, **values: Any) -> None:
        for name, value in values.items():
            object.__setattr__(self, name, value)

    def __setattr__(self, name: str, value: Any) -> None:
        raise Refused(f"changes a {type(self).__name__} after it is rebuilt")

    def __setstate__(self, state: Any) -> None:
        raise Refused(f"changes a {type(self).__name__} after it is rebuilt (BUILD)")


class StorageRecord(_Frozen):
    """A storage the pickle refers to: its zip entry ``data/<key>``, dtype and length,
    checked against the zip directory, its bytes not yet read."""

    __slots__ = ("key", "dtype", "elements")
    key: str
    dtype: torch.dtype
    elements: int


class TensorRecord(_Frozen):
    """A tensor as the file describes it, its bytes not read: a view of ``shape`` and
    ``stride`` from ``offset`` into ``storage``, checked to lie inside it."""

    __slots__ = ("storage", "offset", "shape", "stride")
    storage: StorageRecord
    offset: int
    shape: tuple[int, ...]
    stride: tuple[int, ...]

    @property
    def dtype(self) -> torch.dtype:
        return self.storage.dtype


class _Call(_Frozen):
    """One of the reader's own rebuilders, as the pickle's global of ``name``."""

    __slots__ = ("name", "function")
    name: str
    function: Callable[..., Any]

    def __call__(self, *args: Any) -> Any:
        return self.function(*args)


class _StorageKind(_Frozen):
    """``torch.FloatStorage`` and its kin as a pickle names them: a dtype, never called."""

    __slots__ = ("name", "dtype")
    name: str
    dtype: torch.dtype

    def __call__(self, *args: Any) -> Any:
        raise Refused(f"calls {self.name}: a torch file only names it")


class _NoCalls(type):
    """The type of a module record class: a call of the class (REDUCE) is refused."""

    saved_as: str

    def __call__(cls, *args, **kwargs):
        raise Refused(
            f"calls {cls.saved_as}{_SHORT.repr(args)}: torch.save writes a module by NEWOBJ "
            "and BUILD of its attributes, never by a call"
        )

    def __setattr__(cls, name: str, value: Any) -> None:
        raise Refused(f"changes the class {cls.saved_as}")


class ModuleRecord(metaclass=_NoCalls):
    """A module rebuilt as torch.save writes it: its class's name (``saved_as``) and its
    ``__dict__`` (``attributes``); none of its class's code, so it cannot run."""

    saved_as = "a module"

    def __new__(cls, *args, **kwargs):
        if args or kwargs:
            raise Refused(
                f"makes {cls.saved_as} with arguments {_SHORT.repr(args)}: torch.save "
                "writes a module with none"
            )
        return object.__new__(cls)

    def __setstate__(self, state: Any) -> None:
        if "attributes" in self.__dict__:
            raise Refused(f"sets the attributes of one {self.saved_as} twice")
        if not isinstance(state, dict) or not all(isinstance(k, str) for k in state):
            raise Refused(f"gives {self.saved_as} a {type(state).__name__} as its attributes")
        self.__dict__["attributes"] = state


class _Unpickler(pickle.Unpickler):
    """The pickle of one torch zip file, its globals resolved only to this reader's own
    rebuilders and its storages only to records checked against the zip directory."""

    def __init__(self, data: bytes, file: TorchZip, is_module: Callable[[str], bool]) -> None:
        super().__init__(io.BytesIO(data))
        self.file, self.is_module = file, is_module
        self.storages: dict[str, StorageRecord] = {}
        self.stored = self.tensors = 0
        self.classes: dict[str, type] = {}
        rebuilders = (self.rebuild_tensor, _rebuild_parameter, _rebuild_parameter)
        self.functions: dict[str, Any] = {
            **CONTAINERS,
            **{
                n: _Call(name=n, function=f)
                for n, f in zip(TENSOR_FUNCTIONS, rebuilders, strict=True)
            },
        }

    def find_class(self, module: str, name: str) -> Any:
        full = _python3_name(f"{module}.{name}")
        if full in self.functions:
            return self.functions[full]
        if full in STORAGE_DTYPES:
            return _StorageKind(name=full, dtype=STORAGE_DTYPES[full])
        if self.is_module(full):
            if full not in self.classes:
                short = name.rsplit(".", 1)[-1]
                self.classes[full] = _NoCalls(short, (ModuleRecord,), {"saved_as": full})
            return self.classes[full]
        raise Refused(f"the file refers to {full}, which no model file needs")

    def persistent_load(self, pid: Any) -> StorageRecord:
        if not (isinstance(pid, tuple) and len(pid) == 5 and pid[0] == "storage"):
            raise Refused(f"refers to {_SHORT.repr(pid)}, not a storage")
        _, kind, key, _location, elements = pid
        if not isinstance(kind, _StorageKind) or not isinstance(key, str):
            raise Refused(f"refers to storage {_SHORT.repr(key)} of {_SHORT.repr(kind)}")
        if type(elements) is not int or elements < 0:
            raise Refused(f"storage {key} claims {_SHORT.repr(elements)} elements")
        known = self.storages.get(key)
        if known is not None:
            if (known.dtype, known.elements) != (kind.dtype, elements):
                raise Refused(f"storage {key} is claimed with two sizes")
            return known
        size = self.file.entry_size(f"data/{key}")
        if size != elements * kind.dtype.itemsize:
            raise Refused(
                f"storage {key} claims {elements} elements of {kind.dtype} "
                f"({elements * kind.dtype.itemsize} bytes), its record holds {size} bytes"
            )
        self.stored = self._within_limit(self.stored + elements, "storages")
        record = self.storages[key] = StorageRecord(key=key, dtype=kind.dtype, elements=elements)
        return record

    def _within_limit(self, total: int, what: str) -> int:
        """``total``, the elements the file's storages or tensors hold so far, refused
        past the limit of a model file of this kind."""
        if total > self.file.limits.elements:
            raise Refused(
                f"its {what} hold more than {self.file.limits.elements} elements, "
                "more than a model file of this kind holds"
            )
        return total

    def rebuild_tensor(
        self, storage, offset, size, stride, requires_grad=False, hooks=None, metadata=None
    ) -> TensorRecord:
        """``torch._utils._rebuild_tensor_v2``: a record of a tensor inside its storage."""
        if not isinstance(storage, StorageRecord):
            raise Refused(f"rebuilds a tensor from a {type(storage).__name__}, not a storage")
        shape, strides = _dims(size, "shape"), _dims(stride, "stride")
        bad_offset = type(offset) is not int or not 0 <= offset <= storage.elements
        if bad_offset or len(shape) != len(strides):
            raise Refused(
                f"a tensor of shape {shape} has stride {strides}, offset {_SHORT.repr(offset)}"
                f" (its storage {storage.key} holds {storage.elements} elements)"
            )
        if hooks:
            raise Refused("a tensor carries backward hooks")
        elements = math.prod(shape)
        end = (
            offset + sum((n - 1) * s for n, s in zip(shape, strides, strict=True)) + 1
            if elements
            else 0
        )
        if elements > storage.elements or end > storage.elements:
            raise Refused(
                f"a tensor of shape {shape} (stride {strides}) claims {elements} elements "
                f"over storage {storage.key} of {storage.elements}"
            )
        self.tensors = self._within_limit(self.tensors + elements, "tensors")
        return TensorRecord(storage=storage, offset=offset, shape=shape, stride=strides)


def _rebuild_parameter(data, requires_grad=False, hooks=None, state=None) -> TensorRecord:
    """``torch._utils._rebuild_parameter``: a parameter is its tensor, here."""
    if not isinstance(data, TensorRecord):
        raise Refused(f"makes a parameter of a {type(data).__name__}, not a tensor")
    return data


def _dims(values: Any, what: str) -> tuple[int, ...]:
    """A tensor's shape or stride: at most ``MAX_DIMS`` non-negative ints, each within
    int64 (torch's own type for them: a stride of 2**64 on a dimension of size 1 lies
    inside any storage, and overflows ``as_strided``)."""
    ok = isinstance(values, tuple | list) and len(values) <= MAX_DIMS
    if not ok or not all(type(v) is int and 0 <= v <= INT64_MAX for v in values):
        raise Refused(f"a tensor's {what} is {_SHORT.repr(values)}")
    return tuple(values)


def scan_pickle(data: bytes) -> list[str]:
    """The globals a pickle names, read from its opcodes without building anything;
    :class:`Refused` for an opcode torch.save does not write, more than ``MAX_PICKLE_OPS``
    opcodes, containers nested ``MAX_NESTING`` deep (see :class:`_Nesting`) or a memo
    index past the opcodes read (the unpickler would size its memo by it)."""
    found: set[str] = set()
    strings: list[str] = []
    memo: dict[int, str] = {}
    nesting = _Nesting()
    try:
        for count, (op, arg, _) in enumerate(pickletools.genops(data)):
            if op.name not in PICKLE_OPS:
                raise Refused(f"its pickle uses {op.name}, which torch.save never writes")
            if count >= MAX_PICKLE_OPS:
                raise Refused(f"its pickle has more than {MAX_PICKLE_OPS} opcodes")
            if op.name in ("BINPUT", "LONG_BINPUT") and arg > count:
                raise Refused(f"its pickle stores memo entry {arg} after {count} opcodes")
            if op.name == "FRAME" and arg > len(data):
                raise Refused(f"its pickle claims a frame of {arg} bytes")
            nesting.step(op.name, arg)
            if op.name == "GLOBAL":
                found.add(arg.replace(" ", "."))
            elif op.name == "STACK_GLOBAL" and len(strings) >= 2:
                found.add(f"{strings[-2]}.{strings[-1]}")
            elif isinstance(arg, str) and "UNICODE" in op.name:
                strings.append(arg)
            elif op.name in ("BINPUT", "LONG_BINPUT", "MEMOIZE") and strings:
                memo[len(memo) if op.name == "MEMOIZE" else arg] = strings[-1]
            elif op.name in ("BINGET", "LONG_BINGET") and arg in memo:
                strings.append(memo[arg])
    except ValueError as err:  # pickletools' word for a truncated or malformed pickle
        raise Refused(f"its pickle is malformed ({err})") from err
    return sorted(_python3_name(name) for name in found)


_ADDS = {"APPEND": 1, "SETITEM": 2}  # items added to the container below them
_ADDS_TO_MARK = frozenset(["APPENDS", "SETITEMS", "ADDITEMS"])
_BUILDS = {"TUPLE1": 1, "TUPLE2": 2, "TUPLE3": 3, "REDUCE": 2, "NEWOBJ": 2, "STACK_GLOBAL": 2}
_BUILDS_FROM_MARK = frozenset(["TUPLE", "FROZENSET"])
_NEW_CONTAINERS = frozenset(["EMPTY_TUPLE", "EMPTY_LIST", "EMPTY_DICT", "EMPTY_SET"])
_MEMO_PUTS = frozenset(["BINPUT", "LONG_BINPUT", "MEMOIZE"])
_NO_STACK = frozenset(["PROTO", "FRAME", "STOP", *_MEMO_PUTS])


class _Nesting:
    """How deep the objects a pickle builds nest, followed on a model of the unpickler's
    stack: each place holds a cell ``[depth]`` (0 for a number or a string, 1 for an
    empty container, one more than the deepest item for a container), shared with the
    memo as the object is, so a container filled after it was memoised is seen full.

    Why by hand: the C unpickler builds a tuple of tuples a million deep from a few MB of
    opcodes without recursing, and then hashing it as a dict key recurses in C with no
    check, past the end of the stack (a segfault, not an exception). Only tuples and
    frozensets are hashed, and they are built whole from items already on the stack, so
    their depth here is exact; a mutable container changed after it was nested in another
    counts for that other with the depth it had then."""

    def __init__(self) -> None:
        self.stack: list[list[int]] = []
        self.marks: list[int] = []
        self.memo: dict[int, list[int]] = {}

    def step(self, name: str, arg: Any) -> None:
        """Follow one opcode; Refused where its result nests ``MAX_NESTING`` deep."""
        if name in _NO_STACK:
            if name in _MEMO_PUTS and self.stack:
                self.memo[len(self.memo) if name == "MEMOIZE" else arg] = self.stack[-1]
        elif name == "MARK":
            self.marks.append(len(self.stack))
        elif name == "POP":
            if self.marks and self.marks[-1] == len(self.stack):
                self.marks.pop()
            elif self.stack:
                self.stack.pop()
        elif name == "POP_MARK":
            self._to_mark()
        elif name == "DUP":
            self.stack.append(self.stack[-1] if self.stack else [0])
        elif name in ("BINGET", "LONG_BINGET"):
            self.stack.append(self.memo.get(arg, [0]))
        elif name in _ADDS or name in _ADDS_TO_MARK or name == "BUILD":
            items = self._to_mark() if name in _ADDS_TO_MARK else self._pop(_ADDS.get(name, 1))
            if self.stack:
                self._deepen(self.stack[-1], items, 1)
        elif name in _BUILDS or name in _BUILDS_FROM_MARK or name == "BINPERSID":
            from_mark = name in _BUILDS_FROM_MARK
            items = self._to_mark() if from_mark else self._pop(_BUILDS.get(name, 1))
            # a tuple or frozenset is one deeper than its items; a call's result (a
            # container, a record) is counted as deep as its arguments
            more = 1 if name.startswith(("TUPLE", "FROZEN")) else 0
            self.stack.append(self._deepen([0], items, more))
        else:
            self.stack.append([1 if name in _NEW_CONTAINERS else 0])

    def _pop(self, n: int) -> list[list[int]]:
        items = self.stack[len(self.stack) - min(n, len(self.stack)) :]
        del self.stack[len(self.stack) - len(items) :]
        return items

    def _to_mark(self) -> list[list[int]]:
        mark = self.marks.pop() if self.marks else 0
        items = self.stack[mark:]
        del self.stack[mark:]
        return items

    @staticmethod
    def _deepen(cell: list[int], items: list[list[int]], more: int) -> list[int]:
        """``cell`` at least ``more`` deeper than each of ``items``; Refused past the limit."""
        cell[0] = max([cell[0], *(item[0] + more for item in items)])
        if cell[0] >= MAX_NESTING:
            raise Refused(
                f"its pickle nests containers {MAX_NESTING} deep or more, deeper than a "
                "model file does"
            )
        return cell


def _python3_name(name: str) -> str:
    """``__builtin__.set`` (as protocol 2 writes it) as ``builtins.set``."""
    module, _, rest = name.partition(".")
    return f"{PYTHON2_MODULES.get(module, module)}.{rest}"


# the zip's end record, its ZIP64 locator and ZIP64 end record, as APPNOTE 4.3.14-16 lay
# them out (zipfile's own structures, which are private)
_END = struct.Struct("<4s4H2LH")
_END64_LOCATOR = struct.Struct("<4sLQL")
_END64 = struct.Struct("<4sQ2H2L4Q")


def zip_directory_claims(handle: BinaryIO) -> tuple[int, int] | None:
    """(entries, bytes) of a zip's directory as its end record says, or None where no end
    record is found: read from the end of the file (at most 64 KiB), found where zipfile
    finds it (the last 22 bytes, else the last signature in the last 64 KiB and 22 bytes)
    and with the ZIP64 record zipfile reads just before it.

    Why by hand: ``zipfile.ZipFile`` reads and parses the whole directory the end record
    claims before a caller can count its entries (7.6 million entries of a 357 MB file
    are 3 GB of objects); these few hundred bytes say its size first."""
    handle.seek(0, io.SEEK_END)
    size = handle.tell()
    start = max(size - (1 << 16) - _END.size, 0)
    handle.seek(start)
    tail = handle.read()
    at = len(tail) - _END.size
    if at < 0 or not (tail.startswith(zipfile.stringEndArchive, at) and tail.endswith(b"\0\0")):
        at = tail.rfind(zipfile.stringEndArchive)
        if at < 0 or len(tail) - at < _END.size:
            return None
    fields = _END.unpack_from(tail, at)
    entries, directory = fields[4], fields[5]
    locator = start + at - _END64_LOCATOR.size
    if locator - _END64.size < 0:
        return entries, directory
    handle.seek(locator - _END64.size)
    data = handle.read(_END64.size + _END64_LOCATOR.size)
    if len(data) == _END64.size + _END64_LOCATOR.size:
        signature = _END64_LOCATOR.unpack_from(data, _END64.size)[0]
        record = _END64.unpack_from(data)
        zip64 = (zipfile.stringEndArchive64Locator, zipfile.stringEndArchive64)
        if (signature, record[0]) == zip64:
            entries, directory = record[7], record[8]
    return entries, directory


class TorchZip:
    """An open ``torch.save`` zip file whose directory is within ``limits``: its pickle's
    globals, its objects (:meth:`load`) and its tensors' values (:meth:`tensor`)."""

    def __init__(self, path: Path, archive: zipfile.ZipFile, prefix: str, limits: Limits):
        self.path, self.archive, self.prefix, self.limits = path, archive, prefix, limits
        self.entries = {info.filename: info for info in archive.infolist()}
        self.pickle = b""
        self.arrays: dict[tuple[str, torch.dtype], torch.Tensor] = {}

    @classmethod
    def open(cls, path: str | Path, limits: Limits) -> TorchZip:
        """The file opened and its zip directory checked: the file's size, then the
        directory's entries and bytes from its end record (before zipfile reads it), then
        the entries' sizes inflated, before anything is inflated. The pickle is then read
        (at most its directory size) and scanned."""
        path = Path(path)
        if not path.is_file():
            raise MissingFile(f"no model file at {path}")
        size = path.stat().st_size
        if size > limits.bytes:
            raise TorchFileError(
                path,
                f"refused: {size} bytes, more than the {limits.bytes} a "
                "model file of this kind holds",
            )
        handle = path.open("rb")
        try:
            archive = _open_zip(path, handle)
            file = cls(path, archive, _check_directory(path, archive, limits), limits)
            file.pickle = file.read_entry("data.pkl")
            scan_pickle(file.pickle)
        except Refused as err:
            handle.close()
            raise TorchFileError(path, f"refused, nothing was loaded: {err}") from err
        except BaseException:
            handle.close()
            raise
        return file

    def __enter__(self) -> TorchZip:
        return self

    def __exit__(self, *exc) -> None:
        handle = self.archive.fp  # the file open() opened, which zipfile leaves open
        self.archive.close()
        if handle is not None:
            handle.close()

    def globals(self) -> list[str]:
        """Every global the pickle names: what it would import and call if loaded blindly."""
        return scan_pickle(self.pickle)

    def entry_size(self, name: str) -> int:
        """The inflated size of a record of the file (``data/0``), from the zip directory."""
        return self._info(name).file_size

    def _info(self, name: str) -> zipfile.ZipInfo:
        info = self.entries.get(self.prefix + name)
        if info is None:
            raise Refused(f"refers to {self.prefix + name}, which the zip does not hold")
        return info

    def _chunks(self, name: str, chunk: int = READ_CHUNK) -> Iterator[bytes]:
        """A record's bytes inflated ``chunk`` at a time (the last may be shorter), never
        past its directory size; Refused where it is broken or shorter than that."""
        info = self._info(name)
        left = info.file_size
        try:
            with self.archive.open(info) as stream:
                while left > 0:
                    data = stream.read(min(chunk, left))
                    if not data:
                        break
                    left -= len(data)
                    yield data
        except Exception as err:  # zipfile and zlib raise several types for a broken entry
            raise Refused(f"its record {info.filename} is broken ({err})") from err
        if left:
            raise Refused(f"its record {info.filename} is shorter than its directory says")

    def read_entry(self, name: str) -> bytes:
        """A record's bytes, inflated in chunks and never past its directory size."""
        return b"".join(self._chunks(name))

    def load(self, is_module: Callable[[str], bool]) -> Any:
        """The pickle's object: containers, :class:`ModuleRecord` of the module classes
        ``is_module`` accepts (by ``module.name``) and :class:`TensorRecord`."""
        try:
            if self.prefix + "byteorder" in self.entries:
                order = self.read_entry("byteorder")
                if order != b"little":
                    raise Refused(f"its byte order is {_SHORT.repr(order)}, not little")
            return _Unpickler(self.pickle, self, is_module).load()
        except Refused as err:
            raise TorchFileError(self.path, f"refused, nothing was loaded: {err}") from err
        except Exception as err:  # the unpickler raises several types for a broken pickle
            raise TorchFileError(
                self.path, f"not a readable torch file ({type(err).__name__}: {err})"
            ) from err

    def tensor(self, record: TensorRecord, dtype: torch.dtype | None = None) -> torch.Tensor:
        """A tensor's values, as ``dtype`` where one is given: its storage is read once
        (its size was checked when named) and converted a chunk at a time as it is read,
        so a float64 storage is never held whole beside its float32 copy."""
        dtype = dtype or record.dtype
        key = (record.storage.key, dtype)
        if key not in self.arrays:
            try:
                self.arrays[key] = self._read_storage(record.storage, dtype)
            except Refused as err:
                raise TorchFileError(self.path, err) from err
        try:
            return torch.as_strided(self.arrays[key], record.shape, record.stride, record.offset)
        except (RuntimeError, OverflowError) as err:  # its place was checked: not expected
            raise TorchFileError(
                self.path, f"refused: a tensor of storage {record.storage.key} ({err})"
            ) from err

    def _read_storage(self, storage: StorageRecord, dtype: torch.dtype) -> torch.Tensor:
        """A storage's elements as ``dtype``, read and converted ``READ_CHUNK`` at a time."""
        values = torch.empty(storage.elements, dtype=dtype)
        size = storage.dtype.itemsize
        done = 0
        for data in self._chunks(f"data/{storage.key}", max(READ_CHUNK // size, 1) * size):
            if len(data) % size:
                raise Refused(f"storage {storage.key} ends inside an element")
            chunk = torch.frombuffer(bytearray(data), dtype=storage.dtype)
            values[done : done + len(chunk)] = chunk
            done += len(chunk)
        return values


def _check_directory(path: Path, archive: zipfile.ZipFile, limits: Limits) -> str:
    """The records' folder (``no_01/``), once the directory's sizes are within limits."""
    infos = archive.infolist()
    if len(infos) > MAX_ENTRIES:
        raise Refused(f"{len(infos)} zip entries, more than {MAX_ENTRIES}")
    pickles = [i for i in infos if i.filename.rsplit("/", 1)[-1] == "data.pkl"]
    if len(pickles) != 1:
        raise Refused(f"{len(pickles)} data.pkl records in the zip, not one: not a torch file")
    if pickles[0].file_size > MAX_PICKLE_BYTES:
        raise Refused(
            f"its pickle {pickles[0].filename} inflates to {pickles[0].file_size} bytes "
            f"(its zip directory says), more than {MAX_PICKLE_BYTES}"
        )
    inflated = sum(i.file_size for i in infos)
    if inflated > limits.bytes:
        raise Refused(
            f"its zip entries inflate to {inflated} bytes (its zip directory says), more "
            f"than the {limits.bytes} a model file of this kind holds"
        )
    return pickles[0].filename.removesuffix("data.pkl")


def _open_zip(path: Path, handle: BinaryIO) -> zipfile.ZipFile:
    """The zip of an open file, once its end record claims a directory within
    ``MAX_ENTRIES`` and ``MAX_DIRECTORY_BYTES``; TorchFileError for a file that is not a
    zip or that zipfile cannot read (it raises several types, NotImplementedError for a
    newer zip version among them)."""
    claims = zip_directory_claims(handle)
    if claims is None:
        raise TorchFileError(
            path, "not a torch zip file (torch.save's format since torch 1.6): no zip end record"
        )
    entries, directory = claims
    if entries > MAX_ENTRIES or directory > MAX_DIRECTORY_BYTES:
        raise TorchFileError(
            path,
            f"refused, nothing was loaded: its zip directory claims {entries} entries in "
            f"{directory} bytes, more than the {MAX_ENTRIES} entries and {MAX_DIRECTORY_BYTES} "
            "bytes a model file holds",
        )
    try:
        return zipfile.ZipFile(handle)
    except Exception as err:
        raise TorchFileError(
            path,
            "not a torch zip file (torch.save's format since torch 1.6): "
            f"{type(err).__name__}: {err}",
        ) from err
