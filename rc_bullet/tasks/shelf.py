"""The shelf tasks: put a box (or a can, bottle) from the table into a five-wall shelf, upright.

Frames: the robot base frame, +x away from the robot. The robot approaches the shelf along +x
and grasps the target from the side: the TCP points along +x (into the shelf), the fingers
close along y.

The robot sees the target's position with Gaussian noise of std (1, 0, 2) cm along (approach,
lateral, vertical) = (x, y, z), the paper's "1 cm along y, 2 cm along z" carried from the
authors' frame (approach +y) into ours, sample-and-hold once a second (``noise_period``).
As in the authors' skills, only Pick reads that estimate: Move goes to a pre-place pose computed
from the shelf's pose, and Place is relative to the hand pose it starts from (15 cm in, 2 cm
down, open, retract 20 cm). Every skill keeps the hand's current orientation. So the one
persistent error is the in-hand offset fixed at the grasp: a vertical error carries the box
below its planned height (its bottom is planned 5 mm over the shelf floor, which stands on a
5-10 cm pedestal), and it meets the floor's front edge below its centre of mass: the paper's
dominant failure ("collision", or "collision-slip" when the box turns in the hand). A retry
meets it again; a recovery that first moves the hand up, or in, changes where Place puts it.

``cluttered-shelf`` adds two clutter boxes standing on the shelf floor, anywhere across its
width (the authors' scenes place them without avoiding the box's path); the skills ignore them.

Place's push is compliant along the approach, 300 N/m (``params: {push_stiffness: K}``), and
its goal is set 15 cm ahead at once (``push_goal: step``), as the authors' OSC skill sends one
absolute goal per phase (kp = 150 s^-2 times the arm's task-space inertia: a few hundred N/m
on a Panda). So the push presses with K times the distance left: hard on the floor's front
edge, met early (the detector fires before the box turns far in the hand), and softly on a
jam met near the end, when a clutter box the box shoves reaches the back wall (the box is
then released where it stopped, inside the goal's 5 cm). Place's later phases start from
where the push left the hand. Version 1 pushed along an interpolated path at the robot's
1500 N/m: ``params: {push_stiffness: null}`` still does.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

from rc_bullet.scene import SceneSpec, Shelf
from rc_bullet.skills import Grip, Move, MoveBy, Phase, Skill, keep_orientation
from rc_bullet.tasks.base import ROBOT_FIELDS, ObsField, Task
from rc_bullet.tasks.shelf_scene import ClutteredShelfScene, ShelfScene, sample_shelf_scene
from rc_bullet.types import Camera, norm

# TCP along +x, fingers along world y: the side grasp of the start posture
SIDE_GRASP = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])

GRASP_DEPTH = 0.04  # m: the TCP grasps this far past the target's near (-x) face
PREGRASP = 0.08  # m: approach distance along +x before the grasp
LIFT = 0.03  # m: Pick lifts the target this far off the table after closing
CARRY_CLEARANCE = 0.005  # m: planned gap under the carried target over the shelf floor
TARGET_FRONT = 0.03  # m: the place target is this far in front of the shelf floor's centre
PLACE_IN = 0.15  # m: Place pushes in this far from where it starts (the authors' 15 cm)
PLACE_DOWN = 0.02  # m: then lowers this far before opening (the authors' 2 cm)
RETRACT = 0.20  # m: then retreats this far along -x
TRAVERSE_BACK = 0.06  # m: Move crosses to the shelf this far behind the pre-place pose
APPROACH_SPEED = 0.2  # m/s: the grasp approach, the push into the shelf and the lowering
# goal tolerances
GOAL_RADIUS = 0.05  # m, target centre to the place target (xy)
GOAL_HEIGHT = 0.015  # m, target bottom above the shelf floor
GOAL_TILT = np.radians(11.0)
# m, TCP to target centre: the hand has withdrawn clear of the box (its half-length is 6 cm).
# Not 0.20: the nominal release leaves the TCP 0.22 m away after the 0.20 m retract, but a
# box pushed 2-3 cm back in the hand by a collision, then placed well, ends 0.17-0.19 away
GOAL_RETRACTED = 0.15


TARGET_FIELD: ObsField = ("target_position_observed", 3, "m, world frame, noisy")
# the relative observation: the robot's fields and the target's as the nominal model sees them
RELATIVE_ROBOT_FIELDS: tuple[ObsField, ...] = (
    ("tcp_from_place", 3, "m, world axes: the TCP less the plan's place TCP for this object"),
    ROBOT_FIELDS[1],
    ("opening_over_hold", 1, "m per finger, less the held object's half-width"),
)
RELATIVE_TARGET_FIELD: ObsField = (
    "target_from_place",
    3,
    "m, world axes, noisy: the observed target less the place target",
)

# what 0.1.0's trial-only params ran at in these tasks (accepted at that value, refused at any
# other: rc_bullet.schema)
_REMOVED_PARAMS: dict[str, Any] = {
    "push_goal": "step",
    "goal_retracted": GOAL_RETRACTED,
    "goal_clearance": None,
    "observe_contact": False,
    "observe_opening": True,
    "observe_pose": True,
}


@dataclasses.dataclass(frozen=True)
class ShelfParams:
    """``TaskConfig.params`` of the shelf task. ``push_stiffness`` (N/m): the position
    stiffness along the approach (world x) while Place pushes in, its goal set PLACE_IN ahead
    at once (as the authors' absolute OSC goal), so the push presses with the stiffness times
    the distance left: hard on an obstacle met early (the floor's front edge), softly on one
    met near the end (a jam). 300 N/m is the authors' kp = 150 s^-2 times a 2 kg (Panda-like)
    task-space inertia; our arm's own along x is about 9 kg."""

    push_stiffness: float = 300.0

    REMOVED: ClassVar[dict[str, Any]] = {
        **_REMOVED_PARAMS,
        "observe_relative": True,
        "opening_tolerance": 0.003,
    }

    def __post_init__(self) -> None:
        k = self.push_stiffness
        if not (math.isfinite(k) and k > 0):
            raise ValueError(f"push_stiffness must be a finite value > 0 N/m, got {k}")


@dataclasses.dataclass(frozen=True)
class ClutteredShelfParams(ShelfParams):
    """``TaskConfig.params`` of the cluttered shelf: the shelf's."""

    REMOVED: ClassVar[dict[str, Any]] = {
        **_REMOVED_PARAMS,
        "observe_relative": False,
        "opening_tolerance": 0.0,
    }


class ShelfPick:
    """Go to the observed target (the only skill that reads the estimate), close, lift.
    Sub-goal: held and lifted."""

    name = "Pick"

    def phases(self, task: ShelfTask) -> list[Phase]:
        x, y, z = task.observed_target_position()
        grasp = np.array([x - task.target_size[0] / 2 + GRASP_DEPTH, y, z])
        return [
            Grip(task.world.robot_desc.gripper_open),
            Move(keep_orientation(task, grasp - [PREGRASP, 0.0, 0.0])),
            Move(keep_orientation(task, grasp), APPROACH_SPEED),
            Grip(task.world.robot_desc.gripper_closed),
            Move(keep_orientation(task, grasp + np.array([0.0, 0.0, LIFT])), APPROACH_SPEED),
        ]

    def achieved(self, task: ShelfTask) -> bool:
        bottom = task.target_pose().position[2] - task.target_size[2] / 2
        return task.detector.held and bottom > LIFT / 2


class ShelfMove:
    """Carry the target to the pre-place pose, PLACE_IN in front of the place pose, computed
    from the shelf's pose alone (not from the target estimate)."""

    name = "Move"

    def phases(self, task: ShelfTask) -> list[Phase]:
        cur = task.controller.goal.position
        pre = task.place_tcp() - [PLACE_IN, 0.0, 0.0]
        back = pre[0] - TRAVERSE_BACK  # up and back first: the box clears the shelf's walls
        return [
            Move(keep_orientation(task, [min(cur[0], back), cur[1], pre[2]])),
            Move(keep_orientation(task, [back, pre[1], pre[2]])),
            Move(keep_orientation(task, pre)),
        ]

    def achieved(self, task: ShelfTask) -> bool:
        pre = task.place_tcp() - [PLACE_IN, 0.0, 0.0]
        near = norm(task.controller.tcp_pose().position - pre) < 0.02
        return task.detector.held and bool(near)


class ShelfPlace:
    """From the hand pose it starts at: push PLACE_IN along +x, lower PLACE_DOWN, open,
    retract RETRACT. Sub-goal: the task goal."""

    name = "Place"

    def phases(self, task: ShelfTask) -> list[Phase]:
        start = task.controller.goal.position
        inside = start + np.array([PLACE_IN, 0.0, 0.0])
        k = task.params.push_stiffness
        stiff = task.cfg.impedance.stiffness_position
        # the later phases start from where the push left the hand
        return [
            Move(keep_orientation(task, inside), APPROACH_SPEED, (k, stiff, stiff), path=False),
            MoveBy((0.0, 0.0, -PLACE_DOWN), APPROACH_SPEED),
            Grip(task.world.robot_desc.gripper_open),
            MoveBy((-RETRACT, 0.0, 0.0)),
        ]

    def achieved(self, task: ShelfTask) -> bool:
        return task.goal_reached()


class ShelfTask(Task):
    """Shelf: one box on the table, into the shelf (paper's nominal success: 51 %).

    Observation (float64, in order): the TCP's position (3, m) and rotation (6, first two
    columns), the finger opening (1, m), the target's observed position (3, m, noisy), the
    shelf's floor centre (3, m), the shelf's interior height (1, m), actions taken so far (1).
    Everything but the target's position is observed exactly. Where
    ``relative_observation`` holds (this task, from its version 4; not the cluttered shelf)
    the TCP position, the opening and the target's position are as the nominal model sees
    them for the object it holds: less the plan's place TCP (:meth:`place_tcp`), less the
    object's half-width across the jaws, less the place target (same sizes, other names).
    For one object this is the same information (each offset is a function of the shelf's
    pose and the object's model); across objects it lines up the failure states a
    box-trained policy meets with a can's or a bottle's. ``opening_band`` (m per finger) is
    a dead band on that opening: within it of the held half-width it reads 0, beyond it the
    excess, so "held or not" stays and the object's exact width (known to a few mm) goes.
    """

    name = "shelf"
    # 4: the observation in the nominal model's frame with a 3 mm band on the opening (the
    # params' defaults below); 3: the slip monitor on by default; 2: Place's compliant
    # step-goal push (version 1: a stiff push along a path)
    version = 4
    layout = "shelf"
    skill_names = ("Pick", "Move", "Place")
    Params = ShelfParams
    Scene = ShelfScene
    relative_observation: ClassVar[bool] = True
    opening_band: ClassVar[float] = 0.003  # m per finger
    default_force_threshold = 30.0
    default_slip_alone = True
    default_noise_std = (0.01, 0.0, 0.02)
    # TCP at (0.60, 0, 0.25) in SIDE_GRASP, wrist bent (q5 < 0): the side grasps and the shelf
    # stay on this branch, clear of the straight-wrist singularity q5 = 0
    start_q = (0.0, 0.15341, 2.37595, 0.0, -0.95857, 0.0)
    camera = Camera(target=(0.8, 0.05, 0.1), distance=1.2, yaw=-140.0, pitch=-28.0)

    @property
    def obs_fields(self) -> tuple[ObsField, ...]:
        relative = self.relative_observation
        return (
            *(RELATIVE_ROBOT_FIELDS if relative else ROBOT_FIELDS),
            RELATIVE_TARGET_FIELD if relative else TARGET_FIELD,
            ("shelf_floor_center", 3, "m, world frame"),
            ("shelf_height", 1, "m"),
            ("actions", 1, "count"),
        )

    def plan(self) -> list[Skill]:
        return [ShelfPick(), ShelfMove(), ShelfPlace()]

    def sample_scene(self, rng: np.random.Generator, name: str | None = None) -> SceneSpec:
        return sample_shelf_scene(rng, self.scene_cfg, self.layout, name or self.name)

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

    def place_target(self) -> np.ndarray:
        """Where Place should leave the target's centre while it is still carried (m, world):
        TARGET_FRONT in front of the shelf floor's centre, its bottom CARRY_CLEARANCE over the
        floor. From the shelf's pose alone."""
        c = self.shelf_center()
        bottom = c[2] + CARRY_CLEARANCE
        return np.array([c[0] - TARGET_FRONT, c[1], bottom + self.target_size[2] / 2])

    def place_tcp(self) -> np.ndarray:
        """The TCP position that puts the target at :meth:`place_target` if it sits in the hand
        as the plan grasps it (GRASP_DEPTH past its near face, centred): the nominal model,
        blind to the in-hand error."""
        return self.place_target() - [self.target_size[0] / 2 - GRASP_DEPTH, 0.0, 0.0]

    def goal_reached(self) -> bool:
        pose = self.target_pose()
        c = self.shelf_center()
        if norm(pose.position[:2] - self.place_target()[:2]) > GOAL_RADIUS:
            return False
        bottom = pose.position[2] - self.target_size[2] / 2
        if not -0.005 < bottom - c[2] < GOAL_HEIGHT:
            return False
        if pose.rotation[2, 2] < np.cos(GOAL_TILT):
            return False
        tcp = self.controller.tcp_pose().position
        if norm(tcp - pose.position) < GOAL_RETRACTED:
            return False
        robot_contacts = self.world.contacts(self.world.robot)
        return not any(o == self.detector.target for _, o, _, _ in robot_contacts)

    def _observe(self) -> list[np.ndarray | float]:
        robot, target = self.robot_observation(), self.observed_target_position()
        if self.relative_observation:
            robot[0] = robot[0] - self.place_tcp()
            over = float(robot[2]) - self.target_size[1] / 2
            tol = self.opening_band
            robot[2] = math.copysign(max(abs(over) - tol, 0.0), over)
            target = target - self.place_target()
        out: list[np.ndarray | float] = [
            *robot,
            target,
            self.shelf_center(),
            self.shelf.interior[2],
            self.actions,
        ]
        return out


class ClutteredShelfTask(ShelfTask):
    """Cluttered shelf: the shelf task with clutter boxes on the shelf floor (paper: 38 %).

    Observation: the shelf task's, then each clutter object's position (3, m) and tilt (1, rad).
    """

    name = "cluttered-shelf"
    layout = "cluttered-shelf"
    # 3: the slip monitor on by default, as on the shelf (2: off). It keeps the world-frame
    # observation: the shelf's relative one did not help here (ten paired seeds, -1.0 points)
    version = 3
    Params = ClutteredShelfParams
    Scene = ClutteredShelfScene
    relative_observation = False
    opening_band = 0.0

    @property
    def obs_fields(self) -> tuple[ObsField, ...]:
        extra = []
        for k in range(self.scene_cfg.clutter_count):
            extra += [(f"clutter{k}_position", 3, "m, world frame"), (f"clutter{k}_tilt", 1, "rad")]
        return (*super().obs_fields, *extra)

    def _observe(self) -> list[np.ndarray | float]:
        from rc_bullet.detect import tilt

        out = super()._observe()
        for name in self.detector.clutter:
            pose = self.world.base_pose(name)
            out += [pose.position, tilt(pose)]
        return out
