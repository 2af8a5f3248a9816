"""The arm's kinematic and dynamic model: the only module that imports pinocchio.

The model is built from the robot's URDF and reduced to its arm joints (finger joints locked
open), so ``q`` always has one entry per arm joint in :attr:`RobotDescription.arm_joints` order.
Placements follow Pinocchio's ``oMf`` naming: ``o`` is the robot base frame, which is the world
frame of :class:`rc_bullet.sim.World`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from rc_bullet.assets import RobotDescription, assista
from rc_bullet.config import IKConfig
from rc_bullet.types import IKResult, Pose


class ModelError(ValueError):
    """The robot description does not match its URDF."""


class ArmModel:
    """Forward kinematics, Jacobians, gravity and IK of the arm.

    Args:
        robot: names of the arm joints, fingers and the TCP frame; defaults to the Assista.
    """

    def __init__(self, robot: RobotDescription | None = None) -> None:
        self.desc = robot or assista()
        path = Path(self.desc.urdf)
        if not path.is_file():
            raise ModelError(f"robot URDF not found: {path}")
        try:
            full = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as e:
            raise ModelError(f"Pinocchio could not parse {path}: {e}") from None
        names = list(full.names)
        for j in (*self.desc.arm_joints, *self.desc.finger_joints):
            if j not in names:
                raise ModelError(f"{path} has no joint {j!r}; joints: {names[1:]}")
        lock = [full.getJointId(j) for j in names[1:] if j not in self.desc.arm_joints]
        q_lock = pin.neutral(full)
        for j in self.desc.finger_joints:
            q_lock[full.joints[full.getJointId(j)].idx_q] = self.desc.gripper_open
        self.model = pin.buildReducedModel(full, lock, q_lock)
        if self.model.nq != self.model.nv or self.model.nq != len(self.desc.arm_joints):
            raise ModelError(
                f"reduced model has nq={self.model.nq}, nv={self.model.nv}; expected "
                f"{len(self.desc.arm_joints)} revolute arm joints (no continuous joints)"
            )
        if list(self.model.names)[1:] != list(self.desc.arm_joints):
            raise ModelError(
                f"arm joint order {list(self.model.names)[1:]} is not the "
                f"description's {list(self.desc.arm_joints)}"
            )
        if not self.model.existFrame(self.desc.tcp_frame):
            raise ModelError(f"{path} has no frame {self.desc.tcp_frame!r}")
        self.data = self.model.createData()
        self.tcp_id = self.model.getFrameId(self.desc.tcp_frame)
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self.nq = self.model.nq
        self._upper_indices = np.triu_indices(self.model.nv, 1)

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be {self.nq} finite joint angles (rad), got {q}")
        return q

    def frame_pose(self, q: np.ndarray, frame: str | None = None) -> Pose:
        """``oMf`` of ``frame`` (default the TCP) at configuration ``q``."""
        fid = self.tcp_id if frame is None else self.model.getFrameId(frame)
        if fid >= self.model.nframes:
            raise ModelError(f"no frame {frame!r}")
        pin.forwardKinematics(self.model, self.data, self._check_q(q))
        m = pin.updateFramePlacement(self.model, self.data, fid)  # that frame only
        return Pose.from_matrix(m.rotation, m.translation)

    def tcp_pose(self, q: np.ndarray) -> Pose:
        return self.frame_pose(q)

    def task_state(
        self, q: np.ndarray, goal_position: np.ndarray, goal_rotation: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One pass for control at ``q`` (unchecked, hot path): the TCP error towards the
        goal as world-frame ``p_goal - p`` (m) and ``log3(R_goal R^T)`` (rad), the 6 x n
        TCP Jacobian in LOCAL_WORLD_ALIGNED (linear rows first) and gravity torques (N m)."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)
        # the TCP's placement only (what updateFramePlacements gives it, to the bit); the
        # frame Jacobian is built from the joint placements, not from oMf
        oMf = pin.updateFramePlacement(m, d, self.tcp_id)
        jac = pin.getFrameJacobian(m, d, self.tcp_id, pin.LOCAL_WORLD_ALIGNED)
        g = pin.computeGeneralizedGravity(m, d, q)
        e_pos = goal_position - oMf.translation
        e_rot = pin.log3(goal_rotation @ oMf.rotation.T)
        return e_pos, e_rot, jac, g

    def cartesian_inertia(self, q: np.ndarray, jac: np.ndarray, eps: float = 1e-6) -> np.ndarray:
        """TCP operational-space inertia ``(J M^-1 J^T + eps I)^-1`` (kg, kg m^2), 6 x 6."""
        minv = pin.computeMinverse(self.model, self.data, q)  # the upper triangle only
        iu = self._upper_indices
        minv.T[iu] = minv[iu]  # mirrored exactly; np.triu costs ten times more
        return np.linalg.inv(jac @ minv @ jac.T + eps * np.eye(6))

    def mass_diagonal(self, q: np.ndarray) -> np.ndarray:
        """Diagonal of the joint-space inertia matrix M(q) (kg m^2)."""
        return np.diag(pin.crba(self.model, self.data, q)).copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """6 x n TCP Jacobian, LOCAL_WORLD_ALIGNED (world-aligned axes at the TCP)."""
        q = self._check_q(q)
        return pin.computeFrameJacobian(
            self.model, self.data, q, self.tcp_id, pin.LOCAL_WORLD_ALIGNED
        ).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Joint torques (N m) that hold the arm still against gravity at ``q``."""
        return pin.computeGeneralizedGravity(self.model, self.data, self._check_q(q)).copy()

    def within_limits(self, q: np.ndarray, margin: float = 0.0) -> bool:
        q = self._check_q(q)
        return bool(np.all(q >= self.lower + margin) and np.all(q <= self.upper - margin))

    def ik(
        self,
        target: Pose,
        q0: np.ndarray,
        cfg: IKConfig | None = None,
        rng: np.random.Generator | None = None,
    ) -> IKResult:
        """Damped least squares IK of the TCP to ``target`` (base frame), limits enforced.

        Iterates ``q <- clip(integrate(q, -step * J^T (J J^T + damping I)^-1 err))`` with
        ``err = log6(target^-1 * oMf)`` in the TCP's local frame, until position and rotation
        errors are within tolerance or ``max_iterations``. If that fails and ``rng`` is given,
        retries up to ``cfg.restarts`` times from random configurations inside the limits.
        Returns the best iterate and a success flag; it never raises for an unreachable pose.
        """
        cfg = cfg or IKConfig()
        if not np.all(np.isfinite(target.position)):
            raise ValueError(f"IK target must be finite, got {target}")
        goal = pin.SE3(target.rotation, target.position)
        best = self._clik(goal, self._check_q(q0), cfg)
        if rng is None:
            return best
        for _ in range(cfg.restarts):
            if best.success:
                break
            res = self._clik(goal, rng.uniform(self.lower, self.upper), cfg)
            if res.success or res.position_error + res.rotation_error < (
                best.position_error + best.rotation_error
            ):
                best = res
        return best

    def _clik(self, goal: pin.SE3, q: np.ndarray, cfg: IKConfig) -> IKResult:
        m, d = self.model, self.data
        q = np.clip(q, self.lower, self.upper)
        damp = cfg.damping * np.eye(6)
        pos_err = rot_err = np.inf
        for it in range(1, cfg.max_iterations + 1):
            pin.framesForwardKinematics(m, d, q)
            cur = d.oMf[self.tcp_id]
            pos_err = float(np.linalg.norm(cur.translation - goal.translation))
            rot_err = float(np.linalg.norm(pin.log3(goal.rotation.T @ cur.rotation)))
            if pos_err <= cfg.position_tolerance and rot_err <= cfg.rotation_tolerance:
                return IKResult(q, True, it - 1, pos_err, rot_err)
            delta = goal.actInv(cur)
            err = pin.log6(delta).vector
            # d err / dq = Jlog6(err) J_local(q)
            jac = pin.Jlog6(delta) @ pin.computeFrameJacobian(m, d, q, self.tcp_id, pin.LOCAL)
            # Levenberg-Marquardt damping grows with the error so far-off starts stay stable
            lam = damp + 1e-3 * float(err @ err) * np.eye(6)
            dq = -cfg.step * jac.T @ np.linalg.solve(jac @ jac.T + lam, err)
            q = np.clip(pin.integrate(m, q, dq), self.lower, self.upper)
        return IKResult(q, False, cfg.max_iterations, pos_err, rot_err)
