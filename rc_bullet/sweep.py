"""The protocol matrix: tasks x methods x seeds, each run trained then evaluated.

Layout of a sweep directory (``rc-bullet report`` reads it)::

    RUNS_DIR/sweeps.jsonl                 one line per invocation: the matrix it was asked for
    RUNS_DIR/failures/<task>/             the failure dataset of each task (discovered once)
    RUNS_DIR/nominal/<key>/               the nominal prefixes of each task's evaluation
                                          episodes (simulated once; rc_bullet.prefixes)
    RUNS_DIR/<task>/<method>/seed<S>/     one run (rc_bullet.rundir), with eval.json

Every run is resumable and skipped once complete (trained, and evaluated with the same
episodes and seed), so a sweep can be stopped and started again. Runs execute in local worker
processes (one per core by default: independent runs use both cores, which a synchronous
vectorised env would not), or as Ray tasks on a cluster (``ray_address``; ``pip install
rc_bullet[ray]``), where RUNS_DIR must be on storage every node sees.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import json
import multiprocessing
import os
import signal
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from rc_bullet import rundir
from rc_bullet.config import TaskConfig, TrainConfig
from rc_bullet.progress import Progress
from rc_bullet.schema import to_dict
from rc_bullet.vocab import Method


@dataclass(frozen=True)
class Job:
    """One cell of the matrix: train ``cfg`` into ``run``, then evaluate it."""

    cfg: TrainConfig
    run: str
    episodes: int
    eval_seed: int
    prefixes: str | None = None  # the nominal-prefix cache of the evaluation episodes


def run_job(job: Job) -> dict[str, Any]:
    """Train (resuming a partial run) and evaluate one run; skip what is already done."""
    from rc_bullet.evaluate import evaluate
    from rc_bullet.train import train

    run = Path(job.run)
    done = rundir.read_eval(run, job.episodes, job.eval_seed)
    if done is not None and rundir.is_complete(run):
        return {**done, "skipped": True}
    result = train(job.cfg, run, resume=rundir.has_config(run), progress=False)
    ev = evaluate(job.cfg.task, [run], job.episodes, job.eval_seed, prefixes=job.prefixes)
    entry = ev["runs"][0]
    result = rundir.record_evaluation_wall(run, entry["wall_s"])
    return {**entry, "task": job.cfg.task, "train": result, "skipped": False}


def prefix_job(task: str, episodes: int, eval_seed: int, root: str) -> dict[str, Any]:
    """Simulate ``task``'s nominal evaluation prefixes into the sweep's cache, once. The cache
    is keyed by the task config of the task's failure dataset (the config every run of the
    sweep trains and is evaluated under); returns its ``path`` for the runs."""
    from rc_bullet.discovery import FailureDataset
    from rc_bullet.prefixes import nominal_prefixes, prefix_dir_name

    cfg = FailureDataset(rundir.failures_dir(root, task)).task_config
    path = Path(root) / "nominal" / prefix_dir_name(task, cfg, eval_seed, episodes)
    cached = (path / "manifest.json").exists()
    cache = nominal_prefixes(path, task, cfg, eval_seed, episodes)
    failed = sum(p.failed for p in cache)
    return {"task": task, "path": str(path), "failures": failed, "skipped": cached}


def discover_job(
    task: str, failures: int, seed: int, out: str, cfg: TaskConfig | None = None
) -> dict[str, Any]:
    from rc_bullet.discovery import discover

    if (Path(out) / "manifest.json").exists():
        return {"task": task, "out": out, "skipped": True}
    manifest = discover(task, failures, seed, out, cfg)
    return {"task": task, "out": out, "failures": manifest["failures"], "runs": manifest["runs"]}


def check_datasets(root: str | Path, tasks: Sequence[str], cfg: TaskConfig | None) -> None:
    """Refuse a sweep directory whose failure dataset of a task was discovered under another
    task config than ``cfg`` (default: ``TaskConfig()``): its runs would train and be
    evaluated under that other config, so the matrix would silently mix two settings."""
    from rc_bullet.discovery import DatasetError, FailureDataset
    from rc_bullet.schema import ConfigError
    from rc_bullet.tasks import make_task

    for task in tasks:
        want = to_dict(make_task(task, cfg).cfg)  # as the task resolves it (and checks params)
        path = rundir.failures_dir(root, task)
        if not (path / "manifest.json").exists():
            continue
        try:  # resolved as the task resolves it: 0.1.0's datasets list params it now builds in
            have = to_dict(make_task(task, FailureDataset(path).task_config).cfg)
        except (DatasetError, ConfigError) as e:
            raise SweepError(f"{path}: {e}") from None
        if have != want:
            diff = sorted(k for k in set(have) | set(want) if have.get(k) != want.get(k))
            raise SweepError(
                f"{path} was discovered under another task config (keys differing: "
                f"{', '.join(diff)}); pass the same --task-config, or use another RUNS_DIR"
            )


def plan_jobs(
    root: str | Path,
    tasks: Sequence[str],
    methods: Sequence[Method],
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
                    failures=str(rundir.failures_dir(root, task)),
                )
                jobs.append(
                    Job(cfg, str(rundir.run_dir(root, task, method, seed)), episodes, eval_seed)
                )
    return jobs


def _worker_init() -> None:
    # one core per worker: torch's and OpenMP's thread pools would otherwise oversubscribe
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    # Ctrl-C is the driver's to handle (it stops the workers): no traceback from each of them
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def check_matrix(
    seeds: Sequence[int], timesteps: int, episodes: int, failures: int, workers: int | None
) -> None:
    """Refuse a matrix that cannot run, before anything is created or simulated."""
    bad = []
    if failures < MIN_FAILURES:
        bad.append(
            f"failures {failures}: at least {MIN_FAILURES}, so that the dataset's test split "
            "(a fifth) holds a failure for the learning curve"
        )
    if timesteps < 1 or episodes < 1:
        bad.append(f"timesteps {timesteps} and episodes {episodes} must be >= 1")
    if workers is not None and workers < 1:
        bad.append(f"workers {workers} must be >= 1")
    if any(not 0 <= s < 2**32 for s in seeds):
        bad.append(f"seeds {list(seeds)} must be in [0, 2**32)")
    if bad:
        raise ValueError("; ".join(bad))


MIN_FAILURES = 3  # round(0.8 * 3) = 2 train, 1 test


def sweep(
    root: str | Path,
    tasks: Sequence[str],
    methods: Sequence[Method],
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
    show_bar: bool = True,
    poll_s: float = 10.0,
    task_config: TaskConfig | None = None,
) -> list[dict[str, Any]]:
    """Discover each task's failures, simulate its evaluation episodes' nominal prefixes,
    then train and evaluate every run of the matrix. ``progress`` gets one line per finished
    run; ``show_bar`` adds one progress bar over the whole matrix (control steps) on stderr,
    refreshed every ``poll_s`` seconds. ``task_config`` (default ``TaskConfig()``) is the
    config every task's failures are discovered under, and so the one its runs train and
    are evaluated under (they read it from the dataset); a RUNS_DIR whose datasets were
    discovered under another is refused (:class:`SweepError`)."""
    check_matrix(seeds, timesteps, episodes, failures, workers)
    root = Path(root)
    if ray_address:
        root = root.resolve()  # Ray workers do not share the driver's working directory
    check_datasets(root, tasks, task_config)
    root.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda _msg: None)
    disc = [
        (t, failures, discovery_seed, str(rundir.failures_dir(root, t)), task_config) for t in tasks
    ]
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
                    "task_config": to_dict(task_config) if task_config else None,
                }
            )
            + "\n"
        )
    if ray_address:
        return _sweep_ray(ray_address, disc, jobs, episodes, eval_seed, str(root), say)
    n = workers or os.cpu_count() or 1
    tally = _Tally(len(jobs), say)
    ctx = multiprocessing.get_context("spawn")
    pool = cf.ProcessPoolExecutor(n, mp_context=ctx, initializer=_worker_init)
    try:
        _run_local(pool, disc, jobs, tasks, episodes, eval_seed, root, timesteps, tally, say,
                   show_bar, poll_s)  # fmt: skip
    except BaseException:  # Ctrl-C: stop the workers; finished runs are on disk, the rest resume
        procs = list((getattr(pool, "_processes", None) or {}).values())
        for proc in procs:
            proc.terminate()
        for proc in procs:
            proc.join(timeout=10)
        pool.shutdown(wait=True, cancel_futures=True)  # releases the pool's semaphores
        raise
    pool.shutdown()
    return tally.finish()


def _run_local(
    pool: cf.ProcessPoolExecutor,
    disc: list[tuple],
    jobs: list[Job],
    tasks: Sequence[str],
    episodes: int,
    eval_seed: int,
    root: Path,
    timesteps: int,
    tally: _Tally,
    say: Callable[[str], None],
    show_bar: bool,
    poll_s: float,
) -> None:
    for r in pool.map(discover_job, *zip(*disc, strict=True)):
        say(f"failures {r['task']}: {'cached' if r.get('skipped') else r}")
    k = len(tasks)
    paths = {}
    for r in pool.map(prefix_job, tasks, [episodes] * k, [eval_seed] * k, [str(root)] * k):
        state = "cached" if r["skipped"] else "simulated"
        say(f"nominal prefixes {r['task']}: {r['failures']} failures, {state} -> {r['path']}")
        paths[r["task"]] = r["path"]
    jobs = [replace(j, prefixes=paths[j.cfg.task]) for j in jobs]
    futures = {pool.submit(run_job, j): j for j in jobs}
    total = len(jobs) * timesteps
    finished: set[str] = set()

    def steps() -> int:
        return sum(
            timesteps if j.run in finished else _steps_done(Path(j.run), timesteps) for j in jobs
        )

    bar = Progress("sweep", total, unit="step", initial=steps(), quiet=not show_bar)
    pending = set(futures)
    while pending:
        done, pending = cf.wait(pending, timeout=poll_s, return_when=cf.FIRST_COMPLETED)
        for fut in done:
            finished.add(futures[fut].run)
            tally.add(futures[fut], fut.result)
        bar.update_to(steps(), f"{len(tally.results)}/{len(jobs)} runs done")
    bar.close(f"{len(tally.results)}/{len(jobs)} runs done")


class SweepError(RuntimeError):
    """Some runs of a sweep failed (each named with its error); the others completed."""


class _Tally:
    """The runs' results as they finish, one line each through ``say``; a run that raised is
    reported and the others go on, and :meth:`finish` then raises :class:`SweepError`."""

    def __init__(self, n: int, say: Callable[[str], None]) -> None:
        self.n, self.say = n, say
        self.results: list[dict[str, Any]] = []
        self.failed: list[str] = []

    def add(self, job: Job, result: Callable[[], dict[str, Any]]) -> None:
        k, c = len(self.results) + len(self.failed) + 1, job.cfg
        try:
            r = result()
        except Exception as e:
            run = f"{c.task} {c.method} seed {c.seed}"
            self.failed.append(f"[{k}/{self.n}] {run}: FAILED ({type(e).__name__}: {e})")
            self.say(self.failed[-1])
            return
        self.results.append(r)
        self.say(_line(k, self.n, job, r))

    def finish(self) -> list[dict[str, Any]]:
        if self.failed:
            raise SweepError(
                f"{len(self.failed)} of {self.n} runs failed:\n" + "\n".join(self.failed)
            )
        return self.results


def _steps_done(run: Path, timesteps: int) -> int:
    """Control steps a run has simulated so far (its last progress row; all when complete)."""
    if rundir.is_complete(run):
        return timesteps
    return min(rundir.last_sim_steps(run), timesteps)


def _line(k: int, n: int, job: Job, r: dict[str, Any]) -> str:
    c = job.cfg
    if r.get("skipped"):
        state = "skipped (done)"
    else:
        w = r["train"].get("wall", {})
        state = (
            f"training {w.get('training_s', 0):.0f} s, curve {w.get('curve_s', 0):.0f} s, "
            f"evaluation {rundir.evaluation_s(w) or 0:.0f} s"
        )
    return (
        f"[{k}/{n}] {c.task} {c.method} seed {c.seed}: overall {r['overall_success']:.3f}, "
        f"recovery {r['recovery_success']:.3f}; {state}"
    )


def _sweep_ray(
    address: str,
    disc: list[tuple],
    jobs: list[Job],
    episodes: int,
    eval_seed: int,
    root: str,
    say: Callable[[str], None],
) -> list[dict[str, Any]]:
    try:
        import ray
    except ImportError:
        raise RuntimeError("--ray needs Ray: pip install 'rc_bullet[ray]'") from None
    ray.init(address=address)
    remote_discover = ray.remote(num_cpus=1)(discover_job)
    remote_prefixes = ray.remote(num_cpus=1)(prefix_job)
    remote_run = ray.remote(num_cpus=1)(run_job)
    for r in ray.get([remote_discover.remote(*d) for d in disc]):
        say(f"failures {r['task']}: {'cached' if r.get('skipped') else r}")
    tasks = sorted({d[0] for d in disc})
    paths = {}
    for r in ray.get([remote_prefixes.remote(t, episodes, eval_seed, root) for t in tasks]):
        say(f"nominal prefixes {r['task']}: {r['failures']} failures -> {r['path']}")
        paths[r["task"]] = r["path"]
    jobs = [replace(j, prefixes=paths[j.cfg.task]) for j in jobs]
    pending = {remote_run.remote(j): j for j in jobs}
    tally = _Tally(len(jobs), say)
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        ref = ready[0]
        tally.add(pending.pop(ref), functools.partial(ray.get, ref))
    return tally.finish()


__all__ = [
    "Job",
    "SweepError",
    "plan_jobs",
    "prefix_job",
    "run_job",
    "sweep",
]
