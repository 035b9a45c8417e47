"""Networks prepared for fast CPU inference, giving the same points to float tolerance.

Two runtimes, each kept where it measured fastest here (``docs/research/performance.md``):

- **TorchScript** (:func:`inference_model`) for batches: freeze folds BatchNorm into the
  convolutions and ``optimize_for_inference`` picks oneDNN kernels, with points equal to
  eager PyTorch's within 1e-6. The embedding of a database uses it.
- **ONNX Runtime** (:class:`OnnxPoints`) for one frame at a time: the live path, where it
  has far less per-call overhead than PyTorch, with points equal within 3e-6 on the
  evaluation set and the same decisions on all its videos
  (``garnet_viz.pipeline.live.live_agreement``).

bfloat16 is not used here: at batch 1 and 64x64 it gains nothing, and it moves points by
about 1e-2. The rates behind these choices are in the research record's performance page.
"""

from __future__ import annotations

import hashlib
import logging
import warnings
from pathlib import Path
from typing import Protocol

import numpy as np
import torch

from garnet_viz.data.atomic import write_bytes_atomic
from garnet_viz.errors import UsageError
from garnet_viz.model.checkpoints import FILE_DIGESTS, file_digest
from garnet_viz.model.configs import RUNTIMES
from garnet_viz.model.network import GarNet


class PointNetwork(Protocol):
    """Frames (N, 1, S, S) float32, normalised -> their points (N, 2) float32."""

    def __call__(self, frames: np.ndarray) -> np.ndarray: ...


@torch.inference_mode()
def inference_model(model: GarNet, batch: int = 8) -> torch.jit.ScriptModule:
    """A frozen, inference-optimised trace of an eval-mode copy of the network.

    The model passed in is left in the mode it was in. It is traced with a small example
    batch, which is faster than a large one; the trace runs any batch size.
    """
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    example = torch.zeros(batch, 1, model.input_size, model.input_size, device=device)
    with warnings.catch_warnings():
        # torch 2.13 marks TorchScript deprecated; for batches it is the fastest path
        # measured here (torch.compile and ONNX Runtime were slower).
        warnings.filterwarnings("ignore", category=DeprecationWarning, module="torch.jit")
        # no check_trace: it traces a second time to compare (most of a trace's time), and
        # a ResNet has no data-dependent control flow for it to catch; the
        # trace's points are compared with the eager ones in the tests
        traced = torch.jit.freeze(torch.jit.trace(model, example, check_trace=False))
        traced = torch.jit.optimize_for_inference(traced)
    model.train(was_training)
    return traced


class TorchScriptPoints:
    """The TorchScript trace behind the :class:`PointNetwork` call."""

    def __init__(self, model: GarNet) -> None:
        self.traced = inference_model(model, 1)

    @torch.inference_mode()
    def __call__(self, frames: np.ndarray) -> np.ndarray:
        return self.traced(torch.from_numpy(frames)).numpy()


class OnnxPoints:
    """The network exported to ONNX (torch's exporter, in memory; or ``graph``, its export
    made before) and run by ONNX Runtime on ``threads`` cores (default: torch's thread
    count)."""

    def __init__(
        self, model: GarNet, threads: int | None = None, graph: bytes | None = None
    ) -> None:
        import onnxruntime

        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = threads or torch.get_num_threads()
        options.inter_op_num_threads = 1
        self.session = onnxruntime.InferenceSession(
            graph or export_onnx(model), options, providers=["CPUExecutionProvider"]
        )

    def __call__(self, frames: np.ndarray) -> np.ndarray:
        return self.session.run(None, {"frames": frames})[0]


def export_onnx(model: GarNet) -> bytes:
    """The serialised ONNX graph of the network in eval mode, for any batch size; the model
    is left in the mode it was in."""
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    example = torch.zeros(1, 1, model.input_size, model.input_size, device=device)
    quiet = logging.getLogger("torch.onnx")
    level = quiet.level
    quiet.setLevel(logging.ERROR)  # it names every torchvision op it skips
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            program = torch.onnx.export(
                model,
                (example,),
                None,
                dynamo=True,
                verbose=False,
                input_names=["frames"],
                output_names=["points"],
                dynamic_shapes=({0: torch.export.Dim("batch")},),
            )
    finally:
        quiet.setLevel(level)
        model.train(was_training)
    return program.model_proto.SerializeToString()


def cached_onnx(model: GarNet, checkpoint: Path, cache_dir: Path) -> bytes:
    """The ONNX graph of ``model``, loaded from ``checkpoint``: exported once per checkpoint
    file and torch version and kept in ``cache_dir``, since an export takes seconds per
    network and every ``live`` start needs it. A folder that cannot be written
    only means exporting each time."""
    cache_dir = Path(cache_dir)
    digest = hashlib.sha256(bytes.fromhex(file_digest(Path(checkpoint), cache_dir / FILE_DIGESTS)))
    digest.update(torch.__version__.encode())
    path = cache_dir / f"{Path(checkpoint).stem}_{digest.hexdigest()[:16]}.onnx"
    if path.is_file():
        return path.read_bytes()
    graph = export_onnx(model)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(path, graph)
    except OSError:
        pass
    return graph


def point_network(
    model: GarNet, runtime: str = "onnx", threads: int | None = None, graph: bytes | None = None
):
    """The network as a :class:`PointNetwork` for one frame at a time, on ``runtime``
    (``graph``: its ONNX export, where one was made before)."""
    if runtime == "onnx":
        return OnnxPoints(model, threads, graph)
    if runtime == "torchscript":
        return TorchScriptPoints(model)
    raise UsageError(f"runtime {runtime!r}: expected one of {', '.join(RUNTIMES)}")
