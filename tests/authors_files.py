"""Files in the form of the authors' artefacts, made here: a whole pickled
``TripletNet(ResNet18_Embedding())`` saved from ``__main__`` beside a stand-in
``torchvision.models.resnet`` (the structure of the authors' code, random weights), state
dicts of their names and shapes made in this process, and CSVs in the layout of their
published embeddings. Nothing of theirs is copied or committed."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import torch

AUTHORS_SCRIPT = """
import sys, types
import torch
from torch import nn

resnet = types.ModuleType("torchvision.models.resnet")
sys.modules.update({"torchvision": types.ModuleType("torchvision"),
                    "torchvision.models": types.ModuleType("torchvision.models"),
                    "torchvision.models.resnet": resnet})


class BasicBlock(nn.Module):
    expansion = 1

    def __init__(self, inplanes, planes, stride=1, downsample=None):
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(planes, planes, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.downsample = downsample
        self.stride = stride

    def forward(self, x):
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        return self.relu(self.bn2(self.conv2(out)) + identity)


BasicBlock.__module__ = "torchvision.models.resnet"
resnet.BasicBlock = BasicBlock


def layer(inp, out, stride):
    down = None
    if stride != 1 or inp != out:
        down = nn.Sequential(nn.Conv2d(inp, out, 1, stride, bias=False), nn.BatchNorm2d(out))
    return nn.Sequential(BasicBlock(inp, out, stride, down), BasicBlock(out, out))


class ResNet18_Embedding(nn.Module):
    def __init__(self, classes=2):
        super().__init__()
        self.features = nn.Sequential(
            nn.Conv2d(3, 64, 7, 2, 3, bias=False), nn.BatchNorm2d(64), nn.ReLU(inplace=True),
            nn.MaxPool2d(3, 2, 1), layer(64, 64, 1), layer(64, 128, 2), layer(128, 256, 2),
            layer(256, 512, 2))
        self.features[0] = nn.Conv2d(
            1, 64, kernel_size=(7, 7), stride=(2, 2), padding=(3, 3), bias=False)
        self.fc = nn.Sequential(nn.Linear(512 * 8 * 8, 256), nn.PReLU(), nn.Linear(256, 256),
                                nn.PReLU(), nn.Linear(256, classes))

    def forward(self, x):
        output = self.features(x)
        output = output.reshape(output.shape[0], -1)
        return self.fc(output)

    def get_emdding(self, x):
        return self.forward(x)


class TripletNet(nn.Module):
    def __init__(self, embedding_net):
        super().__init__()
        self.embedding_net = embedding_net

    def forward(self, x1, x2, x3):
        return self.embedding_net(x1), self.embedding_net(x2), self.embedding_net(x3)

    def get_emdding(self, x):
        return self.embedding_net(x)


path, kind, seed, classes = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
torch.manual_seed(seed)
model = TripletNet(ResNet18_Embedding(classes))
with torch.no_grad():  # statistics and slopes that are not the defaults
    for m in model.modules():
        if isinstance(m, nn.BatchNorm2d):
            m.running_mean.uniform_(-0.2, 0.2)
            m.running_var.uniform_(0.5, 1.5)
            m.weight.uniform_(0.5, 1.5)
            m.bias.uniform_(-0.1, 0.1)
        elif isinstance(m, nn.PReLU):
            m.weight.uniform_(0.05, 0.4)
model.eval()
torch.save(model if kind == "whole" else model.state_dict(), path)
x = (torch.rand(3, 1, 256, 256) - 0.00586554) / 0.03234654  # normalised 256x256 inputs
with torch.no_grad():
    torch.save({"x": x, "points": model.get_emdding(x)}, path + ".expected")
"""


def write_authors_model(path: Path, kind: str = "whole", seed: int = 0, classes: int = 2) -> Path:
    """An authors-style model file (``kind`` "whole": ``torch.save(model)``; "state":
    its state dict) and beside it ``PATH.expected``: inputs and the original's points."""
    done = subprocess.run(
        [sys.executable, "-c", AUTHORS_SCRIPT, str(path), kind, str(seed), str(classes)],
        capture_output=True,
        text=True,
    )
    assert done.returncode == 0, done.stderr
    return path


def authors_name(name: str) -> str:
    """The authors' name of a GarNet tensor (``backbone.layer1.0.conv1.weight`` ->
    ``embedding_net.features.4.0.conv1.weight``, ``head.1.weight`` ->
    ``embedding_net.fc.0.weight``)."""
    part, rest = name.split(".", 1)
    index, rest = rest.split(".", 1)
    if part == "head":
        return f"embedding_net.fc.{int(index) - 1}.{rest}"
    feature = {"conv1": 0, "bn1": 1}.get(index)
    return f"embedding_net.features.{feature if feature is not None else int(index[-1]) + 3}.{rest}"


def authors_state(side: int = 8, seed: int = 0) -> dict[str, torch.Tensor]:
    """A state dict with the authors' names and shapes, its head for frames of 32 x
    ``side`` pixels: every tensor a view of one random storage (values 0.01-0.03), so the
    file holds a whole network in 10 MB; ``num_batches_tracked`` is 0."""
    from garnet_viz.model.network import GarNet

    with torch.device("meta"):
        shapes = {k: v.shape for k, v in GarNet(32 * side).state_dict().items()}
    generator = torch.Generator().manual_seed(seed)
    pool = torch.rand(max(math.prod(s) for s in shapes.values()), generator=generator)
    pool = pool * 0.02 + 0.01
    return {
        authors_name(name): (
            torch.tensor(0)
            if name.endswith("num_batches_tracked")
            else pool[: math.prod(s)].view(s)
        )
        for name, s in shapes.items()
    }


PUBLISHED_HEADER = "no,x,y,shape_labels,video_labels"


def write_published_map(
    path: Path, fold: int, videos: int = 2, frames: int = 22, bad_rows: int = 0, far: float = 0.0
) -> Path:
    """A CSV in the layout of the authors' published maps: per shape number 1-5, three
    training garments x ``videos`` runs of ``frames`` rows (video numbers restart per
    garment), points around a centre per shape; then ``bad_rows`` rows holding only ``no``
    and ``x``, as one of the published files has. ``far`` moves shape 5 that far right."""
    import numpy as np

    rng = np.random.default_rng(fold)
    centres = {1: (-2.0, 0.0), 2: (0.0, 2.0), 3: (2.0, 0.0), 4: (0.0, -2.0), 5: (far, 0.0)}
    lines = [PUBLISHED_HEADER]
    for shape in range(1, 6):
        for _garment in range(3):
            for video in range(1, videos + 1):
                for x, y in rng.normal(centres[shape], 0.35, (frames, 2)):
                    lines.append(f"{shape},{x:.10f},{y:.10f},{shape},{video}")
    lines += [f"6,{rng.normal():.10f},,," for _ in range(bad_rows)]
    path.write_text("\n".join(lines) + "\n")
    return path
