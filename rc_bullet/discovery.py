"""Failure discovery: run the nominal plan from random starts, record every detected failure.

A dataset is a directory::

    manifest.json          format, task, seed, counts, the 80/20 split, SHA-256 of every file
    trajectories.npz       the nominal runs: observations every few control steps and at every
                           skill start, the same states' privileged states (PP's inputs,
                           ``Task.privileged_state``), skill ids, run ids and run outcomes
    failures/0000/         one recorded failure: the world snapshot (scene.json, state.bullet,
                           python_state.json, snapshot.json), record.json (type, skill,
                           observation, ...) and state.npz (the physics state, for verify)

Plain formats only (JSON, NPZ, .bullet). The directory is assembled under a hidden sibling
and renamed into place, so an interrupted run leaves nothing that loads.
"""

from __future__ import annotations

import json
import os
import re
import sys
import zipfile
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rc_bullet.config import TaskConfig
from rc_bullet.episodes import SPLIT, episode_rng, stream_rng
from rc_bullet.files import (
    assembled_dir,
    check_files,
    fsync_files,
    json_digest,
    locked,
    manifest_digest,
    read_json,
    read_manifest,
    sha256_file,
)
from rc_bullet.schema import from_dict, to_dict
from rc_bullet.sim import physics_state as _physics_state
from rc_bullet.skills import run_plan
from rc_bullet.snapshot import (
    CHECK_VERSION,
    SNAPSHOT_FILES,
    DiskSnapshot,
    SnapshotError,
    check_restores,
    load_snapshot,
    max_state_difference,
)
from rc_bullet.software import versions
from rc_bullet.tasks import TASK_CLASSES, Task, TaskVersionError, check_task_version, make_task
from rc_bullet.vocab import FAILURE_TYPES

DATASET_FORMAT = 1
RECORD_EVERY = 5  # control steps between recorded trajectory states
TRAIN_FRACTION = 0.8


class DatasetError(ValueError):
    """A failure dataset is missing, corrupt or altered; the message names the file."""


@dataclass(frozen=True)
class FailureRecord:
    """One recorded failure of a dataset (see :class:`FailureDataset`)."""

    id: str
    type: str
    skill: str
    path: Path

    def load(self) -> DiskSnapshot:
        """The failure's snapshot (it carries its scene); checksums verified."""
        return load_snapshot(self.path)


def _write_json(path: Path, data: Any) -> None:
    path.write_text(json.dumps(data, indent=1, sort_keys=True))


