"""Pick-place: move a bread-like box from the source bin into the target bin.

Fully observable, as in the paper (its pick-place observation has no noisy part); a perceived
pose error is an opt-in config (``obs_noise_std``, ``obs_yaw_noise_std``). The bread has a
square footprint, so the jaws can close across either pair of its sides: the skills grasp it
top-down across the pair nearest the hand's current yaw (the hand turns at most 45 deg), and
every later phase keeps the hand's orientation, as the authors' skills do. The skills ignore
the bin walls: a bread near a wall puts a finger on the wall's rim as the hand reaches in, which
the wrist F/T sensor reports as a collision (the paper's dominant pick-place failure). A
quarter turn of the hand before an option makes the jaws close across the other pair of sides,
so the fingers meet the bin from another side: the paper's learned recovery.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

from rc_bullet.scene import (
    Bin,
    BoxObject,
    SceneError,
    SceneSpec,
    Table,
    check_scene_values,
    other_scene_keys,
    uniform,
    validate,
)
from rc_bullet.skills import Grip, Move, Phase, Skill
from rc_bullet.tasks.base import ROBOT_FIELDS, ObsField, Task
from rc_bullet.types import Camera, Pose, norm

HOVER = 0.05  # m: GoToGrasp stops the TCP this far above the grasp point
SAFE_Z = 0.20  # m: TCP height for carrying (the bread clears the bin walls)
PLACE_CLEARANCE = 0.02  # m: bread bottom above the target bin floor at release
APPROACH_SPEED = 0.2  # m/s: reaching in to grasp, lowering to place
GOAL_CLEARANCE = 0.04  # m: TCP to bread centre for the goal to count


@dataclasses.dataclass(frozen=True)
class PickPlaceScene:
    """Pick-place's scene (``TaskConfig.scene``; m, kg/m^3, robot base frame): two
    robosuite-sized bins (``bin_outer`` footprint, ``bin_wall`` thick, ``bin_wall_height``
    high) at ``source_bin_xy`` and ``target_bin_xy``, and the bread (``bread_size``, a square
    footprint the jaws close across either way, ``bread_density``) anywhere in the source bin
    at a random yaw, at least ``bread_margin`` from its inner walls."""

    bin_outer: tuple[float, float] = (0.39, 0.49)
    bin_wall: float = 0.01
    bin_wall_height: float = 0.12
    source_bin_xy: tuple[float, float] = (0.55, -0.26)
    target_bin_xy: tuple[float, float] = (0.55, 0.26)
    bread_size: tuple[float, float, float] = (0.06, 0.06, 0.06)
    bread_density: tuple[float, float] = (120.0, 180.0)
    bread_margin: float = 0.005

    REMOVED: ClassVar[dict[str, Any]]  # set below: the other tasks' 0.1.0 keys

    def __post_init__(self) -> None:
        check_scene_values(self, ("bread_density",))
        inner = (self.bin_outer[0] - 2 * self.bin_wall, self.bin_outer[1] - 2 * self.bin_wall)
        half = (inner[0] / 2 - self.bread_margin, inner[1] / 2 - self.bread_margin)
        if min(half) <= max(self.bread_size[:2]) / 2:
            raise SceneError(
                f"bread_margin {self.bread_margin} leaves no room in a bin of inner size {inner}"
            )


PickPlaceScene.REMOVED = other_scene_keys(PickPlaceScene)


def sample_pick_place_scene(
    rng: np.random.Generator, cfg: PickPlaceScene, layout: str, name: str
) -> SceneSpec:
    """Draw a valid pick-place scene: the bread uniform over the poses whose footprint keeps
    the margin to every wall of the source bin."""
    inner = (cfg.bin_outer[0] - 2 * cfg.bin_wall, cfg.bin_outer[1] - 2 * cfg.bin_wall)
    source = Bin("source_bin", cfg.source_bin_xy, inner, cfg.bin_wall_height, cfg.bin_wall)
    target = Bin(
        "target_bin",
        cfg.target_bin_xy,
        inner,
        cfg.bin_wall_height,
        cfg.bin_wall,
        rgba=(0.40, 0.65, 0.45, 1.0),
    )
    m, size = cfg.bread_margin, cfg.bread_size
    half = (inner[0] / 2 - m, inner[1] / 2 - m)
    for _ in range(1000):  # rejection
        yaw = float(rng.uniform(-np.pi, np.pi))
        c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
        ex = (c * size[0] + s * size[1]) / 2  # half extents of the rotated footprint
        ey = (s * size[0] + c * size[1]) / 2
        dx = float(rng.uniform(-half[0], half[0]))
        dy = float(rng.uniform(-half[1], half[1]))
        if abs(dx) + ex <= half[0] and abs(dy) + ey <= half[1]:
            break
    else:  # pragma: no cover - needs an absurd margin, rejected by PickPlaceScene
        raise SceneError("could not place the bread in its bin")
    x, y = cfg.source_bin_xy[0] + dx, cfg.source_bin_xy[1] + dy
    bread = BoxObject(
        "bread",
        size,
        (round(x, 5), round(y, 5), round(cfg.bin_wall + size[2] / 2, 5)),
        round(yaw, 5),
        uniform(rng, cfg.bread_density),
        rgba=(0.80, 0.60, 0.30, 1.0),
    )
    spec = SceneSpec(name=name, layout=layout, table=Table(), fixtures=(source, target),
                     objects=(bread,))  # fmt: skip
    validate(spec)
    return spec


def top_down(yaw: float) -> np.ndarray:
    """TCP pointing down, fingers closing along the horizontal direction at ``yaw`` + 90 deg."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([1.0, -1.0, -1.0])


