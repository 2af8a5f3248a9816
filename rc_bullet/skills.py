"""Nominal skills as options, and the primitive end-effector moves.

A skill is a small state machine over the impedance controller: at its start it computes a
list of phases from what the task *observes* (never from privileged state), then runs them one
by one. Every control step goes through :meth:`rc_bullet.tasks.Task.control_step`, which runs
the failure detector, so a skill ends on the first failure, early on the task goal, or when
its step budget (its termination) is spent. A skill keeps no state between runs, so any suffix
of a plan can be started from any state: that suffix is an RC *nominal option*.

Phases:

- :class:`Move`: interpolate the TCP goal to a pose at the configured speed, then settle;
  optionally with a softer position stiffness for that move (a compliant push, which settles
  for up to ``COMPLIANT_SETTLE`` s).
- :class:`MoveBy`: the same, to an offset from wherever the goal is when the phase starts.
- :class:`Grip`: command a finger opening and wait for the fingers (at most ``gripper_steps``).
- :class:`Wait`: hold the current goal.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from rc_bullet.types import PlanResult, Pose, SkillOutcome, norm, rotation_angle, slerp
from rc_bullet.vocab import SkillStatus

if TYPE_CHECKING:
    from rc_bullet.tasks.base import Task


@dataclass(frozen=True)
class Move:
    """Move the TCP to ``pose`` (world frame); ``speed`` (m/s) overrides the skill speed.

    ``stiffness`` (N/m along world x, y, z) replaces the controller's position stiffness for
    this move only. Afterwards the goal takes the measured TCP position along every axis made
    softer, so that the restored stiffness does not press on from where contact stopped the
    hand: the next phase starts from where the hand is, as an OSC skill's would.

    ``path=False`` sets the goal to ``pose`` at once instead of moving it along a straight
    path at ``speed`` (an OSC skill's absolute goal): against an obstacle the spring then
    presses with the stiffness times the distance left, not times the lag behind a moving
    goal. It is meant for soft moves: a stiff one jumps (the error clip bounds its force).
    """

    pose: Pose
    speed: float | None = None
    stiffness: tuple[float, float, float] | None = None
    path: bool = True


@dataclass(frozen=True)
class MoveBy:
    """Move the TCP goal by ``offset`` (m, world frame) from where the goal is when the phase
    starts, keeping its orientation; ``speed`` (m/s) overrides the skill speed."""

    offset: tuple[float, float, float]
    speed: float | None = None


@dataclass(frozen=True)
class Grip:
    """Drive each finger to ``opening`` (m) and wait the configured gripper steps."""

    opening: float


@dataclass(frozen=True)
class Wait:
    """Hold the current goal for ``steps`` control steps."""

    steps: int


Phase = Move | MoveBy | Grip | Wait


class Skill(Protocol):
    """A nominal skill: a name, phases computed from the observation, a sub-goal test.

    ``task`` is the task whose plan holds the skill (typed ``Any``: each task's skills take
    its own subclass of :class:`Task`)."""

    name: str

    def phases(self, task: Any) -> list[Phase]: ...

    def achieved(self, task: Any) -> bool: ...


GRIP_TOLERANCE = 0.001  # m per finger: a Grip phase whose fingers are this close is done
# s: a compliant move settles this long at most (the authors' phase length): a soft spring
# closes in slowly, and one stopped by contact never reaches the tolerance
COMPLIANT_SETTLE = 1.0


class _Stop(Exception):
    def __init__(self, status: SkillStatus) -> None:
        self.status = status


def keep_orientation(task: Task, position: Any) -> Pose:
    """A TCP goal at ``position`` (m, world) with the hand's current commanded orientation:
    the skills never re-align the hand, so an orientation a recovery chose persists."""
    return Pose(np.asarray(position, dtype=float), task.controller.goal.quat)


def interpolate(a: Pose, b: Pose, fractions: Iterable[float]) -> Iterator[Pose]:
    """The poses at ``fractions`` of the way from ``a`` to ``b``: positions interpolated
    linearly, orientations by slerp (the goal path of a move)."""
    for s in fractions:
        yield Pose(a.position + (b.position - a.position) * s, slerp(a.quat, b.quat, s))


def run_skill(task: Task, skill: Skill) -> SkillOutcome:
    """Run one skill from the current state until done, goal, failure or budget."""
    cfg = task.cfg.skills
    start = task.steps
    task.set_skill(skill.name)
    budget_end = start + cfg.budget

    def tick() -> None:
        if task.control_step() is not None:
            raise _Stop("failed")
        if task.goal_reached():
            raise _Stop("goal")
        if task.steps >= budget_end:
            raise _Stop("budget")

    ctl = task.controller

    def move(b: Pose, speed: float, settle: int = cfg.settle_steps, path: bool = True) -> None:
        if path:
            a = ctl.goal
            dist = norm(b.position - a.position)
            turn = rotation_angle(a.rotation, b.rotation)
            n = max(1, math.ceil(max(dist / speed, turn / cfg.turn_rate) * task.control_hz))
            for pose in interpolate(a, b, (k / n for k in range(1, n + 1))):
                ctl.set_goal(pose)
                tick()
        ctl.set_goal(b)
        for _ in range(settle):
            tcp = ctl.tcp_pose()
            if (
                norm(tcp.position - b.position) <= cfg.position_tolerance
                and rotation_angle(tcp.rotation, b.rotation) <= cfg.rotation_tolerance
            ):
                break
            tick()

    try:
        for phase in skill.phases(task):
            if isinstance(phase, Move) and phase.stiffness is not None:
                soft = np.asarray(phase.stiffness) < ctl.position_stiffness
                ctl.set_position_stiffness(phase.stiffness)
                try:
                    settle = max(cfg.settle_steps, math.ceil(COMPLIANT_SETTLE * task.control_hz))
                    move(phase.pose, phase.speed or cfg.speed, settle, phase.path)
                finally:
                    goal = ctl.goal.position.copy()
                    goal[soft] = ctl.tcp_pose().position[soft]
                    ctl.set_goal(keep_orientation(task, goal))
                    ctl.set_position_stiffness(None)
            elif isinstance(phase, Move):
                move(phase.pose, phase.speed or cfg.speed, path=phase.path)
            elif isinstance(phase, MoveBy):
                offset = np.asarray(phase.offset, dtype=float)
                move(keep_orientation(task, ctl.goal.position + offset), phase.speed or cfg.speed)
            elif isinstance(phase, Grip):
                ctl.set_gripper(phase.opening)
                for _ in range(cfg.gripper_steps):
                    if abs(ctl.gripper_opening() - phase.opening) <= GRIP_TOLERANCE:
                        break  # already there (e.g. opening an open gripper)
                    tick()
            else:
                for _ in range(phase.steps):
                    tick()
        status: SkillStatus = "goal" if task.goal_reached() else "done"
    except _Stop as stop:
        status = stop.status
    task.set_skill("")
    return SkillOutcome(skill.name, status, task.steps - start)


def run_plan(task: Task, first: int = 0) -> PlanResult:
    """Run the plan suffix from skill ``first`` to its end (an RC nominal option).

    Stops early on a detected failure or the goal; a skill that ends on its budget hands over
    to the next one, as the plan would. Success is the task's goal test at the end.
    """
    plan = task.plan()
    if not 0 <= first < len(plan):
        raise IndexError(f"plan suffix {first} out of range: the plan has {len(plan)} skills")
    start = task.steps
    outcomes = []
    for skill in plan[first:]:
        out = run_skill(task, skill)
        outcomes.append(out)
        if out.status in ("failed", "goal"):
            break
    return PlanResult(task.goal_reached(), task.failure, tuple(outcomes), task.steps - start)


# -- primitives -------------------------------------------------------------------------------

PRIMITIVE_NAMES = (
    "+x", "-x", "+y", "-y", "+z", "-z", "+roll", "-roll", "+pitch", "-pitch", "+yaw", "-yaw",
)  # fmt: skip


def primitive_target(tcp_goal: Pose, index: int, step: float, turn: float) -> Pose:
    """The goal pose of primitive ``index`` from ``tcp_goal``, in the END-EFFECTOR frame.

    Indices 0-5 translate by ``step`` (m) along the TCP's own +x, -x, +y, -y, +z, -z; 6-11
    rotate by ``turn`` (rad) about its own x (roll), y (pitch), z (yaw), + then -.
    """
    if not 0 <= index < len(PRIMITIVE_NAMES):
        raise IndexError(f"primitive index {index} out of range 0..{len(PRIMITIVE_NAMES) - 1}")
    axis, sign = divmod(index, 2)
    sgn = -1.0 if sign else 1.0
    if axis < 3:
        local = np.zeros(3)
        local[axis] = sgn * step
        return Pose(tcp_goal.position + tcp_goal.rotation @ local, tcp_goal.quat)
    rpy = [0.0, 0.0, 0.0]
    rpy[axis - 3] = sgn * turn
    delta = Pose.from_xyz_rpy((0.0, 0.0, 0.0), tuple(rpy))
    return tcp_goal @ delta


__all__ = [
    "PRIMITIVE_NAMES",
    "Grip",
    "Move",
    "MoveBy",
    "Phase",
    "Skill",
    "Wait",
    "interpolate",
    "keep_orientation",
    "primitive_target",
    "run_plan",
    "run_skill",
]
