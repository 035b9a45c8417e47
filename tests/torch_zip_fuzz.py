"""Seeded mutants of a real torch.save file, and a worker that imports them one by one.

A mutant is made from the base file's bytes, the seed and its number alone, so the worker
(a process of its own, under an address-space limit) makes each one itself and a failure
names the mutant that caused it. The mutations are those a damaged or hostile file shows:
truncations, bytes changed in ``data.pkl`` (its CRC made right again, so the pickle is
read), an int of the pickle (any, or one of a tensor's size, stride and offset) set to a
hostile value, fields of the zip directory, local headers or end records changed, and
bytes changed anywhere.

Run as ``python torch_zip_fuzz.py BASE WORKDIR SEED START COUNT``: one JSON line per
mutant, ``{"index", "mutation", "outcome", "message"}``, outcome ``imported``,
``refused`` (the one-line error import-model prints), ``bad-message`` (an error the
command catches, but not one line naming the file) or ``traceback``.
"""

from __future__ import annotations

import io
import json
import pickle
import pickletools
import random
import re
import struct
import sys
import zipfile
from pathlib import Path

HOSTILE_INTS = [
    0,
    1,
    -1,
    2,
    7,
    2**31 - 1,
    2**31,
    2**32,
    2**32 + 1,
    2**62,
    2**63 - 1,
    2**63,
    2**64 - 1,
    2**64,
    2**64 + 1,
    -(2**63),
    10**30,
    1 << 200,
]
# (offset, format) of the fields of a central directory entry and of a local header
DIRECTORY_FIELDS = [(o, f) for o, f in [(4, "H"), (6, "H"), (8, "H"), (10, "H")]]
DIRECTORY_FIELDS += [(16, "I"), (20, "I"), (24, "I"), (28, "H"), (30, "H"), (32, "H")]
DIRECTORY_FIELDS += [(34, "H"), (42, "I")]
LOCAL_FIELDS = [(4, "H"), (6, "H"), (8, "H"), (14, "I"), (18, "I"), (22, "I"), (26, "H")]
LOCAL_FIELDS += [(28, "H")]
END_FIELDS = [(4, "H"), (6, "H"), (8, "H"), (10, "H"), (12, "I"), (16, "I"), (20, "H")]
END64_FIELDS = [(4, "Q"), (16, "I"), (20, "I"), (24, "Q"), (32, "Q"), (40, "Q"), (48, "Q")]
MUTATIONS = ("truncate", "pickle_bytes", "pickle_int", "tensor_int", "directory", "directory")
MUTATIONS += ("end_record", "any_bytes")


def field_value(rng: random.Random, fmt: str, old: int) -> int:
    """A hostile value for a field of ``fmt`` (``H``, ``I``, ``Q``) that held ``old``."""
    top = (1 << (8 * struct.calcsize(fmt))) - 1
    choices = [0, 1, top, top - 1, old + 1, max(old - 1, 0), rng.randint(0, top), 64, 0x3F]
    return min(rng.choice(choices), top)


def set_field(data: bytearray, at: int, field: tuple[int, str], rng: random.Random) -> None:
    offset, fmt = field
    if at + offset + struct.calcsize(fmt) <= len(data):
        (old,) = struct.unpack_from("<" + fmt, data, at + offset)
        struct.pack_into("<" + fmt, data, at + offset, field_value(rng, fmt, old))


def rezipped(base: bytes, pickled: bytes) -> bytes:
    """The base file with its ``data.pkl`` replaced (CRCs and sizes made right)."""
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(base)) as source, zipfile.ZipFile(out, "w") as target:
        for info in source.infolist():
            data = pickled if info.filename.endswith("/data.pkl") else source.read(info)
            target.writestr(info.filename, data)
    return out.getvalue()


def base_pickle(base: bytes) -> bytes:
    with zipfile.ZipFile(io.BytesIO(base)) as source:
        name = next(n for n in source.namelist() if n.endswith("/data.pkl"))
        return source.read(name)


INT_OPS = ("BININT", "BININT1", "BININT2")


def tensor_ints(ops: list) -> list[int]:
    """The places of the ints that place a tensor in its storage: torch.save writes
    ``_rebuild_tensor_v2(storage, offset, size, stride, requires_grad, hooks)``, so they
    are the ints after a storage's persistent id and before ``requires_grad``."""
    places, inside = [], False
    for i, (op, _, _) in enumerate(ops):
        if op.name == "BINPERSID":
            inside = True
        elif op.name in ("NEWFALSE", "NEWTRUE"):
            inside = False
        elif inside and op.name in INT_OPS:
            places.append(i)
    return places


