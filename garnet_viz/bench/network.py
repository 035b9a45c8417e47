"""The network's rates: inference, embedding in each precision, training steps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from garnet_viz.bench.measure import default_database_checkpoints, figure, seconds
from garnet_viz.model.configs import PRECISIONS, get_config
from garnet_viz.model.inference import inference_model
from garnet_viz.model.network import GarNet
from garnet_viz.model.triplets import batch_all_loss, triplet_loss
from garnet_viz.pipeline.database import DEFAULT_ROOT


@torch.inference_mode()
def bench_inference(size: int, batch: int, repeats: int) -> list[dict]:
    model = inference_model(GarNet(size), batch)
    x = torch.rand(batch, 1, size, size)
    one = x[:1]
    model(x)  # warm-up
    batch_rate = [batch / s for s in seconds(lambda: model(x), repeats)]
    single = [1000 * s for s in seconds(lambda: model(one), repeats * 5)]
    return [
        figure(
            f"inference_{size}_batch_frames_per_s",
            "frames/s",
            batch_rate,
            input_size=size,
            batch=batch,
        ),
        figure(f"inference_{size}_single_frame_ms", "ms", single, input_size=size),
    ]


def bench_embedding_precision(size: int, frames: int, repeats: int) -> list[dict]:
    """Embedding ``frames`` uint8 frames (``embed_frames``, batch 256) in fp32 (TorchScript)
    and in bf16 (autocast, channels-last), measured back to back in one run."""
    from garnet_viz.model.embeddings import embed_frames

    model = shipped_network(size)
    images = np.random.default_rng(0).integers(0, 256, (frames, size, size), dtype=np.uint8)
    out = []
    for precision in PRECISIONS:
        embed_frames(model, images[:256], 0.1, 0.2, precision=precision)  # warm-up
        samples = seconds(
            lambda p=precision: embed_frames(model, images, 0.1, 0.2, precision=p), repeats
        )
        out.append(
            figure(
                f"embed_{frames}_frames_{size}_{precision}_s",
                "s",
                samples,
                input_size=size,
                frames=frames,
            )
        )
    return out


def precision_agreement_check() -> dict | None:
    """bf16 against fp32 decisions on every test video of the default database's folds;
    None where it has no checkpoints yet."""
    from garnet_viz.pipeline.database import open_database
    from garnet_viz.pipeline.evaluation import precision_agreement
    from garnet_viz.pipeline.models import open_networks

    if not default_database_checkpoints():
        return None
    db = open_database(DEFAULT_ROOT)
    table = precision_agreement(db, open_networks(db, Path("checkpoints")))
    return {task: row.to_dict() for task, row in table.iterrows()}


def bench_training(config_name: str, steps: int, batch: int | None = None) -> dict:
    config = get_config(config_name)
    model = GarNet(config.input_size)
    optimiser = torch.optim.Adam(model.parameters(), config.lr)
    images = (batch or config.batch) * (5 if config.mining == "batch-all" else 3)
    x = torch.rand(images, 1, config.input_size, config.input_size)
    labels = torch.arange(images) % 5

    def step() -> None:
        points = model(x)
        if config.mining == "batch-all":
            loss, _ = batch_all_loss(points, labels)
        else:
            loss = triplet_loss(*points.chunk(3))
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()

    step()  # warm-up (oneDNN picks its kernels on the first call)
    rates = [images / s for s in seconds(step, steps)]
    return figure(
        f"training_{config_name}_frames_per_s",
        "frames/s",
        rates,
        input_size=config.input_size,
        images_per_step=images,
    )


def shipped_network(size: int) -> GarNet:
    """An untrained network used as the ``cpu`` config's are (with its mirror averaging,
    which doubles the work of a point), in eval mode."""
    return GarNet(size, mirror_average=get_config("cpu").mirror_average).eval()
