#!/usr/bin/env python3
"""Benchmarks of the world layer, printed as ratios measured in the same run.

1. Control steps/s through the wrapper + impedance controller vs raw ``stepSimulation`` of
   the same scene (free-space motion; goal >= 0.75), where the loop's time goes, and the
   ratio a law costing nothing would reach in the same loop (the state read and the
   torque write alone): the bound on any law evaluated in Python before each physics step.
2. A reset into a recorded state of a different scene: pooled worlds + ``restoreState`` vs
   rebuilding the world (goal <= 10 ms median, bit-exact).
3. IK solve time.

Usage: ``python tools/bench.py [--repeats N] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from rc_bullet.control import ArmController
from rc_bullet.robot import ArmModel
from rc_bullet.sim import World, physics_state
from rc_bullet.snapshot import max_state_difference
from rc_bullet.tasks import sample_scene
from rc_bullet.types import Pose


def bench_control(n_control: int, block: int = 5) -> dict:
    """The impedance loop against bare PyBullet, interleaved in blocks of ``block`` control
    steps that start from the same state (saved untimed, then restored), so that a shared
    machine's drift falls on both sides alike: per block, bare physics holding the arm, the
    law timed inside the loop, then the loop as the tasks run it, which carries on."""
    spec = sample_scene(np.random.default_rng(0), "shelf")
    with World(spec) as world:
        ctl = ArmController(world)
        goal = Pose(ctl.goal.position + np.array([0.0, 0.15, -0.10]), ctl.goal.quat)
        ctl.set_goal(goal)
        client, sub = world.client, world.cfg.substeps
        rid = world.body(world.robot)
        arm = world.joint_indices(world.robot, ctl.model.desc.arm_joints)
        torque_mode = 1  # pybullet.TORQUE_CONTROL; tools never import pybullet themselves
        law, spent = ctl._law, [0.0]

        def timed(q: np.ndarray, dq: np.ndarray) -> np.ndarray:
            t0 = time.perf_counter()
            tau = law(q, dq)
            spent[0] += time.perf_counter() - t0
            return tau

        raw_s = loop_s = wrapped_s = 0.0
        for _ in range(0, n_control, block):
            start = world.save()
            # bare PyBullet: fixed gravity torques, no wrapper, no law (the least any
            # torque-controlled loop does)
            hold = ctl.model.gravity(ctl.q()).tolist()
            t = time.perf_counter()
            for _ in range(block * sub):
                client.setJointMotorControlArray(rid, arm, torque_mode, forces=hold)
                client.stepSimulation()
            raw_s += time.perf_counter() - t
            world.restore(start)
            ctl._law = timed  # where the loop's time goes: the law inside it
            t = time.perf_counter()
            ctl.step(block)
            loop_s += time.perf_counter() - t
            ctl._law = law
            world.restore(start)
            t = time.perf_counter()
            ctl.step(block)
            wrapped_s += time.perf_counter() - t
    steps = n_control * sub
    law_us, raw_us = spent[0] / steps * 1e6, raw_s / steps * 1e6
    return {
        "control_steps_per_s": n_control / wrapped_s,
        "raw_control_steps_per_s": n_control / raw_s,
        "ratio": raw_s / wrapped_s,
        "law_us_per_physics_step": law_us,
        "raw_us_per_physics_step": raw_us,
        # what is left: reading the joint state, sending the torques, the loop itself
        "io_us_per_physics_step": loop_s / steps * 1e6 - law_us - raw_us,
        # the ratio a law costing nothing would reach in this loop: the bound on any law
        # evaluated in Python before each physics step
        "zero_cost_law_ratio": raw_s / (loop_s - spent[0]),
    }


def bench_reset(repeats: int) -> dict:
    rng = np.random.default_rng(1)
    specs = [
        sample_scene(rng, layout, name=f"s{i}")
        for i, layout in enumerate(("shelf", "cluttered-shelf", "pick-place", "shelf"))
    ]
    worlds = {}  # kept alive, one per scene, as a Task keeps them
    snaps, refs = [], []
    for spec in specs:
        world = worlds[spec.name] = World(spec)
        ctl = ArmController(world)
        ctl.set_goal(Pose(ctl.goal.position + np.array([0.05, 0.05, -0.1]), ctl.goal.quat))
        ctl.step(5)
        snaps.append((spec, world.save()))
        ctl.step(2)
        refs.append(physics_state(world))
    pooled, rebuilt, worst = [], [], 0.0
    for i in range(repeats):
        spec, snap = snaps[i % len(snaps)]  # always a different scene than the last reset
        t = time.perf_counter()
        world = worlds[spec.name]
        world.restore(snap)
        pooled.append(time.perf_counter() - t)
        world.components["controller"].step(2)
        worst = max(worst, max_state_difference(refs[i % len(snaps)], physics_state(world)))
    for i in range(max(4, repeats // 10)):
        spec, snap = snaps[i % len(snaps)]
        t = time.perf_counter()
        fresh = World(spec)
        ArmController(fresh)
        rebuilt.append(time.perf_counter() - t)
        fresh.close()
    for world in worlds.values():
        world.close()
    p, r = statistics.median(pooled) * 1e3, statistics.median(rebuilt) * 1e3
    return {
        "pooled_reset_ms_median": p,
        "rebuild_ms_median": r,
        "speedup": r / p,
        "max_replay_difference": worst,
    }


def bench_ik(n: int) -> dict:
    arm = ArmModel()
    rng = np.random.default_rng(2)
    home = np.array(arm.desc.home)
    times, ok = [], 0
    for _ in range(n):
        target = arm.tcp_pose(np.clip(home + rng.uniform(-0.5, 0.5, 6), arm.lower, arm.upper))
        t = time.perf_counter()
        res = arm.ik(target, home, rng=rng)
        times.append(time.perf_counter() - t)
        ok += res.success
    return {"ik_ms_median": statistics.median(times) * 1e3, "ik_success": ok / n}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    res = {
        "control": bench_control(args.repeats),
        "reset": bench_reset(args.repeats),
        "ik": bench_ik(max(20, args.repeats // 4)),
    }
    if args.json:
        print(json.dumps(res))
        return
    r, k, c = res["reset"], res["ik"], res["control"]
    print(
        f"control: {c['control_steps_per_s']:.0f} control steps/s with impedance "
        f"vs {c['raw_control_steps_per_s']:.0f} raw -> ratio {c['ratio']:.2f} (goal >= 0.75); "
        f"per physics step: physics {c['raw_us_per_physics_step']:.1f} us, law "
        f"{c['law_us_per_physics_step']:.1f} us, state read + torques "
        f"{c['io_us_per_physics_step']:.1f} us; a law costing nothing would give "
        f"{c['zero_cost_law_ratio']:.2f}"
    )
    print(
        f"reset into another scene: pooled {r['pooled_reset_ms_median']:.3f} ms vs rebuild "
        f"{r['rebuild_ms_median']:.1f} ms median -> {r['speedup']:.0f}x (goal <= 10 ms); "
        f"max replay difference {r['max_replay_difference']:.1e}"
    )
    print(f"ik: {k['ik_ms_median']:.2f} ms median, success {k['ik_success']:.2f}")


if __name__ == "__main__":
    main()
