"""Stack: put a small box on top of a larger one, from the table (the fourth task).

Built only on rc_bullet's public API (``Task``, the scene records, the ``Move``/``Grip``
phases), following ``docs/new_task.md``; it is registered by one line in
:mod:`rc_bullet.registration`.

Frames: the robot base frame, +x away from the robot. The hand works top-down (TCP z pointing
down, fingers closing along world y). The nominal plan believes the base box is
8 cm tall (a CAD model of a fixture); the real one is between 7 and 13 cm. So
the world differs from the model in one persistent way: Move carries the box to a height
computed from the model, and Place lowers it a fixed ``DESCENT`` from wherever it starts. On a
taller base the carried box meets the base's top before Place ends, the wrist force rises, and
the detector stops the robot ("collision"). Retrying Place meets it again; a recovery that
first raises the hand by the height difference (it is observed exactly) then hands over to
Place succeeds.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from rc_bullet.config import TaskConfig
from rc_bullet.scene import BoxObject, SceneSpec, Table, validate
from rc_bullet.skills import Grip, Move, Phase, Skill, keep_orientation
from rc_bullet.tasks.base import ROBOT_FIELDS, ObsField, Task
from rc_bullet.types import Camera, Pose, norm

BASE_SIZE_XY = (0.12, 0.12)  # m
BOX_SIZE = (0.06, 0.06, 0.06)  # m: the box to stack, grasped across y (a narrower one slips out)
BASE_XY = ((0.45, 0.55), (0.10, 0.20))  # m: ranges of the base's centre
BOX_XY = ((0.45, 0.55), (-0.20, -0.10))  # m: ranges of the box's centre
HOVER = 0.06  # m: Pick comes down to the box from this far above its grasp point
DESCENT = 0.05  # m: Place lowers the box this far from where it starts
CLEARANCE = 0.005  # m: planned gap under the box at the end of Place (on the model)
RETREAT = 0.12  # m: Place lifts the open hand this far
APPROACH_SPEED = 0.2  # m/s: descents and the lift after the grasp
GOAL_TILT = math.radians(11.0)  # the stacked box stands upright within this
GOAL_HEIGHT = 0.01  # m: box bottom within this of the base's top
GOAL_RETRACTED = 0.08  # m: TCP at least this far from the box centre


@dataclasses.dataclass(frozen=True)
class StackParams:
    """``TaskConfig.params`` of the stack task: the base box's height in the planner's model
    (m) and the range (m) its real height is drawn from, uniformly."""

    model_base_height: float = 0.08
    base_height: tuple[float, float] = (0.07, 0.13)

    def __post_init__(self) -> None:
        lo, hi = self.base_height
        if not 0.02 <= lo <= hi <= 0.15 or not 0.02 <= self.model_base_height <= 0.15:
            raise ValueError(f"heights must be within [0.02, 0.15] m, low <= high: {self}")


def _down() -> np.ndarray:
    """TCP pointing down, fingers closing along world y."""
    return np.diag([1.0, -1.0, -1.0])


class StackPick:
    """Open, come down over the box, close, lift it to the carrying height. Sub-goal: held."""

    name = "Pick"

    def phases(self, task: StackTask) -> list[Phase]:
        box = task.target_pose().position
        grasp = Pose.from_matrix(_down(), box)
        above = Pose(grasp.position + np.array([0.0, 0.0, HOVER]), grasp.quat)
        up = Pose(np.array([*box[:2], task.carry_z()]), grasp.quat)
        return [
            Grip(task.world.robot_desc.gripper_open),
            Move(above),
            Move(grasp, APPROACH_SPEED),
            Grip(task.world.robot_desc.gripper_closed),
            Move(up, APPROACH_SPEED),
        ]

    def achieved(self, task: StackTask) -> bool:
        bottom = task.target_pose().position[2] - BOX_SIZE[2] / 2
        return task.detector.held and bottom > 0.05


class StackMove:
    """Carry the box, at the carrying height the model gives, to above the base's centre."""

    name = "Move"

    def phases(self, task: StackTask) -> list[Phase]:
        cur = task.controller.goal.position
        x, y = task.base.position[:2]
        z = task.carry_z()
        return [
            Move(keep_orientation(task, [cur[0], cur[1], z])),
            Move(keep_orientation(task, [x, y, z])),
        ]

    def achieved(self, task: StackTask) -> bool:
        tcp = task.controller.tcp_pose().position
        over = norm(tcp[:2] - np.asarray(task.base.position[:2])) < 0.02
        return task.detector.held and bool(over)


