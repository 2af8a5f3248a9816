"""The task base class: one scene per episode, the robot, the detector and the observation.

A task owns the episode: it samples a scene from a seeded generator, builds (or reuses) the
world of that scene, and advances control steps through :meth:`Task.control_step`, which
resamples the observation noise and runs the failure detector. Its Python-side state (step and
action counters, the noise generator and sample, the last failure, the detector's grasp) is a
registered world component, so snapshots restore it with the physics.
"""

from __future__ import annotations

import dataclasses
import typing
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from rc_bullet.config import TaskConfig
from rc_bullet.control import ArmController
from rc_bullet.detect import FailureDetector
from rc_bullet.robot import ArmModel
from rc_bullet.scene import Layout, SceneSpec, other_scene_keys
from rc_bullet.schema import ConfigError, from_dict, to_dict
from rc_bullet.sim import World
from rc_bullet.skills import Skill
from rc_bullet.snapshot import DiskSnapshot, Snapshot, SnapshotError
from rc_bullet.types import Camera, FailureEvent, Pose
from rc_bullet.vocab import FailureType

ObsField = tuple[str, int, str]  # name, size, unit


@dataclasses.dataclass(frozen=True)
class NoScene:
    """The scene parameters of a task that takes none in ``TaskConfig.scene``."""

    REMOVED: ClassVar[dict[str, Any]] = {}


NoScene.REMOVED = other_scene_keys(NoScene)


@dataclass
class _Slot:
    world: World
    controller: ArmController
    detector: FailureDetector
    pristine: Snapshot


