"""The vocabulary of rc_bullet: every fixed set of words, defined once as a ``Literal`` type.

mypy checks each use against these; the tuples (``typing.get_args``) serve the CLI choices and
the checks that turn a wrong word in a config or a file into an error naming the choices.
Task names are the exception: the registry is open (:func:`rc_bullet.registration.register_task`),
so a task name is a ``str`` checked against the registry where it is used.
"""

from __future__ import annotations

import typing
from typing import Literal

TaskName = str  # a registered task (rc_bullet.registration.task_names()), checked on use

Method = Literal["rc", "lazy-rc", "pp", "rlr", "rc-release", "rc-shaped"]
"""Training methods: RecoveryChaining, Lazy RC, primitives plus preconditions, RL recovery, and
RC with the gripper's open and close among its actions (a variant beyond the paper)."""
METHODS: tuple[Method, ...] = typing.get_args(Method)

Mode = Literal["rc", "primitives", "rlr", "rc-release"]
"""Action spaces of the recovery MDP: primitives and options; primitives only; primitives and
the gripper; primitives, the gripper and options."""
MODES: tuple[Mode, ...] = typing.get_args(Mode)
METHOD_MODES: dict[Method, Mode] = {
    "rc": "rc",
    "lazy-rc": "rc",
    "pp": "primitives",
    "rlr": "rlr",
    "rc-release": "rc-release",
    "rc-shaped": "rc",
}
OPTION_MODES: tuple[Mode, ...] = ("rc", "rc-release")
"""The action spaces that end in the nominal options."""
GRIPPER_MODES: tuple[Mode, ...] = ("rlr", "rc-release")
"""The action spaces with the gripper's open and close."""

FailureType = Literal[
    "collision", "collision-slip", "slip", "missed", "dropped", "toppled", "clutter-toppled"
]
"""What the failure detector reports (rc_bullet.detect)."""
FAILURE_TYPES: tuple[FailureType, ...] = typing.get_args(FailureType)

SkillStatus = Literal["done", "goal", "failed", "budget"]
"""How a nominal skill ended: all phases ran; the task goal held early; the detector fired;
its step budget ran out."""

TransitionKind = Literal["primitive", "gripper", "option", "lazy"]
"""What a recovery action was: "lazy" is an option whose success a classifier asserted."""

ActionKind = Literal["primitive", "gripper", "option"]
"""What a runtime :class:`rc_bullet.runtime.RecoveryAction` asks the robot to do."""

Split = Literal["train", "test", "all"]
"""The parts of a failure dataset."""

ObjectShape = Literal["box", "can", "bottle", "mustard"]
"""Target objects of the shelf scenes ("mustard": the paper's unseen bottle, YCB's flat one)."""
OBJECT_SHAPES: tuple[ObjectShape, ...] = typing.get_args(ObjectShape)

ObjectRole = Literal["target", "clutter"]
"""What a scene object is to the task."""

__all__ = [
    "FAILURE_TYPES",
    "GRIPPER_MODES",
    "METHODS",
    "METHOD_MODES",
    "MODES",
    "OBJECT_SHAPES",
    "OPTION_MODES",
    "ActionKind",
    "FailureType",
    "Method",
    "Mode",
    "ObjectRole",
    "ObjectShape",
    "SkillStatus",
    "Split",
    "TaskName",
    "TransitionKind",
]
