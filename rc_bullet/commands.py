"""What each ``rc-bullet`` subcommand does: one function per subcommand, reading top to bottom.
The arguments are parsed in :mod:`rc_bullet.cli`; heavy modules are imported inside the
functions, so ``rc-bullet --help`` starts fast."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from rc_bullet.config import TaskConfig, TrainConfig
from rc_bullet.schema import from_dict, load_yaml, read_yaml_mapping, to_dict


def _scene_keys(args: argparse.Namespace) -> dict:
    """The task's scene keys: the --config YAML's, --shape laid over them."""
    keys = read_yaml_mapping(args.config) if args.config else {}
    return {**keys, "target_shape": args.shape} if args.shape else keys


def cmd_scenes(args: argparse.Namespace) -> int:
    from rc_bullet.scenegen import generate_scenes

    manifest = generate_scenes(
        args.n, args.seed, args.out, args.task, _scene_keys(args), previews=not args.no_preview
    )
    summary = {
        "out": str(args.out),
        "task": args.task,
        "seed": args.seed,
        "scenes": [s["name"] for s in manifest["scenes"]],
    }
    print(
        json.dumps(summary)
        if args.json
        else f"wrote {len(manifest['scenes'])} {args.task} scenes to {args.out}"
    )
    return 0


def _fresh_dir(base: Path) -> Path:
    """``base``, or ``base-2``, ``base-3``, ... : the first that does not exist yet."""
    path, n = base, 1
    while path.exists():
        n += 1
        path = base.with_name(f"{base.name}-{n}")
    return path


def cmd_demo(args: argparse.Namespace) -> int:
    """The whole pipeline, small, on the shelf task: discover, train RC, evaluate, report."""
    from rc_bullet.discovery import discover
    from rc_bullet.evaluate import evaluate
    from rc_bullet.report import write_report
    from rc_bullet.rundir import failures_dir, read_curve, run_dir
    from rc_bullet.train import train

    out = Path(args.out) if args.out else _fresh_dir(Path("rc_bullet_demo"))
    print(f"rc-bullet demo: writing under {out.resolve()}")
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
        given = {"task": args.task, "method": args.method, "seed": args.seed}
        given["failures"] = str(args.failures) if args.failures else None
        for key, value in given.items():
            saved = getattr(cfg, key)
            if value is not None and value != saved and not (
                key == "failures" and Path(value).resolve() == Path(saved).resolve()
            ):
                raise ValueError(
                    f"--{key} {value} contradicts the run's {key} {saved} "
                    f"({args.resume}/config.yaml): leave it out to resume the run"
                )
        if args.config:
            raise ValueError("--config goes with a new run: a resumed run keeps its config")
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


def cmd_convert_run(args: argparse.Namespace) -> int:
    from rc_bullet.legacy import convert_run

    done = convert_run(args.run, trust_pickle=args.trust_pickle)
    print(f"converted {', '.join(str(d) for d in done)}: policy.pth, normalizer.npz")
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
