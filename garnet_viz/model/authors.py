"""The authors' model files, read without running their code, and never past the size of
the network they describe.

The authors' scripts save whole pickled models (``torch.save(model)`` of a
``TripletNet(ResNet18_Embedding())``, see docs/guides/real-data.md); a lab may also hold
plain state dicts of them. Such a file is read by :mod:`garnet_viz.model.torch_zip`, never
by ``torch.load``. Every global its pickle names is listed first: all but torch's layers,
torchvision's ``BasicBlock``, the authors' two class names (under whatever module they were
saved from) and torch's tensors and containers are refused by name before anything is
unpickled. Those classes are rebuilt as records of their attributes, only the way
``torch.save`` writes a module, so none of their code runs and none is called with the
file's arguments. No file may hold more than the largest network accepted (a head for
512x512 frames), which the zip directory and the pickle's storage records show before
anything is read. The tensors are then renamed onto :class:`GarNet`, their shapes checked
against the network the head's size describes before any network is built, and their
values: a non-finite weight or a negative running variance is refused by name.
torchvision is not imported.
"""

from __future__ import annotations

import functools
import hashlib
import math
from pathlib import Path

import torch
from torch.nn.modules import (
    activation,
    batchnorm,
    container,
    conv,
    dropout,
    flatten,
    linear,
    pooling,
)

from garnet_viz import __version__
from garnet_viz.data.labels import class_names
from garnet_viz.data.layout import SHAPES, split_garment_id
from garnet_viz.model.checkpoints import checkpoint_name, save_checkpoint
from garnet_viz.model.configs import PAPER_MEAN, PAPER_STD, get_config
from garnet_viz.model.network import GarNet
from garnet_viz.model.torch_zip import (
    DATA_GLOBALS,
    MAX_PICKLE_BYTES,
    Limits,
    ModuleRecord,
    TensorRecord,
    TorchFileError,
    TorchZip,
)

AUTHORS_CLASSES = ("TripletNet", "ResNet18_Embedding")
BLOCK = "torchvision.models.resnet.BasicBlock"
TORCH_LAYERS = (
    conv.Conv2d,
    batchnorm.BatchNorm2d,
    activation.ReLU,
    activation.PReLU,
    pooling.MaxPool2d,
    container.Sequential,
    linear.Linear,
    flatten.Flatten,
    dropout.Dropout,
)
LAYER_NAMES = frozenset(f"{c.__module__}.{c.__name__}" for c in TORCH_LAYERS)
# the widest head accepted: one for 512x512 frames (the authors' is for 256x256)
LARGEST_INPUT = 512
# a batch-norm layer's batch counter is one int64; a storage behind it of more is refused
MAX_COUNTER_ELEMENTS = 64
# TripletNet > ResNet18_Embedding > features > layerN > block > downsample: 5 levels
MAX_DEPTH = 8
# ResNet18_Embedding.features is torchvision's ResNet-18 children without avgpool and fc
FEATURE_NAMES = {
    "0": "conv1",
    "1": "bn1",
    "4": "layer1",
    "5": "layer2",
    "6": "layer3",
    "7": "layer4",
}
# its fc: Linear, PReLU, Linear, PReLU, Linear; GarNet's head puts a Flatten first
HEAD_NAMES = {str(i): str(i + 1) for i in range(5)}


def is_module_class(name: str) -> bool:
    """Whether a global (``module.name``) is a module class an authors' file may hold."""
    return name in LAYER_NAMES or name == BLOCK or name.rsplit(".", 1)[-1] in AUTHORS_CLASSES


@functools.lru_cache(maxsize=8)
def garnet_shapes(input_size: int) -> dict[str, tuple[int, ...]]:
    """Each tensor's shape in :class:`GarNet` for ``input_size`` frames, from a network on
    the meta device: nothing is allocated."""
    with torch.device("meta"):
        return {k: tuple(v.shape) for k, v in GarNet(input_size).state_dict().items()}


def file_limits() -> Limits:
    """The most an authors' file may hold: the elements of the largest network accepted,
    8 bytes each (float64, the widest dtype a weight is saved in), and a pickle."""
    elements = sum(math.prod(shape) for shape in garnet_shapes(LARGEST_INPUT).values())
    return Limits(elements=elements, bytes=8 * elements + MAX_PICKLE_BYTES)


def pickle_globals(path: str | Path) -> list[str]:
    """Every global (``module.name``) a torch file's pickle refers to, read from its opcodes
    without unpickling anything: what the file would import and call if loaded blindly."""
    with TorchZip.open(path, file_limits()) as file:
        return file.globals()


def _refuse_foreign_globals(path: Path, names: list[str]) -> None:
    """TorchFileError naming every global that no GarNet model file needs."""
    refused = [n for n in names if not is_module_class(n) and n not in DATA_GLOBALS]
    if refused:
        raise TorchFileError(
            path,
            f"refused, nothing was loaded: the file refers to {', '.join(refused)}, "
            "which no GarNet model file needs (it would run code if loaded blindly)",
        )


