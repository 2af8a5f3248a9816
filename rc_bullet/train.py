"""Training a recovery policy with Stable-Baselines3 PPO: RC, Lazy RC, PP and RLR.

Training writes a run directory (:mod:`rc_bullet.rundir` has its format). The budget
``timesteps`` counts simulated control steps (nominal options included, lazy rewards free),
so PPO is stopped by a callback, not by its own action count.
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

from rc_bullet import rundir
from rc_bullet.config import TrainConfig
from rc_bullet.discovery import FailureDataset, check_states
from rc_bullet.envs import RecoveryEnv
from rc_bullet.episodes import LAZY, stream_rng
from rc_bullet.evaluate import score_records
from rc_bullet.files import (
    assembled_dir,
    locked,
    read_json,
    recover_assembled,
    remove_torn_files,
    write_json,
)
from rc_bullet.lazy import OptionClassifiers
from rc_bullet.policy import (
    Policy,
    load_normalizer,
    load_weights,
    make_ppo,
    refuse_legacy,
    save_policy,
)
from rc_bullet.preconditions import Preconditions
from rc_bullet.progress import Progress
from rc_bullet.software import versions
from rc_bullet.tasks import TASK_CLASSES
from rc_bullet.vocab import METHOD_MODES, OPTION_MODES

# TrainConfig fields a resume may change: the budget, and what affects speed only
RESUMABLE_CHANGES = ("timesteps", "max_worlds")


class _Count(BaseCallback):
    """Counts simulated control steps from ``info`` and stops PPO at the budget; at each
    rollout's end refits the Lazy RC classifiers and logs the rollout (progress.jsonl,
    TensorBoard)."""

    def __init__(self, trainer: Trainer) -> None:
        super().__init__()
        self.t = trainer
        self._reset_rollout()

    def _reset_rollout(self) -> None:
        self.options: Counter[int] = Counter()
        self.kinds: Counter[str] = Counter()
        self.episodes = self.successes = self.real_episodes = self.real_successes = 0

    def _on_step(self) -> bool:
        t = self.t
        for info in self.locals["infos"]:
            t.sim_steps += int(info["sim_steps"])
            self.kinds[info["kind"]] += 1
            if "option" in info:
                self.options[int(info["option"])] += 1
            if "is_success" in info:
                self.episodes += 1
                self.successes += bool(info["is_success"])
                if info["kind"] != "lazy":
                    self.real_episodes += 1
                    self.real_successes += bool(info["is_success"])
        if t.pbar is not None:
            t.pbar.update_to(t.sim_steps)
        return t.sim_steps < t.cfg.timesteps

    def _on_rollout_end(self) -> None:
        t = self.t
        row: dict[str, Any] = {
            "sim_steps": t.sim_steps,
            "actions": int(self.model.num_timesteps),
            "episodes": self.episodes,
            "success_rate": self.successes / self.episodes if self.episodes else None,
            "real_success_rate": (
                self.real_successes / self.real_episodes if self.real_episodes else None
            ),
            "kinds": dict(self.kinds),
            "options": [self.options.get(k, 0) for k in range(t.n_options)],
            "wall_s": round(time.perf_counter() - t.start_wall, 2),
        }
        if t.oracle is not None:
            t.oracle.refit()
            row["lazy"] = t.oracle.log()
            for k, s in enumerate(row["lazy"]):
                for key in ("precision", "recall", "hit_rate", "steps_saved"):
                    self.logger.record(f"lazy/option{k}_{key}", s[key])
        self.logger.record("rc/sim_steps", t.sim_steps)
        if row["real_success_rate"] is not None:
            self.logger.record("rc/train_success", row["real_success_rate"])
        for k, n in enumerate(row["options"]):
            self.logger.record(f"rc/option{k}_count", n)
        rundir.append_progress(t.out, row)
        self._reset_rollout()


class _Every(BaseCallback):
    """Calls ``action`` (which moves the next due point on) whenever ``due()`` holds:
    learning-curve scoring and checkpointing."""

    def __init__(self, due: Callable[[], bool], action: Callable[[], None]) -> None:
        super().__init__()
        self.due, self.action = due, action

    def _on_step(self) -> bool:
        if self.due():
            self.action()
        return True


class Trainer:
    """One training run (see the module docstring for what it writes)."""

    def __init__(self, cfg: TrainConfig, out: str | Path, progress: bool = True) -> None:
        if not cfg.failures:
            raise ValueError("TrainConfig.failures: name a failure dataset directory")
        self.cfg, self.out = cfg, Path(out)
        self.progress = progress
        self.dataset = FailureDataset(cfg.failures)
        check_states(self.dataset)  # before this process parses any of its states
        if self.dataset.task_name != cfg.task:
            raise ValueError(
                f"{cfg.failures} is a {self.dataset.task_name!r} dataset, not {cfg.task!r}"
            )
        self.mode = METHOD_MODES[cfg.method]
        self.sim_steps = 0
        self.curve: list[dict[str, float]] = []
        self.next_eval = 0
        self.next_checkpoint = cfg.checkpoint_every
        self.pbar: Progress | None = None
        self.curve_s = 0.0  # wall time spent scoring the learning curve
        self.prior_wall = {"training_s": 0.0, "curve_s": 0.0}  # before a resume
        self.start_wall = time.perf_counter()
        self.oracle: OptionClassifiers | None = None
        self.preconditions: Preconditions | None = None
        self.resumes = 0  # how many times this run was resumed (from the checkpoint)

    # -- building ------------------------------------------------------------------------------

    def _setup(self) -> None:
        cfg = self.cfg
        torch.set_num_threads(cfg.torch_threads)
        n_skills = len(TASK_CLASSES[cfg.task].skill_names)
        if cfg.method == "lazy-rc":
            rng = stream_rng(cfg.seed, LAZY)
            self.oracle = OptionClassifiers(n_skills, cfg.lazy, rng, seed=cfg.seed)
        if cfg.method == "pp":
            pre_dir = self.out / rundir.PRECONDITIONS
            if pre_dir.exists():
                self.preconditions = Preconditions.load(pre_dir, n_skills)
            else:
                self.preconditions, report = Preconditions.fit(
                    self.dataset.trajectories(), n_skills, cfg.pp, cfg.seed
                )
                with assembled_dir(pre_dir) as tmp:
                    self.preconditions.save(tmp)
                    write_json(tmp / "report.json", report)

        n_envs = cfg.ppo.n_envs
        n_train = len(self.dataset.subset("train"))

        def make(i: int) -> Callable[[], RecoveryEnv]:
            return lambda: RecoveryEnv(
                cfg.task,
                self.dataset,
                split="train",
                mode=self.mode,
                cfg=cfg.env,
                max_worlds=cfg.max_worlds,
                oracle=self.oracle,
                reward_model=self.preconditions,
                shard=(i, n_envs) if n_train >= n_envs else None,
            )

        self.venv = DummyVecEnv([make(i) for i in range(n_envs)])
        self.n_options = n_skills if self.mode in OPTION_MODES else 0
        self.eval_env = RecoveryEnv(
            cfg.task, self.dataset, "test", self.mode, cfg.env, cfg.max_worlds
        )

    def _new_model(self) -> tuple[PPO, VecNormalize]:
        cfg = self.cfg
        self.venv.seed(cfg.seed)
        vn = VecNormalize(
            VecMonitor(self.venv), norm_obs=True, norm_reward=False, gamma=cfg.ppo.gamma
        )
        return make_ppo(cfg, vn, str(self.out / rundir.TENSORBOARD)), vn

    def _resumed_model(self, ckpt: Path, state: dict[str, Any]) -> tuple[PPO, VecNormalize]:
        """The checkpoint's model: the config's PPO with the saved weights, optimizer state,
        normalisation and counters (nothing unpickled)."""
        refuse_legacy(ckpt)
        n_obs = int(self.venv.observation_space.shape[0])  # type: ignore[index]
        vn = load_normalizer(ckpt, VecMonitor(self.venv), n_obs)
        model = make_ppo(self.cfg, vn, str(self.out / rundir.TENSORBOARD))
        load_weights(model, ckpt, optimizer=True)
        model.num_timesteps = int(state["num_timesteps"])
        model._n_updates = int(state.get("n_updates", 0))
        return model, vn

    # -- what the callback calls ---------------------------------------------------------------

    def score(self) -> None:
        """One learning-curve point: deterministic recovery success on the test split."""
        t = time.perf_counter()
        policy = Policy(self.out, self.cfg, self.model, self.vn, self.preconditions)
        rate, steps = score_records(self.eval_env, policy.act, policy.finisher())
        self.curve_s += time.perf_counter() - t
        self.curve.append({"sim_steps": self.sim_steps, "test_success": rate, "eval_steps": steps})
        rundir.write_curve(self.out, self.curve)
        self.next_eval = (self.sim_steps // self.cfg.eval_every + 1) * self.cfg.eval_every

    def checkpoint(self) -> None:
        """Write the latest checkpoint atomically (a directory swapped for the old one)."""
        with assembled_dir(self.out / rundir.CHECKPOINT, replace=True) as tmp:
            save_policy(self.model, self.vn, tmp, optimizer=True)
            write_json(
                tmp / rundir.CHECKPOINT_STATE,
                {
                    "sim_steps": self.sim_steps,
                    "num_timesteps": int(self.model.num_timesteps),
                    "n_updates": int(self.model._n_updates),
                    "curve": self.curve,
                    "next_eval": self.next_eval,
                    "resumes": self.resumes,
                    "wall": self.wall(),
                },
            )
            if self.oracle is not None:
                self.oracle.save(tmp / rundir.LAZY)
        every = self.cfg.checkpoint_every
        self.next_checkpoint = (self.sim_steps // every + 1) * every

    def wall(self) -> dict[str, float]:
        """Wall time so far (s), all sessions of the run: training (simulation, PPO updates,
        Lazy RC refits) and learning-curve scoring."""
        total = time.perf_counter() - self.start_wall
        return {
            "training_s": round(self.prior_wall["training_s"] + total - self.curve_s, 1),
            "curve_s": round(self.prior_wall["curve_s"] + self.curve_s, 1),
        }

    # -- the run -------------------------------------------------------------------------------

    def run(self, resume: bool = False) -> dict[str, Any]:
        cfg, out = self.cfg, self.out
        out.mkdir(parents=True, exist_ok=True)
        self._setup()
        ckpt = out / rundir.CHECKPOINT
        if resume and ckpt.exists():
            rundir.check_version(out, cfg.task)
            state = _checkpoint_state(ckpt / rundir.CHECKPOINT_STATE)
            self.resumes = int(state["resumes"]) + 1
            self.venv.seed(cfg.seed + 1000 * self.resumes)  # fresh episodes after a resume
            model, vn = self._resumed_model(ckpt, state)
            self.sim_steps = int(state["sim_steps"])
            self.curve = state["curve"]
            self.next_eval = int(state["next_eval"])
            self.prior_wall = {k: float(v) for k, v in state.get("wall", self.prior_wall).items()}
            self.next_checkpoint = (self.sim_steps // cfg.checkpoint_every + 1) * (
                cfg.checkpoint_every
            )
            if self.oracle is not None:
                self.oracle.load(ckpt / rundir.LAZY)
            rundir.drop_progress_after(out, self.sim_steps)
        else:
            model, vn = self._new_model()
            rundir.drop_progress_after(out, 0)  # rows of a session that died before a checkpoint
        self.model, self.vn = model, vn
        # it trains further (its checkpoint read back whole): its old result no longer holds
        rundir.mark_incomplete(out)
        rundir.write_config(out, cfg)
        rundir.write_task(out, cfg.task, TASK_CLASSES[cfg.task].version, self.dataset.task_config)
        if self.progress:
            self.pbar = Progress(
                f"train {cfg.task} {cfg.method} seed {cfg.seed}",
                cfg.timesteps,
                unit="step",
                initial=self.sim_steps,
            )
        try:
            if self.sim_steps < cfg.timesteps:
                model.learn(
                    total_timesteps=10**9,
                    # in this order: the counts the others read come first
                    callback=CallbackList(
                        [
                            _Count(self),
                            _Every(lambda: self.sim_steps >= self.next_eval, self.score),
                            _Every(lambda: self.sim_steps >= self.next_checkpoint, self.checkpoint),
                        ]
                    ),
                    reset_num_timesteps=not resume,
                    tb_log_name="ppo",
                )
        finally:
            if self.pbar is not None:
                self.pbar.close()
        if not self.curve or self.curve[-1]["sim_steps"] < self.sim_steps:
            self.score()
        self.checkpoint()
        save_policy(model, vn, out, optimizer=False)  # whole before result.json says complete
        result = {
            "complete": True,
            "task": cfg.task,
            "method": cfg.method,
            "seed": cfg.seed,
            "sim_steps": self.sim_steps,
            "actions": int(model.num_timesteps),
            "final_test_success": self.curve[-1]["test_success"],
            "wall_s": round(time.perf_counter() - self.start_wall, 1),
            "wall": self.wall(),
            # a resumed run draws fresh episodes, so it is not bit-identical to an uninterrupted one
            "resumes": self.resumes,
            "dataset": self.dataset.digest,  # which failures, once the files are gone
            "software": versions(),
        }
        if self.oracle is not None:
            result["lazy"] = self.oracle.log()
        rundir.write_result(out, result)
        self.close()
        return result

    def close(self) -> None:
        for env in self.venv.envs:
            env.close()
        self.eval_env.close()


def _checkpoint_state(path: Path) -> dict[str, Any]:
    """A checkpoint's counters, each checked: a defect is a ValueError naming the file and
    the key, never a KeyError from deep in the resume."""
    state = read_json(path, ValueError, "missing (a checkpoint without its counters)")
    if not isinstance(state, dict):
        raise ValueError(f"{path}: not a JSON object")
    for key in ("sim_steps", "num_timesteps", "next_eval", "resumes"):
        if type(state.get(key)) is not int or state[key] < 0:
            raise ValueError(f"{path}: {key}: must be a count, got {state.get(key)!r}")
    if type(state.get("n_updates", 0)) is not int:
        raise ValueError(f"{path}: n_updates: must be a count")
    curve = state.get("curve")
    if not isinstance(curve, list) or not all(
        isinstance(c, dict) and type(c.get("sim_steps")) is int
        and isinstance(c.get("test_success"), (int, float)) for c in curve
    ):  # fmt: skip
        raise ValueError(f"{path}: curve: must be a list of learning-curve points")
    wall = state.get("wall", {})
    if not isinstance(wall, dict) or not all(isinstance(v, (int, float)) for v in wall.values()):
        raise ValueError(f"{path}: wall: must map names to seconds")
    return state


def train(
    cfg: TrainConfig, out: str | Path, resume: bool = False, progress: bool = True
) -> dict[str, Any]:
    """Train ``cfg`` into the run directory ``out``; ``resume`` continues its checkpoint.

    A directory that already holds a different run is refused; a complete run is returned
    as it is.
    """
    out = Path(out)
    trainer = Trainer(cfg, out, progress)  # checks the config and the dataset first
    with locked(out):
        return _train_locked(trainer, cfg, out, resume)


def _train_locked(trainer: Trainer, cfg: TrainConfig, out: Path, resume: bool) -> dict[str, Any]:
    # a process killed mid-save: the checkpoint it was swapping in or out comes back whole
    recover_assembled(out / rundir.CHECKPOINT)
    recover_assembled(out / rundir.PRECONDITIONS)
    remove_torn_files(out)
    if rundir.has_config(out):
        saved = rundir.read_config(out)
        if not resume:
            raise FileExistsError(f"{out} already holds a run; pass --resume to continue it")
        if saved != cfg:
            changed = [
                f.name
                for f in dataclasses.fields(cfg)
                if getattr(saved, f.name) != getattr(cfg, f.name)
                and f.name not in RESUMABLE_CHANGES
                # the same dataset named from another working directory
                and not (
                    f.name == "failures"
                    and Path(saved.failures).resolve() == Path(cfg.failures).resolve()
                )
            ]
            if changed:
                raise ValueError(f"{out}: resume with a different config ({changed})")
        if rundir.is_complete(out) and saved.timesteps >= cfg.timesteps:
            return rundir.read_result(out)
    return trainer.run(resume=resume)


def resume_config(run: str | Path, timesteps: int | None = None) -> TrainConfig:
    """The saved config of ``run`` (with a new budget, to train longer)."""
    cfg = rundir.read_config(run)
    return dataclasses.replace(cfg, timesteps=timesteps) if timesteps else cfg


__all__ = ["Trainer", "resume_config", "train"]
