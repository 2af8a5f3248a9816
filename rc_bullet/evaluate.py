"""Evaluation as the paper does it: fresh random episodes, the nominal plan first, the recovery
policy from the live failure, task success at the end. The episodes and their seed stream are
:mod:`rc_bullet.episodes`' (:func:`~rc_bullet.episodes.evaluation_episodes`).
"""

from __future__ import annotations

import dataclasses
import time
import typing
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rc_bullet import rundir
from rc_bullet.config import TaskConfig
from rc_bullet.discovery import DatasetError, FailureDataset
from rc_bullet.envs import RecoveryEnv, RecoveryMDP, run_recovery
from rc_bullet.episodes import evaluation_episodes
from rc_bullet.files import write_json
from rc_bullet.policy import Policy, load_policy
from rc_bullet.prefixes import nominal_prefixes
from rc_bullet.schema import with_overrides
from rc_bullet.software import versions
from rc_bullet.stats import mean_ci, wilson
from rc_bullet.tasks import TASK_CLASSES, make_task
from rc_bullet.vocab import OBJECT_SHAPES, ObjectShape


def task_config_of(policy: Policy) -> TaskConfig:
    """The task configuration the policy was trained under: ``RUN/task_config.json``, else
    that of its failure dataset."""
    cfg = rundir.read_task_config(policy.run)
    if cfg is not None:
        return cfg
    try:
        return FailureDataset(policy.cfg.failures).task_config
    except DatasetError as e:
        raise FileNotFoundError(
            f"{policy.run / rundir.TASK_CONFIG} is missing and the run's dataset is "
            f"unreadable: {e}"
        ) from None


