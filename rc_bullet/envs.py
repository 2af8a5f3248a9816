"""The RecoveryChaining MDP and its gymnasium environments.

:class:`RecoveryMDP` is the MDP over a live task (used by the envs and by evaluation, which
hands a live failure to a policy); :class:`RecoveryEnv` is the gymnasium glue that starts each
episode from a recorded failure of a dataset. Reward models (the Lazy RC classifiers, the PP
preconditions) are injected objects that satisfy :class:`OptionOracle` or
:class:`StateValue`, so this module imports neither LightGBM nor Stable-Baselines3.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from rc_bullet.config import EnvConfig
from rc_bullet.discovery import FailureDataset, FailureRecord, default_failures
from rc_bullet.registration import ENV_IDS
from rc_bullet.skills import PRIMITIVE_NAMES, interpolate, primitive_target, run_plan
from rc_bullet.snapshot import DiskSnapshot
from rc_bullet.tasks import Task, make_task
from rc_bullet.types import RecoveryResult, Transition
from rc_bullet.vocab import GRIPPER_MODES, MODES, OPTION_MODES, Mode, Split, TransitionKind

GRIPPER_NAMES = ("open", "close")


class OptionOracle(Protocol):
    """Lazy RC: may assert an option's success without simulating it; learns from outcomes."""

    def lazy_success(self, option: int, obs: np.ndarray, rng: np.random.Generator) -> bool:
        """True: skip the rollout, success asserted (a confident classifier, and the real
        rollout not drawn)."""
        ...

    def record(self, option: int, obs: np.ndarray, success: bool, steps: int) -> None: ...


class StateValue(Protocol):
    """PP: the predicted success of each plan suffix from a privileged state
    (``Task.privileged_state``), shape (k,), in [0, 1]."""

    def predict(self, state: np.ndarray) -> np.ndarray: ...


