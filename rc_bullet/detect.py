"""The failure detector: watches every control step and stops the robot at a failure.

It reads only what a real cell could sense or estimate: the wrist F/T sensor, the finger
opening, finger contacts and object poses. A failure is reported once, as a
:class:`~rc_bullet.types.FailureEvent`, and the robot is stopped by holding the TCP where it is.

Failure types:

- ``collision``: external wrist force above the threshold.
- ``collision-slip``: a collision while the held object has turned in the hand.
- ``slip``: the held object has turned in the hand, without a collision (only with
  ``DetectorConfig.slip_alone``: on for the shelf tasks, off for the others).
- ``missed``: the gripper closed on nothing.
- ``dropped``: a held object left the hand.
- ``toppled``: the (unheld) target object tipped over.
- ``clutter-toppled``: a clutter object tilted past the threshold.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rc_bullet.config import DetectorConfig
from rc_bullet.control import ArmController
from rc_bullet.sim import World
from rc_bullet.types import FailureEvent, Pose, norm, rotation_angle
from rc_bullet.vocab import FailureType


def tilt(pose: Pose) -> float:
    """Angle (rad) between a body's z axis and the world's +z."""
    return math.acos(max(-1.0, min(1.0, float(pose.rotation[2, 2]))))


class FailureDetector:
    """Failure predicates over one world, its controller and the task's objects.

    Args:
        world: the world to watch.
        controller: the arm controller (for the TCP pose and the gripper command).
        target: name of the object the task moves.
        clutter: names of objects that must stay upright.
        force_threshold: external wrist force (N) that counts as a collision.
        cfg: the other thresholds.
    """

    def __init__(
        self,
        world: World,
        controller: ArmController,
        target: str,
        clutter: tuple[str, ...],
        force_threshold: float,
        cfg: DetectorConfig,
    ) -> None:
        self.world, self.ctl, self.cfg = world, controller, cfg
        self.target, self.clutter = target, clutter
        self.force_threshold = force_threshold
        desc = world.robot_desc
        self._ft_joint = desc.ft_joint
        self._fingers = tuple(desc.gripper_links[1:])
        # everything distal to the F/T sensor hangs on it: its weight is not an external force
        distal = (*desc.gripper_links, desc.tcp_frame)
        self._gripper_weight = -sum(world.mass(world.robot, lk) for lk in distal) * np.asarray(
            world.cfg.gravity
        )
        self.held = False
        self._grasp: Pose | None = None  # the target in the TCP frame when it was grasped
        self._suppressed: set[str] = set()  # lasting conditions that held when (re)armed

    # -- measurements -------------------------------------------------------------------------

    def wrist_force(self) -> np.ndarray:
        """External force (N, world frame) at the wrist: F/T reading less the gripper weight."""
        w = self.world.joint_wrench(self.world.robot, self._ft_joint, world_frame=True)
        return w.force - self._gripper_weight

    def fingers_touch(self, body: str) -> bool:
        """Both fingers are in contact with ``body``."""
        touching = {
            lk for lk, other, _, _ in self.world.contacts(self.world.robot) if other == body
        }
        return all(f in touching for f in self._fingers)

    def in_hand(self) -> Pose:
        """The target's pose in the TCP frame."""
        return self.ctl.tcp_pose().inverse() @ self.world.base_pose(self.target)

    def slip(self) -> float:
        """How far the held target has turned in the hand since the grasp (rad); -1 when
        nothing is held (the authors' "slip" observation)."""
        if not self.held or self._grasp is None:
            return -1.0
        return self._turned(self.in_hand())

    def _turned(self, in_hand: Pose) -> float:
        """How far (rad) ``in_hand``, the target's pose in the TCP frame now, has turned from
        where it sat at the grasp (only while something is held)."""
        assert self._grasp is not None
        return rotation_angle(in_hand.rotation, self._grasp.rotation)

    def _lasting(self) -> set[str]:
        """Lasting failure conditions that hold now (a collision is an event, not one)."""
        out = set()
        cfg = self.cfg
        if self._closing() and self.ctl.gripper_opening() < cfg.missed_opening:
            out.add("missed")
        if not self.held and tilt(self.world.base_pose(self.target)) > cfg.fall_angle:
            out.add("toppled")
        out.update(n for n in self.clutter if tilt(self.world.base_pose(n)) > cfg.topple_angle)
        return out

    def _closing(self) -> bool:
        return self.ctl.gripper_target < self.world.robot_desc.gripper_open

    def rearm(self) -> None:
        """Start watching from the current state, e.g. a recorded failure a recovery starts
        from: the grasp is re-read, and lasting conditions that already hold (a closed empty
        gripper, a toppled object) are not reported again until they have cleared."""
        self.held = self._closing() and self.fingers_touch(self.target)
        self._grasp = self.in_hand() if self.held else None
        self._suppressed = self._lasting()

    # -- the check ------------------------------------------------------------------------------

    def check(self, skill: str, step: int) -> FailureEvent | None:
        """Evaluate every failure predicate on the current state; ``None`` when all is well."""
        cfg = self.cfg
        closing = self._closing()
        if self._suppressed:
            self._suppressed &= self._lasting()
        quiet = self._suppressed
        if closing and not self.held and self.fingers_touch(self.target):
            self.held, self._grasp = True, self.in_hand()
        elif not closing:
            self.held, self._grasp = False, None

        def event(kind: FailureType, detail: str) -> FailureEvent:
            return FailureEvent(kind, skill, step, detail)

        force = norm(self.wrist_force())
        if force > self.force_threshold:
            if self.held and self._grasp is not None:
                turned = self._turned(self.in_hand())
                if turned > cfg.slip_angle:
                    return event(
                        "collision-slip",
                        f"wrist force {force:.1f} N, object turned {math.degrees(turned):.1f} deg",
                    )
            return event("collision", f"wrist force {force:.1f} N > {self.force_threshold:.0f} N")
        if self.held and self._grasp is not None:
            in_hand = self.in_hand()
            moved = norm(in_hand.position - self._grasp.position)
            if moved > cfg.drop_distance:
                return event("dropped", f"object {moved * 100:.1f} cm from its place in the hand")
            if cfg.slip_alone:
                turned = self._turned(in_hand)
                if turned > cfg.slip_angle:
                    return event(
                        "slip", f"object turned {math.degrees(turned):.1f} deg, {force:.1f} N"
                    )
        if closing and "missed" not in quiet and self.ctl.gripper_opening() < cfg.missed_opening:
            return event("missed", f"gripper closed to {self.ctl.gripper_opening() * 1000:.1f} mm")
        if not self.held:
            t = tilt(self.world.base_pose(self.target))
            if t > cfg.fall_angle and "toppled" not in quiet:
                return event("toppled", f"{self.target} tilted {math.degrees(t):.0f} deg")
        for name in self.clutter:
            t = tilt(self.world.base_pose(name))
            if t > cfg.topple_angle and name not in quiet:
                return event("clutter-toppled", f"{name} tilted {math.degrees(t):.0f} deg")
        return None

    # -- snapshot state -----------------------------------------------------------------------

    def get_state(self) -> dict[str, Any]:
        return {
            "held": self.held,
            "grasp": None if self._grasp is None else self._grasp.to_list(),
            "suppressed": sorted(self._suppressed),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        self.held = bool(state["held"])
        g = state["grasp"]
        self._grasp = None if g is None else Pose.from_list(g)
        self._suppressed = set(state["suppressed"])


__all__ = ["FailureDetector", "tilt"]
