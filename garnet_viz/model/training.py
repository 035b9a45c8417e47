"""Train GarNet for one task, fold, config and modality; resumable, repeatable by seed.

torch and the network's modules are imported in the functions that train: a start that
only checks which networks exist (``TrainRequest``) does not load them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from tqdm import tqdm

from garnet_viz import __version__
from garnet_viz.data.folds import Fold
from garnet_viz.data.index import DatabaseIndex
from garnet_viz.data.labels import LabelSet, class_names
from garnet_viz.data.layout import MODALITIES
from garnet_viz.data.tasks import get_task
from garnet_viz.errors import UsageError
from garnet_viz.model.checkpoints import (
    CheckpointMismatch,
    checkpoint_name,
    load_checkpoint,
    read_checkpoint,
    read_checkpoint_meta,
    save_checkpoint,
)
from garnet_viz.model.configs import PAPER_MEAN, PAPER_STD, VALIDATIONS, TrainConfig
from garnet_viz.model.dataset import load_split, split_sequences
from garnet_viz.model.embeddings import (
    cache_mapped_points,
    embed_database,
    embed_frames,
    warn_if_bf16_is_emulated,
)
from garnet_viz.model.provenance import kernel_level
from garnet_viz.model.triplets import (
    batch_all_loss,
    random_offline_triplets,
    triplet_accuracy,
    triplet_loss,
)

if TYPE_CHECKING:
    import torch

    from garnet_viz.model.network import GarNet


@dataclass(frozen=True)
class TrainRequest:
    """What to train: the task, fold, config and modality, and where to write it."""

    task: str
    fold: Fold
    config: TrainConfig
    modality: str = "depth"
    device: str = "cpu"
    out: Path = Path("checkpoints")
    backbone_weights: Path | None = None
    freeze: bool = False
    validation: str = "videos"  # or "garments": one training garment per class held out
    # a finished checkpoint of another task (the config's backbone_from) whose backbone this
    # network takes, frozen; it must have trained on none but this network's garments
    backbone_from: Path | None = None

    def __post_init__(self) -> None:
        get_task(self.task)  # ValueError naming the known tasks
        if self.modality not in MODALITIES:
            raise UsageError(f"modality {self.modality!r}: expected one of {MODALITIES}")
        if self.validation not in VALIDATIONS:
            raise UsageError(f"validation {self.validation!r}: expected one of {VALIDATIONS}")
        source = self.config.backbone_task_for(self.task)
        if source and not (self.backbone_from or self.backbone_weights):
            raise UsageError(
                f"the {self.config.name} config trains {self.task} on the backbone of the "
                f"fold's {source} network: give backbone_from, its checkpoint "
                "(garnet_viz.pipeline.models.TrainJob finds or trains it)"
            )

    @property
    def frozen(self) -> bool:
        """Whether the backbone stays as loaded (conv1 aside, unless the config's
        ``frozen_stem``): asked for, or taken from another task's network."""
        return self.freeze or self.backbone_from is not None

    @property
    def fixed_backbone(self) -> bool:
        """Whether the whole backbone stays as loaded, conv1 and batch-norm statistics
        included (a frozen backbone under the config's ``frozen_stem``): the head alone
        trains, on the source network's own features."""
        return self.frozen and self.config.frozen_stem

    @property
    def path(self) -> Path:
        """Where the finished checkpoint goes."""
        return self.out / checkpoint_name(
            self.task, self.fold.number, self.config.name, self.modality, self.config.seed
        )


def _batches(labels: np.ndarray, config: TrainConfig, rng: np.random.Generator):
    """Index arrays of one epoch: balanced batches (cpu) or shuffled random triplets (paper)."""
    if config.mining == "batch-all":
        members = [np.flatnonzero(labels == c) for c in np.unique(labels)]
        for _ in range(config.steps_per_epoch):
            yield np.concatenate(
                [rng.choice(m, config.batch, replace=len(m) < config.batch) for m in members]
            )
    else:
        triplets = random_offline_triplets(labels, rng)[rng.permutation(len(labels))]
        steps = len(triplets) // config.batch
        if config.steps_per_epoch:
            steps = min(steps, config.steps_per_epoch)
        for s in range(steps):
            yield triplets[s * config.batch : (s + 1) * config.batch].T.ravel()