class RecoveryMDP:
    """The recovery MDP on a live task, after :meth:`Task.begin_recovery`.

    ``mode``: "rc" = 12 primitives then the k nominal options (Discrete(12 + k)); "primitives"
    = the 12 primitives only (PP); "rlr" = the 12 primitives plus gripper open and close;
    "rc-release" = the 12 primitives, gripper open and close, then the k options.
    ``oracle`` (Lazy RC) may assert an option's success without simulating it;
    ``reward_model`` (PP) rewards each primitive with its bonus. Every transition of the
    recovery problem is here: the envs, training and evaluation all step this class.
    """

    def __init__(
        self,
        task: Task,
        cfg: EnvConfig | None = None,
        mode: Mode = "rc",
        oracle: OptionOracle | None = None,
        reward_model: StateValue | None = None,
        shaping_gamma: float | None = None,
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; choose one of {MODES}")
        self.task, self.cfg, self.mode = task, cfg or EnvConfig(), mode
        self.oracle, self.reward_model = oracle, reward_model
        # with a gamma, reward_model is a potential (potential-based shaping, Ng et al. 1999:
        # F = gamma phi(s') - phi(s), phi = 0 after the episode's end), not PP's bonus
        self.shaping_gamma = shaping_gamma
        self.n_options = len(task.skill_names) if mode in OPTION_MODES else 0
        self.action_names: tuple[str, ...] = (
            *PRIMITIVE_NAMES,
            *(GRIPPER_NAMES if mode in GRIPPER_MODES else ()),
            *(f"option:{s}" for s in task.skill_names[: self.n_options]),
        )
        self.first_option = len(self.action_names) - self.n_options
        self.max_primitives = (
            self.cfg.rlr_max_primitives if mode == "rlr" else self.cfg.max_primitives
        )
        self.primitives = 0
        # the current state's observation (float64), computed once per state and shared by the
        # env, the Lazy RC oracle and the PP bonus; None after the state changed
        self._obs: np.ndarray | None = None

    @property
    def n_actions(self) -> int:
        return len(self.action_names)

    def start(self) -> None:
        """Begin a recovery episode from the task as it stands: no primitives taken yet."""
        self.primitives = 0
        self._obs = None

    def observation(self) -> np.ndarray:
        """The observation (float64) of the current state. Kept between calls, so the task is
        to be stepped only through this MDP between :meth:`start` and the episode's end."""
        if self._obs is None:
            self._obs = self.task.observation()
        return self._obs

    def check_action(self, action: Any) -> int:
        """The action as an int in range; anything else raises ValueError naming it."""
        a = np.asarray(action)
        v = a.reshape(()).item() if a.size == 1 else None
        if isinstance(v, float) and math.isfinite(v) and v.is_integer():
            v = int(v)
        if not isinstance(v, int) or isinstance(v, bool):
            raise ValueError(f"action must be one integer in [0, {self.n_actions}), got {action!r}")
        if not 0 <= v < self.n_actions:
            raise ValueError(
                f"action {v} out of range: Discrete({self.n_actions}) has 0..{self.n_actions - 1}"
                f" ({', '.join(self.action_names)})"
            )
        return v

    def is_option(self, a: int) -> bool:
        return a >= self.first_option

    def step(self, action: Any, rng: np.random.Generator | None = None) -> Transition:
        """One transition. An option runs its plan suffix to the end, unless the oracle (Lazy
        RC) asserts its success without simulating it, drawing from ``rng``; a primitive that
        does not end the episode earns the reward model's bonus (PP)."""
        a = self.check_action(action)
        if self.is_option(a) and self.oracle is not None:
            if rng is None:
                raise ValueError("Lazy RC: step() needs the generator the oracle draws from")
            option = a - self.first_option
            start = self.observation().astype(np.float32)
            if self.oracle.lazy_success(option, start, rng):
                self._count_action()
                return Transition(1.0, True, False, "lazy", True, 0, None)
            t = self._simulate(a)
            self.oracle.record(option, start, t.success, t.sim_steps)
            return t
        if self.reward_model is not None and self.shaping_gamma is not None:
            phi = self._potential()
            t = self._simulate(a)
            phi_next = 0.0 if t.terminated else self._potential()
            return t._replace(reward=t.reward + self.shaping_gamma * phi_next - phi)
        t = self._simulate(a)
        if self.reward_model is not None and not t.terminated:
            state = self.task.privileged_state(self.observation())
            bonus = np.max(self.reward_model.predict(state))
            t = t._replace(reward=float(np.clip(bonus, 0, 1)))
        return t

    def _potential(self) -> float:
        assert self.reward_model is not None
        state = self.task.privileged_state(self.observation())
        return float(np.clip(np.max(self.reward_model.predict(state)), 0.0, 1.0))

    def _count_action(self) -> None:
        self.task.count_action()
        self._obs = None  # the state changes from here on

    def _simulate(self, a: int) -> Transition:
        task = self.task
        self._count_action()
        if self.is_option(a):
            result = run_plan(task, a - self.first_option)
            return Transition(
                float(result.success), True, False, "option", result.success, result.steps,
                result.failure,
            )  # fmt: skip
        ctl, cfg = task.controller, self.cfg
        start = task.steps
        kind: TransitionKind = "primitive"
        if a < len(PRIMITIVE_NAMES):
            a_goal = ctl.goal
            b_goal = primitive_target(a_goal, a, cfg.step, cfg.turn)
            # reached over half the action, held for the rest
            fractions = np.linspace(0.0, 1.0, cfg.primitive_steps // 2 + 1)[1:]
            moves = list(interpolate(a_goal, b_goal, fractions))
        else:
            kind = "gripper"
            desc = task.world.robot_desc
            opening = desc.gripper_open if a == len(PRIMITIVE_NAMES) else desc.gripper_closed
            ctl.set_gripper(opening)
            moves = []
        failure = None
        for k in range(cfg.primitive_steps):
            if k < len(moves):
                ctl.set_goal(moves[k])
            failure = task.control_step()
            if failure is not None:
                break
        self.primitives += 1
        success = failure is None and task.goal_reached()
        terminated = failure is not None or success
        truncated = not terminated and self.primitives >= self.max_primitives
        return Transition(
            float(success), terminated, truncated, kind, success, task.steps - start, failure
        )


def run_recovery(
    mdp: RecoveryMDP,
    act: Callable[[np.ndarray], int],
    finish: Callable[[np.ndarray], int] | None = None,
) -> RecoveryResult:
    """Run a recovery policy ``act`` (observation -> action) on the live task until the
    episode ends. On truncation ``finish`` (PP: privileged state -> skill index) may name a
    plan suffix to run to the end."""
    mdp.start()
    task, steps, actions = mdp.task, 0, []
    while True:
        a = int(act(mdp.observation().astype(np.float32)))
        t = mdp.step(a)
        steps += t.sim_steps
        actions.append(a)
        if t.terminated or t.truncated:
            break
    success, failure = t.success, t.failure
    if t.truncated and finish is not None:
        result = run_plan(task, finish(task.privileged_state(mdp.observation())))
        steps += result.steps
        success, failure = result.success, result.failure
    return RecoveryResult(success, steps, tuple(actions), failure.type if failure else "")


class RecoveryEnv(gym.Env):
    """Recover from a recorded failure with primitives and terminal nominal options.

    ## Description
    Each episode starts at a failure the nominal plan hit (a record of a failure dataset,
    restored exactly: physics and Python-side state). The policy moves the end effector with
    primitives, or hands control back to a suffix of the nominal plan: a terminal *option*.

    ## Action Space
    ``Discrete(12 + k)``: 0-11 are the primitives +x, -x, +y, -y, +z, -z (``step`` m) and
    +roll, -roll, +pitch, -pitch, +yaw, -yaw (``turn`` rad), in the END-EFFECTOR (TCP) frame,
    each one pose target reached over half and held for the rest of ``primitive_steps``
    control steps (20 Hz), the gripper command kept; 12..12+k-1 run the plan suffix from skill
    i (pick-place k = 4: GoToGrasp, Pick, GoToGoal, Place; shelves k = 3: Pick, Move, Place).
    ``mode="primitives"`` (PP) has the 12 primitives only; ``mode="rlr"`` adds gripper open
    and close (14). Anything else (out of range, non-integer, NaN) raises ``ValueError``.

    ## Observation Space
    ``Box(-inf, inf, (d,), float32)``: the task's observation (``task.obs_fields``): TCP
    position (m, world) and rotation (first two matrix columns), finger opening (m), the
    (noisy, for the shelves) object position (m, world), task fixtures, and the number of
    recovery actions taken so far (``info["obs_fields"]`` at reset names them). The shelf
    (v4) gives the TCP, the opening and the object in the nominal model's frame instead: less
    the plan's place TCP, the held object's half-width (within a 3 mm band: 0) and the place
    target.

    ## Rewards
    Sparse: 1 when the task goal holds (after a primitive or at the end of an option), else
    0. ``reward_model`` (PP) adds its per-step bonus ``clip(max_k V_k(s'), 0, 1)`` after each
    primitive, ``s'`` the privileged state (``Task.privileged_state``: the observation plus the
    target's true pose, which the authors' value functions also read); ``oracle`` (Lazy RC)
    may give an option's 1 without simulating it.

    ## Starting State
    A failure drawn uniformly from ``split`` of the dataset with the env's ``np_random``;
    the failure is cleared, the detector re-armed, the future observation noise re-seeded.

    ## Episode End
    Terminated: the goal holds, the detector fires (absorbing failure, reward 0) or an option
    ends (terminal by definition). Truncated: ``max_primitives`` primitives (10; RLR 100).
    The final step's ``info["is_success"]`` tells whether the task was solved.

    ## Arguments
    ``task`` (a registered task: pick-place, shelf, cluttered-shelf, stack); ``failures``
    (dataset directory, or an open :class:`FailureDataset` to share one checked copy between
    envs; ``None`` = the default set, discovered on first use and cached, see
    :func:`default_failures`);
    ``split`` ("train", "test", "all"); ``mode``; ``cfg`` (:class:`EnvConfig`);
    ``max_worlds`` (scenes kept built); ``oracle``; ``reward_model``; ``shard`` = (i, n):
    draw only from every n-th record starting at i, so each of n vectorised envs keeps its
    own few scenes built instead of rebuilding one at almost every reset.

    ## Version History
    - v4 (the shelf only; the cluttered shelf stays v3): the observation in the nominal
      model's frame (``ShelfParams.observe_relative``) with a 3 mm dead band on the finger
      opening (``opening_tolerance``): the same information about the box as v3's, while an
      unseen can's or bottle's failure states read like the box's. Dynamics, reward and
      actions as v3's; ``params: {observe_relative: false, opening_tolerance: 0}`` gives v3's
      observation.
    - v3 (shelf tasks only; the cluttered shelf's v3 came one release after the shelf's):
      the slip monitor is on (``DetectorConfig.slip_alone``): a held object turned more than
      10 deg in the hand ends the nominal plan as a "slip" failure even below the 30 N force
      threshold, as the paper's detector lists slip among its conditions.
    - v2 (shelf tasks only; pick-place stays v1): Place pushes as the authors' OSC phase does,
      compliant along the approach (300 N/m) towards a goal set 15 cm ahead at once, so it
      presses with the distance left; its later phases start from where the hand stopped.
    - v1: the paper's recovery problem. Shelf tasks: noise std (1, 0, 2) cm along (approach,
      lateral, vertical); only Pick reads the estimate, Move goes to a pre-place pose from the
      shelf's pose, Place is relative to the hand; the shelf stands on a 5-10 cm pedestal and
      the box is carried 5 mm over its floor; clutter anywhere across the width. Pick-place:
      fully observable, a square bread grasped across the sides nearest the hand's yaw, 12 cm
      bin walls. Every skill keeps the hand's orientation; plans about 2x shorter; finger pads
      with torsional friction. Failure records name the bodies touched.
    - v0: first version.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 20}  # noqa: RUF012

    def __init__(
        self,
        task: str = "shelf",
        failures: str | os.PathLike | FailureDataset | None = None,
        split: Split = "train",
        mode: Mode = "rc",
        cfg: EnvConfig | None = None,
        max_worlds: int = 48,
        oracle: OptionOracle | None = None,
        reward_model: StateValue | None = None,
        render_mode: str | None = None,
        shard: tuple[int, int] | None = None,
        shaping_gamma: float | None = None,
    ) -> None:
        if isinstance(failures, FailureDataset):  # opened (and checksummed) once, shared
            self.dataset, path = failures, failures.path
        else:
            path = Path(failures) if failures is not None else default_failures(task)
            self.dataset = FailureDataset(path)
        if self.dataset.task_name != task:
            raise ValueError(
                f"{path} is a {self.dataset.task_name!r} failure dataset, not {task!r}"
            )
        self.records: list[FailureRecord] = self.dataset.subset(split)
        if shard is not None:
            i, n = shard
            if not 0 <= i < n:
                raise ValueError(f"shard {shard}: need 0 <= index < count")
            self.records = self.records[i::n]
        if not self.records:
            raise ValueError(f"{path}: split {split!r} (shard {shard}) holds no failures")
        self._loaded: dict[str, DiskSnapshot] = {}
        self.task = make_task(task, self.dataset.task_config, max_worlds)
        self.mdp = RecoveryMDP(self.task, cfg, mode, oracle, reward_model, shaping_gamma)
        self.render_mode = render_mode
        self.action_space = gym.spaces.Discrete(self.mdp.n_actions)
        self.observation_space = gym.spaces.Box(
            -np.inf, np.inf, (self.task.obs_size,), dtype=np.float32
        )
        self.record: FailureRecord | None = None
        self._obs: np.ndarray | None = None

    def _observe(self, obs: np.ndarray) -> np.ndarray:
        self._obs = obs.astype(np.float32)
        return self._obs

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        index = (options or {}).get("record")
        if index is None:
            index = int(self.np_random.integers(len(self.records)))
        self.record = self.records[index]
        if self.record.id not in self._loaded:
            self._loaded[self.record.id] = self.record.load()
        self.task.restore(self._loaded[self.record.id])
        self.task.begin_recovery(np.random.default_rng(self.np_random.integers(2**63)))
        self.mdp.start()
        info = {"record": self.record.id, "failure_type": self.record.type}
        return self._observe(self.mdp.observation()), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        a = self.mdp.check_action(action)
        t = self.mdp.step(a, self.np_random)
        return self._finish(t, a, self._observe(self.mdp.observation()))

    def _finish(
        self, t: Transition, a: int, obs: np.ndarray
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        info: dict[str, Any] = {"sim_steps": t.sim_steps, "kind": t.kind, "action": a}
        if self.mdp.is_option(a):
            info["option"] = a - self.mdp.first_option  # the plan suffix's first skill
        if t.terminated or t.truncated:
            info["is_success"] = bool(t.success)
            info["failure"] = t.failure.type if t.failure is not None else ""
        if not np.all(np.isfinite(obs)):
            raise FloatingPointError(f"non-finite observation after action {a}: {obs}")
        return obs, t.reward, t.terminated, t.truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return self.task.world.render(self.task.camera)

    def close(self) -> None:
        self.task.close()


__all__ = [
    "ENV_IDS",
    "GRIPPER_NAMES",
    "OptionOracle",
    "RecoveryEnv",
    "RecoveryMDP",
    "StateValue",
    "run_recovery",
]
