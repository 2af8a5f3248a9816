"""The shelf tasks: put a box (or can, bottle) from the table into a five-wall shelf, upright.

The robot sees the target's position with Gaussian noise (std 0 / 1 / 2 cm in x / y / z by
default), resampled every ``noise_period`` control steps, and grasps it from the side: the TCP
points along +x (into the shelf), the fingers close along y. The nominal skills trust that
estimate, so a y error makes a finger strike the box and a z error carries the box too high or
too low for the shelf opening: the failures the paper's nominal plan shows.

``cluttered-shelf`` adds clutter boxes standing on the shelf floor beside the place pose; the
nominal skills ignore them.
"""

from __future__ import annotations

import numpy as np

from rc_bullet.scene import Shelf
from rc_bullet.skills import Grip, Move, Phase, Skill
from rc_bullet.tasks.base import ROBOT_FIELDS, ObsField, Task
from rc_bullet.types import Pose

# TCP along +x, fingers along world y: a side grasp reached from the home pose by pitching
SIDE_GRASP = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])

GRASP_DEPTH = 0.04  # m: the TCP grasps this far past the target's near (-x) face
PREGRASP = 0.08  # m: approach distance along +x before the grasp
LIFT = 0.02  # m: lift after closing; the carried box clears the shelf floor by this (the
# paper lowers it 2 cm before release)
PLACE_IN = 0.15  # m: the pre-place pose is this far in front of the place pose
PLACE_DOWN = 0.02  # m: lowering before release
RETRACT = 0.20  # m: retreat along -x after release
TRAVERSE_BACK = 0.08  # m: Move crosses to the shelf this far back, so the box clears its walls
APPROACH_SPEED = 0.08  # m/s: final approaches
# goal tolerances
GOAL_RADIUS = 0.05  # m, target centre to the shelf's centre (xy)
GOAL_HEIGHT = 0.015  # m, target bottom above the shelf floor
GOAL_TILT = np.radians(11.0)
GOAL_RETRACTED = 0.20  # m, TCP to target centre


def _at(p: np.ndarray) -> Pose:
    return Pose.from_matrix(SIDE_GRASP, np.asarray(p, dtype=float))


class ShelfPick:
    """Go to the observed target, close the gripper, lift. Sub-goal: held and lifted."""

    name = "Pick"

    def phases(self, task: ShelfTask) -> list[Phase]:
        x, y, z = task.observed_target_position()
        grasp = np.array([x - task.target_size[0] / 2 + GRASP_DEPTH, y, z])
        return [
            Grip(task.world.robot_desc.gripper_open),
            Move(_at(grasp - [PREGRASP, 0.0, 0.0])),
            Move(_at(grasp), APPROACH_SPEED),
            Grip(task.world.robot_desc.gripper_closed),
            Move(_at(grasp + np.array([0.0, 0.0, LIFT])), APPROACH_SPEED),
        ]

    def achieved(self, task: ShelfTask) -> bool:
        bottom = task.target_pose().position[2] - task.target_size[2] / 2
        return task.detector.held and bottom > LIFT / 2


class ShelfMove:
    """Carry the target to the pre-place pose, in front of the shelf opening."""

    name = "Move"

    def phases(self, task: ShelfTask) -> list[Phase]:
        cur = task.controller.tcp_pose().position
        pre = task.place_tcp() - [PLACE_IN, 0.0, 0.0]
        return [
            Move(_at([cur[0], cur[1], pre[2]])),
            Move(_at([min(cur[0], pre[0]) - TRAVERSE_BACK, pre[1], pre[2]])),
            Move(_at(pre)),
        ]

    def achieved(self, task: ShelfTask) -> bool:
        pre = task.place_tcp() - [PLACE_IN, 0.0, 0.0]
        # against the current (noisy) estimate the Move was planned with a past sample of
        near = np.linalg.norm(task.controller.tcp_pose().position - pre) < 0.05
        return task.detector.held and bool(near)


class ShelfPlace:
    """Push the target into the shelf, lower it, release, retract. Sub-goal: the task goal."""

    name = "Place"

    def phases(self, task: ShelfTask) -> list[Phase]:
        place = task.place_tcp()
        down = place - [0.0, 0.0, PLACE_DOWN]
        return [
            Move(_at(place), APPROACH_SPEED),
            Move(_at(down), APPROACH_SPEED),
            Grip(task.world.robot_desc.gripper_open),
            Move(_at(down - [RETRACT, 0.0, 0.0])),
        ]

    def achieved(self, task: ShelfTask) -> bool:
        return task.goal_reached()


