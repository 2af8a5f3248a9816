#!/usr/bin/env python3
"""Run an exported recovery policy the way a robot would: through ``rc_bullet.runtime`` only.

The simulated task plays the robot. Each evaluation episode runs its nominal plan; at a
detected failure the loop calls ``Recoverer.reset()``, then feeds the task's observation to
``Recoverer.act`` and has the simulated robot execute each returned ``RecoveryAction`` until an
option ends the episode or the primitive budget is spent. The episodes, noise and outcomes are
those of ``rc-bullet evaluate`` for the same seed.

Usage: ``python tools/deploy_loop.py --export FILE.npz --episodes N --seed S [--json]``.
"""

from __future__ import annotations

import argparse
import json

from rc_bullet.config import EnvConfig, TaskConfig
from rc_bullet.envs import RecoveryMDP
from rc_bullet.episodes import evaluation_episodes
from rc_bullet.runtime import Recoverer, RecoveryAction
from rc_bullet.schema import from_dict
from rc_bullet.tasks import TASK_CLASSES, make_task
from rc_bullet.vocab import METHOD_MODES


def execute(mdp: RecoveryMDP, action: RecoveryAction):
    """The simulated robot's controller: a primitive moves the TCP goal in its own frame and
    holds it, a gripper action commands the fingers, an option runs the plan suffix."""
    return mdp.step(action.index)


def deploy(export: str, episodes: int, seed: int) -> dict:
    meta_task = Recoverer.load(export).task
    rec = Recoverer.load(export, task=meta_task, task_version=TASK_CLASSES[meta_task].version)
    cfg = from_dict(TaskConfig, rec.meta["task_config"])
    env_cfg = from_dict(EnvConfig, rec.meta["env_config"])
    task = make_task(rec.task, cfg)
    nominal, detail = 0, []
    try:
        for ep in evaluation_episodes(task, episodes, seed):
            i, outcome = ep.index, ep.outcome
            if outcome == "success":
                nominal += 1
            if not ep.failed:
                continue
            ep.begin_recovery(task)
            mdp = RecoveryMDP(task, env_cfg, METHOD_MODES[rec.method])
            rec.reset()
            mdp.start()
            steps, actions = 0, []
            while True:
                action = rec.act(mdp.observation())
                t = execute(mdp, action)
                steps += t.sim_steps
                actions.append(action.index)
                if t.terminated or t.truncated:
                    break
            detail.append({"episode": i, "failure": outcome, "recovered": bool(t.success),
                           "steps": steps, "actions": actions})  # fmt: skip
    finally:
        task.close()
    recovered = sum(d["recovered"] for d in detail)
    return {
        "task": rec.task,
        "episodes": episodes,
        "seed": seed,
        "nominal_success": nominal / episodes,
        "overall_success": (nominal + recovered) / episodes,
        "failures": len(detail),
        "recovered": recovered,
        "failures_detail": detail,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--export", required=True, help="an rc-bullet export (.npz)")
    ap.add_argument("--episodes", type=int, required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    res = deploy(args.export, args.episodes, args.seed)
    if args.json:
        print(json.dumps(res))
    else:
        print(
            f"{res['task']}: nominal {res['nominal_success']:.1%}, overall "
            f"{res['overall_success']:.1%}; recovered {res['recovered']} of {res['failures']} "
            f"failures ({args.episodes} episodes, seed {args.seed})"
        )


if __name__ == "__main__":
    main()