class GoToGrasp:
    """Open the gripper and hover above the bread, jaws across the pair of its sides nearest
    the hand's yaw."""

    name = "GoToGrasp"

    def phases(self, task: PickPlaceTask) -> list[Phase]:
        return [Grip(task.world.robot_desc.gripper_open), Move(task.grasp_pose(HOVER))]

    def achieved(self, task: PickPlaceTask) -> bool:
        hover = task.grasp_pose(HOVER).position
        return bool(norm(task.controller.tcp_pose().position - hover) < 0.01)


class Pick:
    """Descend to the bread, close, lift to the carrying height. Sub-goal: held and lifted."""

    name = "Pick"

    def phases(self, task: PickPlaceTask) -> list[Phase]:
        quat = task.controller.goal.quat  # the hand's orientation is kept from here on
        grasp = Pose(task.grasp_pose(0.0).position, quat)
        up = Pose(np.array([*grasp.position[:2], SAFE_Z]), quat)
        return [
            Move(grasp, APPROACH_SPEED),
            Grip(task.world.robot_desc.gripper_closed),
            Move(up),
        ]

    def achieved(self, task: PickPlaceTask) -> bool:
        return task.detector.held and task.target_pose().position[2] > 0.12


class GoToGoal:
    """Carry the bread at the safe height to above the target bin's centre."""

    name = "GoToGoal"

    def phases(self, task: PickPlaceTask) -> list[Phase]:
        x, y = task.target_bin.position
        return [Move(Pose(np.array([x, y, SAFE_Z]), task.controller.goal.quat))]

    def achieved(self, task: PickPlaceTask) -> bool:
        return task.detector.held and task.in_target_bin(task.target_pose().position, z=False)


class Place:
    """Lower the bread into the target bin, open, retreat upwards. Sub-goal: the task goal."""

    name = "Place"

    def phases(self, task: PickPlaceTask) -> list[Phase]:
        b = task.target_bin
        quat = task.controller.goal.quat
        h = task.scene.object("bread").size[2]
        z = b.wall + h / 2 + PLACE_CLEARANCE
        return [
            Move(Pose(np.array([*b.position, z]), quat), APPROACH_SPEED),
            Grip(task.world.robot_desc.gripper_open),
            Move(Pose(np.array([*b.position, SAFE_Z]), quat)),
        ]

    def achieved(self, task: PickPlaceTask) -> bool:
        return task.goal_reached()


class PickPlaceTask(Task):
    """Pick-place of the bread between two bins (paper's nominal success: 70 %).

    Observation (float64, in order): TCP position (3, m), TCP rotation (6), finger opening
    (1, m), bread position (3, m), bread rotation (6, first two columns), bread position in the
    TCP frame (3, m), actions taken so far (1).
    """

    name = "pick-place"
    layout = "pick-place"
    skill_names = ("GoToGrasp", "Pick", "GoToGoal", "Place")
    default_force_threshold = 50.0
    # TCP at (0.55, 0, 0.22), pointing down, yaw 0: between the bins, a short reach to either
    start_q = (0.0, 0.22686, 1.71992, 0.0, 1.22404, 0.0)
    camera = Camera(target=(0.5, 0.0, 0.1), distance=1.3, yaw=-70.0, pitch=-35.0)
    Scene = PickPlaceScene

    def sample_scene(self, rng: np.random.Generator, name: str | None = None) -> SceneSpec:
        return sample_pick_place_scene(rng, self.scene_cfg, self.layout, name or self.name)

    @property
    def obs_fields(self) -> tuple[ObsField, ...]:
        return (
            *ROBOT_FIELDS,
            ("bread_position", 3, "m, world frame"),
            ("bread_rotation", 6, "first two columns of its observed rotation matrix"),
            ("bread_in_tcp", 3, "m, TCP frame"),
            ("actions", 1, "count"),
        )

    def plan(self) -> list[Skill]:
        return [GoToGrasp(), Pick(), GoToGoal(), Place()]

    @property
    def target_bin(self) -> Bin:
        b = self.scene.fixture("target_bin")
        assert isinstance(b, Bin)
        return b

    def grasp_pose(self, above: float) -> Pose:
        """TCP pose grasping the bread (``above`` m higher), top-down, jaws across the pair of
        its sides nearest the hand's commanded yaw (the bread's yaw modulo pi/2 nearest to it),
        so the hand turns at most 45 deg."""
        bread = self.observed_target_pose()
        yaw = math.atan2(bread.rotation[1, 0], bread.rotation[0, 0])
        goal = self.controller.goal.rotation
        cur = math.atan2(goal[1, 0], goal[0, 0])
        quarter = math.pi / 2
        yaw = cur + (yaw - cur + quarter / 2) % quarter - quarter / 2
        return Pose.from_matrix(top_down(yaw), bread.position + np.array([0.0, 0.0, above]))

    def in_target_bin(self, p: np.ndarray, z: bool = True) -> bool:
        b = self.target_bin
        c, s = math.cos(b.yaw), math.sin(b.yaw)
        d = p[:2] - np.asarray(b.position)
        local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        inside = bool(np.all(np.abs(local) < np.asarray(b.inner) / 2))
        return inside and (not z or b.wall < p[2] < b.wall + b.wall_height)

    def goal_reached(self) -> bool:
        bread = self.target_pose().position
        if not self.in_target_bin(bread):
            return False
        if norm(self.controller.tcp_pose().position - bread) < GOAL_CLEARANCE:
            return False
        return not any(o == "bread" for _, o, _, _ in self.world.contacts(self.world.robot))

    def _observe(self) -> list[np.ndarray | float]:
        bread = self.observed_target_pose()
        tcp = self.controller.tcp_pose()
        return [
            *self.robot_observation(),
            bread.position,
            bread.rotation[:, :2].T.ravel(),
            (tcp.inverse() @ bread).position,
            self.actions,
        ]
