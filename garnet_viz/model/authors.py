"""The authors' model files, read without running their code.

The authors' scripts save whole pickled models (``torch.save(model)`` of a
``TripletNet(ResNet18_Embedding())``, see docs/guides/real-data.md); a lab may also
hold plain state dicts of them. Unpickling such a file with ``weights_only=False`` runs
whatever it holds, so it is read by torch's own weights-only unpickler with an allowlist:
torch's layers, torchvision's ``BasicBlock`` and the authors' two class names (under
whatever module they were saved from) are rebuilt as plain containers of their parameters;
every other global is refused by name before anything is unpickled. torchvision is not
imported. The parameters are then renamed onto :class:`GarNet` and shape-checked.
"""

from __future__ import annotations

import hashlib
import io
import pickletools
import re
import zipfile
from pathlib import Path

import torch
from torch import nn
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
# what torch's weights-only unpickler rebuilds by itself: tensors, storages, containers
TORCH_DATA = re.compile(
    r"torch\.(\w+Storage|_utils\._rebuild_tensor_v2|_utils\._rebuild_parameter"
    r"|_utils\._rebuild_parameter_with_state|Size|device)"
    r"|collections\.OrderedDict|(__builtin__|builtins)\.(set|dict|list|tuple)"
)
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


class _StateHolder(nn.Module):
    """A module rebuilt from a pickle as a container of its parameters, buffers and
    submodules only: it has none of the original's code, so it cannot run."""

    def forward(self, *args, **kwargs):
        raise RuntimeError("a module read from the authors' file holds weights only")


def pickle_globals(path: Path) -> list[str]:
    """Every global (``module.name``) a torch file's pickle refers to, read from its opcodes
    without unpickling anything: what the file would import and call if loaded blindly."""
    data = path.read_bytes()
    if zipfile.is_zipfile(io.BytesIO(data)):
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            name = next((n for n in archive.namelist() if n.endswith("data.pkl")), None)
            if name is None:
                raise ValueError(f"{path}: a zip file without a pickle: not a torch file")
            data = archive.read(name)
    return sorted(_globals_in(data))


def _globals_in(data: bytes) -> set[str]:
    """The GLOBAL and STACK_GLOBAL names of the pickles at the start of ``data`` (a legacy
    torch file holds several, then raw storage bytes)."""
    found: set[str] = set()
    stream = io.BytesIO(data)
    while stream.tell() < len(data):
        strings: list[str] = []
        memo: dict[int, str] = {}
        try:
            for op, arg, _ in pickletools.genops(stream):
                if op.name == "GLOBAL":
                    found.add(arg.replace(" ", "."))
                elif op.name == "STACK_GLOBAL" and len(strings) >= 2:
                    found.add(f"{strings[-2]}.{strings[-1]}")
                elif isinstance(arg, str) and "UNICODE" in op.name:
                    strings.append(arg)
                elif op.name == "MEMOIZE" and strings:
                    memo[len(memo)] = strings[-1]
                elif op.name in ("BINGET", "LONG_BINGET", "GET") and arg in memo:
                    strings.append(memo[arg])
        except Exception:  # the raw bytes after a legacy file's pickles
            break
    return found


def _allowlist(path: Path, names: list[str]) -> list:
    """The classes the unpickler may rebuild for this file; ValueError naming every other
    global the file refers to."""
    layers = {f"{c.__module__}.{c.__name__}": c for c in TORCH_LAYERS}
    allowed, refused = [], []
    for name in names:
        if name in layers:
            allowed.append(layers[name])
        elif name == BLOCK or name.rsplit(".", 1)[-1] in AUTHORS_CLASSES:
            allowed.append((type(name.rsplit(".", 1)[-1], (_StateHolder,), {}), name))
        elif name in ("__builtin__.set", "builtins.set"):
            allowed.append(set)
        elif not TORCH_DATA.fullmatch(name):
            refused.append(name)
    if refused:
        raise ValueError(
            f"{path}: refused, nothing was loaded: the file refers to {', '.join(refused)}, "
            "which no GarNet model file needs (it would run code if loaded blindly)"
        )
    return allowed


def read_authors_state(path: str | Path) -> tuple[dict[str, torch.Tensor], str]:
    """The parameters and buffers of an authors' model file, by their names in it, and
    what the file was ("whole-model pickle" or "state dict")."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no model file at {path}")
    with torch.serialization.safe_globals(_allowlist(path, pickle_globals(path))):
        try:
            loaded = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as err:  # torch raises several types for a foreign or broken file
            raise ValueError(f"{path}: not a readable model file ({err})") from err
    if isinstance(loaded, dict) and isinstance(loaded.get("state_dict"), dict):
        loaded = loaded["state_dict"]
    if isinstance(loaded, nn.Module):
        return dict(loaded.state_dict()), "whole-model pickle"
    if isinstance(loaded, dict) and all(isinstance(v, torch.Tensor) for v in loaded.values()):
        return dict(loaded), "state dict"
    raise ValueError(f"{path}: holds a {type(loaded).__name__}, not a model or a state dict")


def garnet_name(name: str) -> str:
    """A parameter's name in :class:`GarNet` for its name in the authors' model
    (``embedding_net.features.4.0.conv1.weight`` -> ``backbone.layer1.0.conv1.weight``)."""
    parts = name.removeprefix("module.").removeprefix("embedding_net.").split(".")
    if parts[0] == "features" and parts[1] in FEATURE_NAMES:
        return ".".join(["backbone", FEATURE_NAMES[parts[1]], *parts[2:]])
    if parts[0] == "fc" and parts[1] in HEAD_NAMES:
        return ".".join(["head", HEAD_NAMES[parts[1]], *parts[2:]])
    return name


def authors_network(path: str | Path) -> tuple[GarNet, dict[str, str]]:
    """A :class:`GarNet` in eval mode holding an authors' model file's weights, and where
    they came from; ValueError naming the first tensor that does not fit."""
    path = Path(path)
    state, kind = read_authors_state(path)
    renamed = {garnet_name(k): (k, v) for k, v in state.items()}
    first = renamed.get("head.1.weight")
    if first is None:
        raise ValueError(f"{path}: no ResNet18_Embedding head (fc.0.weight) in the file")
    side = round((first[1].shape[1] / 512) ** 0.5)
    model = GarNet(32 * side)
    own = model.state_dict()
    extra = [theirs for name, (theirs, _) in renamed.items() if name not in own]
    if extra:
        raise ValueError(f"{path}: {extra[0]} has no place in GarNet: not the authors' structure")
    for name, tensor in own.items():
        if name not in renamed:
            raise ValueError(f"{path}: no tensor for {name} (GarNet's name) in the file")
        theirs, value = renamed[name]
        if value.shape != tensor.shape:
            raise ValueError(
                f"{path}: {theirs} has shape {tuple(value.shape)}, GarNet's {name} "
                f"{tuple(tensor.shape)}: not a GarNet model of the authors' structure"
            )
    model.load_state_dict({name: renamed[name][1] for name in own})
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return model.eval(), {"file": str(path), "sha256": digest, "format": kind}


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
