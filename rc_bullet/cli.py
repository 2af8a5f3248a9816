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

from rc_bullet.config import ConfigError, SceneConfig, load_yaml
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
    print(f"[1/3] generating one scene of each layout (seed {args.seed}) in {out}")
    specs = []
    for layout in LAYOUTS:
        manifest = generate_scenes(1, args.seed, out / layout, layout)
        specs.append(manifest["scenes"][0])
        print(f"      {layout:16s} -> {out / layout / manifest['scenes'][0]['preview']}")

    from rc_bullet.scene import SceneSpec

    spec = SceneSpec.from_dict(specs[0]["spec"])
    print("[2/3] impedance control: 10 random TCP goals around home, 2 s each")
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
        print("[3/3] snapshot: save, 100 control steps, restore, replay")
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
    return 0 if diff == 0.0 else 1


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
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, SceneError, FileExistsError, FileNotFoundError) as e:
        print(f"rc-bullet {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
