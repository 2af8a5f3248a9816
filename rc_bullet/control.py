"""Cartesian impedance control of the TCP and force-limited gripper commands.

The law, evaluated from the measured state before every physics step with PyBullet's motors
off::

    e   = [p_goal - p ; log(R_goal R^T)]          (world frame, clipped)
    v   = J(q) dq                                  (LOCAL_WORLD_ALIGNED at the TCP)
    tau = J^T (K e - D(q) v) + g(q) + tau_limits   (clipped to the torque limit)
        (+ N^T m (w^2 (q_home - q) - 2 z w dq)  with more than 6 arm joints: below)

``D(q) = A Z S + S Z A`` with ``A = Lambda(q)^(1/2)``, ``S = K^(1/2)`` and ``Z`` the damping
ratio: each Cartesian mode is damped for its own inertia. A constant D cannot be: the arm is
~1000 times heavier in some directions than about the wrist axis, so a D that damps the arm
makes the wrist's explicit integration unstable, and one the wrist tolerates leaves the arm
ringing. D(q) is refreshed once per control step (the inertia changes slowly).

An arm with more joints than the TCP's six dimensions has a null space the law above leaves
free (a seven-joint arm's elbow swings about 1 rad in a pick-place episode). There, a joint
spring-damper towards the description's ``home`` (natural frequency ``null_frequency``, the
damping ratio, scaled by each joint's inertia ``m``) acts through ``N = I - J^+ J``, refreshed
with D(q), so it moves nothing the TCP feels. With six joints N is 0 and the term is skipped.

The goal is Python-side state: the controller registers itself with the world, so snapshots
carry its goal and gripper command.
"""

from __future__ import annotations

import math
from operator import sub
from typing import Any

import numpy as np

from rc_bullet.config import GripperConfig, ImpedanceConfig
from rc_bullet.robot import ArmModel
from rc_bullet.sim import SimError, World
from rc_bullet.types import Pose


