"""A network prepared for fast CPU inference, giving the same points to float tolerance.

BatchNorm is folded into the preceding convolutions (torch's ``fuse_conv_bn_eval``) and
activations run channels-last, which oneDNN prefers on x86 CPUs.
"""

from __future__ import annotations

import copy

import torch
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from garnet_viz.model.network import BasicBlock, GarNet


def _fold(parent: nn.Module, conv_name: str, bn_name: str) -> None:
    conv, bn = getattr(parent, conv_name), getattr(parent, bn_name)
    setattr(parent, conv_name, fuse_conv_bn_eval(conv, bn))
    setattr(parent, bn_name, nn.Identity())


def fused_for_inference(model: GarNet) -> GarNet:
    """An eval-mode copy with every BatchNorm folded into its convolution, channels-last."""
    fused = copy.deepcopy(model).eval()
    backbone = fused.backbone
    _fold(backbone, "conv1", "bn1")
    for layer in (backbone.layer1, backbone.layer2, backbone.layer3, backbone.layer4):
        for block in layer:
            assert isinstance(block, BasicBlock)
            _fold(block, "conv1", "bn1")
            _fold(block, "conv2", "bn2")
            if block.downsample is not None:
                conv, bn = block.downsample
                block.downsample = nn.Sequential(fuse_conv_bn_eval(conv, bn))
    for parameter in fused.parameters():
        parameter.requires_grad_(False)
    return fused.to(memory_format=torch.channels_last)
