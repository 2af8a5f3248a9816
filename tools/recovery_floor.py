"""How much of the recovery a trivial policy gets: the floor under Table I's recovery numbers.

Runs the nominal plan on the evaluation episodes that ``rc-bullet evaluate`` uses (same task,
episodes and seed), and from every detected failure tries fixed scripted recoveries: each
nominal option alone, and the RLR action set's "open the gripper, then retreat". Prints one
JSON object: per policy the failures recovered, by failure type.

    python tools/recovery_floor.py --task shelf --episodes 200 --seed 1
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from collections.abc import Callable

import numpy as np

from rc_bullet.envs import GRIPPER_NAMES, RecoveryMDP, begin_recovery, run_recovery
from rc_bullet.evaluate import eval_rng
from rc_bullet.skills import PRIMITIVE_NAMES, run_plan
from rc_bullet.tasks import make_task

OPEN = len(PRIMITIVE_NAMES) + GRIPPER_NAMES.index("open")


def scripted(task_name: str) -> dict[str, tuple[str, Callable[[], Callable[[np.ndarray], int]]]]:
    """name -> (MDP mode, factory of a fresh observation -> action function)."""
    from rc_bullet.tasks import TASK_CLASSES

    skills = TASK_CLASSES[task_name].skill_names
    retreat = PRIMITIVE_NAMES.index("-z")  # back along the TCP's approach axis

    def open_then_retreat() -> Callable[[np.ndarray], int]:
        count = {"n": 0}

        def act(_obs: np.ndarray) -> int:
            count["n"] += 1
            return OPEN if count["n"] == 1 else retreat

        return act

    out = {
        f"option {name}": ("rc", (lambda i=i: lambda _obs: len(PRIMITIVE_NAMES) + i))
        for i, name in enumerate(skills)
    }
    out["open, then -z (RLR actions, 100 primitives)"] = ("rlr", open_then_retreat)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="shelf")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()
    policies = scripted(args.task)
    recovered = {name: Counter() for name in policies}
    failures: Counter[str] = Counter()
    nominal = 0
    with make_task(args.task) as task:
        for i in range(args.episodes):
            rng = eval_rng(args.seed, i)
            task.reset(rng)
            result = run_plan(task)
            if result.success:
                nominal += 1
                continue
            if result.failure is None:
                continue
            kind = result.failure.type
            failures[kind] += 1
            snap, scene = task.save(), task.scene
            noise_seed = int(rng.integers(2**63))
            for name, (mode, make_act) in policies.items():
                task.restore(snap, scene)
                begin_recovery(task, np.random.default_rng(noise_seed))
                ok = run_recovery(RecoveryMDP(task, None, mode), make_act()).success
                recovered[name][kind] += int(ok)
    print(
        json.dumps(
            {
                "task": args.task,
                "episodes": args.episodes,
                "seed": args.seed,
                "nominal_success": nominal / args.episodes,
                "failures": dict(sorted(failures.items())),
                "recovered": {
                    n: {"total": sum(c.values()), **dict(sorted(c.items()))}
                    for n, c in recovered.items()
                },
            }
        )
    )


if __name__ == "__main__":
    main()
