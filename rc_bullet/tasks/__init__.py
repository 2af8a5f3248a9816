"""The three tasks, by name: ``pick-place``, ``shelf``, ``cluttered-shelf``."""

from __future__ import annotations

from rc_bullet.config import TASKS, TaskConfig
from rc_bullet.tasks.base import Task
from rc_bullet.tasks.pick_place import PickPlaceTask
from rc_bullet.tasks.shelf import ClutteredShelfTask, ShelfTask

TASK_CLASSES: dict[str, type[Task]] = {
    "pick-place": PickPlaceTask,
    "shelf": ShelfTask,
    "cluttered-shelf": ClutteredShelfTask,
}
assert tuple(TASK_CLASSES) == TASKS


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
    """The task called ``name`` (one of :data:`rc_bullet.config.TASKS`)."""
    if name not in TASK_CLASSES:
        raise ValueError(f"unknown task {name!r}; choose one of {list(TASK_CLASSES)}")
    return TASK_CLASSES[name](cfg, max_worlds)


__all__ = [
    "TASK_CLASSES",
    "ClutteredShelfTask",
    "PickPlaceTask",
    "ShelfTask",
    "Task",
    "TaskVersionError",
    "check_task_version",
    "make_task",
]