def _module_tensors(path: Path, root: ModuleRecord) -> dict[str, TensorRecord]:
    """A whole pickled model's parameters and persistent buffers by their state-dict names,
    read from its modules' attributes as ``Module.state_dict`` names them."""
    found: dict[str, TensorRecord] = {}
    seen: set[int] = set()
    stack = [("", root, 0)]
    while stack:
        prefix, module, depth = stack.pop()
        if id(module) in seen or depth > MAX_DEPTH:
            raise TorchFileError(
                path, f"refused: module {prefix or 'the model'} repeats or nests too deep"
            )
        seen.add(id(module))
        attributes = module.__dict__.get("attributes", {})
        hidden = attributes.get("_non_persistent_buffers_set", set())
        if not isinstance(hidden, set | frozenset):
            raise TorchFileError(path, f"refused: {module.saved_as} has odd buffer names")
        for group in ("_parameters", "_buffers"):
            for name, value in _named(path, attributes.get(group, {}), prefix + group).items():
                if value is None or (group == "_buffers" and name in hidden):
                    continue
                if not isinstance(value, TensorRecord):
                    raise TorchFileError(path, f"refused: {prefix}{name} is not a tensor")
                found[prefix + name] = value
        for name, child in _named(
            path, attributes.get("_modules", {}), prefix + "_modules"
        ).items():
            if child is not None and not isinstance(child, ModuleRecord):
                raise TorchFileError(path, f"refused: {prefix}{name} is not a module")
            if child is not None:
                stack.append((f"{prefix}{name}.", child, depth + 1))
    return found


def _named(path: Path, value: object, where: str) -> dict:
    """A module's dict of parameters, buffers or submodules, keyed by names."""
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise TorchFileError(path, f"refused: {where} is not a dict of names")
    return value


def read_authors_records(file: TorchZip) -> tuple[dict[str, TensorRecord], str]:
    """The tensors of an opened authors' model file, by their names in it (their bytes not
    read), and what the file was ("whole-model pickle" or "state dict")."""
    _refuse_foreign_globals(file.path, file.globals())
    loaded = file.load(is_module_class)
    if isinstance(loaded, dict) and isinstance(loaded.get("state_dict"), dict):
        loaded = loaded["state_dict"]
    if isinstance(loaded, ModuleRecord):
        return _module_tensors(file.path, loaded), "whole-model pickle"
    if isinstance(loaded, dict) and all(
        isinstance(k, str) and isinstance(v, TensorRecord) for k, v in loaded.items()
    ):
        return dict(loaded), "state dict"
    raise TorchFileError(file.path, f"holds a {type(loaded).__name__}, not a model or a state dict")


def garnet_name(name: str) -> str:
    """A parameter's name in :class:`GarNet` for its name in the authors' model
    (``embedding_net.features.4.0.conv1.weight`` -> ``backbone.layer1.0.conv1.weight``)."""
    parts = name.removeprefix("module.").removeprefix("embedding_net.").split(".")
    if len(parts) > 1 and parts[0] == "features" and parts[1] in FEATURE_NAMES:
        return ".".join(["backbone", FEATURE_NAMES[parts[1]], *parts[2:]])
    if len(parts) > 1 and parts[0] == "fc" and parts[1] in HEAD_NAMES:
        return ".".join(["head", HEAD_NAMES[parts[1]], *parts[2:]])
    return name


def _renamed(path: Path, records: dict[str, TensorRecord]) -> dict[str, tuple[str, TensorRecord]]:
    """GarNet's name -> (the file's name, its tensor); two tensors for one name refused."""
    renamed: dict[str, tuple[str, TensorRecord]] = {}
    for theirs, record in records.items():
        name = garnet_name(theirs)
        if name in renamed:
            raise TorchFileError(path, f"{theirs} and {renamed[name][0]} are both GarNet's {name}")
        renamed[name] = (theirs, record)
    return renamed


