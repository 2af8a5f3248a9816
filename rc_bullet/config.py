"""Typed, frozen configuration records, one per stage, that are also the YAML/CLI schema.

Every config is a frozen dataclass whose defaults are the working values; the machinery that
reads and writes them (unknown keys are errors) is :mod:`rc_bullet.schema`.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from typing import Any

from rc_bullet.assets import RobotDescription
from rc_bullet.schema import LATER, ConfigError
from rc_bullet.schema import positive as _positive
from rc_bullet.vocab import Method, TaskName


def _at_most(obj: Any, **bounds: float) -> None:
    """Each named field (or every entry of a tuple field) at most its bound."""
    for name, hi in bounds.items():
        v = getattr(obj, name)
        if any(x > hi for x in (v if isinstance(v, tuple) else (v,))):
            raise ConfigError(f"{type(obj).__name__}.{name} must be <= {hi}, got {v}")


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """The physics world.

    ``time_step`` (s) is the fixed physics step; ``control_hz`` the rate of control steps, each
    an integer number of physics steps (``substeps``).
    """

    time_step: float = 1.0 / 240.0
    control_hz: float = 20.0
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    solver_iterations: int = 100
    table_friction: float = 0.8
    object_friction: float = 0.8
    finger_friction: float = 1.2
    # torsional friction of the finger pads (m): Bullet's point contacts carry no torque about
    # the contact normal, so without it a held object pivots about the jaw axis under its own
    # weight (the in-hand slip and the drops of objects held off their centre of mass); 0.01
    # is a pad patch of about 1.5 cm radius
    finger_spinning_friction: float = 0.01
    REMOVED: typing.ClassVar[dict[str, Any]] = {"object_spinning_friction": 0.0}

    def __post_init__(self) -> None:
        _positive(self, "time_step", "control_hz", "solver_iterations", "finger_friction")
        if not self.finger_spinning_friction >= 0:
            raise ConfigError(
                f"SimConfig.finger_spinning_friction must be >= 0, got "
                f"{self.finger_spinning_friction}"
            )
        if self.time_step > 1.0 / 240.0 + 1e-12:
            raise ConfigError(f"SimConfig.time_step must be <= 1/240 s, got {self.time_step}")
        ratio = 1.0 / (self.control_hz * self.time_step)
        if abs(ratio - round(ratio)) > 1e-6:
            raise ConfigError(
                f"SimConfig: 1/(control_hz * time_step) = {ratio:.6f} must be an integer"
            )

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return round(1.0 / (self.control_hz * self.time_step))


@dataclasses.dataclass(frozen=True)
class GripperConfig:
    """The parallel-jaw gripper: force limit (N per finger), finger speed (m/s), position gain."""

    force: float = 20.0
    max_speed: float = 0.2
    position_gain: float = 0.3

    def __post_init__(self) -> None:
        _positive(self, "force", "max_speed", "position_gain")


@dataclasses.dataclass(frozen=True)
class ImpedanceConfig:
    """Cartesian impedance at the TCP, world-aligned: ``tau = J^T (K e - D(q) v) + g(q)``.

    ``K`` is diagonal: ``stiffness_position`` (N/m) thrice, ``stiffness_rotation`` (N m/rad)
    thrice. ``D(q)`` is the damping that gives every Cartesian mode the ``damping_ratio``
    for the arm's Cartesian inertia at ``q`` (double diagonalisation, Albu-Schaeffer et al.
    2003); it is recomputed once per control step. ``max_position_error`` (m) and
    ``max_rotation_error`` (rad) clip the error so a far goal gives a bounded force. The law
    is evaluated, the arm's model with it, at every physics step.
    Within ``limit_margin`` (rad) of a joint limit a spring-damper of natural frequency
    ``limit_frequency`` (rad/s, scaled by the joint's own inertia) pushes the joint back, so a
    goal near the workspace edge cannot drive it into the stop. ``null_frequency`` (rad/s):
    with more than six arm joints, the null-space spring towards ``home`` (0: none).
    """

    stiffness_position: float = 1500.0
    stiffness_rotation: float = 40.0
    damping_ratio: float = 0.9
    max_position_error: float = 0.05
    max_rotation_error: float = 0.5
    max_torque: float = 150.0
    limit_margin: float = 0.15
    limit_frequency: float = 100.0
    null_frequency: float = dataclasses.field(default=10.0, metadata=LATER)

    REMOVED: typing.ClassVar[dict[str, Any]] = {"torque_every": 1, "model_every": 1}

    def __post_init__(self) -> None:
        if not self.null_frequency >= 0:
            raise ConfigError(
                f"ImpedanceConfig.null_frequency must be >= 0, got {self.null_frequency}"
            )
        gains = ("stiffness_position", "stiffness_rotation", "damping_ratio", "max_torque")
        limits = ("max_position_error", "max_rotation_error", "limit_margin", "limit_frequency")
        _positive(self, *gains, *limits)


@dataclasses.dataclass(frozen=True)
class IKConfig:
    """Damped least squares IK (Pinocchio's CLIK): tolerances in m and rad."""

    position_tolerance: float = 1e-3
    rotation_tolerance: float = math.radians(1.0)
    max_iterations: int = 200
    damping: float = 1e-6
    step: float = 1.0
    restarts: int = 20

    def __post_init__(self) -> None:
        _positive(self, "position_tolerance", "rotation_tolerance", "max_iterations", "step")
        if self.damping < 0 or self.restarts < 0:
            raise ConfigError("IKConfig.damping and IKConfig.restarts must be >= 0")


@dataclasses.dataclass(frozen=True)
class DetectorConfig:
    """When the failure detector stops the robot.

    ``force_threshold`` (N) bounds the external force at the wrist F/T sensor (the reading less
    the gripper's own weight); ``None`` takes the task's default (the paper's 50 N for
    pick-place, 30 N for the shelves). ``missed_opening`` (m per finger): a closed gripper
    narrower than this holds nothing. ``drop_distance`` (m): a held object this far from where
    it sat in the hand is dropped. ``slip_angle`` (rad): a collision while the held object has
    turned this much in the hand is a collision-slip. ``topple_angle`` (rad): a clutter object
    tilted this much is toppled; ``fall_angle`` (rad): an unheld target tilted this much fell.
    ``slip_alone``: a held object turned more than ``slip_angle`` in the hand is a failure
    ("slip") even below the force threshold: the authors' slip monitor and the paper's "slip"
    among the detector's conditions. ``None`` takes the task's default: on for the shelf
    tasks (from their version 3: a round object turns over the shelf floor's edge before the
    force builds, docs/results "Table II"), off for pick-place and the stack.
    """

    force_threshold: float | None = None
    missed_opening: float = 0.004
    drop_distance: float = 0.05
    slip_angle: float = math.radians(10.0)
    topple_angle: float = math.radians(20.0)
    fall_angle: float = math.radians(45.0)
    slip_alone: bool | None = None

    def __post_init__(self) -> None:
        _positive(self, "missed_opening", "drop_distance", "slip_angle", "topple_angle")
        _positive(self, "fall_angle")
        if self.force_threshold is not None and not self.force_threshold > 0:
            raise ConfigError(
                f"DetectorConfig.force_threshold must be > 0, got {self.force_threshold}"
            )


@dataclasses.dataclass(frozen=True)
class SkillConfig:
    """How nominal skills move: TCP speed (m/s), turn rate (rad/s), settling and budgets.

    A move interpolates the impedance goal at ``speed``/``turn_rate`` and then waits up to
    ``settle_steps`` control steps for the TCP to come within ``position_tolerance`` (m) and
    ``rotation_tolerance`` (rad). ``gripper_steps`` control steps are given to each gripper
    command. ``budget`` (control steps) terminates a skill that has not finished.
    """

    speed: float = 0.4
    turn_rate: float = 1.5
    settle_steps: int = 8
    position_tolerance: float = 0.005
    rotation_tolerance: float = math.radians(3.0)
    gripper_steps: int = 8
    budget: int = 200

    def __post_init__(self) -> None:
        _positive(self, "speed", "turn_rate", "settle_steps", "position_tolerance")
        _positive(self, "rotation_tolerance", "gripper_steps", "budget")


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """One task: its scenes, robot gains, skills, detector and observation noise.

    ``scene`` are the task's scene parameters, checked by its ``Task.Scene`` dataclass (the
    shelf tasks': :class:`~rc_bullet.tasks.shelf_scene.ShelfScene`; pick-place's:
    :class:`~rc_bullet.tasks.pick_place.PickPlaceScene`; unknown keys are errors there).

    ``obs_noise_std`` (m, x/y/z) is the Gaussian noise on the observed target position
    (shelf tasks; the paper's 0 / 1 / 2 cm), resampled every ``noise_period`` control steps
    (20 = once a second at 20 Hz). ``obs_yaw_noise_std`` (rad) is the Gaussian noise on the
    observed target yaw, resampled with it. ``None`` takes the task's default (pick-place: no
    position noise, a yaw error; shelves: no yaw error). ``params`` are the task's own
    parameters, checked by its ``Task.Params`` dataclass (unknown keys are errors there).
    ``robot``: the arm (:class:`~rc_bullet.assets.RobotDescription`); None: the Assista.
    """

    scene: dict[str, Any] = dataclasses.field(default_factory=dict)
    sim: SimConfig = SimConfig()
    impedance: ImpedanceConfig = ImpedanceConfig()
    gripper: GripperConfig = GripperConfig()
    detector: DetectorConfig = DetectorConfig()
    skills: SkillConfig = SkillConfig()
    obs_noise_std: tuple[float, float, float] | None = None
    obs_yaw_noise_std: float | None = None
    noise_period: int = 20
    params: dict[str, Any] = dataclasses.field(default_factory=dict)
    robot: RobotDescription | None = dataclasses.field(default=None, metadata=LATER)

    def __post_init__(self) -> None:
        _positive(self, "noise_period")
        if self.obs_noise_std is not None and any(s < 0 for s in self.obs_noise_std):
            raise ConfigError(f"TaskConfig.obs_noise_std must be >= 0, got {self.obs_noise_std}")
        if self.obs_yaw_noise_std is not None and self.obs_yaw_noise_std < 0:
            raise ConfigError(
                f"TaskConfig.obs_yaw_noise_std must be >= 0, got {self.obs_yaw_noise_std}"
            )


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """The recovery MDP.

    A primitive moves the TCP goal by ``step`` (m) or ``turn`` (rad) in the END-EFFECTOR frame
    and holds it for ``primitive_steps`` control steps; the gripper command is kept. A recovery
    episode is truncated after ``max_primitives`` primitives (RC, Lazy RC, PP) or
    ``rlr_max_primitives`` (RLR, which must carry the object all the way with primitives).
    Valid ranges: ``step`` in (0, 0.1] m, ``turn`` in (0, pi] rad, ``primitive_steps`` and
    both budgets in [1, 1000].
    """

    step: float = 0.02
    turn: float = math.pi / 2
    primitive_steps: int = 10
    max_primitives: int = 10
    rlr_max_primitives: int = 100

    def __post_init__(self) -> None:
        _positive(self, "step", "turn", "primitive_steps", "max_primitives", "rlr_max_primitives")
        _at_most(self, step=0.1, turn=math.pi, primitive_steps=1000, max_primitives=1000,
                 rlr_max_primitives=1000)  # fmt: skip


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """Stable-Baselines3 PPO, the paper's settings: ``n_envs`` x ``n_steps`` = 120 actions per
    rollout, minibatches of 60, 10 epochs; separate pi/vf MLPs; ``gamma`` per high-level action.
    Observations are normalised (VecNormalize), rewards are not. Valid ranges: ``gamma`` and
    ``gae_lambda`` in (0, 1], ``clip_range``, ``learning_rate``, ``max_grad_norm`` and
    ``vf_coef`` > 0 (``learning_rate`` <= 1), ``ent_coef`` >= 0, ``n_envs`` in [1, 256],
    ``n_steps``, ``batch_size`` and ``n_epochs`` in [1, 100000], each layer of ``net_arch``
    in [1, 4096] (at most 8 layers)."""

    n_envs: int = 10
    n_steps: int = 12
    batch_size: int = 60
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    net_arch: tuple[int, ...] = (256, 256)
    activation: typing.Literal["tanh", "relu"] = "tanh"

    def __post_init__(self) -> None:
        _positive(self, "n_envs", "n_steps", "batch_size", "n_epochs", "learning_rate", "net_arch")
        _positive(self, "gamma", "gae_lambda", "clip_range", "max_grad_norm", "vf_coef")
        _at_most(self, gamma=1.0, gae_lambda=1.0, learning_rate=1.0, n_envs=256,
                 n_steps=100_000, batch_size=100_000, n_epochs=100_000, net_arch=4096)  # fmt: skip
        if self.ent_coef < 0:
            raise ConfigError(f"PPOConfig.ent_coef must be >= 0, got {self.ent_coef}")
        if not 1 <= len(self.net_arch) <= 8:
            raise ConfigError(f"PPOConfig.net_arch: 1 to 8 layers, got {list(self.net_arch)}")
        if (self.n_envs * self.n_steps) % self.batch_size:
            raise ConfigError(
                f"PPOConfig: n_envs * n_steps = {self.n_envs * self.n_steps} must be a multiple "
                f"of batch_size = {self.batch_size}"
            )


@dataclasses.dataclass(frozen=True)
class LazyConfig:
    """Lazy RC's precision-thresholded option classifiers.

    An option's classifier is used only while a threshold reaching ``precision`` on the
    calibration split also reaches it on the separate confirmation split, with at least
    ``min_samples`` outcomes and ``min_class`` of each class. Even then the real rollout runs
    with probability ``real_prob``. ``holdout`` is the fraction of outcomes held out for each of
    the two splits; ``min_predicted`` the fewest predicted positives a split must have for its
    precision to count. The threshold's calibration precision is judged by its Wilson lower
    bound one standard error down (about 19 correct positives before 0.95 can
    count); the confirmation split is judged by its point estimate. LightGBM:
    ``n_estimators`` trees of ``num_leaves`` leaves.
    """

    precision: float = 0.95
    real_prob: float = 0.2
    min_samples: int = 50
    min_class: int = 20
    holdout: float = 0.2
    min_predicted: int = 5
    n_estimators: int = 50
    num_leaves: int = 7
    learning_rate: float = 0.1
    min_child_samples: int = 10

    REMOVED: typing.ClassVar[dict[str, Any]] = {"threshold_z": 1.0}

    def __post_init__(self) -> None:
        _positive(self, "min_samples", "min_class", "min_predicted", "n_estimators")
        _positive(self, "num_leaves", "learning_rate", "min_child_samples")
        if not 0.0 < self.precision <= 1.0:
            raise ConfigError(f"LazyConfig.precision must be in (0, 1], got {self.precision}")
        if not 0.0 <= self.real_prob <= 1.0:
            raise ConfigError(f"LazyConfig.real_prob must be in [0, 1], got {self.real_prob}")
        if not 0.0 < self.holdout < 0.5:
            raise ConfigError(f"LazyConfig.holdout must be in (0, 0.5), got {self.holdout}")


@dataclasses.dataclass(frozen=True)
class PPConfig:
    """PP's precondition models, fit once on the discovery trajectories and then frozen
    (:mod:`rc_bullet.preconditions`): LightGBM, ``n_estimators`` trees of ``num_leaves``
    leaves; ``heldout`` is the fraction of runs held out to report each model's accuracy."""

    n_estimators: int = 50
    num_leaves: int = 7
    learning_rate: float = 0.1
    min_child_samples: int = 10
    heldout: float = 0.2

    def __post_init__(self) -> None:
        _positive(self, "n_estimators", "num_leaves", "learning_rate", "min_child_samples")
        if not 0.0 < self.heldout < 1.0:
            raise ConfigError(f"PPConfig.heldout must be in (0, 1), got {self.heldout}")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """One training run: ``rc-bullet train`` and the YAML it reads and saves.

    ``timesteps`` counts simulated control steps, nominal-option rollouts included and lazy
    rewards free (the paper's axis). Every ``eval_every`` control steps the deterministic
    policy is scored on the failure dataset's held-out ``test`` split (a learning-curve
    point; not counted in ``timesteps``); every ``checkpoint_every`` a resumable checkpoint is
    written. ``torch_threads`` keeps one run on one core, so parallel runs do not compete.
    ``max_worlds`` is how many failure scenes each env keeps built (about 30 MB each): a
    reset into a kept scene is a state restore (~5 ms), any other rebuilds the world (~35
    ms). It changes speed and memory only, never the results (restores are bit-exact), so a
    run may be resumed with another value.
    """

    task: TaskName = "shelf"
    method: Method = "rc"
    failures: str = ""
    timesteps: int = 200_000
    seed: int = 0
    eval_every: int = 20_000
    checkpoint_every: int = 50_000
    torch_threads: int = 1
    max_worlds: int = 48
    env: EnvConfig = EnvConfig()
    ppo: PPOConfig = PPOConfig()
    lazy: LazyConfig = LazyConfig()
    pp: PPConfig = PPConfig()

    def __post_init__(self) -> None:
        _positive(self, "timesteps", "eval_every", "checkpoint_every", "torch_threads")
        _positive(self, "max_worlds")
        from rc_bullet.registration import task_names

        if self.task not in task_names():
            raise ConfigError(f"TrainConfig.task: {self.task!r} is not one of {list(task_names())}")
        if not 0 <= self.seed < 2**32:
            raise ConfigError(f"TrainConfig.seed must be in [0, 2**32), got {self.seed}")
        _at_most(self, timesteps=10**10, torch_threads=256, max_worlds=10_000)
