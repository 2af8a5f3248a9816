"""A trained policy and its files, in formats that cannot carry code.

A run keeps its network as a torch state dict (``policy.pth``, read back with
``torch.load(weights_only=True)``) and its observation normalisation as plain arrays
(``normalizer.npz``, read with ``allow_pickle=False``); a checkpoint adds the optimizer's
state dict (``optimizer.pth``, ``weights_only`` too). The PPO model around them is rebuilt
from the run's own config (:func:`make_ppo`), never unpickled: Stable-Baselines3's
``model.zip`` and VecNormalize's ``.pkl`` unpickle when loaded, so a file from elsewhere
could run code. Runs of rc_bullet 0.1.0 hold those: :mod:`rc_bullet.legacy` converts them,
the only code that unpickles, behind an explicit flag.
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize

from rc_bullet import rundir
from rc_bullet.config import TrainConfig
from rc_bullet.files import atomic_write
from rc_bullet.preconditions import Preconditions
from rc_bullet.vocab import METHOD_MODES, Mode

_NORMALIZER_ARRAYS = ("obs_mean", "obs_var", "obs_count", "ret_mean", "ret_var", "ret_count")
_NORMALIZER_SCALARS = ("clip_obs", "clip_reward", "gamma", "epsilon")


class PolicyFileError(ValueError):
    """A run's policy files are missing, of the old pickle format, or malformed."""


class Spaces(gym.Env):
    """Only the spaces, so a model and its normalisation can be built without a task."""

    def __init__(self, obs_size: int, n_actions: int) -> None:
        self.obs_size = obs_size
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_size,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(n_actions)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        return np.zeros(self.obs_size, np.float32), {}

    def step(self, action: Any):
        raise NotImplementedError


def make_ppo(cfg: TrainConfig, env: VecEnv, tensorboard_log: str | None = None) -> PPO:
    """The PPO model of ``cfg`` (the paper's settings by default) on ``env``."""
    p = cfg.ppo
    act = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[p.activation]
    return PPO(
        "MlpPolicy",
        env,
        learning_rate=p.learning_rate,
        n_steps=p.n_steps,
        batch_size=p.batch_size,
        n_epochs=p.n_epochs,
        gamma=p.gamma,
        gae_lambda=p.gae_lambda,
        clip_range=p.clip_range,
        ent_coef=p.ent_coef,
        vf_coef=p.vf_coef,
        max_grad_norm=p.max_grad_norm,
        policy_kwargs={
            "net_arch": {"pi": list(p.net_arch), "vf": list(p.net_arch)},
            "activation_fn": act,
        },
        tensorboard_log=tensorboard_log,
        seed=cfg.seed,
        device="cpu",
        verbose=0,
    )


def _torch_bytes(obj: Any) -> bytes:
    buf = io.BytesIO()
    torch.save(obj, buf)
    return buf.getvalue()


def save_policy(model: PPO, normalizer: VecNormalize, directory: Path, optimizer: bool) -> None:
    """Write ``policy.pth`` and ``normalizer.npz`` (and ``optimizer.pth``) into ``directory``,
    each atomically."""
    atomic_write(directory / rundir.MODEL, _torch_bytes(model.policy.state_dict()))
    if optimizer:
        state = model.policy.optimizer.state_dict()
        atomic_write(directory / rundir.OPTIMIZER, _torch_bytes(state))
    n = normalizer
    obs_rms: Any = n.obs_rms
    arrays = {
        "obs_mean": obs_rms.mean, "obs_var": obs_rms.var, "obs_count": obs_rms.count,
        "ret_mean": n.ret_rms.mean, "ret_var": n.ret_rms.var, "ret_count": n.ret_rms.count,
        "clip_obs": n.clip_obs, "clip_reward": n.clip_reward, "gamma": n.gamma,
        "epsilon": n.epsilon, "norm_obs": n.norm_obs, "norm_reward": n.norm_reward,
    }  # fmt: skip
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})  # type: ignore[arg-type]
    atomic_write(directory / rundir.NORMALIZER, buf.getvalue())


def _load_tensors(path: Path) -> Any:
    if not path.is_file():
        raise PolicyFileError(f"{path}: missing (is the run complete?)")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many kinds on a corrupt or foreign file
        raise PolicyFileError(f"{path}: not a torch state dict of plain tensors ({e})") from None


def load_weights(model: PPO, directory: Path, optimizer: bool = False) -> None:
    """Put ``directory``'s weights (and optimizer state) into ``model``, whose architecture
    the run's config built; a mismatch is a :class:`PolicyFileError` naming the file."""
    _put(model.policy, _load_tensors(directory / rundir.MODEL), directory / rundir.MODEL)
    if optimizer:
        path = directory / rundir.OPTIMIZER
        _put(model.policy.optimizer, _load_tensors(path), path)


def _put(target: Any, state: Any, path: Path) -> None:
    try:
        target.load_state_dict(state)
    except (RuntimeError, KeyError, ValueError, TypeError) as e:
        raise PolicyFileError(f"{path}: does not fit the run's model ({e})") from None