def input_size_of(path: Path, renamed: dict[str, tuple[str, TensorRecord]]) -> int:
    """The input size the file's head was made for: its first Linear takes 512 x k x k
    features, the backbone's map of a 32k x 32k frame."""
    if "head.1.weight" not in renamed:
        raise TorchFileError(path, "no ResNet18_Embedding head (fc.0.weight) in the file")
    theirs, record = renamed["head.1.weight"]
    features = record.shape[1] if len(record.shape) == 2 else 0
    side = math.isqrt(features // 512)
    if features != 512 * side * side or not 1 <= side <= LARGEST_INPUT // 32:
        raise TorchFileError(
            path,
            f"{theirs} has shape {record.shape}: a ResNet-18 head takes 512 x k x k features "
            f"(a frame of 32k x 32k pixels, k from 1 to {LARGEST_INPUT // 32})",
        )
    return 32 * side


def _check_shapes(path: Path, renamed: dict[str, tuple[str, TensorRecord]], size: int) -> None:
    """TorchFileError naming the first tensor that has no place in, is missing from or does
    not fit GarNet for ``size`` frames: checked before any network is built."""
    own = garnet_shapes(size)
    extra = [theirs for name, (theirs, _) in renamed.items() if name not in own]
    if extra:
        raise TorchFileError(path, f"{extra[0]} has no place in GarNet: not the authors' structure")
    for name, shape in own.items():
        if name not in renamed:
            raise TorchFileError(path, f"no tensor for {name} (GarNet's name) in the file")
        theirs, record = renamed[name]
        if record.shape != shape:
            raise TorchFileError(
                path,
                f"{theirs} has shape {record.shape}, GarNet's {name} {shape}: not a GarNet "
                "model of the authors' structure",
            )


def _read_values(file: TorchZip, theirs: str, name: str, record: TensorRecord) -> torch.Tensor:
    """A tensor's values as GarNet holds them (float32 weights, read as float32 a chunk at a
    time), its dtype and storage checked before anything is read: weights of another
    dtype than a float, and a batch counter over more than ``MAX_COUNTER_ELEMENTS``
    (GarNet's is one number), are refused by the file's name for them."""
    if name.endswith("num_batches_tracked"):
        if record.storage.elements > MAX_COUNTER_ELEMENTS:
            raise TorchFileError(
                file.path,
                f"refused: {theirs} is a view of a storage of {record.storage.elements} "
                "elements: a batch counter is one number",
            )
        return file.tensor(record)
    if not record.dtype.is_floating_point:
        raise TorchFileError(
            file.path, f"refused: {theirs} holds {record.dtype} values, not numbers"
        )
    return _checked_values(file.path, theirs, name, file.tensor(record, torch.float32))


def _checked_values(path: Path, theirs: str, name: str, value: torch.Tensor) -> torch.Tensor:
    """A float32 tensor, refused by the file's name for it where it holds what no trained
    network does: values that are not finite numbers, or a negative batch-norm variance
    (either maps every frame to NaN)."""
    # a finite sum has no NaN or infinity in it; one that is not is counted
    bad = 0 if torch.isfinite(value.sum()) else int((~torch.isfinite(value)).sum())
    if bad:
        raise TorchFileError(
            path,
            f"refused: {theirs} holds {bad} of {value.numel()} values that are not finite "
            "numbers (NaN or infinity, in float32): the network would map every frame to NaN",
        )
    if name.endswith("running_var") and bool((value < 0).any()):
        raise TorchFileError(
            path,
            f"refused: {theirs} holds negative variances (the lowest {value.min().item():.3g}):"
            " the network would map every frame to NaN",
        )
    return value


def authors_network(path: str | Path) -> tuple[GarNet, dict[str, str]]:
    """A :class:`GarNet` in eval mode holding an authors' model file's weights, and where
    they came from; TorchFileError (a ValueError) naming the file and what was refused."""
    path = Path(path)
    with TorchZip.open(path, file_limits()) as file:
        records, kind = read_authors_records(file)
        renamed = _renamed(path, records)
        size = input_size_of(path, renamed)
        _check_shapes(path, renamed, size)
        weights = {
            name: _read_values(file, theirs, name, record)
            for name, (theirs, record) in renamed.items()
        }
    model = GarNet(size)
    model.load_state_dict(weights)
    return model.eval(), {"file": str(path), "sha256": file_sha256(path), "format": kind}


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file, read a MB at a time (a model file may be hundreds of MB)."""
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        while chunk := handle.read(1 << 20):
            digest.update(chunk)
    return digest.hexdigest()


def import_authors_model(
    path: str | Path, task: str, fold: int, modality: str = "depth", out: str | Path = "checkpoints"
) -> Path:
    """Write an authors' model file as a garnet_viz checkpoint of the ``paper`` config
    (loadable with ``weights_only=True``) for ``task`` and ``fold``; returns its path.

    The file says nothing of the data it was trained on, so the checkpoint is tied to no
    database (any database of the authors' layout may use it) and records the authors'
    protocol: fold K tests garment K of every shape and trains on the others."""
    model, source = authors_network(path)
    garments = [f"{shape}_{g}" for shape in SHAPES for g in range(1, 5)]
    tested = [g for g in garments if split_garment_id(g)[1] == fold]
    meta = {
        "task": task,
        "fold": fold,
        "config": "paper",
        "modality": modality,
        "input_size": model.input_size,
        "garment_window": 0.0,
        "class_names": list(class_names(task)),
        "label_fingerprint": None,
        "label_source": "the authors' (not recorded in the file)",
        "database_fingerprint": None,
        "train_garments": [g for g in garments if g not in tested],
        "validation": "the authors' (not recorded in the file)",
        "validation_garments": [],
        "test_garments": tested,
        "mean": PAPER_MEAN,
        "std": PAPER_STD,
        "train_config": get_config("paper").as_dict(),
        "backbone_weights": "",
        "backbone_from": "",
        "frozen": False,
        "imported_from": source,
        "epochs": 0,
        "train_seconds": 0.0,
        "history": [],
        "version": __version__,
    }
    target = Path(out) / checkpoint_name(task, fold, "paper", modality)
    target.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(target, model, meta)
    return target