def discover(
    task_name: str,
    failures: int,
    seed: int,
    out: str | Path,
    cfg: TaskConfig | None = None,
    max_runs: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Run the nominal plan on fresh episodes until ``failures`` failures are recorded or
    ``max_runs`` (default ``5 * failures``) runs are spent; write the dataset to ``out``.

    Returns the manifest. Deterministic per ``seed``: the same call writes the same bytes.
    """
    if failures < 1:
        raise ValueError(f"failures must be >= 1, got {failures}")
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} already exists; refusing to overwrite a dataset")
    max_runs = 5 * failures if max_runs is None else max_runs
    with locked(out, "failure dataset", beside=True), assembled_dir(out) as tmp:
        manifest = _discover_into(task_name, failures, seed, tmp, cfg, max_runs, progress)
    return manifest


def _discover_into(
    task_name: str,
    failures: int,
    seed: int,
    root: Path,
    cfg: TaskConfig | None,
    max_runs: int,
    progress: Callable[[int, int], None] | None,
) -> dict[str, Any]:
    task = make_task(task_name, cfg)
    trace: dict[str, list] = {k: [] for k in ("obs", "state", "skill", "run", "step")}
    starts: dict[str, list] = {k: [] for k in ("obs", "state", "skill", "run")}
    skill_ids = {name: i for i, name in enumerate(task.skill_names)}
    state = {"run": 0, "skill": ""}

    def observe(t: Task) -> None:
        if t.current_skill != state["skill"]:
            state["skill"] = t.current_skill
            if t.current_skill:
                obs = t.observation()
                starts["obs"].append(obs)
                starts["state"].append(t.privileged_state(obs))
                starts["skill"].append(skill_ids[t.current_skill])
                starts["run"].append(state["run"])
        if t.steps % RECORD_EVERY == 0:
            obs = t.observation()
            trace["obs"].append(obs)
            trace["state"].append(t.privileged_state(obs))
            trace["skill"].append(skill_ids.get(t.current_skill, -1))
            trace["run"].append(state["run"])
            trace["step"].append(t.steps)

    task.observers.append(observe)
    records: list[dict[str, Any]] = []
    run_success, run_failure, run_scene = [], [], []
    runs = 0
    try:
        while len(records) < failures and runs < max_runs:
            state["run"], state["skill"] = runs, ""
            task.reset(episode_rng(seed, runs))
            result = run_plan(task)
            run_success.append(result.success)
            run_failure.append(result.failure.type if result.failure else "")
            run_scene.append(task.scene.to_json())
            if result.failure is not None:
                rid = f"{len(records):04d}"
                rec_dir = root / "failures" / rid
                task.world.save_to_disk(rec_dir)
                phys: dict[str, Any] = _physics_state(task.world)  # Any: numpy's stubs
                np.savez(rec_dir / "state.npz", **phys)
                f = result.failure
                record = {
                    "id": rid,
                    "run": runs,
                    "type": f.type,
                    "skill": f.skill,
                    "control_step": f.control_step,
                    "detail": f.detail,
                    "contacts": list(f.contacts),
                    "observation": task.observation().tolist(),
                    "obs_fields": [list(x) for x in task.obs_fields],
                    "skills_done": [o.skill for o in result.outcomes[:-1]],
                }
                _write_json(rec_dir / "record.json", record)
                records.append(record)
            runs += 1
            if progress is not None:
                progress(len(records), runs)
    finally:
        task.close()

    def arr(values: list, dtype: Any, width: int | None = None) -> np.ndarray:
        if not values:
            return np.zeros((0, width) if width else (0,), dtype=dtype)
        return np.asarray(values, dtype=dtype)

    d, ds = task.obs_size, sum(n for _, n, _ in task.state_fields)
    np.savez(
        root / "trajectories.npz",
        obs=arr(trace["obs"], float, d),
        state=arr(trace["state"], float, ds),
        start_state=arr(starts["state"], float, ds),
        obs_skill=arr(trace["skill"], np.int64),
        obs_run=arr(trace["run"], np.int64),
        obs_step=arr(trace["step"], np.int64),
        start_obs=arr(starts["obs"], float, d),
        start_skill=arr(starts["skill"], np.int64),
        start_run=arr(starts["run"], np.int64),
        run_success=arr(run_success, bool),
        run_failure=arr(run_failure, "U16"),
    )
    ids = [r["id"] for r in records]
    order = stream_rng(seed, SPLIT).permutation(len(ids))
    n_train = round(TRAIN_FRACTION * len(ids))
    split = {
        "train": sorted(ids[i] for i in order[:n_train]),
        "test": sorted(ids[i] for i in order[n_train:]),
    }
    files = sorted(p for p in root.rglob("*") if p.is_file())
    manifest = {
        "format_version": DATASET_FORMAT,
        "task": task_name,
        "task_version": TASK_CLASSES[task_name].version,
        "seed": seed,
        "runs": runs,
        "failures": len(records),
        "nominal_successes": int(sum(run_success)),
        "counts": dict(sorted(Counter(r["type"] for r in records).items())),
        "skill_names": list(task.skill_names),
        "obs_fields": [list(x) for x in task.obs_fields],
        "state_fields": [list(x) for x in task.state_fields],
        "task_config": to_dict(task.cfg),
        "records": [{"id": r["id"], "type": r["type"], "skill": r["skill"]} for r in records],
        "split": split,
        "sha256": {p.relative_to(root).as_posix(): sha256_file(p) for p in files},
        # the same code and seed simulate other bits under other versions (informational)
        "software": versions(),
    }
    _write_json(root / "manifest.json", manifest)
    fsync_files([*files, root / "manifest.json"])
    return manifest


class FailureDataset:
    """A failure dataset read back from disk, every file's checksum verified.

    Raises :class:`DatasetError` naming the first file that is missing, truncated or altered.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        manifest = _checked_manifest(self.path)
        self.manifest = manifest
        self.task_name: str = manifest["task"]
        try:  # datasets from before task versions were recorded are version 0
            check_task_version(self.task_name, manifest.get("task_version", 0), str(self.path))
        except TaskVersionError as e:
            raise DatasetError(str(e)) from None
        self.task_config = from_dict(TaskConfig, manifest["task_config"])
        self.records = [
            FailureRecord(r["id"], r["type"], r["skill"], self.path / "failures" / r["id"])
            for r in manifest["records"]
        ]
        self.split: dict[str, list[str]] = manifest["split"]

    @property
    def digest(self) -> str:
        """A short name of the dataset's contents: its whole manifest (records, split, task
        config, every file's checksum; not the informational ``software``), so it changes
        whenever any of them does. Runs trained on it record it, so a report can tell
        datasets apart after the files are gone. (0.2.0 and earlier hashed the checksums
        alone.)"""
        return manifest_digest(self.manifest)

    def __len__(self) -> int:
        return len(self.records)

    def subset(self, part: str) -> list[FailureRecord]:
        """The records of split ``part`` ("train" or "test"; "all" for every record)."""
        if part == "all":
            return list(self.records)
        if part not in self.split:
            raise KeyError(f"no split {part!r}; splits: {sorted(self.split)} or 'all'")
        ids = set(self.split[part])
        return [r for r in self.records if r.id in ids]

    def trajectories(self) -> dict[str, np.ndarray]:
        """The nominal runs' arrays (``trajectories.npz``), their names, dtypes, shapes and
        indices checked against the manifest: a defect is a :class:`DatasetError` naming the
        array."""
        path = self.path / "trajectories.npz"
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError, zipfile.BadZipFile) as e:
            raise DatasetError(f"{path}: not readable as plain arrays ({e})") from None
        width = {
            "obs": sum(int(n) for _, n, _ in self.manifest["obs_fields"]),
            "state": sum(int(n) for _, n, _ in self.manifest["state_fields"]),
        }
        runs, n_skills = int(self.manifest["runs"]), len(self.manifest["skill_names"])
        expected = {  # name: (kind, trailing width, the rows it has as many of)
            "obs": ("f", width["obs"], "obs"), "state": ("f", width["state"], "obs"),
            "obs_skill": ("i", None, "obs"), "obs_run": ("i", None, "obs"),
            "obs_step": ("i", None, "obs"),
            "start_obs": ("f", width["obs"], "start"),
            "start_state": ("f", width["state"], "start"),
            "start_skill": ("i", None, "start"), "start_run": ("i", None, "start"),
            "run_success": ("b", None, "run"), "run_failure": ("U", None, "run"),
        }  # fmt: skip
        if set(arrays) != set(expected):
            raise DatasetError(f"{path}: arrays {sorted(arrays)}, expected {sorted(expected)}")
        rows = {"obs": len(arrays["obs"]), "start": len(arrays["start_obs"]), "run": runs}
        for name, (kind, cols, group) in expected.items():
            a = arrays[name]
            shape = (rows[group], cols) if cols is not None else (rows[group],)
            if a.dtype.kind != kind or a.shape != shape:
                raise DatasetError(
                    f"{path}: {name}: {a.dtype} {a.shape}, expected kind {kind!r} {shape}"
                )
            if kind == "f" and not np.isfinite(a).all():
                raise DatasetError(f"{path}: {name}: non-finite values")
        bounds = {"obs_run": (0, runs), "start_run": (0, runs), "obs_skill": (-1, n_skills),
                  "start_skill": (-1, n_skills)}  # fmt: skip
        for name, (lo, hi) in bounds.items():
            a = arrays[name]
            if a.size and (a.min() < lo or a.max() >= hi):
                raise DatasetError(f"{path}: {name}: values outside [{lo}, {hi})")
        return arrays


