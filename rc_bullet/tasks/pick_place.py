"""Pick-place: move a bread-like box from the source bin into the target bin.

The robot sees the bread's pose with Gaussian errors, as a pose estimator's would be: std
6 mm in x and y (``obs_noise_std``) and 5 deg in yaw (``obs_yaw_noise_std``), resampled every
``noise_period`` control steps; everything else is observed exactly. The nominal skills
grasp top-down, fingers across the bread's short side at the observed pose, and ignore the
bin walls. A start close to a wall puts a finger on the wall's rim, which the wrist F/T
sensor reports as a collision (the paper's dominant pick-place failure); a position error
over 4 mm across the jaws, or a yaw error of a few degrees, lands a finger on the bread (the
jaws open 6.8 cm around its 6 cm side).
"""

from __future__ import annotations

import math

import numpy as np

from rc_bullet.scene import Bin
from rc_bullet.skills import Grip, Move, Phase, Skill
from rc_bullet.tasks.base import ROBOT_FIELDS, ObsField, Task
from rc_bullet.types import Pose

HOVER = 0.065  # m: GoToGrasp stops the TCP this far above the grasp point
SAFE_Z = 0.25  # m: TCP height for carrying (clears the bin walls)
PLACE_CLEARANCE = 0.02  # m: bread bottom above the target bin floor at release
APPROACH_SPEED = 0.08  # m/s
GOAL_CLEARANCE = 0.04  # m: TCP to bread centre for the goal to count


def top_down(yaw: float) -> np.ndarray:
    """TCP pointing down, fingers closing along the horizontal direction at ``yaw`` + 90 deg."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([1.0, -1.0, -1.0])


class GoToGrasp:
    """Open the gripper and hover above the bread, jaws across its short side."""

    name = "GoToGrasp"

    def phases(self, task: PickPlaceTask) -> list[Phase]:
        return [Grip(task.world.robot_desc.gripper_open), Move(task.grasp_pose(HOVER))]

    def achieved(self, task: PickPlaceTask) -> bool:
        hover = task.grasp_pose(HOVER).position
        return bool(np.linalg.norm(task.controller.tcp_pose().position - hover) < 0.01)


class Pick:
    """Descend to the bread, close, lift to the carrying height. Sub-goal: held and lifted."""

    name = "Pick"

    def phases(self, task: PickPlaceTask) -> list[Phase]:
        grasp = task.grasp_pose(0.0)
        up = Pose(np.array([*grasp.position[:2], SAFE_Z]), grasp.quat)
        return [
            Move(grasp, APPROACH_SPEED),
            Grip(task.world.robot_desc.gripper_closed),
            Move(up, APPROACH_SPEED),
        ]

    def achieved(self, task: PickPlaceTask) -> bool:
        return task.detector.held and task.target_pose().position[2] > 0.12


class GoToGoal:
    """Carry the bread at the safe height to above the target bin's centre."""

    name = "GoToGoal"

    def phases(self, task: PickPlaceTask) -> list[Phase]:
        x, y = task.target_bin.position
        return [Move(Pose(np.array([x, y, SAFE_Z]), task.controller.tcp_pose().quat))]

    def achieved(self, task: PickPlaceTask) -> bool:
        return task.detector.held and task.in_target_bin(task.target_pose().position, z=False)


class Place:
    """Lower the bread into the target bin, open, retreat upwards. Sub-goal: the task goal."""

    name = "Place"

    def phases(self, task: PickPlaceTask) -> list[Phase]:
        b = task.target_bin
        tcp = task.controller.tcp_pose()
        h = task.scene.object("bread").size[2]
        z = b.wall + h / 2 + PLACE_CLEARANCE
        return [
            Move(Pose(np.array([*b.position, z]), tcp.quat), APPROACH_SPEED),
            Grip(task.world.robot_desc.gripper_open),
            Move(Pose(np.array([*b.position, SAFE_Z]), tcp.quat)),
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
    default_noise_std = (0.006, 0.006, 0.0)
    default_yaw_noise_std = math.radians(5.0)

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
        """TCP pose grasping the bread (``above`` m higher): jaws across its short (y) side,
        the yaw taken modulo pi nearest to the current TCP yaw, so the wrist turns least."""
        bread = self.observed_target_pose()
        yaw = math.atan2(bread.rotation[1, 0], bread.rotation[0, 0])
        tcp = self.controller.tcp_pose().rotation
        cur = math.atan2(tcp[1, 0], tcp[0, 0])
        yaw = cur + (yaw - cur + math.pi / 2) % math.pi - math.pi / 2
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
        if np.linalg.norm(self.controller.tcp_pose().position - bread) < GOAL_CLEARANCE:
            return False
        return not any(o == "bread" for _, o, _, _ in self.world.contacts(self.world.robot))

    def _observe(self) -> list[np.ndarray]:
        bread = self.observed_target_pose()
        tcp = self.controller.tcp_pose()
        return [
            *self.robot_observation(),
            bread.position,
            bread.rotation[:, :2].T.ravel(),
            (tcp.inverse() @ bread).position,
            self.actions,
        ]
