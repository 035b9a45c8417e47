"""Training configurations by name: the authors' ``paper`` settings and a ``cpu`` one.

``paper`` follows the original (random offline triplets, 256x256, 30 epochs, batch 28).
``cpu`` is sized for a 2-core CPU (minutes a network: docs/reference/benchmarks.md): 64x64
input taken from a square window around
the garment (two thirds of the frame's height), 6 epochs of 50 balanced batches of 16
frames per class, batch-all in-batch triplet mining with the same loss (squared distances,
margin 1), left-right mirroring of half the training frames and a random zoom of each by up
to 15%, and in use each frame's point averaged with its mirror image's. It trains no weight
network: each fold's weight map is that fold's shape map, shared as it is (``share_map``),
with the weight bins' regions drawn on it; ``--set share_map=false`` trains a weight head on
the frozen shape backbone instead. The window, the zoom, the mirror averaging and the shared
map were chosen on validation garments, held out of each fold's training garments. See
docs/explanation/training.md for the evidence behind each choice; the settings no named
config uses are kept for reproducing the research record and listed in RESEARCH_OPTIONS.
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass

from garnet_viz.data.tasks import task_names
from garnet_viz.errors import UsageError

MININGS = ("random-offline", "batch-all")
# How a network computes: float32, or bfloat16 (autocast; fast on CPUs with AMX).
PRECISIONS = ("fp32", "bf16")
# What a training validates on: the last video of each training garment, or (to choose a
# recipe) one training garment per class held out of training.
VALIDATIONS = ("videos", "garments")
# How the live path runs a network (``garnet_viz.model.inference``).
RUNTIMES = ("onnx", "torchscript")
# The authors' statistics of their masked depth folder.
PAPER_MEAN, PAPER_STD = 0.00586554, 0.03234654


@dataclass(frozen=True)
class TrainConfig:
    """Everything that decides how a network is trained."""

    name: str
    input_size: int
    epochs: int
    steps_per_epoch: int | None  # None: one pass over the training frames per epoch
    batch: int  # triplets (paper) or frames per class (cpu, balanced batches)
    mining: str  # "random-offline" or "batch-all"
    lr: float = 1e-3
    lr_step: int = 8
    lr_gamma: float = 0.1
    margin: float = 1.0
    noise: float = 0.01
    hflip: float = 0.0  # probability of mirroring a training frame left-right
    scale: float = 0.0  # each training frame zoomed by a random factor in 1 +- scale
    stretch: float = 0.0  # and its width alone by a random factor in 1 +- stretch
    # 0: the network sees the whole frame; else a square of this share of the frame's
    # height centred on the garment (garnet_viz.data.frames.garment_window)
    garment_window: float = 0.0
    # "": every task trains its own backbone. A task's name (the cpu config's "shape"): the
    # other tasks take that task's network of the same fold as their backbone, frozen, and
    # train the head alone, as the authors froze an ImageNet backbone
    backbone_from: str = ""
    # with a frozen backbone: False, conv1 still trains (the authors' way); True, conv1 and
    # the batch-norm statistics stay as loaded too, so the head trains on exactly the
    # features of the network the backbone came from
    frozen_stem: bool = False
    # at use (eval mode), each frame's point is the mean of its and its mirror image's
    # (garnet_viz.model.network.GarNet); for networks trained with hflip
    mirror_average: bool = False
    # with backbone_from: 0, the task trains a head on the frozen backbone's features; K, it
    # keeps the other task's whole network, frozen, and fits K small heads on its 2-D point
    # (garnet_viz.model.point_reader), so that its map re-reads the other task's map
    point_heads: int = 0
    # with backbone_from: True, the task's map is the other task's map itself, unchanged
    # (its network saved for this task, no training): what the validation garments
    # preferred for the weight bins on the simulated database, and the cpu config's choice
    # since the 12 test folds of 3 seeds agreed (docs/explanation/training.md)
    share_map: bool = False
    normalisation: str = "paper"  # "paper": the authors' constants; "data": the fold's own
    seed: int = 42
    precision: str = "fp32"  # "bf16": the forward pass under bfloat16 autocast

    def __post_init__(self) -> None:
        """Refuse values no training can use, naming the field."""
        problems = {
            "input_size": self.input_size >= 32,  # the backbone halves it five times
            "epochs": self.epochs >= 1,
            "steps_per_epoch": self.steps_per_epoch is None or self.steps_per_epoch >= 1,
            "batch": self.batch >= 1,
            "mining": self.mining in MININGS,
            "normalisation": self.normalisation in ("paper", "data"),
            "lr": self.lr > 0,
            "hflip": 0 <= self.hflip <= 1,
            "scale": 0 <= self.scale < 1,
            "stretch": 0 <= self.stretch < 1,
            "garment_window": 0 <= self.garment_window <= 1,
            "backbone_from": self.backbone_from in ("", *task_names()),
            "noise": self.noise >= 0,
            "precision": self.precision in PRECISIONS,
            # heads on a point need another task's network to give it
            "point_heads": self.point_heads == 0 or (self.point_heads > 0 and self.backbone_from),
            # a shared map is the other task's map as it is: no heads to fit on it (without
            # backbone_from there is no other map, and every task trains its own)
            "share_map": not (self.share_map and self.point_heads),
        }
        for name, ok in problems.items():
            if not ok:
                raise UsageError(
                    f"training config {self.name!r}: bad {name} {getattr(self, name)!r}"
                )

    def backbone_task_for(self, task: str) -> str:
        """The task whose network of the same fold ``task`` takes as its backbone, or ""
        (the config names none, or ``task`` is that task: it trains its own)."""
        return "" if self.backbone_from == task else self.backbone_from

    def as_dict(self) -> dict:
        """The config as plain values, for checkpoints."""
        return asdict(self)


CONFIGS: dict[str, TrainConfig] = {
    "paper": TrainConfig("paper", 256, 30, None, 28, "random-offline"),
    "cpu": TrainConfig(
        "cpu",
        64,
        6,
        50,
        16,
        "batch-all",
        lr_step=4,
        normalisation="data",
        hflip=0.5,
        scale=0.15,
        garment_window=2 / 3,
        backbone_from="shape",
        frozen_stem=True,  # for a weight network of its own (--set share_map=false)
        mirror_average=True,
        share_map=True,
    ),
}


# Settings that no named config uses, kept so that the research record
# (docs/research/training.md) can be reproduced with ``--set KEY=VALUE``: what each was for.
RESEARCH_OPTIONS = {
    "stretch": "a random stretch of a training frame's width alone, besides the zoom; "
    "tried as augmentation on validation garments and not adopted",
    "point_heads": "K small heads fitted on the shape network's 2-D point as the weight map "
    "(garnet_viz.model.point_reader), with share_map=false; measured below the shared map",
    "share_map=false": "a weight network of its own: a head on the frozen shape backbone "
    "(frozen_stem keeps conv1 and the batch-norm statistics as loaded); better than the shared "
    "map with the authors' per-category bins",
    "precision=bf16": "the training forward pass under bfloat16 autocast; slower than fp32 "
    "on CPUs without AMX or AVX512-BF16",
}


def own_seed(config_name: str) -> int:
    """The seed a named config trains with unless told another (``--seeds``, ``--set
    seed=S``): its networks keep the plain file name. A config the table does not name (an
    imported network's) has the field's default."""
    known = CONFIGS.get(config_name)
    return known.seed if known is not None else TrainConfig.seed


def with_overrides(config: TrainConfig, overrides: dict[str, str]) -> TrainConfig:
    """The config with some fields set from text (``{"input_size": "96"}``), each parsed
    as its field's type; for trying a recipe without adding a named config. An unknown
    field or a value its type cannot take is refused, naming it."""
    settable = sorted(f.name for f in dataclasses.fields(TrainConfig) if f.name != "name")
    values = {}
    for key, text in overrides.items():
        if key not in settable:
            raise UsageError(f"unknown training setting {key!r}: expected one of {settable}")
        current = getattr(config, key)
        if text.lower() == "none" and key == "steps_per_epoch":
            values[key] = None
            continue
        kind = type(current) if current is not None else int
        try:
            values[key] = _parse_bool(text) if kind is bool else kind(text)
        except ValueError:
            raise UsageError(f"training setting {key}={text!r}: expected {kind.__name__}") from None
    return dataclasses.replace(config, **values)


def _parse_bool(text: str) -> bool:
    """``true`` or ``false`` (any case); ValueError otherwise (``bool("false")`` is True)."""
    if text.lower() not in ("true", "false"):
        raise ValueError(text)
    return text.lower() == "true"


def get_config(name: str, epochs: int | None = None) -> TrainConfig:
    """A named config, optionally with another number of epochs."""
    if name not in CONFIGS:
        raise UsageError(f"unknown config {name!r}: expected one of {sorted(CONFIGS)}")
    config = CONFIGS[name]
    if epochs is not None:
        if epochs < 1:
            raise UsageError(f"epochs {epochs}: expected at least 1")
        config = dataclasses.replace(config, epochs=epochs)
    return config
