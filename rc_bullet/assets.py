"""Package data (URDFs) and the description of the robot that the rest of rc_bullet drives.

To bring another arm: write its URDF and a :class:`RobotDescription` naming its joints and
frames, and give it to the tasks as ``TaskConfig.robot`` (YAML ``robot:``); nothing else in
rc_bullet hard-codes the Assista.
"""

from __future__ import annotations

import importlib.resources
import math
from dataclasses import dataclass, field
from pathlib import Path


def urdf_path(name: str) -> Path:
    """Path of a URDF shipped in ``rc_bullet.urdf`` (the repository's top-level ``urdf/``)."""
    path = Path(str(importlib.resources.files("rc_bullet.urdf") / name))
    if not path.is_file():
        raise FileNotFoundError(f"no packaged URDF named {name!r} (looked at {path})")
    return path


@dataclass(frozen=True)
class RobotDescription:
    """Names (not indices) of everything rc_bullet needs to know about an arm + gripper.

    Plain data, so that it is also the YAML/JSON form of ``TaskConfig.robot``. ``urdf`` is a
    path (absolute, or relative to the working directory; kept as a string). ``home`` is the
    arm configuration (rad) a world starts in; ``gripper_open`` / ``gripper_closed`` the finger
    joint values (m, per finger) of an open and a closed hand. ``start_q`` maps a task's name
    to the arm configuration (rad) its episodes start from; a task not named starts from
    ``home`` (the Assista's start poses are the tasks' own, ``Task.start_q``). The arm joints
    must be revolute, in the URDF's chain order; the F/T joint a fixed joint at the wrist.
    ``gripper_links`` names the hand, then the finger links: the detector takes these and the
    TCP's link as all that hangs on the F/T sensor, and both fingers touching as a grasp.
    """

    urdf: str | Path
    arm_joints: tuple[str, ...]
    finger_joints: tuple[str, ...]
    tcp_frame: str
    ft_joint: str
    gripper_links: tuple[str, ...]
    home: tuple[float, ...]
    gripper_open: float
    gripper_closed: float = 0.0
    start_q: dict[str, tuple[float, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "urdf", str(self.urdf))
        n = len(self.arm_joints)
        poses = {"home": self.home, **{f"start_q[{k!r}]": v for k, v in self.start_q.items()}}
        for name, q in poses.items():
            if not (
                isinstance(q, (list, tuple))
                and len(q) == n
                and all(isinstance(v, (int, float)) and math.isfinite(v) for v in q)
            ):
                raise ValueError(
                    f"RobotDescription.{name} must be {n} finite angles (rad), got {q}"
                )
        object.__setattr__(
            self, "start_q", {k: tuple(map(float, v)) for k, v in self.start_q.items()}
        )


def assista() -> RobotDescription:
    """The Mitsubishi Electric Assista with its WSG-32-class gripper (``urdf/assista.urdf``)."""
    return RobotDescription(
        urdf=urdf_path("assista.urdf"),
        arm_joints=tuple(f"assista_joint{i}" for i in range(1, 7)),
        finger_joints=("wsg_finger_left_joint", "wsg_finger_right_joint"),
        tcp_frame="tcp",
        ft_joint="ft_sensor_joint",
        gripper_links=("wsg_body", "wsg_finger_left", "wsg_finger_right"),
        # the top-down reference pose of shared/reference/assista.md
        home=(0.01053, 0.04467, 1.43242, 0.00029, 1.69373, 0.01055),
        gripper_open=0.034,
    )
