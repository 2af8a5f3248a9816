"""Small records shared by every module, and the one place quaternion conventions live.

Conventions used throughout rc_bullet:

- Positions in metres, angles in radians, forces in newtons, torques in newton-metres.
- Quaternions are ``(x, y, z, w)`` (PyBullet's order). Pinocchio's ``SE3`` is converted
  through rotation matrices, never through its own quaternion order.
- A :class:`Pose` is the placement of a frame in its parent (usually the world): ``p_parent =
  R @ p_child + position``. ``a @ b`` composes placements the way ``oMa * aMb`` does in Pinocchio.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from rc_bullet.vocab import FailureType, SkillStatus, TransitionKind


def _vec(x: Any, n: int, name: str) -> np.ndarray:
    a = np.array(x, dtype=float).reshape(-1)  # a copy: never aliases its source
    if a.shape != (n,):
        raise ValueError(f"{name} must have {n} entries, got shape {np.shape(x)}")
    values = a.tolist()
    if not all(map(math.isfinite, values)):  # np.isfinite(a).all() costs three times more
        raise ValueError(f"{name} must be finite, got {values}")
    return a


def norm(v: np.ndarray) -> float:
    """Euclidean norm of a 1-D float64 array: ``np.linalg.norm(v)`` to the bit (it computes
    ``sqrt(v.dot(v))`` of the contiguous array too), without its Python-level dispatch."""
    if not v.flags.c_contiguous:
        v = v.ravel()  # a copy, as np.linalg.norm makes: the same summation
    return math.sqrt(v.dot(v))


# The conversions below run several times per control step, so they work on Python floats
# (the same IEEE double arithmetic as NumPy scalars, in the same order, without the overhead).


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(x, y, z, w)``."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = (q / norm(q)).tolist()
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(x, y, z, w)`` with ``w >= 0`` of a rotation matrix (Shepperd's method)."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = np.asarray(r, dtype=float).tolist()
    t = r00 + r11 + r22
    if t > 0:
        s = 2.0 * math.sqrt(1.0 + t)
        q = [(r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s, 0.25 * s]
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        q = [0.25 * s, (r01 + r10) / s, (r02 + r20) / s, (r21 - r12) / s]
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        q = [(r01 + r10) / s, 0.25 * s, (r12 + r21) / s, (r02 - r20) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        q = [(r02 + r20) / s, (r12 + r21) / s, 0.25 * s, (r10 - r01) / s]
    a = np.array(q)
    a /= norm(a)
    return -a if a[3] < 0 else a


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    cr, sr, cp, sp, cy, sy = (
        np.cos(roll),
        np.sin(roll),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(yaw),
        np.sin(yaw),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rotation_angle(r_a: np.ndarray, r_b: np.ndarray) -> float:
    """Angle (rad) of the rotation taking frame ``a`` to frame ``b``."""
    cos = (np.trace(np.asarray(r_a).T @ np.asarray(r_b)) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


def slerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    """Unit quaternion (xyzw) a fraction ``s`` along the shorter arc from ``q0`` to ``q1``."""
    q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    d = float(q0 @ q1)
    if d < 0.0:
        q1, d = -q1, -d
    if d > 0.9995:  # nearly equal: linear interpolation is exact enough and stable
        q = q0 + s * (q1 - q0)
    else:
        theta = math.acos(d)
        q = (math.sin((1 - s) * theta) * q0 + math.sin(s * theta) * q1) / math.sin(theta)
    return q / norm(q)


@dataclass(frozen=True, eq=False)
class Pose:
    """A rigid placement: ``position`` (m, 3) and unit ``quat`` ``(x, y, z, w)``.

    ``==`` is exact equality of both arrays (no tolerance).
    """

    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    quat: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))

    def __post_init__(self) -> None:
        q = _vec(self.quat, 4, "Pose.quat")
        n = norm(q)
        if not 0.9 < n < 1.1:
            raise ValueError(f"Pose.quat must be a unit quaternion (x, y, z, w), got norm {n:.3f}")
        object.__setattr__(self, "position", _vec(self.position, 3, "Pose.position"))
        # renormalise only what is off: dividing a unit quaternion by its norm (1 +- 1 ulp)
        # flips last bits, and a JSON round trip of a Pose must be exact
        q = q if abs(n - 1.0) < 1e-12 else q / n
        q.flags.writeable = False  # the cached rotation below must not go stale
        object.__setattr__(self, "quat", q)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Pose):
            return NotImplemented
        return bool(
            np.array_equal(self.position, other.position) and np.array_equal(self.quat, other.quat)
        )

    __hash__ = None  # type: ignore[assignment]  # mutable arrays inside

    @classmethod
    def from_matrix(cls, rotation: np.ndarray, position: np.ndarray) -> Pose:
        return cls(position=np.asarray(position, dtype=float), quat=matrix_to_quat(rotation))

    @classmethod
    def from_xyz_rpy(cls, xyz: tuple[float, float, float], rpy=(0.0, 0.0, 0.0)) -> Pose:
        return cls.from_matrix(rpy_to_matrix(*rpy), np.asarray(xyz, dtype=float))

    @property
    def rotation(self) -> np.ndarray:
        """The 3 x 3 rotation matrix, computed on first use and kept (read-only)."""
        r = self.__dict__.get("_rotation")
        if r is None:
            r = quat_to_matrix(self.quat)
            r.flags.writeable = False
            object.__setattr__(self, "_rotation", r)
        return r

    def homogeneous(self) -> np.ndarray:
        t = np.eye(4)
        t[:3, :3] = self.rotation
        t[:3, 3] = self.position
        return t

    def __matmul__(self, other: Pose) -> Pose:
        r = self.rotation
        return Pose.from_matrix(r @ other.rotation, self.position + r @ other.position)

    def inverse(self) -> Pose:
        rt = self.rotation.T
        return Pose.from_matrix(rt, -rt @ self.position)

    def to_list(self) -> list[float]:
        """``[x, y, z, qx, qy, qz, qw]``: the JSON form."""
        return [float(v) for v in (*self.position, *self.quat)]

    @classmethod
    def from_list(cls, values: list[float]) -> Pose:
        v = _vec(values, 7, "pose [x, y, z, qx, qy, qz, qw]")
        return cls(position=v[:3], quat=v[3:])


class IKResult(NamedTuple):
    """Outcome of :meth:`rc_bullet.robot.ArmModel.ik`.

    ``q`` (rad, 6) is the last iterate, inside the joint limits; ``success`` is true only if the
    position error (m) and rotation error (rad) are both within the requested tolerance.
    """

    q: np.ndarray
    success: bool
    iterations: int
    position_error: float
    rotation_error: float


class Wrench(NamedTuple):
    """A force (N, 3) and torque (N m, 3), expressed in the frame named by the producer."""

    force: np.ndarray
    torque: np.ndarray


class JointState(NamedTuple):
    """Positions (rad or m), velocities (rad/s or m/s) and applied efforts of a set of joints."""

    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class FailureEvent(NamedTuple):
    """What the failure detector saw when it stopped the robot.

    ``type`` is one of :data:`rc_bullet.vocab.FAILURE_TYPES`; ``skill`` names the skill that
    was running ("" outside a skill, e.g. during a recovery primitive); ``control_step`` counts
    control steps since the episode began; ``detail`` is a human-readable measurement;
    ``contacts`` names the scene bodies the robot touched when it fired (sorted).
    """

    type: FailureType
    skill: str
    control_step: int
    detail: str
    contacts: tuple[str, ...] = ()


class SkillOutcome(NamedTuple):
    """How one run of a nominal skill ended.

    ``status``: "done" (all its phases ran), "goal" (the task goal held early), "failed"
    (the detector fired) or "budget" (its step budget ran out). ``steps``: control steps used.
    """

    skill: str
    status: SkillStatus
    steps: int


class PlanResult(NamedTuple):
    """A nominal plan (suffix) run to its end: task success, the failure if any, per-skill
    outcomes and the control steps simulated."""

    success: bool
    failure: FailureEvent | None
    outcomes: tuple[SkillOutcome, ...]
    steps: int


class Transition(NamedTuple):
    """One recovery action: its reward, how the episode stands after it, its cost.

    ``kind``: "primitive", "gripper", "option" (simulated) or "lazy" (an option whose success
    a confident classifier asserted, not simulated). ``success``: the task goal holds (for
    "lazy", the classifier's claim). ``sim_steps``: control steps simulated by this action.
    """

    reward: float
    terminated: bool
    truncated: bool
    kind: TransitionKind
    success: bool
    sim_steps: int
    failure: FailureEvent | None


class RecoveryResult(NamedTuple):
    """A recovery episode run to its end: task success, control steps simulated, the
    actions taken (indices into the MDP's action space), and the failure type if it ended
    on one ("" otherwise)."""

    success: bool
    sim_steps: int
    actions: tuple[int, ...]
    failure: str


@dataclass(frozen=True)
class Camera:
    """A pinhole camera looking at ``target`` (m) from ``distance`` (m), yaw/pitch in degrees."""

    target: tuple[float, float, float] = (0.45, 0.05, 0.2)
    distance: float = 1.6
    yaw: float = -40.0
    pitch: float = -25.0
    fov: float = 50.0
    width: int = 480
    height: int = 360
