"""Export a trained run for :mod:`rc_bullet.runtime`: plain arrays and JSON in one ``.npz``.

SB3's ``model.zip`` and VecNormalize's ``.pkl`` unpickle code when loaded; a robot should never
unpickle a file from elsewhere. The export holds the policy network's weights, the observation
normalisation, the observation fields, the action and option names, the primitives' motions and
the task and its version, with a SHA-256 over all of it. PP is not exported: its end-of-budget
choice of plan suffix is a LightGBM model, not the network.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from rc_bullet.config import to_dict
from rc_bullet.envs import GRIPPER_NAMES, RecoveryMDP
from rc_bullet.evaluate import load_policy, task_config_of
from rc_bullet.files import atomic_write
from rc_bullet.runtime import (
    _CHECKSUM,
    _META,
    EXPORT_FORMAT,
    ExportError,
    export_digest,
    rotation_vector,
)
from rc_bullet.skills import PRIMITIVE_NAMES, primitive_target
from rc_bullet.tasks import TASK_CLASSES, make_task
from rc_bullet.types import Pose
from rc_bullet.vocab import GRIPPER_MODES


def export_policy(run: str | Path, out: str | Path) -> dict[str, Any]:
    """Write the policy of ``run`` to ``out`` (``.npz``, atomically); returns its metadata."""
    policy = load_policy(run)
    cfg = policy.cfg
    if cfg.method == "pp":
        raise ValueError(
            f"{run}: PP cannot be exported (its final plan-suffix choice is a LightGBM model); "
            "export an rc, lazy-rc or rlr run"
        )
    task = make_task(cfg.task, task_config_of(policy))  # no world is built until a reset
    mdp = RecoveryMDP(task, cfg.env, policy.mode)  # the action layout (no world is needed)
    state = {k: v.detach().cpu().numpy() for k, v in policy.model.policy.state_dict().items()}
    n_hidden = len(cfg.ppo.net_arch)
    arrays: dict[str, Any] = {}  # Any: numpy's stubs misread **arrays as allow_pickle
    for i in range(n_hidden):
        arrays[f"pi_w{i}"] = state[f"mlp_extractor.policy_net.{2 * i}.weight"]
        arrays[f"pi_b{i}"] = state[f"mlp_extractor.policy_net.{2 * i}.bias"]
    arrays["action_w"] = state["action_net.weight"]
    arrays["action_b"] = state["action_net.bias"]
    rms = policy.normalizer.obs_rms
    if isinstance(rms, dict):
        raise ExportError(f"{run}: dict observations cannot be exported")
    arrays["obs_mean"] = np.asarray(rms.mean, dtype=np.float64)
    arrays["obs_var"] = np.asarray(rms.var, dtype=np.float64)
    motions = [
        primitive_target(Pose(), k, cfg.env.step, cfg.env.turn) for k in range(len(PRIMITIVE_NAMES))
    ]
    arrays["primitive_translation"] = np.array([m.position for m in motions])
    arrays["primitive_rotation"] = np.array([rotation_vector(m.quat) for m in motions])
    if arrays["action_w"].shape[0] != mdp.n_actions:
        raise ValueError(f"{run}: the network has {arrays['action_w'].shape[0]} actions, "
                         f"the task's MDP {mdp.n_actions}")  # fmt: skip
    meta = {
        "format_version": EXPORT_FORMAT,
        "task": cfg.task,
        "task_version": TASK_CLASSES[cfg.task].version,
        "method": cfg.method,
        "train_seed": cfg.seed,
        "run": str(run),
        "observation_fields": [list(f) for f in task.obs_fields],
        "option_names": list(task.skill_names[: mdp.n_options]),
        "action_names": list(mdp.action_names),
        "primitive_names": list(PRIMITIVE_NAMES),
        "gripper_names": list(GRIPPER_NAMES) if policy.mode in GRIPPER_MODES else [],
        "task_config": to_dict(task.cfg),  # to rebuild the same simulated task
        "env_config": to_dict(cfg.env),
        "max_primitives": mdp.max_primitives,
        "primitive_duration_s": cfg.env.primitive_steps / task.cfg.sim.control_hz,
        "primitive_step_m": cfg.env.step,
        "primitive_turn_rad": cfg.env.turn,
        "hidden_layers": n_hidden,
        "activation": cfg.ppo.activation,
        "obs_epsilon": float(policy.normalizer.epsilon),
        "obs_clip": float(policy.normalizer.clip_obs),
    }
    arrays[_META] = np.array(json.dumps(meta, sort_keys=True))
    arrays[_CHECKSUM] = np.array(export_digest(arrays))
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    atomic_write(out, buf.getvalue())
    return meta


__all__ = ["export_policy"]
