"""Trained networks of a database: finding the usable checkpoints, training what is
missing, and the cached points of every frame."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from garnet_viz.data.atomic import file_lock
from garnet_viz.data.folds import Fold, validation_fold
from garnet_viz.data.tasks import get_task
from garnet_viz.errors import MissingFile, UsageError
from garnet_viz.model.checkpoint_meta import CheckpointMeta
from garnet_viz.model.checkpoints import incompatibility, read_checkpoint_meta
from garnet_viz.model.configs import TrainConfig, get_config, own_seed, with_overrides
from garnet_viz.model.embeddings import embed_database
from garnet_viz.model.training import TrainRequest, train
from garnet_viz.pipeline.database import Database


@dataclass(frozen=True)
class TrainJob:
    """Which networks to train and how: tasks x folds (None: all folds) of one config,
    once per seed of ``seeds`` (None: the config's own seed), each seed's networks apart."""

    tasks: Sequence[str]
    folds: Sequence[int] | None = None
    config: str = "cpu"
    modality: str = "depth"
    epochs: int | None = None
    device: str = "cpu"
    out: Path = Path("checkpoints")
    backbone_weights: Path | None = None
    freeze: bool = False
    validation: str = "videos"
    overrides: dict[str, str] = field(default_factory=dict)
    seeds: Sequence[int] | None = None

    def configs(self) -> list[TrainConfig]:
        """The config once per seed (the seed of ``--set seed=S``, or the named config's
        own, without ``seeds``)."""
        config = with_overrides(get_config(self.config, self.epochs), self.overrides)
        if not self.seeds:
            return [config]
        if "seed" in self.overrides:
            raise UsageError("give the seeds with --seeds or --set seed=S, not both")
        if len(set(self.seeds)) != len(self.seeds):
            raise UsageError(f"seeds {list(self.seeds)}: each seed once")
        return [dataclasses.replace(config, seed=s) for s in self.seeds]

    def requests(self, db: Database) -> list[TrainRequest]:
        """One request per seed, task and fold, validated before anything trains; preceded
        by the backbone networks they take (the config's ``backbone_from``, of the same
        seed) that have no usable checkpoint yet."""
        ordered: dict[Path, TrainRequest] = {}
        for config in self.configs():
            for task in self.tasks:
                for k in self.folds or db.fold_numbers:
                    self._add(ordered, db, task, db.fold(k), config)
        return list(ordered.values())

    def _add(self, ordered: dict, db: Database, task: str, fold: Fold, config: TrainConfig) -> None:
        """Add one task and fold's request to ``ordered``, after its backbone's."""
        source = self._backbone_source(db, task, fold, config)
        pending = source is not None and source.path not in ordered
        if pending and not _finished(source.path, db):
            ordered[source.path] = source
        request = self._request(task, fold, config, source.path if source else None)
        ordered.setdefault(request.path, request)

    def _request(
        self, task: str, fold: Fold, config: TrainConfig, backbone_from: Path | None = None
    ) -> TrainRequest:
        return TrainRequest(
            task,
            fold,
            config,
            self.modality,
            self.device,
            Path(self.out),
            self.backbone_weights,
            self.freeze,
            self.validation,
            backbone_from,
        )

    def _backbone_source(
        self, db: Database, task: str, fold: Fold, config: TrainConfig
    ) -> TrainRequest | None:
        """The network whose backbone ``task`` takes (the config's ``backbone_from``), or
        None: the same fold, config and modality, trained on exactly its training
        garments. A trial on validation garments gets its own, trained without them."""
        source = config.backbone_task_for(task)
        if not source or self.backbone_weights:
            return None
        request = self._request(source, fold, config)
        if self.validation == "garments":
            label_of = {g: db.labels.label(task, g) for g in fold.train}
            inner = Fold(fold.number, validation_fold(fold, label_of).train, fold.test)
            out = Path(self.out) / f"backbones-for-{task}"
            request = dataclasses.replace(request, fold=inner, out=out)
        return dataclasses.replace(request, validation="videos")


def _finished(path: Path, db: Database) -> bool:
    return path.is_file() and usable(read_checkpoint_meta(path), db)


def train_many(db: Database, job: TrainJob, *, progress: bool = True, on_epoch=None) -> list[Path]:
    """Train every network of the job on the open database; returns the checkpoint paths.
    ``on_epoch`` is given each epoch's report (``garnet_viz.model.training.EpochReport``)."""
    requests = job.requests(db)
    found = [_stamp(r.path) for r in requests]  # what was there when this job started
    return [_train_once(db, r, progress, on_epoch, s) for r, s in zip(requests, found, strict=True)]


def _train_once(db: Database, request: TrainRequest, progress: bool, on_epoch, before=None) -> Path:
    """Train one network under its lock (``NAME.pt.lock``): a second process on the same
    checkpoint folder waits, then keeps the network that another finished since this
    job started (``before``: the checkpoint then) instead of training it again (a lab's
    scheduler may start the 8 jobs of a run at once, or twice)."""
    path = request.path

    def waiting() -> None:
        if progress:
            print(f"waiting for {path.name}: another process is training it", flush=True)

    with file_lock(path.with_name(path.name + ".lock"), waiting):
        if before != _stamp(path) and _finished(path, db):
            if progress:
                print(f"kept {path}: another process trained it since this job started")
            return path
        return train(db.index, db.labels, request, progress, on_epoch)


def _stamp(path: Path) -> tuple[int, int] | None:
    """What identifies one version of a file: its size and modification time."""
    return (path.stat().st_size, path.stat().st_mtime_ns) if path.is_file() else None


def missing_requests(db: Database, job: TrainJob) -> list[TrainRequest]:
    """The job's networks that have no checkpoint usable with this database and its
    current labels."""
    return [r for r in job.requests(db) if not _finished(r.path, db)]


def recipe_changes(meta: CheckpointMeta, config: TrainConfig) -> dict[str, tuple]:
    """The settings in which a checkpoint's recorded recipe differs from ``config``, as
    {setting: (recorded, current)}; a setting the checkpoint predates counts at its
    default, which is what training did before the setting existed. Where another task
    takes its backbone from is no change to that task's own network."""
    fields = dataclasses.fields(TrainConfig)
    defaults = {f.name: f.default for f in fields if f.default is not dataclasses.MISSING}
    recorded = {**defaults, **meta.train_config}
    current = config.as_dict()
    ignored = {"name"}
    if meta.task == config.backbone_from:
        # the source task trains its own backbone and head either way
        ignored.update(("backbone_from", "point_heads", "share_map"))
    return {
        k: (recorded.get(k), v)
        for k, v in current.items()
        if k not in ignored and recorded.get(k) != v
    }


def _short(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else repr(value)


def kept_recipe_notices(db: Database, job: TrainJob) -> list[str]:
    """One line per network of the job kept although the config's recipe changed since it
    was trained (a checkpoint is used while it fits the database and labels): so that a
    user who updated the project knows to delete it to train the current recipe."""
    missing = {r.path for r in missing_requests(db, job)}
    notices = []
    for request in job.requests(db):
        if request.path in missing:
            continue
        changes = recipe_changes(read_checkpoint_meta(request.path), request.config)
        if changes:
            text = ", ".join(f"{k} {_short(a)} -> {_short(b)}" for k, (a, b) in changes.items())
            notices.append(
                f"      {request.path} is kept, trained with another {request.config.name} "
                f"recipe ({text}): delete it to train the current one"
            )
    return notices


def ensure_models(db: Database, job: TrainJob, report=print, on_epoch=None) -> list[Path]:
    """Train the job's networks that have no checkpoint usable with this database and its
    current labels; returns the ones trained (``on_epoch``: as ``train_many`` takes it)."""
    trained = []
    for request in missing_requests(db, job):
        report(f"[2/4] {_plan(request)} ...")
        trained.append(_train_once(db, request, True, on_epoch))
    return trained


def _plan(request: TrainRequest) -> str:
    """What training a request does, in a line for the user."""
    config, source = request.config, request.backbone_from
    name = f"{request.task} fold {request.fold.number} ({config.name} config"
    if source and config.point_heads:
        heads = f"{config.point_heads} heads on the points of {source.name}"
        return f"fitting {name}: {heads}; seconds)"
    if source and config.share_map:
        return (
            f"sharing {name}: the map of {source.name}, no training; its points of every "
            "frame, cached for the views: about a minute on 2 cores the first time)"
        )
    on = f", on the frozen backbone of {source.name}" if source else ""
    return (
        f"training {name}: {config.epochs} epochs of {config.steps_per_epoch} steps{on}; "
        "a few minutes on 2 cores)"
    )


def usable(meta: CheckpointMeta, db: Database, check_labels: bool = True) -> bool:
    """Whether a checkpoint was trained on this database (and, for a versioned task,
    these labels)."""
    labels = db.labels.fingerprint if get_task(meta.task).versioned else None
    return incompatibility(meta, db.index.fingerprint, labels, check_labels) is None


def checkpoint_paths(folder: str | Path) -> list[Path]:
    """The finished checkpoints in a folder (not the ``.partial`` ones)."""
    folder = Path(folder)
    paths = sorted(p for p in folder.glob("*.pt") if not p.name.endswith(".partial.pt"))
    if not paths:
        raise MissingFile(f"no checkpoint (*.pt) in {folder}: run garnet-viz train first")
    return paths


@dataclass(frozen=True)
class Networks:
    """The usable networks of one checkpoint folder on one database, of one training
    seed: (path, metadata) of each, every file read once (``open_networks``). A command
    opens them once, after any training, and passes them to what evaluates, embeds or
    shows them; where new networks are trained, it opens them again."""

    folder: Path
    seed: int | None  # the seed whose networks these are (None: the folder has none)
    checkpoints: tuple[tuple[Path, CheckpointMeta], ...]
    seeds: tuple[int, ...] = ()  # every seed the folder has networks of on this database

    @property
    def paths(self) -> list[Path]:
        return [p for p, _ in self.checkpoints]

    def of_tasks(self, tasks: Sequence[str] | None) -> Networks:
        """These networks, of ``tasks`` only (None: all of them)."""
        if tasks is None:
            return self
        kept = tuple((p, m) for p, m in self.checkpoints if m.task in tasks)
        return dataclasses.replace(self, checkpoints=kept)


def open_networks(db: Database, folder: str | Path, seed: int | None = None) -> Networks:
    """The networks of ``folder`` trained on this database with one seed (``chosen_seed``:
    by default the config's own), others left alone (labels are checked where the points
    are used); each file read once. One seed at a time, so that no map mixes the points of
    two seeds' networks; two networks of one task, fold and modality are refused."""
    folder = Path(folder)
    found = [(p, read_checkpoint_meta(p)) for p in checkpoint_paths(folder)]
    found = [(p, m) for p, m in found if usable(m, db, check_labels=False)]
    picked = chosen_seed(found, seed, folder)
    chosen = [(p, m) for p, m in found if m.seed == picked]
    seen: dict[tuple, Path] = {}
    for path, meta in chosen:
        key = (meta.task, meta.fold, meta.modality)
        if key in seen:  # their points would be mixed on one map
            raise UsageError(
                f"two networks for {key[0]} fold {key[1]} ({key[2]}) in {folder}: "
                f"{seen[key].name} and {path.name}; keep one per folder (another --out)"
            )
        seen[key] = path
    seeds = tuple(sorted({m.seed for _, m in found}))
    return Networks(folder, picked, tuple(chosen), seeds)


def chosen_seed(metas: list[tuple[Path, CheckpointMeta]], seed: int | None, folder) -> int | None:
    """The seed whose networks are used: ``seed``, refused where ``folder`` has none of
    it; by default the config's own seed, or where the folder holds none of that, its
    lowest (None for no networks)."""
    seeds = sorted({m.seed for _, m in metas})
    if seed is not None and seed not in seeds:
        held = ", ".join(map(str, seeds)) or "none"
        raise MissingFile(
            f"no networks of seed {seed} in {folder} (its seeds: {held}): train them with "
            f"garnet-viz train --seeds {seed}"
        )
    if seed is not None or not seeds:
        return seed
    own = sorted({own_seed(m.config) for _, m in metas} & set(seeds))
    return (own or seeds)[0]


def seed_text(points: pd.DataFrame) -> str:
    """Which training seed's networks made ``points`` (an embeddings table, or a map's
    training rows), for the views' info text: ``networks of seed 42``; "" for points
    that record none (imported maps)."""
    if "seed" not in points or points.empty:
        return ""
    seeds = sorted({int(s) for s in points.seed.unique()})
    return f"networks of seed {', '.join(map(str, seeds))}"


def load_embeddings(
    db: Database,
    networks: Networks,
    *,
    check_labels: bool = True,
    precision: str = "fp32",
) -> pd.DataFrame:
    """Points of every frame for each of ``networks`` (one seed's), cached beside the
    checkpoints, each network's apart; the table's ``seed`` column names it.

    ``check_labels=False`` accepts weight networks trained on other labels (relabelling);
    ``precision="bf16"`` embeds under bfloat16 autocast (cached apart).
    """
    if not networks.checkpoints:
        raise MissingFile(f"no checkpoint in {networks.folder} was trained on {db.index.root}")
    fingerprint = db.labels.fingerprint if check_labels else None
    cache = networks.folder / "embeddings"
    return embed_database(db.index, networks.paths, fingerprint, cache, precision)
