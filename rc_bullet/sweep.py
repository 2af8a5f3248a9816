"""The protocol matrix: tasks x methods x seeds, each run trained then evaluated.

Layout of a sweep directory (``rc-bullet report`` reads it)::

    RUNS_DIR/sweeps.jsonl                 one line per invocation: the matrix it was asked for
    RUNS_DIR/failures/<task>/             the failure dataset of each task (discovered once)
    RUNS_DIR/<task>/<method>/seed<S>/     one run (see rc_bullet.train), with eval.json

Every run is resumable and skipped once complete (trained, and evaluated with the same
episodes and seed), so a sweep can be stopped and started again. Runs execute in local worker
processes (one per core by default: independent runs use both cores, which a synchronous
vectorised env would not), or as Ray tasks on a cluster (``ray_address``; ``pip install
rc_bullet[ray]``), where RUNS_DIR must be on storage every node sees.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from rc_bullet.config import TrainConfig


@dataclass(frozen=True)
class Job:
    """One cell of the matrix: train ``cfg`` into ``run``, then evaluate it."""

    cfg: TrainConfig
    run: str
    episodes: int
    eval_seed: int


def run_dir(root: str | Path, task: str, method: str, seed: int) -> Path:
    return Path(root) / task / method / f"seed{seed}"


def failures_dir(root: str | Path, task: str) -> Path:
    return Path(root) / "failures" / task


def _evaluated(run: Path, episodes: int, seed: int) -> dict[str, Any] | None:
    try:
        ev = json.loads((run / "eval.json").read_text())
    except (OSError, ValueError):
        return None
    return ev if ev.get("episodes") == episodes and ev.get("seed") == seed else None


def run_job(job: Job) -> dict[str, Any]:
    """Train (resuming a partial run) and evaluate one run; skip what is already done."""
    from rc_bullet.evaluate import evaluate
    from rc_bullet.train import is_complete, train

    run = Path(job.run)
    done = _evaluated(run, job.episodes, job.eval_seed)
    if done is not None and is_complete(run):
        return {**done, "skipped": True}
    result = train(job.cfg, run, resume=(run / "config.yaml").exists(), progress=False)
    ev = evaluate(job.cfg.task, [run], job.episodes, job.eval_seed)
    return {**ev["runs"][0], "task": job.cfg.task, "train": result, "skipped": False}


def discover_job(task: str, failures: int, seed: int, out: str) -> dict[str, Any]:
    from rc_bullet.discovery import discover

    if (Path(out) / "manifest.json").exists():
        return {"task": task, "out": out, "skipped": True}
    manifest = discover(task, failures, seed, out)
    return {"task": task, "out": out, "failures": manifest["failures"], "runs": manifest["runs"]}


def plan_jobs(
    root: str | Path,
    tasks: Sequence[str],
    methods: Sequence[str],
    seeds: Sequence[int],
    timesteps: int,
    episodes: int,
    eval_seed: int,
    base: TrainConfig | None = None,
) -> list[Job]:
    """The matrix, seed-major, so that a sweep cut short still has every method at the
    same number of seeds."""
    base = base or TrainConfig()
    jobs = []
    for seed in seeds:
        for task in tasks:
            for method in methods:
                cfg = replace(
                    base,
                    task=task,
                    method=method,
                    seed=seed,
                    timesteps=timesteps,
                    failures=str(failures_dir(root, task)),
                )
                jobs.append(Job(cfg, str(run_dir(root, task, method, seed)), episodes, eval_seed))
    return jobs


def _worker_init() -> None:
    # one core per worker: torch's and OpenMP's thread pools would otherwise oversubscribe
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def sweep(
    root: str | Path,
    tasks: Sequence[str],
    methods: Sequence[str],
    seeds: Sequence[int],
    timesteps: int,
    episodes: int = 200,
    eval_seed: int = 1,
    failures: int = 100,
    discovery_seed: int = 0,
    workers: int | None = None,
    ray_address: str | None = None,
    base: TrainConfig | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Discover each task's failures, then train and evaluate every run of the matrix."""
    root = Path(root)
    if ray_address:
        root = root.resolve()  # Ray workers do not share the driver's working directory
    root.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda _msg: None)
    disc = [(t, failures, discovery_seed, str(failures_dir(root, t))) for t in tasks]
    jobs = plan_jobs(root, tasks, methods, seeds, timesteps, episodes, eval_seed, base)
    with open(root / "sweeps.jsonl", "a") as fh:  # one line per invocation: the matrix asked
        fh.write(
            json.dumps(
                {
                    "tasks": list(tasks),
                    "methods": list(methods),
                    "seeds": list(seeds),
                    "timesteps": timesteps,
                    "episodes": episodes,
                    "eval_seed": eval_seed,
                    "failures": failures,
                    "discovery_seed": discovery_seed,
                }
            )
            + "\n"
        )
    if ray_address:
        return _sweep_ray(ray_address, disc, jobs, say)
    n = workers or os.cpu_count() or 1
    results = []
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(n, mp_context=ctx, initializer=_worker_init) as pool:
        for r in pool.map(discover_job, *zip(*disc, strict=True)):
            say(f"failures {r['task']}: {'cached' if r.get('skipped') else r}")
        futures = {pool.submit(run_job, j): j for j in jobs}
        for k, fut in enumerate(cf.as_completed(futures), 1):
            j = futures[fut]
            r = fut.result()
            results.append(r)
            say(_line(k, len(jobs), j, r))
    return results


def _line(k: int, n: int, job: Job, r: dict[str, Any]) -> str:
    c = job.cfg
    state = "skipped (done)" if r.get("skipped") else f"trained {r['train']['wall_s']:.0f} s"
    return (
        f"[{k}/{n}] {c.task} {c.method} seed {c.seed}: overall {r['overall_success']:.3f}, "
        f"recovery {r['recovery_success']:.3f}; {state}"
    )


def _sweep_ray(
    address: str, disc: list[tuple], jobs: list[Job], say: Callable[[str], None]
) -> list[dict[str, Any]]:
    try:
        import ray
    except ImportError:
        raise RuntimeError("--ray needs Ray: pip install 'rc_bullet[ray]'") from None
    ray.init(address=address)
    remote_discover = ray.remote(num_cpus=1)(discover_job)
    remote_run = ray.remote(num_cpus=1)(run_job)
    for r in ray.get([remote_discover.remote(*d) for d in disc]):
        say(f"failures {r['task']}: {'cached' if r.get('skipped') else r}")
    pending = {remote_run.remote(j): j for j in jobs}
    results = []
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        j = pending.pop(ready[0])
        r = ray.get(ready[0])
        results.append(r)
        say(_line(len(results), len(jobs), j, r))
    return results


__all__ = ["Job", "failures_dir", "plan_jobs", "run_dir", "run_job", "sweep"]