class StackPlace:
    """From where it starts: lower DESCENT, open, lift RETREAT. Sub-goal: the task goal."""

    name = "Place"

    def phases(self, task: StackTask) -> list[Phase]:
        start = task.controller.goal.position
        down = start - [0.0, 0.0, DESCENT]
        return [
            Move(keep_orientation(task, down), APPROACH_SPEED),
            Grip(task.world.robot_desc.gripper_open),
            Move(keep_orientation(task, down + np.array([0.0, 0.0, RETREAT]))),
        ]

    def achieved(self, task: StackTask) -> bool:
        return task.goal_reached()


class StackTask(Task):
    """Stack a 6 cm cube on a 12 x 12 cm base box of unmodelled height.

    Observation (float64, in order): TCP position (3, m), TCP rotation (6, first two columns),
    finger opening (1, m), the box's position (3, m) and rotation (6), the base's top centre
    (3, m), actions taken so far (1). Fully observable; only the plan is blind to the base's
    real height.
    """

    name = "stack"
    layout = "stack"
    Params = StackParams
    skill_names = ("Pick", "Move", "Place")
    default_force_threshold = 30.0
    start_q = (0.0, 0.22686, 1.71992, 0.0, 1.22404, 0.0)  # TCP (0.55, 0, 0.22), pointing down
    camera = Camera(target=(0.5, 0.0, 0.08), distance=1.0, yaw=-60.0, pitch=-30.0)

    @property
    def obs_fields(self) -> tuple[ObsField, ...]:
        return (
            *ROBOT_FIELDS,
            ("box_position", 3, "m, world frame"),
            ("box_rotation", 6, "first two columns of its rotation matrix"),
            ("base_top", 3, "m, world frame: the centre of the base box's top face"),
            ("actions", 1, "count"),
        )

    @classmethod
    def unperturbed(cls, cfg: TaskConfig) -> TaskConfig:
        """The base as tall as the model says."""
        model = StackParams(**cfg.params).model_base_height
        params = {**cfg.params, "base_height": (model, model)}
        return dataclasses.replace(super().unperturbed(cfg), params=params)

    def sample_scene(self, rng: np.random.Generator, name: str | None = None) -> SceneSpec:
        def u(lo_hi: tuple[float, float]) -> float:
            return round(float(rng.uniform(*lo_hi)), 5)

        h = u(self.params.base_height)
        base = BoxObject(
            "base", (*BASE_SIZE_XY, h), (u(BASE_XY[0]), u(BASE_XY[1]), h / 2), 0.0, 600.0,
            role="clutter", rgba=(0.30, 0.45, 0.75, 1.0),
        )  # fmt: skip
        box = BoxObject("box", BOX_SIZE, (u(BOX_XY[0]), u(BOX_XY[1]), BOX_SIZE[2] / 2), 0.0, 300.0)
        spec = SceneSpec(name or self.name, self.layout, Table(), (), (box, base))
        validate(spec)
        return spec

    def plan(self) -> list[Skill]:
        return [StackPick(), StackMove(), StackPlace()]

    @property
    def base(self) -> BoxObject:
        b = self.scene.object("base")
        assert isinstance(b, BoxObject)
        return b

    def carry_z(self) -> float:
        """TCP height (m) that ends Place's descent with the box CLEARANCE over the model's
        base top, the box held at its centre as Pick grasps it."""
        return self.params.model_base_height + CLEARANCE + BOX_SIZE[2] / 2 + DESCENT

    def base_top(self) -> np.ndarray:
        pose = self.world.base_pose("base")
        return pose.position + pose.rotation @ np.array([0.0, 0.0, self.base.size[2] / 2])

    def goal_reached(self) -> bool:
        pose = self.target_pose()
        top = self.base_top()
        half = np.asarray(BASE_SIZE_XY) / 2 - 0.01
        if np.any(np.abs(pose.position[:2] - top[:2]) > half):
            return False
        if abs(pose.position[2] - BOX_SIZE[2] / 2 - top[2]) > GOAL_HEIGHT:
            return False
        if pose.rotation[2, 2] < math.cos(GOAL_TILT):
            return False
        tcp = self.controller.tcp_pose().position
        if norm(tcp - pose.position) < GOAL_RETRACTED:
            return False
        return not any(o == "box" for _, o, _, _ in self.world.contacts(self.world.robot))

    def _observe(self) -> list[np.ndarray | float]:
        box = self.target_pose()
        return [
            *self.robot_observation(),
            box.position,
            box.rotation[:, :2].T.ravel(),
            self.base_top(),
            self.actions,
        ]


__all__ = ["StackParams", "StackTask"]