RECORD_FILES = (*SNAPSHOT_FILES, "record.json", "state.npz")
_ID = re.compile(r"[0-9A-Za-z_-]{1,64}")


def _checked_manifest(path: Path) -> dict[str, Any]:
    """The manifest of the dataset at ``path``, its structure checked and every file the
    format names (not the manifest's own list) confined to ``path`` and checksummed: any
    defect is one :class:`DatasetError` naming the file and the field."""
    meta_file = path / "manifest.json"
    meta = read_manifest(meta_file, DATASET_FORMAT, DatasetError, "failure dataset")

    def bad(field: str, why: str) -> DatasetError:
        return DatasetError(f"{meta_file}: {field}: {why}")

    records = meta.get("records")
    if not isinstance(records, list) or not records:
        raise bad("records", "must be a non-empty list")
    ids = []
    for i, r in enumerate(records):
        if not isinstance(r, dict):
            raise bad(f"records[{i}]", "must be a mapping")
        rid = r.get("id")
        if not isinstance(rid, str) or not _ID.fullmatch(rid):
            raise bad(
                f"records[{i}].id", f"must be a plain name (letters, digits, - _), got {rid!r}"
            )
        if r.get("type") not in FAILURE_TYPES:
            raise bad(f"records[{i}].type", f"must be one of {list(FAILURE_TYPES)}")
        if not isinstance(r.get("skill"), str):
            raise bad(f"records[{i}].skill", "must be a string")
        ids.append(rid)
    if len(set(ids)) != len(ids):
        raise bad("records", f"duplicate ids {sorted({x for x in ids if ids.count(x) > 1})}")
    split = meta.get("split")
    if not isinstance(split, dict) or set(split) != {"train", "test"}:
        raise bad("split", "must map exactly 'train' and 'test' to lists of record ids")
    for part, members in split.items():
        if not isinstance(members, list) or not all(isinstance(m, str) for m in members):
            raise bad(f"split.{part}", "must be a list of record ids")
        unknown = sorted(set(members) - set(ids))
        if unknown or len(set(members)) != len(members):
            raise bad(f"split.{part}", f"unknown or repeated ids {unknown or members}")
    if set(split["train"]) & set(split["test"]):
        raise bad(
            "split", f"train and test share {sorted(set(split['train']) & set(split['test']))}"
        )
    if not isinstance(meta.get("task_config"), dict) or not isinstance(meta.get("task"), str):
        raise bad("task, task_config", "missing")
    for key in ("obs_fields", "state_fields"):
        fields = meta.get(key)
        if not isinstance(fields, list) or not all(
            isinstance(f, list) and len(f) == 3 and isinstance(f[0], str)
            and type(f[1]) is int and f[1] > 0 and isinstance(f[2], str)
            for f in fields
        ):  # fmt: skip
            raise bad(key, "must be a list of [name, size > 0, description]")
    names = meta.get("skill_names")
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise bad("skill_names", "must be a non-empty list of names")
    if type(meta.get("runs")) is not int or meta["runs"] < 0:
        raise bad("runs", "must be a count")
    files = ["trajectories.npz", *(f"failures/{i}/{f}" for i in ids for f in RECORD_FILES)]
    check_files(meta_file, meta.get("sha256"), files, DatasetError, "dataset")
    for i, r in enumerate(records):  # each agrees with the record file it summarises
        rec_file = path / "failures" / r["id"] / "record.json"
        rec = read_json(rec_file, DatasetError)
        for key in ("id", "type", "skill"):
            if not isinstance(rec, dict) or rec.get(key) != r[key]:
                raise bad(f"records[{i}].{key}", f"differs from {rec_file}")
    return meta


