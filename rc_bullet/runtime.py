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
import os
import stat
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
    """An export file is unreadable, altered, malformed, or for another task or task version;
    the one line names the field."""


# what :meth:`Recoverer.load` accepts (an export outside them is refused, naming the field)
MAX_FILE_BYTES = 64 * 2**20  # the file on disk
MAX_ARRAY_BYTES = 64 * 2**20  # one array, as declared before anything is decompressed
MAX_TOTAL_BYTES = 256 * 2**20  # all arrays together, as declared
MAX_LAYERS = 8
MAX_PRIMITIVES = 1000  # a recovery's primitive budget
MAX_TRANSLATION_M = 0.1  # one primitive's TCP translation
MAX_ROTATION_RAD = math.pi  # one primitive's TCP rotation
MAX_DURATION_S = 10.0  # one primitive's duration
_META_TYPES: dict[str, type | tuple[type, ...]] = {
    "task": str, "task_version": int, "method": str, "observation_fields": list,
    "option_names": list, "action_names": list, "primitive_names": list, "gripper_names": list,
    "max_primitives": int, "primitive_duration_s": (int, float), "hidden_layers": int,
    "activation": str, "obs_epsilon": (int, float), "obs_clip": (int, float),
}  # fmt: skip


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
        _check_meta(meta)
        _check_arrays(arrays, meta)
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
        _check_container(path)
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
        try:
            meta = json.loads(str(arrays[_META]))
        except (ValueError, RecursionError) as e:
            raise ExportError(f"{path}: {_META} is not valid JSON ({e})") from None
        if not isinstance(meta, dict):
            raise ExportError(f"{path}: {_META} must be a JSON object")
        if meta.get("format_version") != EXPORT_FORMAT:
            raise ExportError(f"{path}: export format {meta.get('format_version')} unsupported")
        if task is not None and meta["task"] != task:
            raise ExportError(f"{path}: exported for task {meta['task']!r}, not {task!r}")
        if task_version is not None and int(meta["task_version"]) != task_version:
            raise ExportError(
                f"{path}: exported for {meta['task']} version {meta['task_version']}, this "
                f"needs version {task_version}; export a policy trained on the current task"
            )
        try:
            return cls(arrays, meta)
        except ExportError as e:
            raise ExportError(f"{path}: {e}") from None
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as e:
            raise ExportError(f"{path}: malformed export ({type(e).__name__}: {e})") from None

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


def _check_container(path: Path) -> None:
    """A regular file of a sane size whose arrays declare sane sizes: nothing is
    decompressed (no zip bomb) and nothing blocks (no FIFO) before this holds."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise ExportError(f"{path}: no such export file") from None
    except OSError as e:
        raise ExportError(f"{path}: cannot be read ({e.strerror or e})") from None
    if not stat.S_ISREG(st.st_mode):
        raise ExportError(f"{path}: not a regular file")
    if st.st_size > MAX_FILE_BYTES:
        raise ExportError(f"{path}: {st.st_size} bytes, more than an export's {MAX_FILE_BYTES}")
    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as e:
        raise ExportError(f"{path}: truncated or corrupt, not a readable export ({e})") from None
    for info in infos:
        if not info.filename.endswith(".npy") or info.file_size > MAX_ARRAY_BYTES:
            raise ExportError(
                f"{path}: member {info.filename!r} ({info.file_size} bytes declared) is not an "
                f"array of at most {MAX_ARRAY_BYTES} bytes"
            )
    if sum(i.file_size for i in infos) > MAX_TOTAL_BYTES:
        raise ExportError(f"{path}: its arrays declare more than {MAX_TOTAL_BYTES} bytes")


def _check_meta(meta: dict[str, Any]) -> None:
    for key, kind in _META_TYPES.items():
        value = meta.get(key)
        if not isinstance(value, kind) or isinstance(value, bool):
            raise ExportError(f"meta.{key}: missing or not a {kind}")
    for key in ("option_names", "action_names", "primitive_names", "gripper_names"):
        if not all(isinstance(x, str) for x in meta[key]):
            raise ExportError(f"meta.{key}: must be a list of names")
    fields = meta["observation_fields"]
    if not fields or not all(
        isinstance(f, list) and len(f) == 3 and isinstance(f[0], str)
        and isinstance(f[1], int) and not isinstance(f[1], bool) and 1 <= f[1] <= 10_000
        for f in fields
    ):  # fmt: skip
        raise ExportError("meta.observation_fields: must be [name, size >= 1, unit] each")
    n = len(meta["primitive_names"]) + len(meta["gripper_names"]) + len(meta["option_names"])
    if n != len(meta["action_names"]) or len(meta["gripper_names"]) not in (0, 2):
        raise ExportError(
            f"meta.action_names: {len(meta['action_names'])} names, but primitives, gripper "
            f"and options make {n}"
        )
    checks = {
        "max_primitives": 1 <= meta["max_primitives"] <= MAX_PRIMITIVES,
        "primitive_duration_s": 0 < meta["primitive_duration_s"] <= MAX_DURATION_S,
        "hidden_layers": 1 <= meta["hidden_layers"] <= MAX_LAYERS,
        "activation": meta["activation"] in ("tanh", "relu"),
        "obs_epsilon": 0 < meta["obs_epsilon"] < 1,
        "obs_clip": 0 < meta["obs_clip"] <= 1e6,
    }
    for key, ok in checks.items():
        if not ok:
            raise ExportError(f"meta.{key}: {meta[key]!r} is out of range")


def _check_arrays(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    n_layers, n_obs = meta["hidden_layers"], sum(f[1] for f in meta["observation_fields"])
    names = ["obs_mean", "obs_var", "action_w", "action_b", "primitive_translation",
             "primitive_rotation"] + [f"pi_{k}{i}" for i in range(n_layers) for k in "wb"]
    for name in names:  # fmt: skip
        a = arrays.get(name)
        if a is None or a.dtype.kind != "f":
            raise ExportError(f"array {name}: missing or not floating point")
        if not np.all(np.isfinite(a)):
            raise ExportError(f"array {name}: not finite")
    if arrays["obs_var"].shape != (n_obs,) or np.any(arrays["obs_var"] < 0):
        raise ExportError(f"array obs_var: must be {n_obs} variances >= 0")
    width = n_obs
    for i in range(n_layers):
        w, b = arrays[f"pi_w{i}"], arrays[f"pi_b{i}"]
        if w.ndim != 2 or w.shape[1] != width or b.shape != (w.shape[0],):
            raise ExportError(f"array pi_w{i}: shape {w.shape} does not follow layer {i - 1}")
        width = w.shape[0]
    head, bias = arrays["action_w"], arrays["action_b"]
    n_actions = len(meta["action_names"])
    if head.shape != (n_actions, width) or bias.shape != (n_actions,):
        raise ExportError(f"array action_w: shape {head.shape}, need ({n_actions}, {width})")
    for name, bound in (("primitive_translation", MAX_TRANSLATION_M),
                        ("primitive_rotation", MAX_ROTATION_RAD)):  # fmt: skip
        a = arrays[name]
        if a.shape != (len(meta["primitive_names"]), 3):
            raise ExportError(f"array {name}: shape {a.shape}, need one 3-vector a primitive")
        if np.any(np.linalg.norm(a, axis=1) > bound + 1e-9):
            raise ExportError(f"array {name}: a primitive moves more than {bound} per step")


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
