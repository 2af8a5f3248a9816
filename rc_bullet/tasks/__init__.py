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


def make_task(name: str, cfg: TaskConfig | None = None, max_worlds: int = 1) -> Task:
    """The task called ``name`` (one of :data:`rc_bullet.config.TASKS`)."""
    if name not in TASK_CLASSES:
        raise ValueError(f"unknown task {name!r}; choose one of {list(TASK_CLASSES)}")
    return TASK_CLASSES[name](cfg, max_worlds)


__all__ = ["TASK_CLASSES", "ClutteredShelfTask", "PickPlaceTask", "ShelfTask", "Task", "make_task"]
