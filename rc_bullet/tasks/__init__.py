"""The tasks by name: those of :mod:`rc_bullet.registration` (``pick-place``, ``shelf``,
``cluttered-shelf`` and any registered since)."""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from rc_bullet.config import TaskConfig
from rc_bullet.registration import task_entry, task_names
from rc_bullet.scene import SceneSpec
from rc_bullet.tasks.base import Task
from rc_bullet.tasks.pick_place import PickPlaceTask
from rc_bullet.tasks.shelf import ClutteredShelfTask, ShelfTask


class _TaskClasses(Mapping[str, type[Task]]):
    """The registered task classes by name (:mod:`rc_bullet.registration`), each imported on
    first use and checked against its registry entry."""

    def __init__(self) -> None:
        self._loaded: dict[str, type[Task]] = {}

    def __getitem__(self, name: str) -> type[Task]:
        if name not in self._loaded:
            try:
                entry = task_entry(name)
            except ValueError as e:
                raise KeyError(str(e)) from None
            module, cls_name = entry.entry_point.split(":")
            cls = getattr(importlib.import_module(module), cls_name, None)
            if not (isinstance(cls, type) and issubclass(cls, Task)):
                raise TypeError(f"task {name!r}: {entry.entry_point} is not a Task subclass")
            if cls.name != name or cls.version != entry.version:
                raise ValueError(
                    f"task {name!r}: {entry.entry_point} has name {cls.name!r} and version "
                    f"{cls.version}, registered as {name!r} version {entry.version}"
                )
            self._loaded[name] = cls
        return self._loaded[name]

    def __iter__(self) -> Iterator[str]:
        return iter(task_names())

    def __len__(self) -> int:
        return len(task_names())

    def __contains__(self, name: object) -> bool:
        return name in task_names()


TASK_CLASSES: Mapping[str, type[Task]] = _TaskClasses()


class TaskVersionError(ValueError):
    """Data written by another version of a task's code; the message names both versions."""


def check_task_version(task: str, version: int, where: str) -> None:
    """Refuse data (``where``) written by version ``version`` of ``task`` unless that is the
    installed version: its failures and policies belong to other dynamics."""
    if task not in TASK_CLASSES:
        raise ValueError(f"{where}: unknown task {task!r}; choose one of {list(TASK_CLASSES)}")
    current = TASK_CLASSES[task].version
    if version != current:
        raise TaskVersionError(
            f"{where}: written by {task!r} task version {version}, but this rc_bullet has "
            f"version {current}; rediscover the failures / retrain the policy"
        )


def make_task(name: str, cfg: TaskConfig | None = None, max_worlds: int = 1) -> Task:
    """The task called ``name`` (a registered one: :func:`rc_bullet.registration.task_names`)."""
    if name not in TASK_CLASSES:
        raise ValueError(f"unknown task {name!r}; choose one of {list(TASK_CLASSES)}")
    return TASK_CLASSES[name](cfg, max_worlds)


def sample_scene(
    rng: np.random.Generator,
    task: str = "shelf",
    scene: dict[str, Any] | None = None,
    name: str = "scene",
) -> SceneSpec:
    """A scene of ``task`` drawn from ``rng``, with ``scene`` laid over the task's scene
    parameters (``TaskConfig.scene``); nothing is simulated."""
    return make_task(task, TaskConfig(scene=scene or {})).sample_scene(rng, name)


__all__ = [
    "TASK_CLASSES",
    "ClutteredShelfTask",
    "PickPlaceTask",
    "ShelfTask",
    "Task",
    "TaskVersionError",
    "check_task_version",
    "make_task",
    "sample_scene",
]
