"""Running the nominal plan on fresh random episodes, and the per-episode seeding.

Episode ``i`` of a run seeded ``seed`` draws everything (scene, noise) from
``np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,)))``, so any episode can be
replayed on its own and runs with different episode counts share their first episodes.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

import numpy as np

from rc_bullet.skills import run_plan
from rc_bullet.tasks import Task
from rc_bullet.types import PlanResult

NO_GOAL = "no-goal"  # the plan ran to its end, no failure detected, goal not reached


def episode_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of episode ``index`` of a run seeded ``seed``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def outcome_label(result: PlanResult) -> str:
    """ "success", the detected failure type, or :data:`NO_GOAL`."""
    if result.success:
        return "success"
    return result.failure.type if result.failure is not None else NO_GOAL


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


__all__ = ["NO_GOAL", "episode_rng", "outcome_label", "run_nominal"]