def evaluate(
    task_name: str,
    runs: Sequence[str | Path],
    episodes: int,
    seed: int,
    progress: Callable[[int, int], None] | None = None,
    save: bool = True,
    prefixes: str | Path | None = None,
    target_object: str | None = None,
    config_overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Evaluate the policies of ``runs`` on the same ``episodes`` fresh episodes.

    Returns ``{"task", "episodes", "seed", "nominal_success", "overall_success",
    "recovery_success", "ci95", "runs": [...]}``: overall and recovery success are means over
    the runs, ``ci95`` their Student-t interval (one run: the Wilson interval over episodes).
    With ``save`` each run gets ``RUN/eval.json`` (what reports read), unless that file holds
    an evaluation with other episodes or seed: then it is kept and this one goes to
    ``RUN/eval-n<episodes>-seed<seed>.json``, so no result is overwritten by another. With
    ``prefixes`` (a directory) the nominal part of the episodes comes from that cache
    (:mod:`rc_bullet.prefixes`), simulated into it first if it is not there; the outcomes are
    the same either way. ``target_object`` ("box", "can", "bottle"; shelf tasks) swaps the
    object the policies were trained on for another (the observation layout is the same; the
    nominal skills read the object's size from the scene); the result then has ``"object"``
    and ``eval.json`` is not written (the run's own evaluation stays what reports read).
    ``config_overrides`` (TaskConfig keys, nested as in a config file) are laid over the
    trained task configuration, a deliberate mismatch as ``target_object`` is (for example
    ``{"sim": {"object_friction": 0.5}}``); the result then has
    ``"config_overrides"`` and ``eval.json`` is not written either.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    policies = [load_policy(r) for r in runs]
    for p in policies:
        if p.cfg.task != task_name:
            raise ValueError(f"{p.run} was trained on {p.cfg.task!r}, not {task_name!r}")
    configs = [task_config_of(p) for p in policies]
    if any(c != configs[0] for c in configs):
        raise ValueError("the runs were trained under different task configurations")
    cfg = configs[0] if configs else TaskConfig()
    if target_object is not None:
        cfg = with_target_object(task_name, cfg, target_object)
        save = False
    if config_overrides:
        cfg = with_overrides(cfg, config_overrides, where="evaluation overrides")
        save = False
    start = time.perf_counter()
    task = make_task(task_name, cfg)
    nominal, failed = 0, 0
    recovered = [0] * len(policies)
    recovery_s = [0.0] * len(policies)
    by_type: list[dict[str, list[int]]] = [{} for _ in policies]  # type -> [failures, recovered]
    # per failure: episode, nominal outcome, recovered, control steps, actions (paired tests)
    detail: list[list[dict[str, Any]]] = [[] for _ in policies]
    try:
        for p in policies:  # before any simulation: the layout must match
            n_obs = p.model.observation_space.shape[0]  # type: ignore[index]
            if n_obs != task.obs_size:
                raise ValueError(
                    f"{p.run} observes {n_obs} values, but {task_name} as configured here "
                    f"observes {task.obs_size}: an override that changes the observation "
                    "layout cannot be evaluated with this policy"
                )
        cache = (
            None
            if prefixes is None
            else nominal_prefixes(prefixes, task_name, cfg, seed, episodes)
        )
        for ep in evaluation_episodes(task, episodes, seed, cache):
            i, outcome = ep.index, ep.outcome
            if outcome == "success":
                nominal += 1
            elif ep.state is not None:
                failed += 1
                snap = ep.state()
                for j, p in enumerate(policies):
                    t = time.perf_counter()
                    ep.begin_recovery(task, snap)
                    mdp = RecoveryMDP(task, p.cfg.env, p.mode)
                    rec = run_recovery(mdp, p.act, p.finisher())
                    ok = rec.success
                    detail[j].append(
                        {
                            "episode": i,
                            "failure": outcome,
                            "recovered": ok,
                            "steps": rec.sim_steps,
                            "actions": list(rec.actions),
                        }
                    )
                    recovered[j] += ok
                    counts = by_type[j].setdefault(outcome, [0, 0])
                    counts[0] += 1
                    counts[1] += ok
                    recovery_s[j] += time.perf_counter() - t
            if progress is not None:
                progress(i + 1, episodes)
    finally:
        task.close()
    nominal_s = time.perf_counter() - start - sum(recovery_s)
    per_run: list[dict[str, Any]] = []
    software = versions()
    for j, (p, r, types) in enumerate(zip(policies, recovered, by_type, strict=True)):
        entry = {
            "run": str(p.run),
            "method": p.cfg.method,
            "train_seed": p.cfg.seed,
            "overall_success": (nominal + r) / episodes,
            "recovery_success": r / failed if failed else 0.0,
            "recovered": r,
            "by_failure_type": dict(sorted(types.items())),
            "failures_detail": detail[j],
            # the shared nominal part is split evenly between the runs evaluated together
            "wall_s": {
                "nominal": round(nominal_s / len(policies), 2),
                "recovery": round(recovery_s[j], 2),
                "prefix_cache": cache is not None,
            },
            "software": software,
        }
        per_run.append(entry)
        if save:
            write_json(
                rundir.eval_file(p.run, episodes, seed),
                {
                    "task": task_name,
                    "episodes": episodes,
                    "seed": seed,
                    "nominal_success": nominal / episodes,
                    "failures": failed,
                    "ci95": list(wilson(nominal + r, episodes)),
                    **entry,
                },
            )
    if per_run:
        overall, lo, hi = mean_ci([e["overall_success"] for e in per_run], bounds=(0.0, 1.0))
        if len(per_run) == 1:
            lo, hi = wilson(nominal + recovered[0], episodes)
        recovery = float(np.mean([e["recovery_success"] for e in per_run]))
    else:
        overall, recovery = nominal / episodes, 0.0
        lo, hi = wilson(nominal, episodes)
    return {
        "task": task_name,
        **({"object": target_object} if target_object is not None else {}),
        **({"config_overrides": config_overrides} if config_overrides else {}),
        "episodes": episodes,
        "seed": seed,
        "nominal_success": nominal / episodes,
        "overall_success": overall,
        "recovery_success": recovery,
        "ci95": [lo, hi],
        "failures": failed,
        "runs": per_run,
    }


def with_target_object(task_name: str, cfg: TaskConfig, target_object: str) -> TaskConfig:
    """``cfg`` with the shelf task's target swapped for ``target_object``."""
    shape = typing.cast(ObjectShape, target_object)
    if shape not in OBJECT_SHAPES:
        raise ValueError(
            f"unknown object {target_object!r}; known objects: {', '.join(OBJECT_SHAPES)}"
        )
    scene_keys = {f.name for f in dataclasses.fields(TASK_CLASSES[task_name].Scene)}
    if "target_shape" not in scene_keys:
        raise ValueError(f"--object applies to the shelf tasks, not {task_name!r}")
    return dataclasses.replace(cfg, scene={**cfg.scene, "target_shape": shape})


def score_records(
    env: RecoveryEnv, act: Callable[[np.ndarray], int], finish: Callable[[np.ndarray], int] | None
) -> tuple[float, int]:
    """Recovery success of ``act`` over every record of a :class:`RecoveryEnv`'s split (the
    learning-curve metric); returns the rate and the control steps it simulated."""
    wins, steps = 0, 0
    for k in range(len(env.records)):
        env.reset(seed=k, options={"record": k})
        r = run_recovery(env.mdp, act, finish)
        wins += r.success
        steps += r.sim_steps
    return wins / len(env.records), steps


__all__ = [
    "Policy",
    "evaluate",
    "load_policy",
    "score_records",
]
