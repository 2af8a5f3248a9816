"""The task registry and the Gymnasium ids of the RC environments (``import rc_bullet`` runs it).

Every task is one line here: its name, where its class lives (``"module:Class"``, imported only
when the task is first used, so importing rc_bullet stays light) and its version. The version
is the env id's suffix and must equal the class's ``Task.version``; it changes with the task's
dynamics, reward or spaces. A task of your own registers the same way, from your package::

    from rc_bullet.registration import register_task
    register_task("my-task", "my_package.my_task:MyTask", version=1)

after which ``make_task("my-task")``, ``gymnasium.make("rc_bullet/MyTaskRecovery-v1")``, the
configs and every ``rc-bullet`` command know it (``docs/new_task.md``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import gymnasium as gym


@dataclass(frozen=True)
class TaskEntry:
    """A registered task: ``name``, ``entry_point`` (``"module:Class"``) and ``version``."""

    name: str
    entry_point: str
    version: int

    @property
    def env_id(self) -> str:
        camel = "".join(part.capitalize() for part in self.name.split("-"))
        return f"rc_bullet/{camel}Recovery-v{self.version}"


_TASKS: dict[str, TaskEntry] = {}
ENV_IDS: dict[str, str] = {}  # task name -> Gymnasium id, kept by register_task


def register_task(name: str, entry_point: str, version: int) -> TaskEntry:
    """Register a task (and its Gymnasium id); registering the same entry again is a no-op."""
    if not re.fullmatch(r"[a-z][a-z0-9]*(-[a-z0-9]+)*", name):
        raise ValueError(f"task name {name!r}: use lowercase words joined by '-'")
    if not re.fullmatch(r"[\w.]+:\w+", entry_point):
        raise ValueError(f"task {name!r}: entry point {entry_point!r} is not 'module:Class'")
    if not isinstance(version, int) or isinstance(version, bool) or version < 0:
        raise ValueError(f"task {name!r}: version must be an integer >= 0, got {version!r}")
    entry = TaskEntry(name, entry_point, version)
    old = _TASKS.get(name)
    if old is not None and old != entry:
        raise ValueError(f"task {name!r} is already registered as {old}")
    _TASKS[name] = entry
    ENV_IDS[name] = entry.env_id
    if entry.env_id not in gym.registry:
        gym.register(entry.env_id, entry_point="rc_bullet.envs:RecoveryEnv", kwargs={"task": name})
    return entry


def task_names() -> tuple[str, ...]:
    """The registered task names, in registration order."""
    return tuple(_TASKS)


def task_entry(name: str) -> TaskEntry:
    """The registry entry of ``name``; an unknown name is an error listing the known ones."""
    try:
        return _TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; choose one of {list(_TASKS)}") from None


def register_envs() -> None:
    """Make sure every registered task's Gymnasium id exists (idempotent)."""
    for entry in _TASKS.values():
        register_task(entry.name, entry.entry_point, entry.version)


# the tasks that ship with rc_bullet
register_task("pick-place", "rc_bullet.tasks.pick_place:PickPlaceTask", version=1)
register_task("shelf", "rc_bullet.tasks.shelf:ShelfTask", version=4)
register_task("cluttered-shelf", "rc_bullet.tasks.shelf:ClutteredShelfTask", version=3)
register_task("stack", "rc_bullet.tasks.stack:StackTask", version=1)

__all__ = ["ENV_IDS", "TaskEntry", "register_envs", "register_task", "task_entry", "task_names"]
