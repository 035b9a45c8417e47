"""GarNet's network: a ResNet-18 backbone with a 1-channel stem and a head to a 2-D point.

torchvision is not a dependency, so the backbone is written out here with torchvision's
parameter names (conv1, bn1, layer1..layer4 with their blocks and downsample), so that a
torchvision-format weights file a user has on disk loads as it is.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from garnet_viz.errors import UnreadableFile
from garnet_viz.model.point_reader import PointReader


class BasicBlock(nn.Module):
    """ResNet's two 3x3 convolutions with a shortcut."""

    def __init__(self, in_channels: int, channels: int, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, channels, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(channels)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(channels, channels, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(channels)
        self.downsample = None
        if stride != 1 or in_channels != channels:
            self.downsample = nn.Sequential(
                nn.Conv2d(in_channels, channels, 1, stride, bias=False), nn.BatchNorm2d(channels)
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        shortcut = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        return self.relu(self.bn2(self.conv2(out)) + shortcut)


class ResNet18Backbone(nn.Module):
    """ResNet-18 up to layer4 (no avgpool, no fc), taking 1-channel images."""

    def __init__(self) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(1, 64, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        widths = (64, 128, 256, 512)
        layers, in_channels = [], 64
        for i, width in enumerate(widths):
            stride = 1 if i == 0 else 2
            layers.append(
                nn.Sequential(BasicBlock(in_channels, width, stride), BasicBlock(width, width))
            )
            in_channels = width
        self.layer1, self.layer2, self.layer3, self.layer4 = layers

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        return self.layer4(self.layer3(self.layer2(self.layer1(x))))


class GarNet(nn.Module):
    """Backbone, flattened feature map, Linear-PReLU-Linear-PReLU-Linear to the 2-D point.

    With ``mirror_average`` the network in eval mode gives each frame the mean of its point
    and its mirror image's (left-right): for a network trained on mirrored frames half the
    time, the two are views of the same garment, and their mean is steadier than either
    (``docs/explanation/training.md``). Training mode is the plain network, so the loss
    sees each training frame once, as before.

    With ``point_heads`` the network is another task's network (its backbone and head,
    frozen) followed by a :class:`PointReader` of its point: a map placed from that task's
    map, fitted by ``garnet_viz.model.training`` without training the network itself. A
    shared map (``share_map``) is that network saved for another task, with no reader.
    """

    def __init__(
        self,
        input_size: int = 256,
        hidden: int = 256,
        mirror_average: bool = False,
        point_heads: int = 0,
    ):
        super().__init__()
        self.input_size = input_size
        self.mirror_average = mirror_average
        self.backbone = ResNet18Backbone()
        side = -(-input_size // 32)  # the backbone halves the size five times
        self.head = nn.Sequential(
            nn.Flatten(),
            nn.Linear(512 * side * side, hidden),
            nn.PReLU(),
            nn.Linear(hidden, hidden),
            nn.PReLU(),
            nn.Linear(hidden, 2),
        )
        self.reader = PointReader(point_heads) if point_heads else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.training or not self.mirror_average:
            points = self.head(self.backbone(x))
        else:
            points = self.head(self.backbone(torch.cat([x, x.flip(-1)])))
            points = points.view(2, -1, 2).mean(0)
        return self.map_points(points)

    def map_points(self, points: torch.Tensor) -> torch.Tensor:
        """Where the head's 2-D points land on this network's map: through the reader,
        or unchanged where there is none (a network of its own, or a shared map)."""
        return points if self.reader is None else self.reader(points)


def load_backbone_weights(model: GarNet, path: str | Path) -> list[str]:
    """Load a torchvision-format ResNet-18 state dict from a file into the backbone, or the
    backbone of a garnet_viz checkpoint (its ``backbone.`` weights; the head is ignored).

    A 3-channel conv1 is summed over its colour channels: for a grey image copied to three
    channels, the summed kernel gives the same response. fc weights are ignored. Returns the
    names loaded; raises ValueError naming missing or mis-shaped parameters.
    """
    state = torch.load(path, map_location="cpu", weights_only=True)
    if isinstance(state, dict) and "state_dict" in state:
        state = state["state_dict"]
    state = {
        k.removeprefix("module.").removeprefix("backbone."): v
        for k, v in state.items()
        if not k.startswith(("fc.", "head."))
    }
    conv1 = state.get("conv1.weight")
    if conv1 is not None and conv1.shape[1] == 3:
        state["conv1.weight"] = conv1.sum(dim=1, keepdim=True)
    own = model.backbone.state_dict()
    missing = sorted(set(own) - set(state))
    wrong = sorted(k for k in own if k in state and state[k].shape != own[k].shape)
    if missing or wrong:
        raise UnreadableFile(
            f"{path}: not a ResNet-18 state dict (missing {missing[:5]}, wrong shape {wrong[:5]})"
        )
    model.backbone.load_state_dict({k: state[k] for k in own})
    return sorted(own)


def freeze_backbone(model: GarNet, stem: bool = False) -> None:
    """Freeze the backbone except conv1, as the authors did with ImageNet weights, or
    with ``stem`` conv1 too, so that only the head trains."""
    for name, parameter in model.backbone.named_parameters():
        parameter.requires_grad = not stem and name.startswith("conv1.")
