"""A checkpoint's metadata read without torch, so that a start that only checks which
networks are usable (and reads their cached points) never imports it.

A ``torch.save`` file is a zip whose ``data.pkl`` pickles the saved dictionary; its tensors
are calls of ``torch._utils._rebuild_tensor_v2`` on storages named by persistent ids. Here
that pickle is unpickled with a placeholder for every tensor and storage (their bytes are
never read) and nothing else callable but ``OrderedDict``. What this reader does not
rebuild (another global, a placeholder inside the metadata, a pickle too large, any fault)
makes it answer None: the caller then reads the file with torch, as before, so the
metadata is the same either way. The hardened reader of the authors' files is
``model.torch_zip``; this one reads only what ``model.checkpoints`` writes.
"""

from __future__ import annotations

import collections
import io
import pickle
import zipfile
from pathlib import Path
from typing import Any

MAX_PICKLE_BYTES = 8 << 20  # a checkpoint's pickle (metadata, and its tensors' records)
TENSOR_BUILDERS = frozenset(
    {
        "torch._utils._rebuild_tensor_v2",
        "torch._utils._rebuild_parameter",
        "torch._utils._rebuild_parameter_with_state",
    }
)


class _Placeholder:
    """A tensor or storage not rebuilt: only its place in the saved dictionary is kept."""

    __slots__ = ()

    def __call__(self, *args: Any) -> _Placeholder:
        return self


PLACEHOLDER = _Placeholder()


class _MetaUnpickler(pickle.Unpickler):
    """Unpickles ``data.pkl`` calling nothing but ``OrderedDict`` and the placeholder."""

    def find_class(self, module: str, name: str) -> Any:
        full = f"{module}.{name}"
        if full == "collections.OrderedDict":
            return collections.OrderedDict
        if full in TENSOR_BUILDERS or (module == "torch" and name.endswith("Storage")):
            return PLACEHOLDER
        raise pickle.UnpicklingError(f"{full}: not a global this reader rebuilds")

    def persistent_load(self, pid: Any) -> _Placeholder:
        return PLACEHOLDER  # a storage: its bytes stay in the zip


def _plain(value: Any) -> bool:
    """Whether ``value`` holds no placeholder (metadata is plain data)."""
    if isinstance(value, _Placeholder):
        return False
    if isinstance(value, dict):
        return all(_plain(k) and _plain(v) for k, v in value.items())
    if isinstance(value, list | tuple | set | frozenset):
        return all(_plain(v) for v in value)
    return True


def read_meta_without_torch(path: Path) -> dict[str, Any] | None:
    """The ``meta`` entry of the checkpoint at ``path``, or None where this reader cannot
    give it exactly as ``torch.load`` would (the caller then uses torch)."""
    try:
        with zipfile.ZipFile(path) as archive:
            pickles = [i for i in archive.infolist() if i.filename.endswith("/data.pkl")]
            if len(pickles) != 1 or pickles[0].file_size > MAX_PICKLE_BYTES:
                return None
            data = archive.read(pickles[0])
        saved = _MetaUnpickler(io.BytesIO(data), encoding="utf-8").load()
    except Exception:  # not a zip, a global refused, a broken pickle: torch decides
        return None
    meta = saved.get("meta") if isinstance(saved, dict) else None
    return meta if isinstance(meta, dict) and _plain(meta) else None
