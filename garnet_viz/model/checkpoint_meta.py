"""A checkpoint's metadata as one typed record, with the defaults for older files in one place.

A checkpoint stores its metadata as a plain dictionary (the file format, read by
``model.meta_reader`` without torch). :meth:`CheckpointMeta.from_dict` reads that dictionary,
giving each key a checkpoint written before it existed the value that checkpoint was used
with; :meth:`CheckpointMeta.as_dict` gives back the dictionary as stored (the same keys in
the same order, keys this class does not name kept as they were), so a file read and
written again holds what it held.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, fields
from typing import Any

from garnet_viz.errors import UnreadableFile
from garnet_viz.model.configs import own_seed

# keys every checkpoint has recorded since the first one
REQUIRED = (
    "task",
    "fold",
    "config",
    "modality",
    "input_size",
    "class_names",
    "label_fingerprint",
    "label_source",
    "database_fingerprint",
    "train_garments",
    "test_garments",
    "mean",
    "std",
    "version",
    "epochs",
    "train_seconds",
)


@dataclass(frozen=True, kw_only=True)
class CheckpointMeta:
    """What a checkpoint records of its network: the task, fold, recipe and data it was
    trained for, its normalisation and its training run. ``label_fingerprint`` is None for
    a task whose labels are not versioned, ``database_fingerprint`` None for a network
    imported from the authors' files (``imported_from`` says which file)."""

    task: str
    fold: int
    config: str
    modality: str
    input_size: int
    class_names: list[str]
    label_fingerprint: str | None
    label_source: str
    database_fingerprint: str | None
    train_garments: list[str]
    test_garments: list[str]
    mean: float
    std: float
    version: str
    epochs: int
    train_seconds: float
    # the training seed: for a file that records none, the train_config's, else the
    # config's own seed (an imported network's)
    seed: int
    # the share of the frame's height the input window takes around the garment
    # (0: the whole frame, as every checkpoint written before the field)
    garment_window: float = 0.0
    validation: str = "videos"
    validation_garments: list[str] = field(default_factory=list)
    train_config: dict[str, Any] = field(default_factory=dict)
    backbone_weights: str = ""
    backbone_from: str = ""
    frozen: bool = False
    # the CPU kernel level torch trained at (``avx512``, ``avx2``: see
    # ``model.provenance``); None before the field and for an imported network
    kernels: str | None = None
    # heads re-reading another network's point (0: a network of its own), or that
    # network's map taken as it is
    point_heads: int = 0
    share_map: bool = False
    imported_from: dict[str, Any] | None = None
    history: list[dict[str, Any]] = field(default_factory=list)
    # keys this class does not name, and the stored keys' order, for writing back
    extra: dict[str, Any] = field(default_factory=dict, repr=False)
    stored_keys: tuple[str, ...] = field(default=(), repr=False)

    @property
    def mirror_average(self) -> bool:
        """Whether the network's points average each frame with its mirror image (False
        for every checkpoint written before the setting, as they were used then)."""
        return bool(self.train_config.get("mirror_average", False))

    @classmethod
    def from_dict(cls, stored: dict[str, Any], *, source: str = "checkpoint") -> CheckpointMeta:
        """The metadata of a stored dictionary (copied, so the record owns its values);
        ``source`` names the file in the error for a dictionary that lacks a key."""
        missing = [key for key in REQUIRED if key not in stored]
        if missing:
            raise UnreadableFile(f"{source}: its metadata records no {', '.join(missing)}")
        stored = copy.deepcopy(stored)
        named = {f.name for f in fields(cls)} - {"extra", "stored_keys"}
        values = {key: value for key, value in stored.items() if key in named}
        values["seed"] = _seed(stored)
        if "garment_window" in stored:
            values["garment_window"] = float(stored["garment_window"])
        extra = {key: value for key, value in stored.items() if key not in named}
        return cls(**values, extra=extra, stored_keys=tuple(stored))

    def as_dict(self) -> dict[str, Any]:
        """The dictionary a checkpoint stores: the keys it was read with, in their order
        (a default supplied for an older file is not written), or, for a record built in
        code, every field this class names; then any key it does not name."""
        names = [f.name for f in fields(self) if f.name not in ("extra", "stored_keys")]
        keys = self.stored_keys or (*names, *self.extra)
        written = {}
        for key in keys:
            written[key] = self.extra[key] if key in self.extra else getattr(self, key)
        return copy.deepcopy(written)


def _seed(stored: dict[str, Any]) -> int:
    """The training seed a stored dictionary records (its config's own seed for an
    imported network, which records none)."""
    if "seed" in stored:
        return int(stored["seed"])
    recorded = stored.get("train_config", {}).get("seed")
    return int(recorded) if recorded is not None else own_seed(stored.get("config", ""))
