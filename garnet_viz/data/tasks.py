"""The prediction tasks: what each one calls its classes and how a garment gets its label.

Every layer asks this registry instead of naming tasks: the command line's ``--task``
choices, training (which labels a checkpoint depends on), evaluation, the views and live
all loop over ``TASKS``. A new task is one ``register`` call.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from garnet_viz.data.layout import SHAPES, WEIGHT_BINS, split_garment_id
from garnet_viz.errors import UsageError


class GarmentBins(Protocol):
    """What a task needs of a label set (``garnet_viz.data.labels.LabelSet`` is one): the
    weight bin of a garment. Named here so that the registry does not import the labels
    module, which imports the registry."""

    def bin_of(self, garment: str) -> str: ...


@dataclass(frozen=True)
class Task:
    """One task: its classes in order, and the class name a label set gives a garment.

    ``versioned`` tasks take their labels from the label store (they can be relabelled, and
    a network trained on one version is stale under another); the others read the label
    off the garment itself.
    """

    name: str
    classes: tuple[str, ...]
    class_of: Callable[[GarmentBins, str], str]
    versioned: bool = False

    def label(self, labels: GarmentBins, garment_id: str) -> int:
        """The class index of a garment under these labels."""
        return self.classes.index(self.class_of(labels, garment_id))


TASKS: dict[str, Task] = {}


def register(task: Task) -> Task:
    """Add (or replace) a task in the registry; returns it."""
    TASKS[task.name] = task
    return task


def get_task(name: str) -> Task:
    """The task of that name; ValueError naming the known ones otherwise."""
    try:
        return TASKS[name]
    except KeyError:
        raise UsageError(f"unknown task {name!r}: expected one of {task_names()}") from None


def task_names() -> tuple[str, ...]:
    """Every registered task, in registration order."""
    return tuple(TASKS)


def versioned_task() -> Task:
    """The task whose labels the label store versions (the weight bins)."""
    return next(t for t in TASKS.values() if t.versioned)


register(Task("shape", SHAPES, lambda labels, garment: split_garment_id(garment)[0]))
register(
    Task("weight", WEIGHT_BINS, lambda labels, garment: labels.bin_of(garment), versioned=True)
)
