#!/usr/bin/env python3
"""Where a protocol run's time goes, and what the whole protocol costs on this machine.

Trains one short run of a task (the protocol's PPO settings), evaluates it with and without
the shared nominal prefixes, and times each part: physics (``stepSimulation``), the impedance
law, PPO's updates, curve scoring, evaluation and everything else (skills, detector,
observations, resets). It then projects one 200K-step run and the whole protocol (3 tasks x
4 methods x 5 seeds, 200 evaluation episodes each) onto ``--workers`` cores, next to the floor:
bare physics for the same control steps. All numbers come from the same process, so the
shares hold on a loaded machine even when the seconds do not.

Usage: ``python tools/bench_protocol.py [--task shelf] [--steps 6000] [--failures 30]
[--episodes 40] [--workers 2] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from rc_bullet import rundir
from rc_bullet import sim as sim_module
from rc_bullet import train as train_module
from rc_bullet.config import TrainConfig
from rc_bullet.control import ArmController
from rc_bullet.discovery import discover
from rc_bullet.evaluate import evaluate
from rc_bullet.train import train

PROTOCOL_STEPS, PROTOCOL_RUNS, PROTOCOL_EPISODES = 200_000, 60, 200
PROTOCOL_EVAL_EVERY = 25_000  # docs/results/protocol.yaml


class Timer:
    """Accumulated seconds and calls of a wrapped function."""

    def __init__(self) -> None:
        self.s, self.calls = 0.0, 0

    def wrap(self, fn):
        def timed(*a, **k):
            t = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                self.s += time.perf_counter() - t
                self.calls += 1

        return timed


def measure(task: str, steps: int, failures: int, episodes: int, out: Path) -> dict:
    data = out / "failures"
    t = time.perf_counter()
    discover(task, failures, 0, data)
    discover_s = time.perf_counter() - t
    physics, law, ppo = Timer(), Timer(), Timer()
    pb = sim_module.pybullet
    raw_step, raw_law, raw_train = pb.stepSimulation, ArmController._law, train_module.PPO.train
    pb.stepSimulation = physics.wrap(raw_step)
    ArmController._law = law.wrap(raw_law)
    train_module.PPO.train = ppo.wrap(raw_train)
    try:
        cfg = TrainConfig(task=task, method="rc", failures=str(data), timesteps=steps,
                          eval_every=max(steps // 2, 1), checkpoint_every=steps)  # fmt: skip
        t = time.perf_counter()
        result = train(cfg, out / "run", progress=False)
        train_s = time.perf_counter() - t
        marks = (physics.s, law.s, physics.calls)
        t = time.perf_counter()
        plain = evaluate(task, [out / "run"], episodes, 1, save=False)
        eval_plain_s = time.perf_counter() - t
        cache = out / "prefixes"
        evaluate(task, [out / "run"], episodes, 1, save=False, prefixes=cache)  # builds it
        t = time.perf_counter()
        cached = evaluate(task, [out / "run"], episodes, 1, save=False, prefixes=cache)
        eval_cached_s = time.perf_counter() - t
    finally:
        pb.stepSimulation, ArmController._law, train_module.PPO.train = raw_step, raw_law, raw_train
    assert cached["runs"][0]["failures_detail"] == plain["runs"][0]["failures_detail"]
    physics_train, law_train, physics_calls = marks
    sim_steps = result["sim_steps"]
    curve_s = result["wall"]["curve_s"]
    learn_s = train_s - curve_s
    per_step = {  # seconds per simulated control step during training
        "physics": physics_train / sim_steps,
        "law": law_train / sim_steps,
        "ppo_updates": ppo.s / sim_steps,
    }
    per_step["other"] = learn_s / sim_steps - sum(per_step.values())
    curve_points = PROTOCOL_STEPS // PROTOCOL_EVAL_EVERY + 1
    n_curve = max(len(rundir.read_curve(out / "run")), 1)
    run = {
        "training": learn_s / sim_steps * PROTOCOL_STEPS,
        "curve": curve_s / n_curve * curve_points,
        "evaluation_uncached": eval_plain_s / episodes * PROTOCOL_EPISODES,
        "evaluation_cached": eval_cached_s / episodes * PROTOCOL_EPISODES,
    }
    physics_per_control = physics_train / sim_steps
    return {
        "task": task,
        "sim_steps": sim_steps,
        "physics_us_per_physics_step": physics_train / max(physics_calls, 1) * 1e6,
        "training_share": {k: v * sim_steps / learn_s for k, v in per_step.items()},
        "run_s": run,
        "run_floor_s": physics_per_control * PROTOCOL_STEPS,
        "discover_s": discover_s,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="shelf")
    ap.add_argument("--steps", type=int, default=6000)
    ap.add_argument("--failures", type=int, default=30)
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="rc_bullet_bench_") as tmp:
        res = measure(args.task, args.steps, args.failures, args.episodes, Path(tmp))
    r = res["run_s"]
    run_now = r["training"] + r["curve"] + r["evaluation_cached"]
    run_before = r["training"] + r["curve"] + r["evaluation_uncached"]
    res["protocol_h"] = run_now * PROTOCOL_RUNS / args.workers / 3600
    res["protocol_h_uncached"] = run_before * PROTOCOL_RUNS / args.workers / 3600
    res["protocol_floor_h"] = res["run_floor_s"] * PROTOCOL_RUNS / args.workers / 3600
    if args.json:
        print(json.dumps(res))
        return
    share = res["training_share"]
    print(f"{args.task}: {res['sim_steps']} control steps trained; physics "
          f"{res['physics_us_per_physics_step']:.0f} us per 1/240 s step")  # fmt: skip
    print("training time: " + ", ".join(f"{k} {v:.0%}" for k, v in share.items()))
    print(
        f"one 200K-step run, projected: training {r['training']:.0f} s, curve {r['curve']:.0f} s,"
        f" evaluation {r['evaluation_cached']:.0f} s with shared prefixes "
        f"({r['evaluation_uncached']:.0f} s without); "
        f"floor (bare physics) {res['run_floor_s']:.0f} s"
    )
    print(
        f"protocol (60 runs on {args.workers} cores): {res['protocol_h']:.1f} h "
        f"({res['protocol_h_uncached']:.1f} h without shared prefixes; goal <= 2 h); "
        f"floor {res['protocol_floor_h']:.1f} h"
    )


if __name__ == "__main__":
    main()
