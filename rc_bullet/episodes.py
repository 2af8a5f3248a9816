"""The episodes rc_bullet runs, and the seed streams they draw from, named once.

Every random draw is ``np.random.SeedSequence(seed, spawn_key=(*stream, index))`` of one of
the named streams below, so any episode can be replayed alone and no two uses share draws:

    NOMINAL      (i,)              fresh nominal episodes: discovery, ``rc-bullet nominal``,
                                   ``rc-bullet render`` without a policy
    EVALUATION   (7_000_001, i)    evaluation episodes (``rc-bullet evaluate``): a stream
                                   discovery never uses, so no evaluation episode is a
                                   training failure whatever the seeds
    SPLIT        (2**31,)          a failure dataset's train/test permutation
    LAZY         (1,)              Lazy RC's real-rollout draws and outcome parts

An evaluation episode (:func:`evaluation_episodes`) is: reset from its generator, run the
nominal plan, and at a detected failure draw the recovery's noise seed from the same
generator; :meth:`Episode.begin_recovery` restores that live failure. ``rc-bullet evaluate``,
the nominal-prefix cache, ``rc-bullet render --policy`` and the tools iterate these, so they
all see the same episodes.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from rc_bullet.skills import run_plan
from rc_bullet.snapshot import DiskSnapshot, Snapshot
from rc_bullet.tasks import Task
from rc_bullet.types import PlanResult

NOMINAL: tuple[int, ...] = ()
EVALUATION: tuple[int, ...] = (7_000_001,)
SPLIT: tuple[int, ...] = (2**31,)
LAZY: tuple[int, ...] = (1,)

NO_GOAL = "no-goal"  # the plan ran to its end, no failure detected, goal not reached


def stream_rng(seed: int, stream: tuple[int, ...], *index: int) -> np.random.Generator:
    """The generator of ``stream`` (one of the names above) for ``seed`` and ``index``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(*stream, *index)))


def episode_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of fresh nominal episode ``index`` of a run seeded ``seed``."""
    return stream_rng(seed, NOMINAL, index)


def eval_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of evaluation episode ``index`` of an evaluation seeded ``seed``."""
    return stream_rng(seed, EVALUATION, index)


def outcome_label(result: PlanResult) -> str:
    """ "success", the detected failure type, or :data:`NO_GOAL`."""
    if result.success:
        return "success"
    return result.failure.type if result.failure is not None else NO_GOAL


def noise_seed_after(result: PlanResult, rng: np.random.Generator) -> int | None:
    """The seed the recovery's observation noise restarts from, drawn from the episode's
    generator after its plan (None when the plan did not fail)."""
    return int(rng.integers(2**63)) if result.failure is not None else None


def begin_recovery(task: Task, noise_seed: int) -> None:
    """Hand the live failure the task stands at to a recovery, its noise from ``noise_seed``."""
    task.begin_recovery(np.random.default_rng(noise_seed))


def simulate(
    task: Task, episodes: int, rng_of: Callable[[int], np.random.Generator]
) -> Iterator[tuple[int, str, int | None]]:
    """Run the nominal plan of each episode; yield ``(index, outcome, noise_seed)`` with the
    task left at the episode's end (at the live failure when it failed)."""
    for i in range(episodes):
        rng = rng_of(i)
        task.reset(rng)
        result = run_plan(task)
        yield i, outcome_label(result), noise_seed_after(result, rng)


class _Cached(Protocol):
    """One episode of a nominal-prefix cache (:class:`rc_bullet.prefixes.Prefix`)."""

    @property
    def index(self) -> int: ...
    @property
    def outcome(self) -> str: ...
    @property
    def noise_seed(self) -> int | None: ...
    @property
    def failed(self) -> bool: ...

    def load(self) -> DiskSnapshot: ...


@dataclass(frozen=True)
class Episode:
    """The nominal part of one evaluation episode: its ``outcome`` ("success", the failure
    type, or "no-goal") and, where it failed, the noise seed and the live failure's state."""

    index: int
    outcome: str
    noise_seed: int | None
    state: Callable[[], Snapshot | DiskSnapshot] | None

    @property
    def failed(self) -> bool:
        return self.state is not None

    def begin_recovery(self, task: Task, snapshot: Snapshot | DiskSnapshot | None = None) -> None:
        """Put ``task`` at this episode's live failure (``snapshot``: its state, loaded once
        by the caller that restores it several times) and begin the recovery."""
        if self.state is None or self.noise_seed is None:
            raise ValueError(f"episode {self.index} did not fail: there is nothing to recover")
        task.restore(snapshot if snapshot is not None else self.state())
        begin_recovery(task, self.noise_seed)


def evaluation_episodes(
    task: Task, episodes: int, seed: int, cache: Iterable[_Cached] | None = None
) -> Iterator[Episode]:
    """The evaluation episodes ``0..episodes-1`` of ``seed``: read from a nominal-prefix
    ``cache`` of them, or simulated now in ``task``."""
    if cache is not None:
        for p in cache:
            yield Episode(p.index, p.outcome, p.noise_seed, p.load if p.failed else None)
        return
    for i, outcome, noise_seed in simulate(task, episodes, lambda k: eval_rng(seed, k)):
        if noise_seed is None:
            yield Episode(i, outcome, None, None)
        else:
            yield Episode(i, outcome, noise_seed, _held(task.save()))


def _held(snap: Snapshot) -> Callable[[], Snapshot]:
    return lambda: snap


def run_nominal(
    task: Task,
    episodes: int,
    seed: int,
    progress: Callable[[int, PlanResult], None] | None = None,
) -> dict:
    """Run the full nominal plan on ``episodes`` fresh episodes; returns the summary
    ``{"task", "episodes", "success_rate", "mean_steps", "failures": {type: count},
    "failure_contacts": {body: failures}, "seed"}``: ``mean_steps`` is the mean number of
    control steps of the successful episodes (``None`` without one), ``failure_contacts``
    counts the failures in which the robot, or the object it holds, touched each scene body
    when the detector fired."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    counts: Counter[str] = Counter()
    contacts: Counter[str] = Counter()
    success_steps: list[int] = []
    for i in range(episodes):
        task.reset(episode_rng(seed, i))
        result = run_plan(task)
        counts[outcome_label(result)] += 1
        if result.success:
            success_steps.append(result.steps)
        if result.failure is not None:
            contacts.update(result.failure.contacts)
        if progress is not None:
            progress(i, result)
    successes = counts.pop("success", 0)
    return {
        "task": task.name,
        "episodes": episodes,
        "success_rate": successes / episodes,
        "mean_steps": float(np.mean(success_steps)) if success_steps else None,
        "failures": dict(sorted(counts.items())),
        "failure_contacts": dict(sorted(contacts.items())),
        "seed": seed,
    }


__all__ = [
    "EVALUATION",
    "LAZY",
    "NOMINAL",
    "NO_GOAL",
    "SPLIT",
    "Episode",
    "begin_recovery",
    "episode_rng",
    "eval_rng",
    "evaluation_episodes",
    "noise_seed_after",
    "outcome_label",
    "run_nominal",
    "simulate",
    "stream_rng",
]