def training_inputs(
    frames: np.ndarray, mean: float, std: float, config: TrainConfig, rng, *, device="cpu"
) -> torch.Tensor:
    """A training batch: the config's uniform noise, then each frame mirrored left-right
    with probability ``config.hflip`` (a garment and its mirror image are equally likely
    on the table), zoomed by up to ``config.scale`` and widened or narrowed by up to
    ``config.stretch``, normalised."""
    import torch

    x = torch.from_numpy(frames).to(device=device, dtype=torch.float32).div_(255).unsqueeze(1)
    if config.noise:
        generator = torch.Generator(device="cpu").manual_seed(int(rng.integers(2**31)))
        x += config.noise * torch.rand(x.shape, generator=generator).to(device)
    if config.hflip:
        flip = torch.from_numpy(rng.random(len(x)) < config.hflip).to(device)
        x[flip] = x[flip].flip(-1)
    if config.scale or config.stretch:
        factors = _random_factors(rng, config.scale, len(x))
        x = _zoom(x, factors, _random_factors(rng, config.stretch, len(x)))
    return (x - mean) / std


def _random_factors(rng, spread: float, n: int) -> np.ndarray:
    """``n`` factors drawn uniformly in 1 +- ``spread``; ones, drawing nothing, for 0 (so a
    config without the augmentation keeps the random stream of one without the field)."""
    return 1 + rng.uniform(-spread, spread, n) if spread else np.ones(n)


def _zoom(x: torch.Tensor, factors: np.ndarray, widths: np.ndarray) -> torch.Tensor:
    """Each frame magnified by its factor about the frame's centre, and its width by
    ``widths`` more (background 0 beyond the edge): a garment a little larger or smaller,
    wider or narrower than the ones trained on."""
    import torch

    theta = torch.zeros(len(x), 2, 3, dtype=x.dtype, device=x.device)
    inverse = torch.as_tensor(1 / factors, dtype=x.dtype, device=x.device)
    theta[:, 1, 1] = inverse
    theta[:, 0, 0] = inverse / torch.as_tensor(widths, dtype=x.dtype, device=x.device)
    grid = torch.nn.functional.affine_grid(theta, list(x.shape), align_corners=False)
    return torch.nn.functional.grid_sample(x, grid, align_corners=False)


def _step_loss(model, x, labels_t, config):
    import torch

    # bf16: the network under bfloat16 autocast (AMX), the loss on float32 points
    with torch.autocast(x.device.type, dtype=torch.bfloat16, enabled=config.precision == "bf16"):
        points = model(x)
    points = points.float()
    if config.mining == "batch-all":
        return batch_all_loss(points, labels_t, config.margin)
    a, p, n = points.chunk(3)
    loss = triplet_loss(a, p, n, config.margin)
    accuracy = ((a - p).pow(2).sum(1) < (a - n).pow(2).sum(1)).float().mean()
    return loss, accuracy


def _new_model(request: TrainRequest) -> GarNet:
    import torch

    from garnet_viz.model.network import GarNet, freeze_backbone, load_backbone_weights

    torch.manual_seed(request.config.seed)
    model = GarNet(request.config.input_size, mirror_average=request.config.mirror_average)
    weights = request.backbone_weights or request.backbone_from
    if weights:
        load_backbone_weights(model, weights)
    if request.frozen:
        freeze_backbone(model, stem=request.fixed_backbone)
    return model.to(request.device)


def _check_backbone_source(request: TrainRequest, index: DatabaseIndex, train: list[str]) -> None:
    """Refuse a backbone network that cannot stand in this one's place: another database,
    input or modality, or one that trained on a garment this network does not train on
    (a test or validation garment would leak into the fold through it)."""
    meta = read_checkpoint_meta(request.backbone_from)
    config = request.config
    expected = {
        "database_fingerprint": index.fingerprint,
        "modality": request.modality,
        "input_size": config.input_size,
        "garment_window": config.garment_window,
    }
    recorded = meta.as_dict()  # as stored: a key an older file lacks is refused
    for key, value in expected.items():
        if recorded.get(key) != value:
            raise CheckpointMismatch(
                f"backbone {request.backbone_from}: its {key} is {recorded.get(key)!r}, this "
                f"network's {value!r}: delete it to train the current one first"
            )
    if meta.seed != config.seed:
        raise CheckpointMismatch(
            f"backbone {request.backbone_from}: trained with seed {meta.seed}, this "
            f"network with seed {config.seed}: a seed's networks take the same seed's backbone"
        )
    unseen = sorted(set(meta.train_garments) - set(train))
    if unseen:
        raise CheckpointMismatch(
            f"backbone {request.backbone_from} trained on {', '.join(unseen)}, which "
            f"{request.task} fold {request.fold.number} does not train on: it would see them "
            "through the backbone"
        )