class ShelfTask(Task):
    """Shelf: one box on the table, into the shelf (paper's nominal success: 51 %).

    Observation (float64, in order): TCP position (3, m), TCP rotation (6, first two columns),
    finger opening (1, m), the target's observed position (3, m, noisy), the shelf's floor centre
    (3, m), the shelf's interior height (1, m), actions taken so far (1).
    """

    name = "shelf"
    layout = "shelf"
    skill_names = ("Pick", "Move", "Place")
    default_force_threshold = 30.0
    default_noise_std = (0.0, 0.01, 0.02)
    # TCP at (0.60, 0, 0.25) in SIDE_GRASP, wrist bent (q5 < 0): the side grasps and the shelf
    # stay on this branch, clear of the straight-wrist singularity q5 = 0
    start_q = (0.0, 0.15341, 2.37595, 0.0, -0.95857, 0.0)

    @property
    def obs_fields(self) -> tuple[ObsField, ...]:
        return (
            *ROBOT_FIELDS,
            ("target_position_observed", 3, "m, world frame, noisy"),
            ("shelf_floor_center", 3, "m, world frame"),
            ("shelf_height", 1, "m"),
            ("actions", 1, "count"),
        )

    def plan(self) -> list[Skill]:
        return [ShelfPick(), ShelfMove(), ShelfPlace()]

    @property
    def shelf(self) -> Shelf:
        shelf = self.scene.fixture("shelf")
        assert isinstance(shelf, Shelf)
        return shelf

    @property
    def target_size(self) -> tuple[float, float, float]:
        return self.scene.object(self.detector.target).size

    def shelf_center(self) -> np.ndarray:
        """Centre of the shelf's interior floor (m, world frame)."""
        s = self.shelf
        return np.array([s.position[0], s.position[1], s.elevation + s.wall])

    def place_tcp(self) -> np.ndarray:
        """Where the TCP releases: so that the target, where the robot *believes* it sits in
        the hand (TCP minus its observed position), is centred on the shelf floor, LIFT above
        it. The nominal model trusts the noisy estimate, here as everywhere."""
        c = self.shelf_center()
        h = self.target_size[2]
        in_hand = self.controller.tcp_pose().position - self.observed_target_position()
        return np.array([c[0], c[1], c[2] + h / 2 + LIFT]) + in_hand

    def goal_reached(self) -> bool:
        pose = self.target_pose()
        c = self.shelf_center()
        if np.linalg.norm(pose.position[:2] - c[:2]) > GOAL_RADIUS:
            return False
        bottom = pose.position[2] - self.target_size[2] / 2
        if not -0.005 < bottom - c[2] < GOAL_HEIGHT:
            return False
        if pose.rotation[2, 2] < np.cos(GOAL_TILT):
            return False
        tcp = self.controller.tcp_pose().position
        if np.linalg.norm(tcp - pose.position) < GOAL_RETRACTED:
            return False
        return not any(
            o == self.detector.target for _, o, _, _ in self.world.contacts(self.world.robot)
        )

    def _observe(self) -> list[np.ndarray]:
        return [
            *self.robot_observation(),
            self.observed_target_position(),
            self.shelf_center(),
            self.shelf.interior[2],
            self.actions,
        ]


class ClutteredShelfTask(ShelfTask):
    """Cluttered shelf: the shelf task with clutter boxes on the shelf floor (paper: 38 %).

    Observation: the shelf task's, then each clutter object's position (3, m) and tilt (1, rad).
    """

    name = "cluttered-shelf"
    layout = "cluttered-shelf"

    @property
    def obs_fields(self) -> tuple[ObsField, ...]:
        extra = []
        for k in range(self.cfg.scene.clutter_count):
            extra += [(f"clutter{k}_position", 3, "m, world frame"), (f"clutter{k}_tilt", 1, "rad")]
        return (*super().obs_fields, *extra)

    def _observe(self) -> list[np.ndarray]:
        from rc_bullet.detect import tilt

        out = super()._observe()
        for name in self.detector.clutter:
            pose = self.world.base_pose(name)
            out += [pose.position, tilt(pose)]
        return out
