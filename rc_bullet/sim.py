"""The PyBullet world: the only module that imports pybullet.

A :class:`World` owns one ``BulletClient`` in DIRECT mode holding the robot and one
:class:`~rc_bullet.scene.SceneSpec`. Bodies, links and joints are addressed by name. Time
advances in fixed physics steps (``SimConfig.time_step``); a control step is
``SimConfig.substeps`` of them.

Commands are Python-side state: joint torques (re-applied before every physics step, since
PyBullet clears them after each one) and position-motor targets (which PyBullet keeps but does
not put in its saved states). Snapshots therefore hold the physics state *and* the commands,
the step counter and the state of every registered component (the controller's goal, ...), so a
restore reproduces the future bit for bit. On disk a snapshot is the scene spec, a ``.bullet``
file and JSON, with checksums (:mod:`rc_bullet.snapshot`); it restores in a fresh process.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import tempfile
import weakref
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from rc_bullet.assets import RobotDescription, assista
from rc_bullet.config import SimConfig
from rc_bullet.scene import SceneSpec, body_pose, is_static
from rc_bullet.snapshot import (
    DiskSnapshot,
    Snapshot,
    SnapshotError,
    Stateful,
    load_snapshot,
    scene_key,
    write_snapshot,
)
from rc_bullet.types import Camera, JointState, Pose, Wrench, quat_to_matrix
from rc_bullet.urdfgen import write_urdfs


@contextlib.contextmanager
def _native_stdout_silenced(fds: tuple[int, ...] = (1,)):
    """Point file descriptors ``fds`` (stdout) at /dev/null: PyBullet's C code prints
    banners ('argv[0]=', its build time) straight to them, which would corrupt a ``--json``
    line on stdout and clutter every command's stderr."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = {}
    try:
        for fd in fds:
            saved[fd] = os.dup(fd)
    except OSError:  # no usable descriptor: nothing to protect
        for dup in saved.values():
            os.close(dup)
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(devnull, fd)
        yield
    finally:
        for fd, dup in saved.items():
            os.dup2(dup, fd)
            os.close(dup)
        os.close(devnull)


with _native_stdout_silenced((1, 2)):  # the build-time banner goes to stderr
    import pybullet
    from pybullet_utils import bullet_client


class SimError(RuntimeError):
    """The simulator was asked for something impossible; the message names the problem."""


