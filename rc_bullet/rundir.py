"""The run directory: one training run's files, their names, and how they are read and written.

A run directory holds::

    config.yaml          the resolved TrainConfig (``--resume`` reads it back)
    task.json            {"task", "version"}: the task code the run was trained against
    task_config.json     the TaskConfig of its failure dataset (to rebuild the same task)
    progress.jsonl       one line per PPO rollout: control steps, option counts, lazy stats
    curve.json           the learning curve: test-split recovery success vs control steps
    checkpoint/          the latest checkpoint (policy.pth, optimizer.pth, normalizer.npz,
                         state.json: counters; lazy/: Lazy RC's data)
    tb/                  TensorBoard logs
    preconditions/       PP only: the frozen LightGBM precondition models (text)
    policy.pth, normalizer.npz, result.json    written when the run is complete, in this
                         order (result.json says ``complete`` once the others are whole)

Nothing here is pickled: ``policy.pth`` is a torch state dict read with
``weights_only=True``, ``normalizer.npz`` plain arrays (:mod:`rc_bullet.policy`).
    eval.json            the evaluation ``rc-bullet evaluate`` (or a sweep) wrote

A sweep's directory holds its runs at ``RUNS_DIR/<task>/<method>/seed<S>/`` and each task's
failure dataset at ``RUNS_DIR/failures/<task>/`` (:func:`run_dir`, :func:`failures_dir`).
Every other module asks this one for a run's files, so the format lives in one place.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path
from typing import Any

import yaml

from rc_bullet.config import TaskConfig, TrainConfig
from rc_bullet.files import atomic_write, write_json
from rc_bullet.schema import from_dict, load_yaml, to_dict

CONFIG = "config.yaml"
TASK = "task.json"
TASK_CONFIG = "task_config.json"
PROGRESS = "progress.jsonl"
CURVE = "curve.json"
RESULT = "result.json"
EVAL = "eval.json"
MODEL = "policy.pth"  # the network's state dict (torch, loaded with weights_only=True)
NORMALIZER = "normalizer.npz"  # the observation normalisation, plain arrays
OPTIMIZER = "optimizer.pth"  # in a checkpoint: the optimizer's state dict
LEGACY_MODEL = "model.zip"  # 0.1.0's pickled files: refused, converted by rc_bullet.legacy
LEGACY_NORMALIZER = "vecnormalize.pkl"
CHECKPOINT = "checkpoint"
CHECKPOINT_STATE = "state.json"
LAZY = "lazy"
PRECONDITIONS = "preconditions"
TENSORBOARD = "tb"

RESULT_FILES = (CONFIG, TASK, TASK_CONFIG, RESULT, CURVE, PROGRESS)
"""The plain files of a run that ``rc-bullet report`` reads (with the eval files)."""
MODEL_FILES = (MODEL, NORMALIZER)
"""What ``rc-bullet evaluate`` needs beyond the plain files."""


def run_dir(root: str | Path, task: str, method: str, seed: int) -> Path:
    """Where a sweep keeps the run of ``task``, ``method`` and ``seed``."""
    return Path(root) / task / method / f"seed{seed}"


def failures_dir(root: str | Path, task: str) -> Path:
    """Where a sweep keeps the failure dataset of ``task``."""
    return Path(root) / "failures" / task


def has_config(run: str | Path) -> bool:
    """True when ``run`` holds a run (complete or not)."""
    return (Path(run) / CONFIG).exists()


def read_config(run: str | Path) -> TrainConfig:
    """The run's saved :class:`TrainConfig`."""
    return load_yaml(TrainConfig, Path(run) / CONFIG)


def write_config(run: str | Path, cfg: TrainConfig) -> None:
    atomic_write(Path(run) / CONFIG, yaml.safe_dump(to_dict(cfg), sort_keys=False).encode())


def write_task(run: str | Path, task: str, version: int, task_config: TaskConfig) -> None:
    """Record the task (name, code version) and the task config the run trains under."""
    write_json(Path(run) / TASK_CONFIG, to_dict(task_config))
    write_json(Path(run) / TASK, {"task": task, "version": version})


def check_version(run: str | Path, task: str) -> None:
    """Refuse a run of ``task`` trained against another version of its code."""
    from rc_bullet.tasks import check_task_version

    check_task_version(task, task_version(run), str(run))


def task_version(run: str | Path) -> int:
    """The task code version the run was trained against (runs from before versions were
    recorded have no ``task.json``: version 0)."""
    path = Path(run) / TASK
    return int(json.loads(path.read_text())["version"]) if path.exists() else 0


def read_task_config(run: str | Path) -> TaskConfig | None:
    """The run's ``task_config.json``, or None where the run has none (older runs: the task
    config is then that of its failure dataset)."""
    path = Path(run) / TASK_CONFIG
    if not path.exists():
        return None
    return from_dict(TaskConfig, json.loads(path.read_text()), where=str(path))