def _normalisation(config: TrainConfig, frames: np.ndarray) -> tuple[float, float]:
    """The authors' constants, or the mean and std of (a sample of) the fold's frames."""
    if config.normalisation == "paper":
        return PAPER_MEAN, PAPER_STD
    sample = frames[:: max(1, len(frames) // 500)] / 255.0
    return float(sample.mean()), float(sample.std())


def _metadata(
    request: TrainRequest, index: DatabaseIndex, labels: LabelSet, splits: dict, mean, *, std
) -> dict:
    config = request.config
    garments = index.sequences.garment_id
    return {
        "task": request.task,
        "fold": request.fold.number,
        "config": config.name,
        "seed": config.seed,
        "modality": request.modality,
        "input_size": config.input_size,
        "garment_window": config.garment_window,
        "class_names": list(class_names(request.task)),
        "label_fingerprint": labels.fingerprint if get_task(request.task).versioned else None,
        "label_source": labels.source,
        "database_fingerprint": index.fingerprint,
        "train_garments": sorted(garments.loc[splits["train"]].unique()),
        "validation": request.validation,
        "validation_garments": (
            sorted(garments.loc[splits["val"]].unique()) if request.validation == "garments" else []
        ),
        "test_garments": list(request.fold.test),
        "mean": mean,
        "std": std,
        "train_config": config.as_dict(),
        "backbone_weights": str(request.backbone_weights or ""),
        "backbone_from": str(request.backbone_from or ""),
        "frozen": request.frozen,
        "version": __version__,
        # the CPU kernels that trained it: another level trains other weights
        "kernels": kernel_level(),
    }


_PROGRESS_KEYS = ("epochs", "train_seconds", "history")


def _resume(partial: Path, meta: dict, model, optimiser, scheduler) -> tuple[int, float, list]:
    """Restore an interrupted run of the same request; (next epoch, seconds, history)."""
    if not partial.is_file():
        return 0, 0.0, []
    state = read_checkpoint(partial)
    saved = {k: v for k, v in state["meta"].items() if k not in _PROGRESS_KEYS}
    if saved != meta:
        return 0, 0.0, []
    model.load_state_dict(state["state_dict"])
    optimiser.load_state_dict(state["optimiser"])
    scheduler.load_state_dict(state["scheduler"])
    done = state["meta"]
    return done["epochs"], done["train_seconds"], done["history"]


SAMPLE_FRAMES = 300  # training frames shown on the map each epoch, the same every epoch


@dataclass
class EpochReport:
    """What one epoch of a network did, for watching the map form: its losses step by step,
    the validation videos' points and triplet accuracy, and the points of a fixed sample of
    the training frames (every epoch the same frames, taken without a random draw, so that
    the training itself is as it is without the report)."""

    task: str
    fold: int
    epoch: int  # 1-based
    epochs: int
    classes: tuple[str, ...]
    step_losses: list[float]
    loss: float
    val_triplet_accuracy: float
    val_points: np.ndarray
    val_labels: np.ndarray
    sample_points: np.ndarray
    sample_labels: np.ndarray


EpochCallback = Callable[[EpochReport], None]


@dataclass
class _Run:
    """One training run's state: what an epoch needs besides its number."""

    request: TrainRequest
    model: GarNet
    optimiser: torch.optim.Optimizer
    scheduler: torch.optim.lr_scheduler.LRScheduler
    train_data: object
    val_data: object
    labels_t: torch.Tensor
    mean: float
    std: float
    progress: bool
    on_epoch: EpochCallback | None = None

    @property
    def name(self) -> str:
        return f"{self.request.task} fold {self.request.fold.number}"


def _train_epoch(run: _Run, rng: np.random.Generator, desc: str) -> tuple[list, float]:
    """One epoch of steps; (the losses step by step, mean in-batch triplet accuracy)."""
    config, data = run.request.config, run.train_data
    run.model.train()
    if run.request.fixed_backbone:
        run.model.backbone.eval()  # its batch-norm statistics stay the source network's
    batches = list(_batches(data.labels, config, rng))
    bar = tqdm(batches, desc=desc, disable=not run.progress, leave=False)
    losses, accuracies = [], []
    for idx in bar:
        x = training_inputs(
            data.frames[idx], run.mean, run.std, config, rng, device=run.request.device
        )
        loss, accuracy = _step_loss(run.model, x, run.labels_t[idx], config)
        run.optimiser.zero_grad()
        loss.backward()
        run.optimiser.step()
        losses.append(loss.item())
        accuracies.append(accuracy.item())
        bar.set_postfix(loss=f"{np.mean(losses):.3f}", acc=f"{np.mean(accuracies):.3f}")
    return losses, float(np.mean(accuracies))


def _epoch(run: _Run, epoch: int) -> dict:
    """Train one epoch and measure the validation videos; the epoch's history row."""
    from garnet_viz.model.inference import inference_model

    config = run.request.config
    rng = np.random.default_rng([config.seed, epoch])
    losses, accuracy = _train_epoch(run, rng, f"{run.name} epoch {epoch + 1}")
    loss = float(np.mean(losses))
    run.scheduler.step()
    val = run.val_data
    traced = inference_model(run.model)  # one trace for the validation and the report
    val_points = embed_frames(
        run.model, val.frames, run.mean, run.std, run.request.device, traced=traced
    )
    val_accuracy = triplet_accuracy(val_points, val.labels)
    if run.on_epoch is not None:
        report = _report(
            run, epoch, losses, loss, val_accuracy, val_points=val_points, traced=traced
        )
        run.on_epoch(report)
    if run.progress:
        print(
            f"{run.name} epoch {epoch + 1}/{config.epochs}: loss {loss:.3f}, "
            f"val triplet accuracy {val_accuracy:.3f}"
        )
    return {
        "epoch": epoch + 1,
        "loss": loss,
        "train_triplet_accuracy": accuracy,
        "val_triplet_accuracy": val_accuracy,
    }


def _report(
    run: _Run, epoch: int, losses, loss, val_accuracy, *, val_points, traced
) -> EpochReport:
    """The epoch's report, with the points of the fixed sample of training frames (in eval
    mode, no random numbers drawn: the next epoch trains as it would without it)."""
    data, request = run.train_data, run.request
    sample = np.unique(np.linspace(0, len(data.labels) - 1, SAMPLE_FRAMES).round().astype(int))
    frames = data.frames[sample]
    points = embed_frames(run.model, frames, run.mean, run.std, request.device, traced=traced)
    return EpochReport(
        request.task,
        request.fold.number,
        epoch + 1,
        request.config.epochs,
        tuple(class_names(request.task)),
        [float(v) for v in losses],
        loss,
        val_accuracy,
        val_points,
        np.asarray(run.val_data.labels),
        points,
        np.asarray(data.labels[sample]),
    )


def _checked_splits(
    index: DatabaseIndex, labels: LabelSet, request: TrainRequest
) -> tuple[dict, dict]:
    """(each training garment's class, the fold's sequences by split), the backbone
    network, if any, checked against the training garments."""
    label_of = {g: labels.label(request.task, g) for g in request.fold.train}
    splits = split_sequences(index, request.fold, request.validation, label_of)
    if request.backbone_from:
        garments = index.sequences.garment_id.loc[splits["train"]].unique()
        _check_backbone_source(request, index, list(garments))
    return label_of, splits


def _prepare(
    index: DatabaseIndex,
    labels: LabelSet,
    request: TrainRequest,
    progress: bool,
    on_epoch: EpochCallback | None = None,
):
    """(run, metadata): the fold's data loaded, the model, optimiser and schedule made."""
    import torch

    config = request.config
    _, splits = _checked_splits(index, labels, request)
    train_data, val_data = (
        load_split(
            index,
            splits[s],
            request.modality,
            config.input_size,
            request.task,
            labels=labels,
            window=config.garment_window,
        )
        for s in ("train", "val")
    )
    mean, std = _normalisation(config, train_data.frames)
    model = _new_model(request)
    if config.precision == "bf16":
        warn_if_bf16_is_emulated(request.device)
    optimiser = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], config.lr)
    scheduler = torch.optim.lr_scheduler.StepLR(optimiser, config.lr_step, config.lr_gamma)
    labels_t = torch.as_tensor(train_data.labels.copy(), device=request.device)
    run = _Run(
        request,
        model,
        optimiser,
        scheduler,
        train_data,
        val_data,
        labels_t,
        mean,
        std,
        progress,
        on_epoch,
    )
    return run, _metadata(request, index, labels, splits, mean, std=std)