def check_states(ds: FailureDataset) -> None:
    """Restore every record's state once in a child process before any restores in this one
    (:func:`rc_bullet.snapshot.check_restores`), and compare it with the record's
    ``state.npz``: a crafted state file that crashes PyBullet, or restores to another state,
    is a :class:`DatasetError` naming it. A dataset that passed is remembered by its digest
    in :func:`cache_dir`."""
    check_restores(
        ds.task_name,
        ds.manifest["task_config"],
        [rec.path for rec in ds.records],
        cache_dir() / "checked" / f"dataset-v{CHECK_VERSION}-{ds.digest}",
        DatasetError,
        reference="state.npz",
    )


def verify(path: str | Path) -> dict[str, Any]:
    """Restore every record in a fresh task and compare with its saved state.

    Returns ``{"records", "restored", "max_state_error"}``; ``restored`` counts the records
    that came back bit-exact (physics and Python-side state). Never writes into ``path``.
    """
    ds = FailureDataset(path)
    check_states(ds)  # a state that would crash this process is named, not parsed here
    task = make_task(ds.task_name, ds.task_config)
    restored, worst = 0, 0.0
    try:
        for rec in ds.records:
            try:
                snap = rec.load()
            except SnapshotError as e:
                raise DatasetError(str(e)) from None
            task.restore(snap)
            try:
                with np.load(rec.path / "state.npz", allow_pickle=False) as z:
                    saved = {k: z[k] for k in z.files}
                err = max_state_difference(saved, _physics_state(task.world))
            except (OSError, ValueError, zipfile.BadZipFile) as e:
                where = rec.path / "state.npz"
                raise DatasetError(f"{where}: not this record's state ({e})") from None
            python_same = task.world._python_state() == snap.python_state
            worst = max(worst, err)
            restored += int(err == 0.0 and python_same)
    finally:
        task.close()
    return {"records": len(ds.records), "restored": restored, "max_state_error": worst}


