"""A ``torch.save`` file read as data, within size limits, without ``torch.load``.

torch's own loader trusts a file's records: it inflates a zip entry whatever its size, its
weights-only unpickler calls an allowed class with whatever arguments the pickle gives
(``Linear(65536, 65536)`` asks for 16 GiB), and it builds a tensor of any shape over a
storage of one element (a stride of 0). Here every size is checked before anything is
allocated: the entries' sizes from the zip directory, each storage's size from the
pickle's reference to it (before its bytes are read), each tensor's extent against its
storage. The pickle is first scanned opcode by opcode (without building anything), then
unpickled with only:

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
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from garnet_viz.errors import GarnetVizError, MissingFile

MAX_PICKLE_BYTES = 8 << 20  # a whole pickled ResNet-18 model is about 30 kB
MAX_ENTRIES = 4096  # a ResNet-18 state dict has about 130 storages
MAX_DIMS = 8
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
        if type(offset) is not int or offset < 0 or len(shape) != len(strides):
            raise Refused(f"a tensor of shape {shape} has stride {strides}, offset {offset}")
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
    """A tensor's shape or stride: at most ``MAX_DIMS`` non-negative ints."""
    ok = isinstance(values, tuple | list) and len(values) <= MAX_DIMS
    if not ok or not all(type(v) is int and v >= 0 for v in values):
        raise Refused(f"a tensor's {what} is {_SHORT.repr(values)}")
    return tuple(values)


def scan_pickle(data: bytes) -> list[str]:
    """The globals a pickle names, read from its opcodes without building anything;
    :class:`Refused` for an opcode torch.save does not write or a memo index past the
    opcodes read (the unpickler would size its memo by it)."""
    found: set[str] = set()
    strings: list[str] = []
    memo: dict[int, str] = {}
    try:
        for count, (op, arg, _) in enumerate(pickletools.genops(data)):
            if op.name not in PICKLE_OPS:
                raise Refused(f"its pickle uses {op.name}, which torch.save never writes")
            if op.name in ("BINPUT", "LONG_BINPUT") and arg > count:
                raise Refused(f"its pickle stores memo entry {arg} after {count} opcodes")
            if op.name == "FRAME" and arg > len(data):
                raise Refused(f"its pickle claims a frame of {arg} bytes")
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


def _python3_name(name: str) -> str:
    """``__builtin__.set`` (as protocol 2 writes it) as ``builtins.set``."""
    module, _, rest = name.partition(".")
    return f"{PYTHON2_MODULES.get(module, module)}.{rest}"


class TorchZip:
    """An open ``torch.save`` zip file whose directory is within ``limits``: its pickle's
    globals, its objects (:meth:`load`) and its tensors' bytes (:meth:`tensor`)."""

    def __init__(self, path: Path, archive: zipfile.ZipFile, prefix: str, limits: Limits):
        self.path, self.archive, self.prefix, self.limits = path, archive, prefix, limits
        self.entries = {info.filename: info for info in archive.infolist()}
        self.pickle = b""
        self.arrays: dict[str, torch.Tensor] = {}

    @classmethod
    def open(cls, path: str | Path, limits: Limits) -> TorchZip:
        """The file opened and its zip directory checked: the file's size, the entries'
        count and their sizes inflated, before anything is inflated. The pickle is then
        read (at most its directory size) and scanned."""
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
        try:
            archive = zipfile.ZipFile(path)
        except (zipfile.BadZipFile, OSError, ValueError) as err:
            raise TorchFileError(
                path, f"not a torch zip file (torch.save's format since torch 1.6): {err}"
            ) from err
        try:
            file = cls(path, archive, cls._check_directory(path, archive, limits), limits)
            file.pickle = file.read_entry("data.pkl")
            scan_pickle(file.pickle)
        except Refused as err:
            archive.close()
            raise TorchFileError(path, f"refused, nothing was loaded: {err}") from err
        except BaseException:
            archive.close()
            raise
        return file

    @staticmethod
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

    def __enter__(self) -> TorchZip:
        return self

    def __exit__(self, *exc) -> None:
        self.archive.close()

    def globals(self) -> list[str]:
        """Every global the pickle names: what it would import and call if loaded blindly."""
        return scan_pickle(self.pickle)

    def entry_size(self, name: str) -> int:
        """The inflated size of a record of the file (``data/0``), from the zip directory."""
        info = self.entries.get(self.prefix + name)
        if info is None:
            raise Refused(f"refers to {self.prefix + name}, which the zip does not hold")
        return info.file_size

    def read_entry(self, name: str) -> bytes:
        """A record's bytes, inflated in chunks and never past its directory size."""
        info = self.entries.get(self.prefix + name)
        if info is None:
            raise Refused(f"refers to {self.prefix + name}, which the zip does not hold")
        out = bytearray()
        try:
            with self.archive.open(info) as stream:
                while len(out) < info.file_size:
                    chunk = stream.read(min(READ_CHUNK, info.file_size - len(out)))
                    if not chunk:
                        break
                    out += chunk
        except Exception as err:  # zipfile and zlib raise several types for a broken entry
            raise Refused(f"its record {info.filename} is broken ({err})") from err
        if len(out) != info.file_size:
            raise Refused(f"its record {info.filename} is shorter than its directory says")
        return bytes(out)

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

    def tensor(self, record: TensorRecord) -> torch.Tensor:
        """A tensor's values, its storage read once (its size was checked when named)."""
        key = record.storage.key
        if key not in self.arrays:
            try:
                raw = bytearray(self.read_entry(f"data/{key}"))
            except Refused as err:
                raise TorchFileError(self.path, err) from err
            flat = (
                torch.frombuffer(raw, dtype=record.dtype)
                if raw
                else torch.empty(0, dtype=record.dtype)
            )
            self.arrays[key] = flat
        return torch.as_strided(self.arrays[key], record.shape, record.stride, record.offset)