def train(
    index: DatabaseIndex,
    labels: LabelSet,
    request: TrainRequest,
    progress: bool = True,
    on_epoch: EpochCallback | None = None,
) -> Path:
    """Train on the fold's training garments only; returns the checkpoint's path.
    ``on_epoch`` is given each epoch's :class:`EpochReport` (the trained weights are the
    same with it or without).

    Each epoch writes a ``.partial`` checkpoint, from which an interrupted run resumes.
    A config with ``point_heads`` fits heads on the backbone network's points instead, and
    one with ``share_map`` keeps that network's map as it is.
    """
    request.out.mkdir(parents=True, exist_ok=True)
    if (request.config.point_heads or request.config.share_map) and request.backbone_from:
        return _fit_point_reader(index, labels, request, progress)
    run, meta = _prepare(index, labels, request, progress, on_epoch)
    partial = request.path.with_suffix(".partial.pt")
    start, seconds, history = _resume(partial, meta, run.model, run.optimiser, run.scheduler)
    for epoch in range(start, request.config.epochs):
        started = time.perf_counter()
        history.append(_epoch(run, epoch))
        seconds += time.perf_counter() - started
        epoch_meta = {**meta, "epochs": epoch + 1, "train_seconds": seconds, "history": history}
        save_checkpoint(
            partial,
            run.model,
            epoch_meta,
            optimiser=run.optimiser.state_dict(),
            scheduler=run.scheduler.state_dict(),
        )
    final = read_checkpoint(partial)
    save_checkpoint(request.path, run.model, final["meta"])
    partial.unlink()
    return request.path


