"""Run a trained recovery on a robot: NumPy only, no simulator, no pickle.

``rc-bullet export RUN --out FILE.npz`` writes a trained policy as plain arrays and JSON (see
:mod:`rc_bullet.export`). This module reads it back with ``np.load(allow_pickle=False)`` and
imports nothing but NumPy, so it runs wherever the robot's own controller runs::

    rec = Recoverer.load("shelf_rc.npz", task="shelf", task_version=4)
    rec.reset()                              # a new failure was detected
    while True:
        action = rec.act(observation)        # fields in rec.observation_fields order
        if action.kind == "option":          # hand back to the nominal plan from
            run_nominal_suffix(action.skill)  # this skill on: the recovery ends here
            break
        if action.kind == "primitive":       # move the end effector, in ITS OWN frame
            move_ee(action.translation, action.rotation, action.duration_s)
        else:                                # "gripper" (RLR only)
            set_gripper(action.gripper)
        if rec.budget_left == 0:             # truncated: the recovery failed
            break

A primitive moves the TCP goal by ``translation`` (m, TCP frame) or turns it by the rotation
vector ``rotation`` (rad, TCP frame), reaching the new goal linearly over the first half of
``duration_s`` and holding it for the rest, the gripper command kept. An option runs the
nominal plan's suffix from skill ``skill`` (index ``option``) to the end of the task.

The file is checked when loaded: a truncated or altered export fails its checksum, and one
made for another task or task version is refused by name.
"""

from __future__ import annotations

import hashlib
import json
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rc_bullet.vocab import ActionKind

EXPORT_FORMAT = 1
_META = "meta_json"
_CHECKSUM = "sha256"


class ExportError(ValueError):
    """An export file is unreadable, altered, or for another task or task version."""


@dataclass(frozen=True)
class RecoveryAction:
    """One action of the recovery policy, for the robot's controller to execute.

    ``index`` is the action's index in the policy's action space, ``name`` its label (``+z``,
    ``open``, ``option Place``). A ``primitive`` has ``translation`` (m) and ``rotation``
    (rad, rotation vector), both in the END-EFFECTOR (TCP) frame, and ``duration_s``; a
    ``gripper`` action (RLR) has ``gripper`` "open" or "close"; an ``option`` has the plan
    suffix's first skill, ``option`` (its index) and ``skill`` (its name), and ends the
    recovery.
    """

    index: int
    name: str
    kind: ActionKind
    translation: np.ndarray | None = None
    rotation: np.ndarray | None = None
    duration_s: float | None = None
    gripper: str | None = None
    option: int | None = None
    skill: str | None = None

    @property
    def terminal(self) -> bool:
        """True for an option: the nominal plan takes over to the end of the episode."""
        return self.kind == "option"


