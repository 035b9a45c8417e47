"""A network prepared for fast CPU inference, giving the same points to float tolerance.

TorchScript's freeze folds BatchNorm into the convolutions and ``optimize_for_inference``
picks oneDNN kernels: measured here at 64x64, batch 256, 2 cores, 991 frames/s against 560
for eager PyTorch, with points equal to within 1e-6 (bfloat16 autocast reached only 780
frames/s and moved points by 1e-2, so it is not used).
"""

from __future__ import annotations

import warnings

import torch

from garnet_viz.model.network import GarNet


@torch.inference_mode()
def inference_model(model: GarNet, batch: int = 8) -> torch.jit.ScriptModule:
    """A frozen, inference-optimised trace of an eval-mode copy of the network.

    The model passed in is left in the mode it was in. Tracing with a small example batch
    costs 0.8 s against 2.3 s for 256 frames; the trace runs any batch size.
    """
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    example = torch.zeros(batch, 1, model.input_size, model.input_size, device=device)
    with warnings.catch_warnings():
        # torch 2.13 marks TorchScript deprecated; it is the fastest path measured here
        # (torch.compile and ONNX Runtime were not tried yet).
        warnings.filterwarnings("ignore", category=DeprecationWarning, module="torch.jit")
        traced = torch.jit.freeze(torch.jit.trace(model, example))
        traced = torch.jit.optimize_for_inference(traced)
    model.train(was_training)
    return traced