def load_normalizer(directory: Path, venv: VecEnv, obs_size: int) -> VecNormalize:
    """The observation normalisation of ``directory/normalizer.npz`` around ``venv``."""
    path = directory / rundir.NORMALIZER
    if not path.is_file():
        raise PolicyFileError(f"{path}: missing (is the run complete?)")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: np.asarray(z[k]) for k in z.files}
    except Exception as e:
        raise PolicyFileError(f"{path}: not a normalisation file ({e})") from None
    names = (*_NORMALIZER_ARRAYS, *_NORMALIZER_SCALARS, "norm_obs", "norm_reward")
    missing = [k for k in names if k not in data]
    if missing:
        raise PolicyFileError(f"{path}: lacks {missing}")
    if data["obs_mean"].shape != (obs_size,) or data["obs_var"].shape != (obs_size,):
        raise PolicyFileError(f"{path}: statistics of {data['obs_mean'].shape}, need ({obs_size},)")
    for k in names:
        if data[k].dtype.kind not in "fib" or not np.all(np.isfinite(data[k])):
            raise PolicyFileError(f"{path}: {k} must be finite numbers")
    if np.any(data["obs_var"] < 0) or np.any(data["ret_var"] < 0):
        raise PolicyFileError(f"{path}: a variance is negative")
    n = VecNormalize(
        venv,
        norm_obs=bool(data["norm_obs"]),
        norm_reward=bool(data["norm_reward"]),
        clip_obs=float(data["clip_obs"]),
        clip_reward=float(data["clip_reward"]),
        gamma=float(data["gamma"]),
        epsilon=float(data["epsilon"]),
    )
    obs_rms: Any = n.obs_rms  # one array space: a RunningMeanStd
    obs_rms.mean, obs_rms.var = data["obs_mean"], data["obs_var"]
    obs_rms.count = float(data["obs_count"])
    n.ret_rms.mean, n.ret_rms.var = data["ret_mean"], data["ret_var"]
    n.ret_rms.count = float(data["ret_count"])
    return n


def refuse_legacy(directory: Path) -> None:
    """Refuse a directory that holds 0.1.0's pickled policy files only, naming the converter."""
    legacy = directory / rundir.LEGACY_MODEL
    if legacy.exists() and not (directory / rundir.MODEL).exists():
        raise PolicyFileError(
            f"{directory}: a run of rc_bullet 0.1.0 ({rundir.LEGACY_MODEL}, "
            f"{rundir.LEGACY_NORMALIZER}: pickle, which runs code when loaded); if you trust "
            f"where it came from, convert it: rc-bullet convert-run {directory} --trust-pickle"
        )


@dataclass
class Policy:
    """A trained recovery policy read from a run directory."""

    run: Path
    cfg: TrainConfig
    model: PPO
    normalizer: VecNormalize
    preconditions: Preconditions | None

    @property
    def mode(self) -> Mode:
        return METHOD_MODES[self.cfg.method]

    def act(self, obs: np.ndarray) -> int:
        x = self.normalizer.normalize_obs(np.asarray(obs, dtype=np.float32)[None])
        action, _ = self.model.predict(x, deterministic=True)
        return int(np.asarray(action).reshape(-1)[0])

    def finisher(self) -> Callable[[np.ndarray], int] | None:
        """PP runs the plan suffix its preconditions rate best at the end of its primitives
        (a function of the privileged state, ``Task.privileged_state``)."""
        pre = self.preconditions
        if pre is None:
            return None
        return lambda state: int(np.argmax(pre.predict(state)))


def load_policy(run: str | Path, directory: str | Path | None = None) -> Policy:
    """The policy of ``run`` (its weights from ``directory``, default the run itself; its
    checkpoint's with ``RUN/checkpoint``), the model rebuilt from the run's config, its
    normalisation and, for PP, its precondition models. Nothing is unpickled."""
    from rc_bullet.tasks import TASK_CLASSES

    run = Path(run)
    cfg = rundir.read_config(run)
    rundir.check_version(run, cfg.task)
    where = Path(directory) if directory is not None else run
    refuse_legacy(where)
    weights = _load_tensors(where / rundir.MODEL)
    try:  # the spaces from the weights: the first layer's inputs, the action head's outputs
        n_obs = int(weights["mlp_extractor.policy_net.0.weight"].shape[1])
        n_actions = int(weights["action_net.weight"].shape[0])
    except (KeyError, TypeError, AttributeError, IndexError) as e:
        raise PolicyFileError(f"{where / rundir.MODEL}: not a recovery policy ({e})") from None
    venv = DummyVecEnv([lambda: Spaces(n_obs, n_actions)])
    with warnings.catch_warnings():  # the one-env rollout buffer's size: no training here
        warnings.simplefilter("ignore", UserWarning)
        model = make_ppo(cfg, venv)
    _put(model.policy, weights, where / rundir.MODEL)  # read once, above
    normalizer = load_normalizer(where, venv, n_obs)
    normalizer.training, normalizer.norm_reward = False, False
    pre = None
    if cfg.method == "pp":
        n_skills = len(TASK_CLASSES[cfg.task].skill_names)
        pre = Preconditions.load(run / rundir.PRECONDITIONS, n_skills)
    return Policy(run, cfg, model, normalizer, pre)


__all__ = [
    "Policy",
    "PolicyFileError",
    "Spaces",
    "load_normalizer",
    "load_policy",
    "load_weights",
    "make_ppo",
    "refuse_legacy",
    "save_policy",
]