def _points_by_side(
    table: pd.DataFrame, splits: dict, label_of: Callable[[str], int]
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The source network's cached points and their classes, for the training and the
    validation sequences."""
    points, classes = {}, {}
    for side in ("train", "val"):
        rows = table[table.sequence.isin(splits[side])]
        points[side] = rows[["x", "y"]].to_numpy(np.float32)
        classes[side] = rows.garment_id.map(label_of).to_numpy(np.int64)
    return points, classes


def _mapped(model: GarNet, points: np.ndarray) -> np.ndarray:
    """Another task's points (N, 2) as ``model``'s map places them (its reader, or the
    shared map as it is), without gradients."""
    import torch

    with torch.no_grad():
        return model.map_points(torch.tensor(points)).numpy()


def _fit_point_reader(
    index: DatabaseIndex, labels: LabelSet, request: TrainRequest, progress: bool
) -> Path:
    """The backbone task's network, frozen whole, with a :class:`PointReader` of its point
    fitted on the training frames (seconds, no epochs): the map re-reads that task's map;
    with ``share_map``, no reader: the map is that task's map. The source network's points
    come from the embeddings cache in ``out/embeddings``, the one the views fill, so a
    network that the views have shown is not run again. Its one history row holds the
    training and validation triplet accuracies."""
    started = time.perf_counter()
    config = request.config
    label_of, splits = _checked_splits(index, labels, request)
    model, source_meta = load_checkpoint(request.backbone_from)
    if model.mirror_average != config.mirror_average:
        raise CheckpointMismatch(
            f"backbone {request.backbone_from}: its mirror_average is {model.mirror_average}, "
            f"this network's {config.mirror_average}: the reader would read other points"
        )
    table = embed_database(index, [request.backbone_from], None, request.out / "embeddings")
    table = table[table.modality == request.modality]
    points, classes = _points_by_side(table, splits, label_of)
    loss = 0.0  # a shared map fits nothing
    if config.point_heads:
        from garnet_viz.model.point_reader import fit_point_reader

        model.reader, loss = fit_point_reader(
            points["train"],
            classes["train"],
            len(class_names(request.task)),
            config.point_heads,
            config.seed,
            batch=config.batch,
        )
    accuracy = {
        f"{side}_triplet_accuracy": triplet_accuracy(_mapped(model, points[side]), classes[side])
        for side in ("train", "val")
    }
    if progress:
        how = f"{config.point_heads} heads on the points" if config.point_heads else "the map"
        print(
            f"{request.task} fold {request.fold.number}: {how} of {request.backbone_from.name}, "
            f"val triplet accuracy {accuracy['val_triplet_accuracy']:.3f}"
        )
    meta = _metadata(request, index, labels, splits, source_meta.mean, std=source_meta.std)
    progress_meta = {
        "point_heads": config.point_heads,
        "share_map": config.share_map,
        "epochs": 1,
        "train_seconds": time.perf_counter() - started,
        "history": [{"epoch": 1, "loss": loss, **accuracy}],
    }
    save_checkpoint(request.path, model, {**meta, **progress_meta})
    mapped = _mapped(model, table[["x", "y"]].to_numpy(np.float32))
    cache_mapped_points(index, request.path, table, mapped, request.out / "embeddings")
    return request.path