# -- the default failure sets of the env ids ---------------------------------------------------

DEFAULT_FAILURES = 30  # records in the default failure set of an env id: 24 train, 6 test
DEFAULT_SEED = 0


def cache_dir() -> Path:
    """Where default failure sets are cached: ``$RC_BULLET_CACHE`` or ``~/.cache/rc_bullet``."""
    env = os.environ.get("RC_BULLET_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "rc_bullet"


def default_failures(task: str, cfg: TaskConfig | None = None) -> Path:
    """The default failure set of ``task``: :data:`DEFAULT_FAILURES` failures (split 24
    train / 6 test) discovered with seed :data:`DEFAULT_SEED` on first use (10-60 s; one
    line on stderr says so), then read from the cache (:func:`cache_dir`).

    Deterministic: the cache key holds the task configuration, so a changed default makes a
    new set rather than reusing a stale one.
    """
    probe = make_task(task, cfg)
    key = json_digest(to_dict(probe.cfg), 12)
    probe.close()
    version = TASK_CLASSES[task].version
    name = f"{task}-v{version}-f{DATASET_FORMAT}-n{DEFAULT_FAILURES}-s{DEFAULT_SEED}-{key}"
    path = cache_dir() / "failures" / name
    if not (path / "manifest.json").exists():
        print(
            f"rc_bullet: discovering {task}'s default failure set ({DEFAULT_FAILURES} failures,"
            f" seed {DEFAULT_SEED}) into {path}; once",
            file=sys.stderr,
            flush=True,
        )
        try:
            discover(
                task, DEFAULT_FAILURES, DEFAULT_SEED, path, cfg, max_runs=25 * DEFAULT_FAILURES
            )
        except FileExistsError:
            pass  # another process finished it first; its rename was atomic
    return path


__all__ = [
    "DATASET_FORMAT",
    "DEFAULT_FAILURES",
    "DatasetError",
    "FailureDataset",
    "FailureRecord",
    "cache_dir",
    "check_states",
    "default_failures",
    "discover",
    "verify",
]
