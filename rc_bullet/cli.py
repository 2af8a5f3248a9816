"""The ``rc-bullet`` command line. Each subcommand reads top to bottom."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
import time
from pathlib import Path

from rc_bullet.config import SceneConfig, TaskConfig, TrainConfig
from rc_bullet.registration import task_names
from rc_bullet.scene import LAYOUTS, SceneError
from rc_bullet.schema import ConfigError, from_dict, load_yaml, read_yaml_mapping, to_dict
from rc_bullet.vocab import METHODS, OBJECT_SHAPES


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
    """The whole pipeline, small, on the shelf task: discover, train RC, evaluate, report."""
    from rc_bullet.discovery import discover
    from rc_bullet.evaluate import evaluate
    from rc_bullet.report import write_report
    from rc_bullet.rundir import failures_dir, read_curve, run_dir
    from rc_bullet.train import train

    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="rc_bullet_demo_"))
    t0 = time.perf_counter()

    def stamp() -> str:
        return f"({time.perf_counter() - t0:.0f} s)"

    data = failures_dir(out, "shelf")
    print(f"[1/4] shelf: discovering {args.failures} nominal failures -> {data}")
    show = _progress("      discover", args.failures, False)
    manifest = discover(
        "shelf", args.failures, args.seed, data, progress=lambda n, r: show(n, f"after {r} runs")
    )
    print(
        f"      {manifest['failures']} failures in {manifest['runs']} nominal runs "
        f"({manifest['counts']}) {stamp()}"
    )
    run = run_dir(out, "shelf", "rc", args.seed)
    cfg = TrainConfig(
        task="shelf",
        method="rc",
        failures=str(data),
        timesteps=args.timesteps,
        seed=args.seed,
        eval_every=max(args.timesteps // 5, 1),
        checkpoint_every=args.timesteps,
    )
    print(f"[2/4] training RC (PPO, paper settings) for {args.timesteps} control steps -> {run}")
    result = train(cfg, run)
    curve = ", ".join(
        f"{p['test_success']:.0%}" for p in read_curve(run)
    )
    print(f"      test-split recovery success along training: {curve} {stamp()}")
    print(f"[3/4] evaluating Nom and Nom+RC on {args.episodes} fresh episodes")
    show = _progress("      evaluate", args.episodes, False)
    ev = evaluate("shelf", [run], args.episodes, args.seed + 1, lambda i, _: show(i))
    print(
        f"      nominal {ev['nominal_success']:.0%}, Nom+RC {ev['overall_success']:.0%} "
        f"(recovered {ev['runs'][0]['recovered']} of {ev['failures']} failures) {stamp()}"
    )
    print(f"[4/4] report -> {out / 'report'}")
    files = write_report(out, out / "report")
    print((out / "report" / "table1.md").read_text())
    print("      " + "\n      ".join(str(f) for f in files))
    print(
        f"done in {time.perf_counter() - t0:.0f} s; train more: rc-bullet train --resume {run} "
        f"--timesteps 200000"
    )
    return 0 if result["complete"] else 1


def _task_config(args: argparse.Namespace) -> TaskConfig | None:
    return load_yaml(TaskConfig, args.config) if args.config else None


def _emit(args: argparse.Namespace, data: dict, text: str) -> None:
    """One JSON object on stdout with --json, else the human-readable line."""
    print(json.dumps(data) if args.json else text)


def _progress(label: str, total: int, quiet: bool):
    """Progress on stderr (stdout stays clean for --json): a bar on a terminal, a line now and
    then in a log file."""
    from rc_bullet.progress import Progress

    bar = Progress(label, total, quiet=quiet, interval=30.0)

    def show(done: int, extra: str = "") -> None:
        bar.update_to(done, extra)
        if done >= total:
            bar.close(extra)

    return show


def cmd_nominal(args: argparse.Namespace) -> int:
    from rc_bullet.episodes import run_nominal
    from rc_bullet.tasks import make_task

    show = _progress(f"nominal {args.task}", args.episodes, args.quiet)
    with make_task(args.task, _task_config(args)) as task:
        summary = run_nominal(task, args.episodes, args.seed, lambda i, _: show(i + 1))
    _emit(
        args,
        summary,
        (
            f"{args.task}: nominal success {summary['success_rate']:.1%} over "
            f"{args.episodes} episodes (seed {args.seed}); failures {summary['failures']}"
        ),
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
    _emit(
        args,
        out,
        (
            f"recorded {manifest['failures']} failures in {manifest['runs']} runs "
            f"({manifest['counts']}) -> {args.out}"
        ),
    )
    return 0 if manifest["failures"] == args.failures else 1


def cmd_failures_verify(args: argparse.Namespace) -> int:
    from rc_bullet.discovery import DatasetError, verify

    try:
        result = verify(args.dir)
    except DatasetError as e:
        print(f"rc-bullet failures verify: {e}", file=sys.stderr)
        return 1
    _emit(
        args,
        result,
        (
            f"{result['restored']}/{result['records']} records restored bit-exact; "
            f"max state error {result['max_state_error']:.1e}"
        ),
    )
    return 0 if result["restored"] == result["records"] else 1


def cmd_render(args: argparse.Namespace) -> int:
    from rc_bullet.tasks import make_task
    from rc_bullet.video import (
        contact_sheet,
        record_episode,
        record_recovery,
        write_png,
        write_video,
    )

    png = args.out.suffix.lower() == ".png"
    if args.policy is None:
        with make_task(args.task, _task_config(args)) as task:
            frames, outcome = record_episode(task, args.seed, args.episode, every=args.every)
        if png:
            write_png(frames[len(frames) // 2], args.out)  # mid-episode: the robot at work
        else:
            write_video(frames, args.out)
        print(
            f"{args.task} seed {args.seed} episode {args.episode}: {outcome}; "
            f"{len(frames)} frames -> {args.out}"
        )
        return 0
    from rc_bullet.episodes import eval_rng
    from rc_bullet.evaluate import load_policy, task_config_of

    policy = load_policy(args.policy)
    if policy.cfg.task != args.task:
        raise ValueError(f"{args.policy} was trained on {policy.cfg.task!r}, not {args.task!r}")
    with make_task(args.task, task_config_of(policy)) as task:
        frames, summary = record_recovery(
            task,
            eval_rng(args.seed, args.episode),
            policy.act,
            policy.mode,
            policy.cfg.env,
            policy.finisher(),
            every=args.every,
        )
    if png:
        write_png(contact_sheet(frames), args.out)
    else:
        write_video(frames, args.out)
    rec = summary["recovered"]
    what = (
        f"nominal {summary['nominal']}"
        if rec is None
        else f"{summary['nominal']}, then {', '.join(summary['actions'])}: "
        + ("recovered" if rec else "not recovered")
    )
    print(
        f"{args.task} evaluation seed {args.seed} episode {args.episode}: {what}; "
        f"{len(frames)} frames -> {args.out}"
    )
    return 0


def _train_config(args: argparse.Namespace) -> TrainConfig:
    """Defaults <- --config YAML <- the flags given on the command line."""
    failures = getattr(args, "failures", None)
    overrides = {
        k: v
        for k, v in {
            "task": args.task,
            "method": args.method,
            "failures": str(failures) if failures else None,
            "timesteps": getattr(args, "timesteps", None),
            "seed": getattr(args, "seed", None),
        }.items()
        if v is not None
    }
    if args.config:
        return load_yaml(TrainConfig, args.config, overrides)
    return from_dict(TrainConfig, overrides)


def cmd_config(args: argparse.Namespace) -> int:
    """Print the configuration in force, every default written out, as YAML that the
    matching flag reads back unchanged."""
    import yaml

    from rc_bullet.tasks import TASK_CLASSES

    if args.of == "task":
        cfg = load_yaml(TaskConfig, args.task_config) if args.task_config else None
        data = to_dict(TASK_CLASSES[args.task].resolve(cfg))
    else:
        if args.task_config:
            raise ValueError("--task-config goes with --of task")
        data = to_dict(_train_config(args))
    print(yaml.safe_dump(data, sort_keys=False), end="")
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from rc_bullet.train import resume_config, train

    if args.resume:
        cfg, out = resume_config(args.resume, args.timesteps), args.resume
    else:
        if args.out is None:
            raise ValueError("--out RUN is required (or --resume RUN)")
        cfg, out = _train_config(args), args.out
    result = train(cfg, out, resume=bool(args.resume), progress=not args.quiet)
    _emit(
        args,
        {**result, "out": str(out)},
        (
            f"trained {cfg.method} on {cfg.task} (seed {cfg.seed}) for {result['sim_steps']} "
            f"control steps: test-split recovery {result['final_test_success']:.1%} -> {out}"
        ),
    )
    return 0


def cmd_evaluate(args: argparse.Namespace) -> int:
    from rc_bullet.evaluate import evaluate

    show = _progress(f"evaluate {args.task}", args.episodes, args.quiet)
    res = evaluate(
        args.task,
        args.policy,
        args.episodes,
        args.seed,
        lambda i, _: show(i),
        prefixes=args.prefixes,
        target_object=args.object,
        config_overrides=read_yaml_mapping(args.config) if args.config else None,
    )
    if args.json:
        print(json.dumps(res))
    else:
        lo, hi = res["ci95"]
        what = f"{args.task} ({args.object})" if args.object else args.task
        print(
            f"{what}: nominal {res['nominal_success']:.1%}, overall "
            f"{res['overall_success']:.1%} [{lo:.1%}, {hi:.1%}], recovery "
            f"{res['recovery_success']:.1%} of {res['failures']} failures, "
            f"{args.episodes} episodes (seed {args.seed})"
        )
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from rc_bullet.sweep import SweepError, sweep

    base = load_yaml(TrainConfig, args.config) if args.config else None
    task_cfg = load_yaml(TaskConfig, args.task_config) if args.task_config else None
    try:
        results = sweep(
            args.out,
            args.tasks,
            args.methods,
            args.seeds,
            args.timesteps,
            episodes=args.episodes,
            eval_seed=args.eval_seed,
            failures=args.failures,
            workers=args.workers,
            ray_address=args.ray,
            base=base,
            progress=lambda m: print(m, flush=True),
            task_config=task_cfg,
        )
    except SweepError as e:
        print(f"rc-bullet sweep: error: {e}", file=sys.stderr)
        return 1
    print(f"{len(results)} runs complete in {args.out}; next: rc-bullet report {args.out}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from rc_bullet.export import export_policy

    meta = export_policy(args.run, args.out)
    _emit(
        args,
        {"out": str(args.out), **meta},
        (
            f"exported {meta['method']} for {meta['task']} v{meta['task_version']} "
            f"({len(meta['action_names'])} actions, {sum(f[1] for f in meta['observation_fields'])}"
            f" observation entries) -> {args.out}; load it with rc_bullet.runtime.Recoverer"
        ),
    )
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from rc_bullet.report import write_report

    if args.out is None and len(args.runs_dir) > 1:
        raise SystemExit("rc-bullet report: with several RUNS_DIRs give --out")
    out = args.out or args.runs_dir[0] / "report"
    files = write_report(args.runs_dir, out)
    print((out / "table1.md").read_text())
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def cmd_archive(args: argparse.Namespace) -> int:
    from rc_bullet.report import archive

    files = archive(args.runs_dir, args.dest, models=args.models)
    size = sum(f.stat().st_size for f in files)
    print(f"archived {len(files)} files ({size / 1e6:.1f} MB) -> {args.dest}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rc-bullet", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("demo", help="the pipeline, small, on shelf: discover, train, evaluate")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--failures", type=int, default=40, help="failures to discover")
    d.add_argument("--timesteps", type=int, default=50_000, help="RC training control steps")
    d.add_argument("--episodes", type=int, default=50, help="evaluation episodes")
    d.add_argument("--out", type=Path, default=None, help="output directory (default: a temp dir)")
    d.set_defaults(func=cmd_demo)

    s = sub.add_parser("scenes", help="generate random scenes (URDFs, manifest, previews)")
    s.add_argument("--n", type=int, required=True, help="number of scenes")
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--out", type=Path, required=True, help="new output directory")
    s.add_argument("--layout", choices=LAYOUTS, default="shelf")
    s.add_argument(
        "--shape",
        choices=OBJECT_SHAPES,
        default=None,
        help="the object to shelve (default: the config's, a box)",
    )
    s.add_argument("--config", type=Path, default=None, help="YAML file of SceneConfig keys")
    s.add_argument("--no-preview", action="store_true", help="skip the PNG previews")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=cmd_scenes)

    def task_args(q: argparse.ArgumentParser) -> None:
        q.add_argument("--task", choices=task_names(), required=True)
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

    r = sub.add_parser(
        "render", help="render a nominal or recovery episode headless (.gif, .mp4, .png)"
    )
    task_args(r)
    r.add_argument("--out", type=Path, required=True)
    r.add_argument(
        "--policy",
        type=Path,
        default=None,
        help="a run: render evaluation episode --episode of --seed (as rc-bullet evaluate "
        "draws it) with this policy recovering from its failure; .png gives a contact sheet",
    )
    r.add_argument("--episode", type=int, default=0, help="episode index within the seed")
    r.add_argument("--every", type=int, default=2, help="control steps per frame")
    r.set_defaults(func=cmd_render)

    t = sub.add_parser("train", help="train a recovery policy (PPO): rc, lazy-rc, pp, rlr")
    t.add_argument("--task", choices=task_names(), default=None)
    t.add_argument("--method", choices=METHODS, default=None)
    t.add_argument("--failures", type=Path, default=None, help="failure dataset directory")
    t.add_argument("--timesteps", type=int, default=None, help="simulated control steps")
    t.add_argument("--seed", type=int, default=None)
    t.add_argument("--out", type=Path, default=None, help="new run directory")
    t.add_argument("--resume", type=Path, default=None, help="continue this run directory")
    t.add_argument("--config", type=Path, default=None, help="YAML file of TrainConfig keys")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_train)

    cf = sub.add_parser(
        "config",
        help="print the configuration a run would use, every default written out, as YAML",
        description="Print the configuration in force as YAML: --of train (the default) the "
        "TrainConfig that train/sweep --config read back; --of task the task's resolved "
        "TaskConfig (its detector, noise and params filled in) that discover/nominal/evaluate "
        "--config and sweep --task-config read back.",
    )
    cf.add_argument("--task", choices=task_names(), required=True)
    cf.add_argument("--method", choices=METHODS, default=None)
    cf.add_argument("--of", choices=("train", "task"), default="train")
    cf.add_argument("--config", type=Path, default=None, help="YAML file of TrainConfig keys")
    cf.add_argument("--task-config", type=Path, default=None, help="YAML of TaskConfig keys")
    cf.set_defaults(func=cmd_config)

    x = sub.add_parser("export", help="a trained run as plain arrays for rc_bullet.runtime")
    x.add_argument("run", type=Path, help="a complete run directory (rc, lazy-rc or rlr)")
    x.add_argument("--out", type=Path, required=True, help="the export file (.npz)")
    x.add_argument("--json", action="store_true", help="print one JSON object")
    x.set_defaults(func=cmd_export)
    e = sub.add_parser("evaluate", help="Nom + recovery success on fresh random episodes")
    e.add_argument("--task", choices=task_names(), required=True)
    e.add_argument("--policy", type=Path, nargs="+", required=True, help="run directories")
    e.add_argument("--episodes", type=int, required=True)
    e.add_argument("--seed", type=int, required=True)
    e.add_argument(
        "--object",
        default=None,
        help="shelf tasks: evaluate with this target object instead of the trained one "
        f"({', '.join(OBJECT_SHAPES)})",
    )
    e.add_argument(
        "--config",
        help="YAML file of TaskConfig keys laid over the trained ones (a deliberate "
        "mismatch, e.g. sim: {object_friction: 0.5}); eval.json is not written",
    )
    e.add_argument(
        "--prefixes",
        type=Path,
        help="nominal-prefix cache directory: reused when it matches, simulated into when absent",
    )
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.add_argument("--quiet", action="store_true", help="no progress on stderr")
    e.set_defaults(func=cmd_evaluate)

    sw = sub.add_parser("sweep", help="train and evaluate the tasks x methods x seeds matrix")
    sw.add_argument("--tasks", choices=task_names(), nargs="+", required=True)
    sw.add_argument("--methods", choices=METHODS, nargs="+", required=True)
    sw.add_argument("--seeds", type=int, nargs="+", required=True)
    sw.add_argument("--timesteps", type=int, required=True, help="control steps per run")
    sw.add_argument("--out", type=Path, required=True, help="RUNS_DIR (reused: runs resume)")
    sw.add_argument("--episodes", type=int, default=200, help="evaluation episodes per run")
    sw.add_argument("--eval-seed", type=int, default=1)
    sw.add_argument("--failures", type=int, default=100, help="failures discovered per task")
    sw.add_argument("--workers", type=int, default=None, help="local processes (default: cores)")
    sw.add_argument("--ray", default=None, metavar="ADDRESS", help="run on this Ray cluster")
    sw.add_argument("--config", type=Path, default=None, help="YAML of TrainConfig defaults")
    sw.add_argument(
        "--task-config",
        type=Path,
        default=None,
        help="YAML of TaskConfig keys for every task's failures, training and evaluation",
    )
    sw.set_defaults(func=cmd_sweep)

    rp = sub.add_parser("report", help="Table I (Markdown, CSV) and the plots of a sweep")
    rp.add_argument(
        "runs_dir", type=Path, nargs="+", help="a sweep's or archive's directory, or several"
    )
    rp.add_argument("--out", type=Path, default=None, help="default: RUNS_DIR/report")
    rp.set_defaults(func=cmd_report)

    ar = sub.add_parser(
        "archive", help="copy a sweep's plain result files (what report reads) to commit them"
    )
    ar.add_argument("runs_dir", type=Path)
    ar.add_argument("dest", type=Path)
    ar.add_argument("--models", action="store_true", help="also the models (what evaluate needs)")
    ar.set_defaults(func=cmd_archive)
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