class World:
    """The robot plus one scene in its own PyBullet client.

    Args:
        scene: the scene to build (table, fixtures, objects).
        cfg: physics settings.
        robot: which robot to load and how its joints are named.
    """

    def __init__(
        self,
        scene: SceneSpec,
        cfg: SimConfig | None = None,
        robot: RobotDescription | None = None,
    ) -> None:
        self.scene = scene
        self.cfg = cfg or SimConfig()
        self.robot_desc = robot or assista()
        self.key = scene_key(scene, self.robot_desc, self.cfg)
        with _native_stdout_silenced():
            self._client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self._closed = False
        self._tmp = tempfile.TemporaryDirectory(prefix="rc_bullet_scene_")
        self._bodies: dict[str, int] = {}
        self._joints: dict[str, dict[str, int]] = {}
        self._links: dict[str, dict[str, int]] = {}
        self._torques: dict[str, tuple[list[int], list[float]]] = {}
        self._motors: dict[str, dict[int, tuple[float, float, float, float]]] = {}
        self._components: dict[str, Stateful] = {}
        self._base_inertial: dict[str, tuple[Pose, Pose]] = {}
        self.sim_steps = 0
        try:
            self._build()
        except BaseException:
            self.close()
            raise

    # -- construction -------------------------------------------------------------------------

    def _build(self) -> None:
        c = self._client
        c.resetSimulation()
        c.setGravity(*self.cfg.gravity)
        c.setPhysicsEngineParameter(
            fixedTimeStep=self.cfg.time_step,
            numSubSteps=0,
            numSolverIterations=self.cfg.solver_iterations,
            deterministicOverlappingPairs=1,
        )
        desc = self.robot_desc
        if not Path(desc.urdf).is_file():
            raise SimError(f"robot URDF not found: {desc.urdf}")
        rid = self._load(Path(desc.urdf), "robot", fixed=True)
        robot_name = self._register(rid)
        self.robot = robot_name
        for name in (*desc.arm_joints, *desc.finger_joints, desc.ft_joint):
            self.joint(robot_name, name)  # fail early on a description that does not match
        arm = [self.joint(robot_name, j) for j in desc.arm_joints]
        fingers = [self.joint(robot_name, j) for j in desc.finger_joints]
        for j in range(c.getNumJoints(rid)):
            c.changeDynamics(rid, j, linearDamping=0.0, angularDamping=0.0)
        # torque control: PyBullet's default velocity motors must be switched off
        c.setJointMotorControlArray(rid, arm, pybullet.VELOCITY_CONTROL, forces=[0.0] * len(arm))
        c.enableJointForceTorqueSensor(rid, self.joint(robot_name, desc.ft_joint), True)
        for link in desc.gripper_links:
            c.changeDynamics(
                rid,
                self.link(robot_name, link),
                lateralFriction=self.cfg.finger_friction,
                spinningFriction=self.cfg.finger_spinning_friction,
            )
        for j, q in zip(arm, desc.home, strict=True):
            c.resetJointState(rid, j, q)
        for j in fingers:
            c.resetJointState(rid, j, desc.gripper_open)
        if len(fingers) == 2:
            # keeps the jaws centred: two force-saturated position motors alone let the pair
            # drift sideways together under load, which reads as in-hand slip
            gear = c.createConstraint(
                rid,
                fingers[0],
                rid,
                fingers[1],
                pybullet.JOINT_GEAR,
                [0, 1, 0],
                [0, 0, 0],
                [0, 0, 0],
            )
            c.changeConstraint(gear, gearRatio=-1, erp=0.2, maxForce=200)

        paths = write_urdfs(self.scene, self._tmp.name)
        for name in self.scene.body_names():
            static = is_static(self.scene, name)
            bid = self._load(paths[name], name, fixed=static)
            got = self._register(bid)
            if got != name:
                raise SimError(f"URDF {paths[name]} names its robot {got!r}, expected {name!r}")
            self.reset_base_pose(name, body_pose(self.scene, name))
            mu = self.cfg.table_friction if static else self.cfg.object_friction
            c.changeDynamics(bid, -1, lateralFriction=mu)
            if not static:
                c.changeDynamics(
                    bid,
                    -1,
                    activationState=pybullet.ACTIVATION_STATE_DISABLE_SLEEPING,
                    linearDamping=0.0,
                    angularDamping=0.0,
                )

    def _load(self, path: Path, what: str, fixed: bool) -> int:
        try:
            return self._client.loadURDF(
                str(path),
                useFixedBase=fixed,
                flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
            )
        except pybullet.error as e:
            raise SimError(f"PyBullet could not load the {what} URDF {path}: {e}") from None

    def _register(self, bid: int) -> str:
        c = self._client
        name = c.getBodyInfo(bid)[1].decode()
        if name in self._bodies:
            raise SimError(f"two bodies are named {name!r}")
        self._bodies[name] = bid
        self._joints[name] = {}
        self._links[name] = {c.getBodyInfo(bid)[0].decode(): -1}
        for j in range(c.getNumJoints(bid)):
            info = c.getJointInfo(bid, j)
            self._joints[name][info[1].decode()] = j
            self._links[name][info[12].decode()] = j
        self._motors[name] = {}
        inertial = Pose(*(np.array(v) for v in c.getDynamicsInfo(bid, -1)[3:5]))
        self._base_inertial[name] = (inertial, inertial.inverse())  # the inverse: hot path
        return name

    def close(self) -> None:
        """Disconnect and delete the scene files; the world is unusable afterwards."""
        if not self._closed:
            self._closed = True
            with contextlib.suppress(pybullet.error):
                self._client.disconnect()
            self._tmp.cleanup()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        if not getattr(self, "_closed", True):
            self.close()

    @property
    def client(self) -> bullet_client.BulletClient:
        """The raw PyBullet client: an escape hatch (benchmarks, experiments). Calls made
        through it bypass the Python-side state that snapshots keep."""
        return self._client

    # -- names ----------------------------------------------------------------------------------

    @property
    def body_names(self) -> list[str]:
        return list(self._bodies)

    def body(self, name: str) -> int:
        """PyBullet id of body ``name``."""
        try:
            return self._bodies[name]
        except KeyError:
            raise LookupError(f"no body named {name!r}; bodies: {self.body_names}") from None

    def joint(self, body: str, name: str) -> int:
        """Index of joint ``name`` of ``body``."""
        joints = self._joints.get(body)
        if joints is None:  # a body without joints, or an unknown one (named with the known)
            self.body(body)
            joints = {}
        try:
            return joints[name]
        except KeyError:
            raise LookupError(
                f"body {body!r} has no joint {name!r}; joints: {list(joints)}"
            ) from None

    def link(self, body: str, name: str) -> int:
        """Index of link ``name`` of ``body`` (-1 for the base link)."""
        links = self._links.get(body)
        if links is None:
            self.body(body)
            links = {}
        try:
            return links[name]
        except KeyError:
            raise LookupError(f"body {body!r} has no link {name!r}; links: {list(links)}") from None

    def joint_indices(self, body: str, names: tuple[str, ...] | list[str]) -> list[int]:
        return [self.joint(body, n) for n in names]

    # -- reading state -----------------------------------------------------------------------

    def joint_state(self, body: str, joints: list[int]) -> JointState:
        """Positions, velocities and last applied efforts of joint indices ``joints``."""
        states = self._client.getJointStates(self.body(body), joints)
        return JointState(
            np.array([s[0] for s in states]),
            np.array([s[1] for s in states]),
            np.array([s[3] for s in states]),
        )

    def base_pose(self, body: str) -> Pose:
        """World pose of the base frame of ``body`` (its URDF root link frame)."""
        pos, quat = self._client.getBasePositionAndOrientation(self.body(body))
        # PyBullet reports the base's inertial (COM) frame; shift back to the URDF link frame
        return Pose(np.array(pos), np.array(quat)) @ self._base_inertial[body][1]

    def base_velocity(self, body: str) -> tuple[np.ndarray, np.ndarray]:
        """Linear (m/s) and angular (rad/s) velocity of the base of ``body``, world frame."""
        lin, ang = self._client.getBaseVelocity(self.body(body))
        return np.array(lin), np.array(ang)

    def link_pose(self, body: str, link: str) -> Pose:
        """World pose of the URDF frame of ``link`` of ``body``."""
        idx = self.link(body, link)
        if idx == -1:
            return self.base_pose(body)
        s = self._client.getLinkState(self.body(body), idx, computeForwardKinematics=True)
        return Pose(np.array(s[4]), np.array(s[5]))

    def mass(self, body: str, link: str | None = None) -> float:
        """Mass (kg) of ``body``'s ``link`` (its base link when ``None``)."""
        idx = -1 if link is None else self.link(body, link)
        return float(self._client.getDynamicsInfo(self.body(body), idx)[0])

    def contact_force(self, body: str, other: str | None = None, link: str | None = None) -> float:
        """Sum of contact normal forces (N) on ``body`` (or its ``link``), optionally only
        against ``other``, from the last physics step."""
        kwargs: dict[str, int] = {"bodyA": self.body(body)}
        if other is not None:
            kwargs["bodyB"] = self.body(other)
        if link is not None:
            kwargs["linkIndexA"] = self.link(body, link)
        return float(sum(p[9] for p in self._client.getContactPoints(**kwargs)))

    def contacts(self, body: str) -> list[tuple[str, str, str, float]]:
        """(link of ``body``, other body, its link, normal force N) of every contact point."""
        names = {v: k for k, v in self._bodies.items()}
        pts = self._client.getContactPoints(bodyA=self.body(body))
        link = self._link_name
        return [(link(body, p[3]), names[p[2]], link(names[p[2]], p[4]), float(p[9])) for p in pts]

    def _link_name(self, body: str, idx: int) -> str:
        return next(k for k, v in self._links[body].items() if v == idx)

    def joint_wrench(self, body: str, joint: str, world_frame: bool = False) -> Wrench:
        """Reaction wrench of a joint with its force/torque sensor enabled (N, N m).

        For the robot's F/T joint this is the wrist wrench: the gripper's weight and inertia
        plus whatever the gripper touches, in the joint frame (the child link's frame at the
        joint), or rotated into the world frame with ``world_frame``.
        """
        bid, j = self.body(body), self.joint(body, joint)
        r = self._client.getJointState(bid, j)[2]
        force, torque = np.array(r[:3]), np.array(r[3:])
        if world_frame:
            quat = self._client.getLinkState(bid, j, computeForwardKinematics=True)[5]
            rot = quat_to_matrix(np.array(quat))
            force, torque = rot @ force, rot @ torque
        return Wrench(force, torque)

    # -- commands -----------------------------------------------------------------------------

    def set_torques(self, body: str, joints: list[int], torques: np.ndarray) -> None:
        """Hold joint torques (N m) for every following physics step, until changed."""
        tau = np.asarray(torques, dtype=float)
        if tau.shape != (len(joints),) or not np.all(np.isfinite(tau)):
            raise SimError(f"torques must be {len(joints)} finite numbers, got {tau}")
        self._torques[body] = (list(joints), tau.tolist())

    def set_position_targets(
        self,
        body: str,
        joints: list[int],
        targets: np.ndarray,
        forces: np.ndarray,
        max_velocity: float,
        position_gain: float,
    ) -> None:
        """Drive joints to position targets with PyBullet's position motors (force-limited)."""
        targets = np.asarray(targets, dtype=float)
        forces = np.asarray(forces, dtype=float)
        if not (np.all(np.isfinite(targets)) and np.all(np.isfinite(forces))):
            raise SimError(f"position targets must be finite, got {targets}, forces {forces}")
        for j, q, f in zip(joints, targets.tolist(), forces.tolist(), strict=True):
            cmd = (q, f, float(max_velocity), float(position_gain))
            self._motors[body][j] = cmd
            self._apply_motor(body, j, cmd)

    def _apply_motor(self, body: str, j: int, cmd: tuple[float, float, float, float]) -> None:
        q, f, vmax, kp = cmd
        self._client.setJointMotorControl2(
            self.body(body),
            j,
            pybullet.POSITION_CONTROL,
            targetPosition=q,
            force=f,
            maxVelocity=vmax,
            positionGain=kp,
        )

    def reset_joints(self, body: str, joints: list[int], q: np.ndarray) -> None:
        """Teleport joints to positions ``q`` at rest (scene setup only; not physical)."""
        for j, v in zip(joints, np.asarray(q, dtype=float).tolist(), strict=True):
            self._client.resetJointState(self.body(body), j, v, 0.0)

    def reset_base_pose(self, body: str, pose: Pose) -> None:
        """Teleport the base of ``body`` to ``pose`` at rest (scene setup only)."""
        bid = self.body(body)
        com = pose @ self._base_inertial[body][0]
        self._client.resetBasePositionAndOrientation(bid, com.position.tolist(), com.quat.tolist())
        self._client.resetBaseVelocity(bid, [0, 0, 0], [0, 0, 0])

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps, applying the held torques before each."""
        c = self._client
        for _ in range(n):
            for body, (joints, tau) in self._torques.items():
                c.setJointMotorControlArray(
                    self._bodies[body], joints, pybullet.TORQUE_CONTROL, forces=tau
                )
            c.stepSimulation()
        self.sim_steps += n

    def step_torque_law(
        self,
        body: str,
        joints: list[int],
        n: int,
        law: Callable[[np.ndarray, np.ndarray], np.ndarray],
    ) -> None:
        """Advance ``n`` physics steps under a joint-torque feedback law.

        Before each step, read the positions (rad) and velocities (rad/s) of ``joints`` and
        apply ``law(q, dq)`` (N m) for that step; the last torques stay held afterwards, as
        after :meth:`set_torques`. This is the controller's hot loop, so it calls PyBullet's
        functions directly rather than through the client wrapper.
        """
        if n < 1:
            return
        bid, cid = self.body(body), self._client._client
        joints = list(joints)
        others = [(self._bodies[b], j, t) for b, (j, t) in self._torques.items() if b != body]
        get, command = pybullet.getJointStates, pybullet.setJointMotorControlArray
        step, mode = pybullet.stepSimulation, pybullet.TORQUE_CONTROL
        tau: list[float] = []
        for _ in range(n):
            states = get(bid, joints, physicsClientId=cid)
            tau = law(np.array([s[0] for s in states]), np.array([s[1] for s in states])).tolist()
            if len(tau) != len(joints) or not math.isfinite(sum(tau)):
                raise SimError(f"torque law gave {tau} for {len(joints)} joints of {body!r}")
            for other, j, t in others:
                command(other, j, mode, forces=t, physicsClientId=cid)
            command(bid, joints, mode, forces=tau, physicsClientId=cid)
            step(physicsClientId=cid)
        self._torques[body] = (joints, tau)
        self.sim_steps += n

    @property
    def time(self) -> float:
        """Simulated time (s) since the world was built."""
        return self.sim_steps * self.cfg.time_step

    # -- snapshots ----------------------------------------------------------------------------

    @property
    def components(self) -> dict[str, Stateful]:
        """Registered stateful components by name (read-only view)."""
        return dict(self._components)

    def register(self, name: str, component: Stateful) -> None:
        """Include ``component.get_state()`` in every snapshot, under ``name``."""
        if name in self._components and self._components[name] is not component:
            raise SimError(f"a component is already registered as {name!r}")
        self._components[name] = component

    def _python_state(self) -> dict[str, Any]:
        return {
            "sim_steps": self.sim_steps,
            "torques": {b: [j, t] for b, (j, t) in self._torques.items()},
            "motors": {b: {str(j): list(c) for j, c in m.items()} for b, m in self._motors.items()},
            "components": {k: c.get_state() for k, c in self._components.items()},
        }

    def _set_python_state(self, state: dict[str, Any]) -> None:
        self.sim_steps = int(state["sim_steps"])
        self._torques = {b: (list(j), list(t)) for b, (j, t) in state["torques"].items()}
        self._motors = {b: {} for b in self._bodies}
        for body, motors in state["motors"].items():
            for j, cmd in motors.items():
                self._motors[body][int(j)] = tuple(cmd)
                # PyBullet keeps motor targets outside its saved state (bullet3 #4364)
                self._apply_motor(body, int(j), tuple(cmd))
        missing = set(self._components) - set(state["components"])
        if missing:
            raise SnapshotError(f"snapshot holds no state for component(s) {sorted(missing)}")
        for k, comp in self._components.items():
            comp.set_state(state["components"][k])

    def save(self) -> Snapshot:
        """Snapshot the current state in memory (about 2 ms); restore with :meth:`restore`."""
        sid = self._client.saveState()
        snap = Snapshot(
            self.key, self.scene.name, sid, json.loads(json.dumps(self._python_state()))
        )
        weakref.finalize(snap, _remove_state, weakref.ref(self), sid)
        # Continue from a restored copy, through the very path restore() takes: the live
        # contact cache and motor impulses hold details no saved state does, so only this
        # makes "save, run, restore, run" replay bit for bit.
        self.restore(snap)
        return snap

    def restore(self, snap: Snapshot | DiskSnapshot) -> None:
        """Return exactly to a snapshot taken in a world of the same scene (same key)."""
        if snap.key != self.key:
            other = snap.scene_name if isinstance(snap, Snapshot) else snap.scene.name
            raise SnapshotError(
                f"snapshot of scene {other!r} (key {snap.key}) cannot be restored into this world "
                f"of scene {self.scene.name!r} (key {self.key}): rebuild that scene first"
            )
        self._drop_contact_cache()
        if isinstance(snap, Snapshot):
            self._client.restoreState(stateId=snap.state_id)
        else:
            self._client.restoreState(fileName=str(snap.bullet_file))
        self._set_python_state(snap.python_state)

    def _drop_contact_cache(self) -> None:
        """Empty Bullet's contact manifolds before a restore.

        ``restoreState`` overwrites the manifolds a snapshot holds but keeps any others, whose
        warm-start impulses then leak into the restored future (seen as 1e-3 m differences
        after a restore into a state taken before the first step). Moving every body apart
        and running collision detection drops them all; the restore puts the bodies back.
        """
        c = self._client
        for i, bid in enumerate(self._bodies.values()):
            c.resetBasePositionAndOrientation(bid, [0.0, 0.0, 1000.0 + 10.0 * i], [0, 0, 0, 1])
        c.performCollisionDetection()

    def save_to_disk(self, out_dir: str | Path) -> Path:
        """Write the current state as a snapshot directory (atomically); returns its path.

        The directory holds ``scene.json``, ``state.bullet``, ``python_state.json`` and
        ``snapshot.json`` (format, key, SHA-256 of the others). No pickle.
        """
        out = Path(out_dir)
        if out.exists():
            raise SnapshotError(f"{out} already exists; refusing to overwrite a snapshot")
        write_snapshot(
            out,
            self.key,
            self.scene,
            self._python_state(),
            lambda path: self._client.saveBullet(str(path)),
        )
        self.restore(load_snapshot(out))  # continue from what a fresh process will see
        return out

    # -- pictures -----------------------------------------------------------------------------

    def render(self, camera: Camera | None = None) -> np.ndarray:
        """RGB image (height x width x 3, uint8) from PyBullet's headless Tiny renderer."""
        cam = camera or Camera()
        c = self._client
        view = c.computeViewMatrixFromYawPitchRoll(
            cam.target, cam.distance, cam.yaw, cam.pitch, 0.0, 2
        )
        proj = c.computeProjectionMatrixFOV(cam.fov, cam.width / cam.height, 0.02, 5.0)
        _, _, rgba, _, _ = c.getCameraImage(
            cam.width,
            cam.height,
            view,
            proj,
            renderer=pybullet.ER_TINY_RENDERER,
            lightDirection=[0.4, -0.6, 1.0],
            shadow=0,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)[:, :, :3]


def _remove_state(world_ref: weakref.ref, state_id: int) -> None:
    world = world_ref()
    if world is not None and not world._closed:
        try:
            world._client.removeState(state_id)
        except pybullet.error:
            pass


def physics_state(world: World) -> dict[str, np.ndarray]:
    """Every body's base pose and velocity and every joint's position and velocity."""
    c = world._client
    out = {}
    for name, bid in world._bodies.items():
        pos, quat = c.getBasePositionAndOrientation(bid)
        lin, ang = c.getBaseVelocity(bid)
        n = c.getNumJoints(bid)
        js = c.getJointStates(bid, list(range(n))) if n else []
        out[name] = np.array(
            [*pos, *quat, *lin, *ang, *(s[0] for s in js), *(s[1] for s in js)], dtype=float
        )
    return out


__all__ = ["SimError", "World", "physics_state"]