class ArmController:
    """Drives the world's robot: a TCP impedance goal and a gripper opening.

    Args:
        world: the world whose robot to drive (its description must match ``model``'s).
        model: the arm model (Pinocchio).
        gains: impedance gains.
        gripper: gripper force and speed.
    """

    def __init__(
        self,
        world: World,
        model: ArmModel | None = None,
        gains: ImpedanceConfig | None = None,
        gripper: GripperConfig | None = None,
    ) -> None:
        self.world = world
        self.model = model or ArmModel(world.robot_desc)
        self.gains = gains or ImpedanceConfig()
        self.gripper_cfg = gripper or GripperConfig()
        desc = self.model.desc
        self._robot = world.robot
        self._arm = world.joint_indices(self._robot, desc.arm_joints)
        self._fingers = world.joint_indices(self._robot, desc.finger_joints)
        g = self.gains
        self._k = np.array([g.stiffness_position] * 3 + [g.stiffness_rotation] * 3)
        self._sqrt_k = np.sqrt(self._k)
        self._max_position_error = g.max_position_error
        self._damping = np.zeros((6, 6))
        self._m_diag = np.zeros(6)
        self._lower_soft = self.model.lower + g.limit_margin
        self._upper_soft = self.model.upper - g.limit_margin
        self._lower_list = self._lower_soft.tolist()
        self._upper_list = self._upper_soft.tolist()
        self._physics_step = 0
        n = len(self._arm)
        self._posture = np.array(desc.home) if n > 6 and g.null_frequency > 0 else None
        self._null = np.zeros((n, n))
        self.set_goal(self.tcp_pose())
        self.gripper_target = desc.gripper_open
        self.set_gripper(self.gripper_target)
        world.register("controller", self)

    # -- reading ------------------------------------------------------------------------------

    def q(self) -> np.ndarray:
        """Arm joint positions (rad)."""
        return self.world.joint_state(self._robot, self._arm).position

    def tcp_pose(self) -> Pose:
        """TCP pose in the world (base) frame, from Pinocchio FK of the simulated joints."""
        return self.model.tcp_pose(self.q())

    def gripper_opening(self) -> float:
        """Current opening of each finger (m); the jaw gap is twice this."""
        return float(np.mean(self.world.joint_state(self._robot, self._fingers).position))

    # -- commands -----------------------------------------------------------------------------

    def set_goal(self, pose: Pose) -> None:
        """Hold the TCP at ``pose`` (world frame) from the next physics step on."""
        if not isinstance(pose, Pose):
            raise TypeError(f"goal must be a Pose, got {type(pose).__name__}")
        self.goal = pose
        # the rotation matrix once per goal, not once per physics step
        self._goal_cache = (pose.position, pose.rotation)

    def set_gripper(self, opening: float) -> None:
        """Drive both fingers to ``opening`` (m each), force-limited (symmetric jaws)."""
        desc = self.model.desc
        lo, hi = sorted((desc.gripper_closed, desc.gripper_open))
        if not np.isfinite(opening) or not lo <= opening <= hi:
            raise SimError(f"gripper opening must be within [{lo}, {hi}] m, got {opening}")
        self.gripper_target = float(opening)
        c = self.gripper_cfg
        n = len(self._fingers)
        self.world.set_position_targets(
            self._robot,
            self._fingers,
            np.full(n, opening),
            np.full(n, c.force),
            c.max_speed,
            c.position_gain,
        )

    @property
    def position_stiffness(self) -> np.ndarray:
        """The position stiffness in use (N/m along world x, y, z)."""
        return self._k[:3].copy()

    def set_position_stiffness(self, stiffness: tuple[float, float, float] | None) -> None:
        """Use ``stiffness`` (N/m along world x, y, z) from the next control step on; ``None``
        restores the gains' ``stiffness_position``. The damping follows (it scales with the
        square root of the stiffness), and the error clip grows as the stiffness falls, so the
        force a far goal asks for keeps its bound (``stiffness_position`` times
        ``max_position_error``). Skills set it for one phase and restore it, so it is not
        snapshot state."""
        k = self.gains.stiffness_position
        new = np.full(3, k) if stiffness is None else np.asarray(stiffness, dtype=float)
        if new.shape != (3,) or not np.all(np.isfinite(new)) or np.any(new <= 0):
            raise SimError(f"position stiffness must be 3 finite values > 0 N/m, got {stiffness}")
        self._k = np.concatenate([new, self._k[3:]])
        self._sqrt_k = np.sqrt(self._k)
        self._max_position_error = self.gains.max_position_error * max(1.0, k / float(new.min()))

    def open_gripper(self) -> None:
        self.set_gripper(self.model.desc.gripper_open)

    def close_gripper(self) -> None:
        self.set_gripper(self.model.desc.gripper_closed)

    def _update_damping(self, q: np.ndarray, jac: np.ndarray) -> None:
        self._m_diag = self.model.mass_diagonal(q)
        if self._posture is not None:
            self._null = np.eye(len(q)) - np.linalg.pinv(jac) @ jac
        w, v = np.linalg.eigh(self.model.cartesian_inertia(q, jac))
        a = (v * np.sqrt(np.clip(w, 0.0, None))) @ v.T
        zs = self.gains.damping_ratio * self._sqrt_k
        self._damping = a * zs[None, :] + zs[:, None] * a

    def _law(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """The impedance torques (N m) at the measured ``q`` (rad), ``dq`` (rad/s); called
        before every physics step, so it keeps to few NumPy calls."""
        k = self._physics_step
        self._physics_step = k + 1
        e_pos, e_rot, jac, g = self.model.task_state(q, *self._goal_cache)
        if k == 0:
            self._update_damping(q, jac)
        self._clip(e_pos, e_rot)
        wrench = self._k * np.concatenate([e_pos, e_rot]) - self._damping @ (jac @ dq)
        return self._finish(jac.T @ wrench + g, q, dq)

    def _clip(self, e_pos: np.ndarray, e_rot: np.ndarray) -> None:
        """Scale the position (m) and rotation (rad) errors in place to their bounds."""
        n_pos, n_rot = math.sqrt(e_pos @ e_pos), math.sqrt(e_rot @ e_rot)
        if n_pos > self._max_position_error:
            e_pos *= self._max_position_error / n_pos
        if n_rot > self.gains.max_rotation_error:
            e_rot *= self.gains.max_rotation_error / n_rot

    def _finish(self, tau: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """``tau`` plus the joint-limit springs where needed, clipped to the torque limit."""
        gains = self.gains
        if self._posture is not None:
            w = gains.null_frequency
            pull = w * w * (self._posture - q) - 2.0 * gains.damping_ratio * w * dq
            tau = tau + self._null @ (self._m_diag * pull)  # N is symmetric
        qs = q.tolist()
        # a < b exactly when a - b < 0 (finite doubles); map() keeps the test in C
        if min(map(sub, qs, self._lower_list)) < 0.0 or min(map(sub, self._upper_list, qs)) < 0.0:
            # one-sided spring-dampers near the joint limits, shaped by each joint's inertia
            below = np.maximum(self._lower_soft - q, 0.0)
            above = np.maximum(q - self._upper_soft, 0.0)
            w = gains.limit_frequency
            zone = (below > 0) | (above > 0)
            tau += self._m_diag * (w * w * (below - above) - 2.0 * w * dq * zone)
        limit = gains.max_torque
        taus = tau.tolist()
        if max(taus) > limit or min(taus) < -limit:
            # np.clip's dispatch costs more than the two ufuncs it amounts to
            tau = np.minimum(np.maximum(tau, -limit), limit)
        return tau

    def torque(self) -> np.ndarray:
        """The impedance torques (N m) for the current simulated state, as the first physics
        step of a control step applies them (the damping refreshed there)."""
        js = self.world.joint_state(self._robot, self._arm)
        self._physics_step = 0
        return self._law(js.position, js.velocity)

    def step(self, control_steps: int = 1) -> None:
        """Advance ``control_steps`` control steps (each ``SimConfig.substeps`` physics steps)."""
        n = self.world.cfg.substeps
        for _ in range(control_steps):
            self._physics_step = 0
            self.world.step_torque_law(self._robot, self._arm, n, self._law)

    # -- snapshot state -----------------------------------------------------------------------

    def get_state(self) -> dict[str, Any]:
        return {"goal": self.goal.to_list(), "gripper_target": self.gripper_target}

    def set_state(self, state: dict[str, Any]) -> None:
        self.set_goal(Pose.from_list(state["goal"]))
        self.gripper_target = float(state["gripper_target"])
