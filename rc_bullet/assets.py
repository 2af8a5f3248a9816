"""Package data (URDFs) and the description of the robot that the rest of rc_bullet drives.

To bring another arm: write its URDF and a :class:`RobotDescription` naming its joints and
frames; nothing else in rc_bullet hard-codes the Assista.
"""

from __future__ import annotations

import importlib.resources
from dataclasses import dataclass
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

    ``home`` is the arm configuration (rad) a world starts in; ``gripper_open`` the finger
    joint value (m, per finger) of an open hand.
    """

    urdf: Path
    arm_joints: tuple[str, ...]
    finger_joints: tuple[str, ...]
    tcp_frame: str
    ft_joint: str
    gripper_links: tuple[str, ...]
    home: tuple[float, ...]
    gripper_open: float
    gripper_closed: float = 0.0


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