def export_digest(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 over every array's name, dtype, shape and bytes (the checksum itself aside)."""
    h = hashlib.sha256()
    for name in sorted(arrays):
        if name == _CHECKSUM:
            continue
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _activation(name: str):
    if name == "tanh":
        return np.tanh
    if name == "relu":
        return lambda x: np.maximum(x, 0.0)
    raise ExportError(f"unknown activation {name!r} (tanh or relu)")


class Recoverer:
    """A trained recovery policy loaded from an export file (:meth:`load`).

    Attributes:
        task, task_version, method: what the policy was trained for.
        observation_fields: ``(name, size, unit)`` of each observation entry group, in order.
        option_names: the skill each nominal option starts the plan suffix from.
        action_names: every action's label, in action-index order.
        max_primitives: primitives before a recovery is truncated (a failure).
    """

    def __init__(self, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        self.meta = meta
        self.task: str = meta["task"]
        self.task_version: int = int(meta["task_version"])
        self.method: str = meta["method"]
        self.observation_fields: tuple[tuple[str, int, str], ...] = tuple(
            (str(n), int(k), str(u)) for n, k, u in meta["observation_fields"]
        )
        self.option_names: tuple[str, ...] = tuple(meta["option_names"])
        self.action_names: tuple[str, ...] = tuple(meta["action_names"])
        self.primitive_names: tuple[str, ...] = tuple(meta["primitive_names"])
        self.gripper_names: tuple[str, ...] = tuple(meta["gripper_names"])
        self.max_primitives: int = int(meta["max_primitives"])
        self.primitive_duration_s: float = float(meta["primitive_duration_s"])
        self.obs_size = sum(k for _, k, _ in self.observation_fields)
        self._mean = arrays["obs_mean"].astype(np.float64)
        self._std = np.sqrt(arrays["obs_var"].astype(np.float64) + float(meta["obs_epsilon"]))
        self._clip = float(meta["obs_clip"])
        n_layers = int(meta["hidden_layers"])
        self._layers = [
            (arrays[f"pi_w{i}"].astype(np.float32), arrays[f"pi_b{i}"].astype(np.float32))
            for i in range(n_layers)
        ]
        self._head = (arrays["action_w"].astype(np.float32), arrays["action_b"].astype(np.float32))
        self._act_fn = _activation(meta["activation"])
        self._translation = arrays["primitive_translation"].astype(np.float64)
        self._rotation = arrays["primitive_rotation"].astype(np.float64)
        sizes = [
            (self._mean.shape, (self.obs_size,)),
            (self._head[0].shape[0:1], (len(self.action_names),)),
            (self._translation.shape, (len(self.primitive_names), 3)),
        ]
        for got, want in sizes:
            if got != want:
                raise ExportError(f"export arrays do not fit its description: {got} != {want}")
        self.first_option = len(self.action_names) - len(self.option_names)
        self.budget_left = self.max_primitives

    @classmethod
    def load(
        cls, path: str | Path, task: str | None = None, task_version: int | None = None
    ) -> Recoverer:
        """Read and check an export; ``task`` / ``task_version``, when given, must match."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except FileNotFoundError:
            raise ExportError(f"{path}: no such export file") from None
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
            msg = f"{path}: truncated or corrupt, not a readable export ({e})"
            raise ExportError(msg) from None
        if _CHECKSUM not in arrays or _META not in arrays:
            raise ExportError(f"{path}: not an rc_bullet policy export (no checksum)")
        if str(arrays[_CHECKSUM]) != export_digest(arrays):
            raise ExportError(f"{path}: checksum mismatch (truncated or altered)")
        meta = json.loads(str(arrays[_META]))
        if meta.get("format_version") != EXPORT_FORMAT:
            raise ExportError(f"{path}: export format {meta.get('format_version')} unsupported")
        if task is not None and meta["task"] != task:
            raise ExportError(f"{path}: exported for task {meta['task']!r}, not {task!r}")
        if task_version is not None and int(meta["task_version"]) != task_version:
            raise ExportError(
                f"{path}: exported for {meta['task']} version {meta['task_version']}, this "
                f"needs version {task_version}; export a policy trained on the current task"
            )
        return cls(arrays, meta)

    def reset(self) -> None:
        """Start a new recovery (a failure was just detected): the primitive budget refills."""
        self.budget_left = self.max_primitives

    def _check(self, observation: Any) -> np.ndarray:
        obs = np.asarray(observation, dtype=np.float64).reshape(-1)
        if obs.shape != (self.obs_size,):
            raise ValueError(
                f"observation has {obs.size} entries, expected {self.obs_size} "
                f"({', '.join(f'{n}[{k}]' for n, k, _ in self.observation_fields)})"
            )
        if not np.isfinite(obs).all():
            start = 0
            for name, k, _ in self.observation_fields:
                if not np.isfinite(obs[start : start + k]).all():
                    raise ValueError(f"observation field {name!r} is not finite")
                start += k
        return obs

    def logits(self, observation: Any) -> np.ndarray:
        """The policy's action logits at ``observation`` (normalised as in training)."""
        # the same float32 cast and float64 normalisation as VecNormalize, then float32 layers
        obs = self._check(observation).astype(np.float32)
        x = np.clip((obs - self._mean) / self._std, -self._clip, self._clip)
        h = x.astype(np.float32)
        for w, b in self._layers:
            h = self._act_fn(h @ w.T + b)
        return h @ self._head[0].T + self._head[1]

    def act(self, observation: Any) -> RecoveryAction:
        """The deterministic action at ``observation``; raises ``ValueError`` for an
        observation of the wrong length (naming the expected one) or with a non-finite
        field (naming it), and ``RuntimeError`` once the primitive budget is spent."""
        if self.budget_left <= 0:
            raise RuntimeError(
                f"the recovery used its {self.max_primitives} primitives: it failed; "
                "call reset() at the next failure"
            )
        return self.action(int(np.argmax(self.logits(observation))))

    def action(self, index: int) -> RecoveryAction:
        """The :class:`RecoveryAction` of action ``index`` (counts against the budget)."""
        if not 0 <= index < len(self.action_names):
            raise ValueError(f"action {index} out of range 0..{len(self.action_names) - 1}")
        name = self.action_names[index]
        if index >= self.first_option:
            k = index - self.first_option
            skill = self.option_names[k]
            return RecoveryAction(index, f"option {skill}", "option", option=k, skill=skill)
        self.budget_left -= 1
        n_prim = len(self.primitive_names)
        if index < n_prim:
            return RecoveryAction(
                index,
                name,
                "primitive",
                translation=self._translation[index].copy(),
                rotation=self._rotation[index].copy(),
                duration_s=self.primitive_duration_s,
            )
        return RecoveryAction(index, name, "gripper", gripper=self.gripper_names[index - n_prim])


def rotation_vector(quat: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle, rad) of a unit quaternion ``(x, y, z, w)``."""
    q = np.asarray(quat, dtype=float)
    q = q / np.linalg.norm(q)
    if q[3] < 0:
        q = -q
    s = float(np.linalg.norm(q[:3]))
    if s < 1e-12:
        return np.zeros(3)
    return q[:3] / s * 2.0 * math.atan2(s, float(q[3]))


__all__ = [
    "EXPORT_FORMAT",
    "ExportError",
    "Recoverer",
    "RecoveryAction",
    "export_digest",
    "rotation_vector",
]
