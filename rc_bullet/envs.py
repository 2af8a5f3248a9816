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
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from rc_bullet.config import EnvConfig
from rc_bullet.discovery import FailureDataset, FailureRecord, check_states, default_failures
from rc_bullet.registration import ENV_IDS
from rc_bullet.skills import PRIMITIVE_NAMES, interpolate, primitive_target, run_plan
from rc_bullet.snapshot import DiskSnapshot, load_snapshot
from rc_bullet.tasks import Task, make_task
from rc_bullet.types import RecoveryResult, Transition
from rc_bullet.vocab import GRIPPER_MODES, MODES, OPTION_MODES, Mode, Split, TransitionKind

GRIPPER_NAMES = ("open", "close")
FRAME_EVERY = 2  # control steps between the pictures of render_mode="rgb_array_list"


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
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; choose one of {MODES}")
        self.task, self.cfg, self.mode = task, cfg or EnvConfig(), mode
        self.oracle, self.reward_model = oracle, reward_model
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
        t = self._simulate(a)
        if self.reward_model is not None and not t.terminated:
            state = self.task.privileged_state(self.observation())
            bonus = np.max(self.reward_model.predict(state))
            t = t._replace(reward=float(np.clip(bonus, 0, 1)))
        return t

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
    and close (14); ``mode="rc-release"`` (the ``rc-release`` method) has the 12 primitives,
    open and close, then the k options (14 + k). Anything else (out of range, non-integer,
    NaN) raises ``ValueError``.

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
    envs; ``None`` = the default set: 30 failures, 24 train and 6 test, discovered on first
    use in 10-60 s, one line on stderr, and cached, see :func:`default_failures`);
    ``split`` ("train", "test", "all"); ``mode``; ``cfg`` (:class:`EnvConfig`);
    ``max_worlds`` (scenes kept built); ``oracle``; ``reward_model``; ``shard`` = (i, n):
    draw only from every n-th record starting at i, so each of n vectorised envs keeps its
    own few scenes built instead of rebuilding one at almost every reset; ``render_mode``
    (``"rgb_array"``: the current picture; ``"rgb_array_list"``: every picture since the last
    ``render()``, one each 2 control steps through primitives and options, 10 a simulated
    second, so ``gymnasium.wrappers.RecordVideo`` shows a whole recovery).

    ## Info
    ``reset``: ``record`` (the failure's id), ``failure_type`` and ``obs_fields`` (the
    observation's field names, in order). ``step``: ``sim_steps`` (control steps simulated),
    ``kind`` (primitive, gripper, option, lazy), ``action``, ``option`` (an option's first
    skill) and, at the episode's end, ``is_success`` and ``failure``.

    ## Copies
    ``copy.deepcopy(env)`` and ``pickle`` give an env of its own (its own physics client) in
    the same state: the same actions give the same observations.

    ## Version History
    - v4 (the shelf only; the cluttered shelf stays v3): the observation in the nominal
      model's frame (``ShelfTask.relative_observation``) with a 3 mm dead band on the finger
      opening (``ShelfTask.opening_band``): the same information about the box as v3's, while
      an unseen can's or bottle's failure states read like the box's. Dynamics, reward and
      actions as v3's.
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

    metadata: dict[str, Any] = {  # noqa: RUF012
        "render_modes": ["rgb_array", "rgb_array_list"],
        "render_fps": 20 // FRAME_EVERY,
    }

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
    ) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(
                f"render_mode {render_mode!r}: choose one of {self.metadata['render_modes']}"
            )
        if isinstance(failures, FailureDataset):  # opened (and checksummed) once, shared
            self.dataset, path = failures, failures.path
        else:
            path = Path(failures) if failures is not None else default_failures(task)
            self.dataset = FailureDataset(path)
            check_states(self.dataset)  # before this process parses any of its states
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
        self.mdp = RecoveryMDP(self.task, cfg, mode, oracle, reward_model)
        self.render_mode = render_mode
        self.action_space = gym.spaces.Discrete(self.mdp.n_actions)
        self.observation_space = gym.spaces.Box(
            -np.inf, np.inf, (self.task.obs_size,), dtype=np.float32
        )
        self.record: FailureRecord | None = None
        self._obs: np.ndarray | None = None
        # what a copy or an unpickled env is rebuilt from (its own world, then the state)
        self._init_args: dict[str, Any] = {
            "task": task, "failures": str(path), "split": split, "mode": mode, "cfg": cfg,
            "max_worlds": max_worlds, "oracle": oracle, "reward_model": reward_model,
            "render_mode": render_mode, "shard": shard,
        }  # fmt: skip
        self._frames: list[np.ndarray] = []
        if render_mode == "rgb_array_list":
            self.task.observers.append(self._grab)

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
        if self.render_mode == "rgb_array_list":
            self._frames = [self._picture()]
        info = {
            "record": self.record.id,
            "failure_type": self.record.type,
            "obs_fields": [name for name, _, _ in self.task.obs_fields],
        }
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

    def render(self) -> Any:
        """``rgb_array``: the current picture (RGB uint8, the task's camera).
        ``rgb_array_list``: every picture since the last call, one each :data:`FRAME_EVERY`
        control steps through primitives and options (10 a simulated second), so a video
        shows a whole recovery."""
        if self.render_mode == "rgb_array":
            return self._picture()
        if self.render_mode == "rgb_array_list":
            frames, self._frames = self._frames, []
            return frames
        return None

    def _picture(self) -> np.ndarray:
        return self.task.world.render(self.task.camera)

    def _grab(self, task: Task) -> None:
        if task.steps % FRAME_EVERY == 0:
            self._frames.append(self._picture())

    def close(self) -> None:
        self.task.close()

    # -- copies and pickles: an env of its own, in the same state ------------------------------

    def __getstate__(self) -> dict[str, Any]:
        """Plain data: the constructor's arguments, the generator, and during an episode the
        world's snapshot as files (scene, ``.bullet`` state, Python-side state)."""
        state: dict[str, Any] = {
            "init": self._init_args,
            "np_random": None if self._np_random is None else self._np_random.bit_generator.state,
            "np_random_seed": self._np_random_seed,
            "record": None if self.record is None else self.record.id,
            "obs": self._obs,
            "primitives": self.mdp.primitives,
            "snapshot": None,
        }
        if self._obs is not None:
            with tempfile.TemporaryDirectory() as tmp:
                # the world continues from what it wrote, as the copy will: the two stay equal
                snap = self.task.world.save_to_disk(Path(tmp) / "snapshot")
                state["snapshot"] = {f.name: f.read_bytes() for f in snap.iterdir()}
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state["init"])  # type: ignore[misc]
        if state["np_random"] is not None:
            self._np_random = np.random.Generator(np.random.PCG64())
            self._np_random.bit_generator.state = state["np_random"]
        self._np_random_seed = state["np_random_seed"]
        if state["snapshot"] is not None:
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / "snapshot"
                path.mkdir()
                for name, data in state["snapshot"].items():
                    (path / name).write_bytes(data)
                self.task.restore(load_snapshot(path))
            self.record = next(r for r in self.records if r.id == state["record"])
            self._obs = state["obs"]
            self.mdp.primitives = state["primitives"]


__all__ = [
    "ENV_IDS",
    "GRIPPER_NAMES",
    "OptionOracle",
    "RecoveryEnv",
    "RecoveryMDP",
    "StateValue",
    "run_recovery",
]
