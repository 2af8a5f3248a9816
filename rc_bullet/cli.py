"""The ``rc-bullet`` command line. Each subcommand reads top to bottom."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rc_bullet.config import TASKS, ConfigError, SceneConfig, TaskConfig, load_yaml
from rc_bullet.scene import LAYOUTS, SceneError


def _scene_config(args: argparse.Namespace) -> SceneConfig:
    cfg = load_yaml(SceneConfig, args.config) if args.config else SceneConfig()
    return dataclasses.replace(cfg, target_shape=args.shape) if args.shape else cfg


def cmd_scenes(args: argparse.Namespace) -> int:
    from rc_bullet.scenegen import generate_scenes

    manifest = generate_scenes(
        args.n, args.seed, args.out, args.layout, _scene_config(args), previews=not args.no_preview
    )
    summary = {
        "out": str(args.out),
        "layout": args.layout,
        "seed": args.seed,
        "scenes": [s["name"] for s in manifest["scenes"]],
    }
    print(
        json.dumps(summary)
        if args.json
        else f"wrote {len(manifest['scenes'])} {args.layout} scenes to {args.out}"
    )
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """A short, real run of the world: scenes, previews, impedance control, snapshots."""
    from rc_bullet.control import ArmController
    from rc_bullet.scenegen import generate_scenes
    from rc_bullet.sim import World, max_state_difference, physics_state
    from rc_bullet.types import Pose, rotation_angle

    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="rc_bullet_demo_"))
    print(f"[1/4] generating one scene of each layout (seed {args.seed}) in {out}")
    specs = []
    for layout in LAYOUTS:
        manifest = generate_scenes(1, args.seed, out / layout, layout)
        specs.append(manifest["scenes"][0])
        print(f"      {layout:16s} -> {out / layout / manifest['scenes'][0]['preview']}")

    from rc_bullet.scene import SceneSpec

    spec = SceneSpec.from_dict(specs[0]["spec"])
    print("[2/4] impedance control: 10 random TCP goals around home, 2 s each")
    rng = np.random.default_rng(args.seed)
    with World(spec) as world:
        ctl = ArmController(world)
        home = world.save()
        errors = []
        t0 = time.perf_counter()
        for _ in range(10):
            world.restore(home)
            q = ctl.q() + rng.uniform(-0.3, 0.3, ctl.model.nq)
            goal = ctl.model.tcp_pose(np.clip(q, ctl.model.lower + 0.2, ctl.model.upper - 0.2))
            ctl.set_goal(goal)
            ctl.step(40)
            tcp = ctl.tcp_pose()
            errors.append(
                (
                    np.linalg.norm(tcp.position - goal.position) * 1000,
                    np.degrees(rotation_angle(tcp.rotation, goal.rotation)),
                )
            )
        wall = time.perf_counter() - t0
        err = np.array(errors)
        print(
            f"      max error {err[:, 0].max():.2f} mm / {err[:, 1].max():.2f} deg; "
            f"{400 / wall:.0f} control steps/s"
        )
        print("[3/4] snapshot: save, 100 control steps, restore, replay")
        world.restore(home)
        ctl.set_goal(Pose(ctl.goal.position + np.array([0.0, 0.1, -0.15]), ctl.goal.quat))
        snap = world.save()
        first = []
        for _ in range(100):
            ctl.step(1)
            first.append(physics_state(world))
        world.restore(snap)
        diff = 0.0
        for ref in first:
            ctl.step(1)
            diff = max(diff, max_state_difference(ref, physics_state(world)))
        print(f"      max replay difference {diff:.1e} (0 = bit-identical)")

    from rc_bullet.discovery import discover, verify
    from rc_bullet.rollout import run_nominal
    from rc_bullet.tasks import make_task

    print("[4/4] shelf task: nominal plan on 10 episodes, then 3 failures recorded and verified")
    with make_task("shelf") as task:
        nominal = run_nominal(task, 10, args.seed)
    print(f"      nominal success {nominal['success_rate']:.0%}; failures {nominal['failures']}")
    manifest = discover("shelf", 3, args.seed, out / "failures")
    check = verify(out / "failures")
    print(
        f"      {manifest['failures']} failures ({manifest['counts']}) in {manifest['runs']} runs "
        f"-> {out / 'failures'}; {check['restored']}/{check['records']} restore bit-exact"
    )
    ok = diff == 0.0 and check["restored"] == check["records"]
    return 0 if ok else 1


def _task_config(args: argparse.Namespace) -> TaskConfig | None:
    return load_yaml(TaskConfig, args.config) if args.config else None


def _progress(label: str, total: int, quiet: bool):
    """A one-line progress counter on stderr (stdout stays clean for --json)."""
    start = time.perf_counter()

    def show(done: int, extra: str = "") -> None:
        if quiet:
            return
        rate = done / max(time.perf_counter() - start, 1e-9)
        end = "\n" if done >= total else ""
        print(f"\r{label}: {done}/{total} {extra} ({rate:.1f}/s)", end=end, file=sys.stderr)

    return show


def cmd_nominal(args: argparse.Namespace) -> int:
    from rc_bullet.rollout import run_nominal
    from rc_bullet.tasks import make_task

    show = _progress(f"nominal {args.task}", args.episodes, args.quiet)
    with make_task(args.task, _task_config(args)) as task:
        summary = run_nominal(task, args.episodes, args.seed, lambda i, _: show(i + 1))
    if args.json:
        print(json.dumps(summary))
    else:
        print(
            f"{args.task}: nominal success {summary['success_rate']:.1%} over "
            f"{args.episodes} episodes (seed {args.seed}); failures {summary['failures']}"
        )
    return 0


def cmd_discover(args: argparse.Namespace) -> int:
    from rc_bullet.discovery import discover

    show = _progress(f"discover {args.task}", args.failures, args.quiet)
    manifest = discover(
        args.task,
        args.failures,
        args.seed,
        args.out,
        _task_config(args),
        progress=lambda n, runs: show(n, f"failures after {runs} runs"),
    )
    if not args.quiet:
        print(file=sys.stderr)
    out = {"task": args.task, "failures": manifest["failures"], "runs": manifest["runs"]}
    out["out"] = str(args.out)
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"recorded {manifest['failures']} failures in {manifest['runs']} runs "
            f"({manifest['counts']}) -> {args.out}"
        )
    return 0 if manifest["failures"] == args.failures else 1


def cmd_failures_verify(args: argparse.Namespace) -> int:
    from rc_bullet.discovery import DatasetError, verify

    try:
        result = verify(args.dir)
    except DatasetError as e:
        print(f"rc-bullet failures verify: {e}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"{result['restored']}/{result['records']} records restored bit-exact; "
            f"max state error {result['max_state_error']:.1e}"
        )
    return 0 if result["restored"] == result["records"] else 1


def cmd_render(args: argparse.Namespace) -> int:
    from rc_bullet.tasks import make_task
    from rc_bullet.video import record_episode, write_png, write_video

    with make_task(args.task, _task_config(args)) as task:
        frames, outcome = record_episode(task, args.seed, args.episode, every=args.every)
    if args.out.suffix.lower() == ".png":
        write_png(frames[len(frames) // 2], args.out)  # mid-episode: the robot at work
    else:
        write_video(frames, args.out)
    print(
        f"{args.task} seed {args.seed} episode {args.episode}: {outcome}; "
        f"{len(frames)} frames -> {args.out}"
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rc-bullet", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("demo", help="a short real run: scenes, previews, control, snapshots")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--out", type=Path, default=None, help="output directory (default: a temp dir)")
    d.set_defaults(func=cmd_demo)

    s = sub.add_parser("scenes", help="generate random scenes (URDFs, manifest, previews)")
    s.add_argument("--n", type=int, required=True, help="number of scenes")
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--out", type=Path, required=True, help="new output directory")
    s.add_argument("--layout", choices=LAYOUTS, default="shelf")
    s.add_argument(
        "--shape",
        choices=("box", "can", "bottle"),
        default=None,
        help="the object to shelve (default: the config's, a box)",
    )
    s.add_argument("--config", type=Path, default=None, help="YAML file of SceneConfig keys")
    s.add_argument("--no-preview", action="store_true", help="skip the PNG previews")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=cmd_scenes)

    def task_args(q: argparse.ArgumentParser) -> None:
        q.add_argument("--task", choices=TASKS, required=True)
        q.add_argument("--seed", type=int, required=True)
        q.add_argument("--config", type=Path, default=None, help="YAML file of TaskConfig keys")

    n = sub.add_parser("nominal", help="nominal success rate over fresh random episodes")
    task_args(n)
    n.add_argument("--episodes", type=int, required=True)
    n.add_argument("--json", action="store_true", help="print one JSON object")
    n.add_argument("--quiet", action="store_true", help="no progress on stderr")
    n.set_defaults(func=cmd_nominal)

    dc = sub.add_parser("discover", help="record nominal failures into a dataset")
    task_args(dc)
    dc.add_argument("--failures", type=int, required=True, help="failures to record")
    dc.add_argument("--out", type=Path, required=True, help="new dataset directory")
    dc.add_argument("--json", action="store_true", help="print one JSON object")
    dc.add_argument("--quiet", action="store_true", help="no progress on stderr")
    dc.set_defaults(func=cmd_discover)

    fl = sub.add_parser("failures", help="failure datasets")
    fsub = fl.add_subparsers(dest="failures_command", required=True)
    fv = fsub.add_parser("verify", help="restore every record and check it is bit-exact")
    fv.add_argument("dir", type=Path)
    fv.add_argument("--json", action="store_true", help="print one JSON object")
    fv.set_defaults(func=cmd_failures_verify)

    r = sub.add_parser("render", help="render a nominal episode headless (.gif, .mp4, .png)")
    task_args(r)
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--episode", type=int, default=0, help="episode index within the seed")
    r.add_argument("--every", type=int, default=2, help="control steps per frame")
    r.set_defaults(func=cmd_render)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, SceneError, FileExistsError, FileNotFoundError, ValueError) as e:
        print(f"rc-bullet {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