class Task:
    """Base class of the three tasks; subclasses set the class attributes and fill in
    :meth:`plan`, :meth:`goal_reached` and :meth:`_observe`.

    Args:
        cfg: the task configuration (``None`` fields take the task's defaults).
        max_worlds: worlds kept alive, one per scene (1 for fresh episodes; more when resets
            jump between the scenes of a failure dataset).
    """

    name: ClassVar[str]
    # bumped with any change of the task's dynamics, skills, reward or observation: datasets
    # and runs record it, and those of another version are refused
    version: ClassVar[int] = 1
    layout: ClassVar[Layout]
    skill_names: ClassVar[tuple[str, ...]]
    default_force_threshold: ClassVar[float]
    default_slip_alone: ClassVar[bool] = False  # DetectorConfig.slip_alone's default
    default_noise_std: ClassVar[tuple[float, float, float]] = (0.0, 0.0, 0.0)
    default_yaw_noise_std: ClassVar[float] = 0.0
    start_q: ClassVar[tuple[float, ...] | None] = None  # arm joints (rad); None = robot home
    # the task's own parameters (TaskConfig.params), a frozen dataclass whose defaults are
    # the task's; None: it takes none
    Params: ClassVar[type | None] = None
    # the task's scene parameters (TaskConfig.scene), a frozen dataclass, read by
    # sample_scene (as ``self.scene_cfg``)
    Scene: ClassVar[type] = NoScene
    # the view of pictures and videos (rc-bullet render, env.render())
    camera: ClassVar[Camera] = Camera(target=(0.6, 0.0, 0.1), distance=1.3, yaw=-110.0, pitch=-30.0)

    def __init__(self, cfg: TaskConfig | None = None, max_worlds: int = 1) -> None:
        self.cfg = self.resolve(cfg)
        self.params: Any = (
            None if self.Params is None else from_dict(self.Params, self.cfg.params, "params")
        )
        self.scene_cfg: Any = from_dict(self.Scene, self.cfg.scene, "scene")
        det = self.cfg.detector
        assert det.force_threshold is not None
        self.force_threshold = float(det.force_threshold)  # N, the detector's collision level
        if max_worlds < 1:
            raise ValueError("max_worlds must be >= 1")
        self.max_worlds = max_worlds
        self._slots: OrderedDict[str, _Slot] = OrderedDict()
        self._model: ArmModel | None = None
        self.control_hz = self.cfg.sim.control_hz
        self._slot: _Slot | None = None
        self.builds = 0
        # called after every control step (e.g. to record trajectories); not snapshot state
        self.observers: list[Callable[[Task], None]] = []
        self._clear_episode_state(np.random.default_rng(0))

    @classmethod
    def resolve(cls, cfg: TaskConfig | None = None) -> TaskConfig:
        """``cfg`` with every default this task fills in written out: the detector's force
        threshold and slip monitor, the observation noise, and the task's params (every
        field of :attr:`Params`, checked). This is the configuration in force, what datasets,
        caches and ``rc-bullet config`` record, so a changed default cannot pass for the old
        one; resolving it again changes nothing."""
        cfg = cfg or TaskConfig()
        def given(value: Any, default: Any) -> Any:
            return default if value is None else value

        det = dataclasses.replace(
            cfg.detector,
            force_threshold=given(cfg.detector.force_threshold, cls.default_force_threshold),
            slip_alone=given(cfg.detector.slip_alone, cls.default_slip_alone),
        )
        noise = given(cfg.obs_noise_std, cls.default_noise_std)
        yaw = given(cfg.obs_yaw_noise_std, cls.default_yaw_noise_std)
        if cls.Params is None:
            if cfg.params:
                raise ConfigError(f"task {cls.name!r} takes no params, got {sorted(cfg.params)}")
            params: dict[str, Any] = {}
        else:
            params = to_dict(from_dict(cls.Params, cfg.params, f"TaskConfig.params ({cls.name})"))
        scene = to_dict(from_dict(cls.Scene, cfg.scene, f"TaskConfig.scene ({cls.name})"))
        return dataclasses.replace(
            cfg, scene=scene, detector=det, obs_noise_std=noise, obs_yaw_noise_std=yaw,
            params=params,
        )  # fmt: skip

    @classmethod
    def unperturbed(cls, cfg: TaskConfig) -> TaskConfig:
        """``cfg`` with the task's perturbations removed, so every skill of the plan reaches its
        sub-goal (tests). The default: no observation noise."""
        return dataclasses.replace(cfg, obs_noise_std=(0.0, 0.0, 0.0), obs_yaw_noise_std=0.0)

    # -- episode lifecycle ---------------------------------------------------------------------

    @property
    def obs_fields(self) -> tuple[ObsField, ...]:
        """(name, size, unit) of each observation field, in order."""
        raise NotImplementedError

    @property
    def obs_size(self) -> int:
        return sum(n for _, n, _ in self.obs_fields)

    @property
    def state_fields(self) -> tuple[ObsField, ...]:
        """(name, size, unit) of each field of :meth:`privileged_state`, in order."""
        return (*self.obs_fields, *PRIVILEGED_FIELDS)

    def privileged_state(self, obs: np.ndarray | None = None) -> np.ndarray:
        """The observation (``obs`` when the caller already has it), then the target's true
        pose, also in the TCP frame (float64).

        PP's precondition models read this (as the authors' value functions read the true
        state: their shelf keys include the hand-to-box offset and the box's orientation), so
        they can tell an in-hand offset or a turned box that the noisy observation hides. No
        policy sees it."""
        tcp, target = self.controller.tcp_pose(), self.target_pose()
        in_tcp = tcp.rotation.T @ (target.position - tcp.position)
        return np.concatenate(
            [
                self.observation() if obs is None else obs,
                target.position,
                target.rotation[:, :2].T.ravel(),
                in_tcp,
            ]
        )

    @property
    def _active(self) -> _Slot:
        if self._slot is None:
            raise RuntimeError("call reset() first")
        return self._slot

    @property
    def world(self) -> World:
        return self._active.world

    @property
    def controller(self) -> ArmController:
        return self._active.controller

    @property
    def detector(self) -> FailureDetector:
        return self._active.detector

    @property
    def scene(self) -> SceneSpec:
        return self.world.scene

    def sample_scene(self, rng: np.random.Generator, name: str | None = None) -> SceneSpec:
        """A valid scene of this task drawn from ``rng`` (and from ``self.scene_cfg``, the
        task's scene parameters), named ``name`` (default: the task's name); the same
        generator state, the same spec."""
        raise NotImplementedError(f"task {self.name!r} does not sample scenes")

    def reset(self, rng: np.random.Generator, scene: SceneSpec | None = None) -> np.ndarray:
        """Start a fresh episode: a scene drawn from ``rng`` (or ``scene``), robot at home.

        The same generator state gives the same episode, bit for bit.
        """
        if scene is None:
            scene = self.sample_scene(rng)
        self._attach(scene)
        self.world.restore(self._active.pristine)
        self._clear_episode_state(np.random.default_rng(rng.integers(2**63)))
        self.detector.rearm()
        return self.observation()

    def restore(self, snapshot: Snapshot | DiskSnapshot) -> np.ndarray:
        """Return exactly to a saved state (physics and Python-side state). A snapshot read
        from disk carries its scene (the world is built unless one is kept); one in memory
        belongs to a world this task keeps."""
        if isinstance(snapshot, DiskSnapshot):
            self._attach(snapshot.scene)
        else:
            slot = self._slots.get(snapshot.key)
            if slot is None:
                raise SnapshotError(
                    f"snapshot of scene {snapshot.scene_name!r}: its world is no longer kept"
                    f" (max_worlds={self.max_worlds})"
                )
            self._slots.move_to_end(snapshot.key)
            self._slot = slot
        self.world.restore(snapshot)
        return self.observation()

    def save(self) -> Snapshot:
        """Snapshot the current state in memory (physics plus this task's Python state)."""
        return self.world.save()

    def close(self) -> None:
        for slot in self._slots.values():
            slot.world.close()
        self._slots.clear()
        self._slot = None

    def __enter__(self) -> Task:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _attach(self, scene: SceneSpec) -> None:
        if scene.layout != self.layout:
            raise ValueError(
                f"task {self.name!r} needs a {self.layout!r} scene, got {scene.layout!r}"
            )
        for key, slot in self._slots.items():
            if slot.world.scene == scene:
                self._slots.move_to_end(key)
                self._slot = slot
                return
        while len(self._slots) >= self.max_worlds:
            _, old = self._slots.popitem(last=False)
            old.world.close()
        cfg = self.cfg
        world = World(scene, cfg.sim, cfg.robot)
        self.builds += 1
        if self._model is None:
            self._model = ArmModel(world.robot_desc)
        # the task's start pose is the Assista's; another arm's comes from its description
        start = self.start_q if cfg.robot is None else cfg.robot.start_q.get(self.name)
        if start is not None:
            arm = world.joint_indices(world.robot, world.robot_desc.arm_joints)
            world.reset_joints(world.robot, arm, np.array(start))
        ctl = ArmController(world, self._model, cfg.impedance, cfg.gripper)
        det = FailureDetector(
            world,
            ctl,
            self.target_name(scene),
            self.clutter_names(scene),
            self.force_threshold,
            cfg.detector,
        )
        world.register("task", self)
        world.register("detector", det)
        self._slot = _Slot(world, ctl, det, world.save())
        self._slots[world.key] = self._slot

    def _clear_episode_state(self, noise_rng: np.random.Generator) -> None:
        self.steps = 0  # control steps this episode
        self.actions = 0  # skills or recovery actions taken this episode
        self.current_skill = ""
        self.failure: FailureEvent | None = None
        self._noise_rng = noise_rng
        self._yaw_noise = 0.0
        self._noise = self._draw_noise()

    # -- what recoveries and skills call (the task's own fields are set only here) ------------

    def begin_recovery(self, noise_rng: np.random.Generator | None = None) -> None:
        """Hand this stopped, failed task over to a recovery: the failure is cleared, the
        detector re-reads the grasp and ignores conditions that already hold, the action count
        restarts. ``noise_rng`` (optional) re-seeds the future observation noise."""
        self.failure = None
        self.actions = 0
        self.current_skill = ""
        self.detector.rearm()
        if noise_rng is not None:
            self.reseed_noise(noise_rng)

    def count_action(self) -> None:
        """One more recovery action taken (an observation field)."""
        self.actions += 1

    def set_skill(self, name: str) -> None:
        """The nominal skill now running ("" for none): the detector reports failures in it."""
        self.current_skill = name

    # -- stepping ------------------------------------------------------------------------------

    def control_step(self) -> FailureEvent | None:
        """Advance one control step; run the detector; stop the robot on a failure.

        Returns the failure the detector reported at this step, else ``None``.
        """
        self.controller.step(1)
        self.steps += 1
        if self.steps % self.cfg.noise_period == 0:
            self._noise = self._draw_noise()
        event = self.detector.check(self.current_skill, self.steps)
        if event is not None:
            event = event._replace(contacts=self._touched())
        if event is not None and self.failure is None:
            self.failure = event
            self.controller.set_goal(self.controller.tcp_pose())  # stop where it is
        for observer in self.observers:
            observer(self)
        return event

    def _touched(self) -> tuple[str, ...]:
        """Scene bodies the robot touches, or the object it holds touches (sorted)."""
        robot = self.world.robot
        touched = {o for _, o, _, _ in self.world.contacts(robot)}
        if self.detector.held:
            touched |= {o for _, o, _, _ in self.world.contacts(self.detector.target)}
        return tuple(sorted(touched - {robot}))

    def reseed_noise(self, rng: np.random.Generator) -> None:
        """Draw the future observation noise from a generator seeded by ``rng`` (the current
        sample is kept: it is what the robot saw last)."""
        self._noise_rng = np.random.default_rng(rng.integers(2**63))

    def _draw_noise(self) -> np.ndarray:
        std = np.asarray(self.cfg.obs_noise_std, dtype=float)
        noise = self._noise_rng.normal(0.0, 1.0, 3) * std
        if self.cfg.obs_yaw_noise_std:  # drawn only where used: other streams stay as they were
            self._yaw_noise = float(self._noise_rng.normal()) * self.cfg.obs_yaw_noise_std
        return noise

    # -- what subclasses provide -----------------------------------------------------------------

    def target_name(self, scene: SceneSpec) -> str:
        return next(o.name for o in scene.objects if o.role == "target")

    def clutter_names(self, scene: SceneSpec) -> tuple[str, ...]:
        return tuple(o.name for o in scene.objects if o.role == "clutter")

    def plan(self) -> list[Skill]:
        raise NotImplementedError

    def goal_reached(self) -> bool:
        """f_goal on the true (simulated) state."""
        raise NotImplementedError

    def _observe(self) -> list[np.ndarray | float]:
        raise NotImplementedError

    def observation(self) -> np.ndarray:
        """The observation vector, fields in :attr:`obs_fields` order (float64)."""
        parts = self._observe()
        obs = np.concatenate([np.atleast_1d(np.asarray(p, dtype=float)) for p in parts])
        if obs.shape != (self.obs_size,):
            raise AssertionError(
                f"{self.name}: observation has {obs.shape}, expected {self.obs_size}"
            )
        return obs

    # helpers shared by the tasks

    def target_pose(self) -> Pose:
        """True pose of the target object (world frame)."""
        return self.world.base_pose(self.detector.target)

    def observed_target_pose(self) -> Pose:
        """The target's pose as the robot perceives it: position plus the current noise, yaw
        turned by the current yaw error (about the world z axis)."""
        true = self.target_pose()
        turn = Pose.from_xyz_rpy((0.0, 0.0, 0.0), (0.0, 0.0, self._yaw_noise))
        return Pose.from_matrix(turn.rotation @ true.rotation, true.position + self._noise)

    def observed_target_position(self) -> np.ndarray:
        """The target's position as the robot perceives it (m): truth plus the current noise."""
        return self.target_pose().position + self._noise

    def robot_observation(self) -> list[np.ndarray | float]:
        """TCP position (m), TCP rotation as its first two columns (6), finger opening (m)."""
        tcp = self.controller.tcp_pose()
        return [tcp.position, tcp.rotation[:, :2].T.ravel(), self.controller.gripper_opening()]

    # -- snapshot state ------------------------------------------------------------------------

    def get_state(self) -> dict[str, Any]:
        return {
            "steps": self.steps,
            "actions": self.actions,
            "current_skill": self.current_skill,
            "failure": None
            if self.failure is None
            else [*self.failure[:4], list(self.failure.contacts)],
            "noise": self._noise.tolist(),
            "noise_rng": self._noise_rng.bit_generator.state,
            **({"yaw_noise": self._yaw_noise} if self.cfg.obs_yaw_noise_std else {}),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        self.steps = int(state["steps"])
        self.actions = int(state["actions"])
        self.current_skill = str(state["current_skill"])
        f = state["failure"]
        self.failure = (
            None
            if f is None
            else FailureEvent(
                typing.cast(FailureType, str(f[0])), str(f[1]), int(f[2]), str(f[3]), tuple(f[4])
            )
        )
        self._noise = np.array(state["noise"], dtype=float)
        self._yaw_noise = float(state.get("yaw_noise", 0.0))
        rng = np.random.default_rng()
        rng.bit_generator.state = state["noise_rng"]
        self._noise_rng = rng


ROBOT_FIELDS: tuple[ObsField, ...] = (
    ("tcp_position", 3, "m, world frame"),
    ("tcp_rotation", 6, "first two columns of the TCP rotation matrix, world frame"),
    ("gripper_opening", 1, "m per finger"),
)
PRIVILEGED_FIELDS: tuple[ObsField, ...] = (
    ("target_position_true", 3, "m, world frame"),
    ("target_rotation_true", 6, "first two columns of the target's rotation, world frame"),
    ("target_in_tcp", 3, "m, the target's origin in the TCP frame"),
)