def read_result(run: str | Path) -> dict[str, Any]:
    return json.loads((Path(run) / RESULT).read_text())


def write_result(run: str | Path, result: dict[str, Any]) -> None:
    write_json(Path(run) / RESULT, result)


def is_complete(run: str | Path) -> bool:
    """True when ``run`` holds a finished training run."""
    try:
        return bool(read_result(run).get("complete"))
    except (OSError, ValueError):
        return False


def read_progress(run: str | Path) -> list[dict[str, Any]]:
    """The progress rows of ``run``, in order ([] when there are none)."""
    path = Path(run) / PROGRESS
    if not path.exists():
        return []
    return [json.loads(x) for x in path.read_text().split("\n") if x]


def append_progress(run: str | Path, row: dict[str, Any]) -> None:
    with open(Path(run) / PROGRESS, "a") as fh:
        fh.write(json.dumps(row) + "\n")


def drop_progress_after(run: str | Path, sim_steps: int) -> None:
    """Keep the progress rows up to the checkpoint a run resumes from: the rollouts logged
    after it are trained again, and would otherwise appear twice. A torn last line (the
    process died while writing it) is dropped with a warning naming the file; any other
    unreadable line is an error naming the file and the line."""
    path = Path(run) / PROGRESS
    if not path.exists():
        return
    lines = path.read_text().splitlines(keepends=True)
    kept = []
    for i, line in enumerate(lines):
        try:
            row = json.loads(line)
            steps = int(row["sim_steps"])
        except (ValueError, KeyError, TypeError):
            if i == len(lines) - 1:
                warnings.warn(f"{path}: dropped a torn last line", stacklevel=2)
                continue
            raise ValueError(f"{path}, line {i + 1}: not a progress row") from None
        if steps <= sim_steps:
            kept.append(line if line.endswith("\n") else line + "\n")
    if kept != lines:
        atomic_write(path, "".join(kept).encode())


def mark_incomplete(run: str | Path) -> None:
    """Before a complete run trains further: its result no longer describes its files."""
    if is_complete(run):
        write_result(run, {**read_result(run), "complete": False})



def last_sim_steps(run: str | Path) -> int:
    """Control steps in the last progress row (0 without one), read from the file's end."""
    try:
        with open(Path(run) / PROGRESS, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            fh.seek(max(fh.tell() - 4096, 0))
            last = fh.read().decode(errors="replace").strip().splitlines()[-1]
        return int(json.loads(last)["sim_steps"])
    except (OSError, IndexError, ValueError, KeyError):
        return 0


def read_curve(run: str | Path) -> list[dict[str, Any]]:
    path = Path(run) / CURVE
    return json.loads(path.read_text()) if path.exists() else []


def write_curve(run: str | Path, curve: list[dict[str, Any]]) -> None:
    write_json(Path(run) / CURVE, curve)


def read_eval(run: str | Path, episodes: int | None = None, seed: int | None = None):
    """The run's ``eval.json`` (None if absent or unreadable); with ``episodes`` and ``seed``,
    only an evaluation of those."""
    try:
        ev = json.loads((Path(run) / EVAL).read_text())
    except (OSError, ValueError):
        return None
    if episodes is None and seed is None:
        return ev
    return ev if ev.get("episodes") == episodes and ev.get("seed") == seed else None


def eval_file(run: str | Path, episodes: int, seed: int) -> Path:
    """Where an evaluation of ``run`` with these settings is written: ``eval.json`` unless it
    holds another evaluation, then ``eval-n<episodes>-seed<seed>.json``."""
    run = Path(run)
    try:
        old = json.loads((run / EVAL).read_text())
    except (OSError, ValueError):
        return run / EVAL
    if old.get("episodes") == episodes and old.get("seed") == seed:
        return run / EVAL
    return run / f"eval-n{episodes}-seed{seed}.json"


def record_evaluation_wall(run: Path, evaluation: dict[str, Any]) -> dict[str, Any]:
    """Add the evaluation's wall time to ``RUN/result.json``'s split; returns the result."""
    result = read_result(run)
    wall = dict(result.get("wall", {}))
    wall["evaluation_nominal_s"] = evaluation["nominal"]
    wall["evaluation_recovery_s"] = evaluation["recovery"]
    wall["evaluation_prefix_cache"] = evaluation["prefix_cache"]
    result["wall"] = wall
    write_result(run, result)
    return result


def evaluation_s(wall: dict[str, Any]) -> float | None:
    """The evaluation's wall seconds in a run's split; None where it was not timed (only a
    sweep's evaluation is, :func:`record_evaluation_wall`)."""
    if "evaluation_recovery_s" not in wall:
        return None
    return float(wall.get("evaluation_nominal_s", 0.0) + wall["evaluation_recovery_s"])