def pickle_int(pickled: bytes, rng: random.Random, *, tensors: bool) -> bytes:
    """One int opcode of the pickle (of a tensor's place in its storage, with ``tensors``)
    set to a hostile value, re-encoded as pickle does."""
    ops = [(op, arg, pos) for op, arg, pos in pickletools.genops(pickled)]
    places = [i for i, (op, _, _) in enumerate(ops) if op.name in INT_OPS]
    i = rng.choice(tensor_ints(ops) if tensors else places)
    op, old, pos = ops[i]
    end = ops[i + 1][2]
    value = rng.choice([*HOSTILE_INTS, old * 2, old + 1, -old])
    return pickled[:pos] + pickle.dumps(value, protocol=2)[2:-1] + pickled[end:]


def flipped(data: bytes, rng: random.Random, start: int = 0, end: int | None = None) -> bytes:
    """1 to 4 bytes of ``data[start:end]`` set to random values."""
    out = bytearray(data)
    end = len(out) if end is None else end
    for _ in range(rng.randint(1, 4)):
        out[rng.randrange(start, end)] = rng.randrange(256)
    return bytes(out)


def mutant(base: bytes, seed: int, index: int) -> tuple[str, bytes]:
    """Mutant ``index`` of ``base`` for ``seed``: (what was done, its bytes)."""
    rng = random.Random(seed * 1_000_003 + index)
    kind = MUTATIONS[index % len(MUTATIONS)]
    if kind == "truncate":
        cut = rng.choice([rng.randrange(len(base)), len(base) - rng.randrange(1, 4096)])
        return f"truncate to {cut} bytes", base[:cut]
    if kind == "pickle_bytes":
        return "bytes of data.pkl changed", rezipped(base, flipped(base_pickle(base), rng))
    if kind in ("pickle_int", "tensor_int"):
        changed = pickle_int(base_pickle(base), rng, tensors=kind == "tensor_int")
        return f"{kind} of data.pkl changed", rezipped(base, changed)
    data = bytearray(base)
    if kind == "directory":
        signature, fields = rng.choice(
            [(b"PK\x01\x02", DIRECTORY_FIELDS), (b"PK\x03\x04", LOCAL_FIELDS)]
        )
        places = [m.start() for m in re.finditer(re.escape(signature), data)]
        at, field = rng.choice(places), rng.choice(fields)
        set_field(data, at, field, rng)
        return f"{signature!r} entry at {at}, field {field} changed", bytes(data)
    if kind == "end_record":
        signature, fields = rng.choice([(b"PK\x05\x06", END_FIELDS), (b"PK\x06\x06", END64_FIELDS)])
        at, field = data.rfind(signature), rng.choice(fields)
        set_field(data, at, field, rng)
        return f"{signature!r} end record field {field} changed", bytes(data)
    return "bytes changed anywhere", flipped(base, rng)


def outcome(path: Path) -> tuple[str, str]:
    """What importing one file gives, as import-model would report it."""
    from garnet_viz.commands.runner import ERRORS
    from garnet_viz.model.authors import authors_network

    try:
        authors_network(path)
    except ERRORS as err:
        text = str(err)
        one_line = "\n" not in text and str(path) in text
        return ("refused" if one_line else "bad-message"), text[:300]
    except Exception as err:  # what the command would print as a traceback
        return "traceback", f"{type(err).__name__}: {err}"[:300]
    return "imported", ""


def work(base_path: Path, folder: Path, seed: int, start: int, count: int) -> None:
    base = base_path.read_bytes()
    path = folder / "no_01.pth"
    for index in range(start, start + count):
        what, data = mutant(base, seed, index)
        path.write_bytes(data)
        print(f"start {index}", file=sys.stderr, flush=True)  # the last one, if this dies
        found, message = outcome(path)
        line = {"index": index, "mutation": what, "outcome": found, "message": message}
        print(json.dumps(line), flush=True)


if __name__ == "__main__":
    base_file, workdir, seed_, start_, count_ = sys.argv[1:6]
    work(Path(base_file), Path(workdir), int(seed_), int(start_), int(count_))
