"""The ``rc-bullet`` command line: its parser, its reference page and its entry point; what each
subcommand does is in :mod:`rc_bullet.commands`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from rc_bullet.commands import (
    cmd_archive,
    cmd_config,
    cmd_demo,
    cmd_discover,
    cmd_evaluate,
    cmd_export,
    cmd_failures_verify,
    cmd_nominal,
    cmd_render,
    cmd_report,
    cmd_scenes,
    cmd_sweep,
    cmd_train,
)
from rc_bullet.registration import task_names
from rc_bullet.scene import SceneError
from rc_bullet.schema import ConfigError
from rc_bullet.vocab import METHODS, OBJECT_SHAPES


class _Help(argparse.HelpFormatter):
    """Help that shows each option's default (where it has one worth showing)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        shown = action.default not in (None, False, argparse.SUPPRESS)
        if shown and action.option_strings and "%(default)" not in text:
            text += " (default: %(default)s)"
        return text


def _sub(group: Any, name: str, help: str, **kw: Any) -> argparse.ArgumentParser:
    """A subcommand whose description is its help line unless it has its own."""
    kw.setdefault("description", help[0].upper() + help[1:] + ".")
    return group.add_parser(name, help=help, formatter_class=_Help, **kw)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="rc-bullet",
        description="rc_bullet: learn and run recovery policies for model-based manipulation "
        "(RecoveryChaining in PyBullet). Each subcommand has its own --help.",
        formatter_class=_Help,
    )
    sub = p.add_subparsers(dest="command", required=True)

    d = _sub(sub, "demo", help="the pipeline, small, on shelf: discover, train, evaluate")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--failures", type=int, default=40, help="failures to discover")
    d.add_argument("--timesteps", type=int, default=50_000, help="RC training control steps")
    d.add_argument("--episodes", type=int, default=50, help="evaluation episodes")
    d.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output directory (default: ./rc_bullet_demo, or -2, -3, ... if it exists)",
    )
    d.set_defaults(func=cmd_demo)

    s = _sub(sub, "scenes", help="generate random scenes (URDFs, manifest, previews)")
    s.add_argument("--n", type=int, required=True, help="number of scenes")
    s.add_argument("--seed", type=int, required=True)
    s.add_argument("--out", type=Path, required=True, help="new output directory")
    s.add_argument("--task", choices=task_names(), default="shelf", help="whose scenes")
    s.add_argument(
        "--shape",
        choices=OBJECT_SHAPES,
        default=None,
        help="the object to shelve (default: the config's, a box)",
    )
    s.add_argument(
        "--config", type=Path, default=None, help="YAML file of the task's scene keys"
    )
    s.add_argument("--no-preview", action="store_true", help="skip the PNG previews")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=cmd_scenes)

    def task_args(q: argparse.ArgumentParser) -> None:
        q.add_argument("--task", choices=task_names(), required=True)
        q.add_argument("--seed", type=int, required=True)
        q.add_argument("--config", type=Path, default=None, help="YAML file of TaskConfig keys")

    n = _sub(sub, "nominal", help="nominal success rate over fresh random episodes")
    task_args(n)
    n.add_argument("--episodes", type=int, required=True)
    n.add_argument("--json", action="store_true", help="print one JSON object")
    n.add_argument("--quiet", action="store_true", help="no progress on stderr")
    n.set_defaults(func=cmd_nominal)

    dc = _sub(sub, "discover", help="record nominal failures into a dataset")
    task_args(dc)
    dc.add_argument("--failures", type=int, required=True, help="failures to record")
    dc.add_argument("--out", type=Path, required=True, help="new dataset directory")
    dc.add_argument("--json", action="store_true", help="print one JSON object")
    dc.add_argument("--quiet", action="store_true", help="no progress on stderr")
    dc.set_defaults(func=cmd_discover)

    fl = _sub(sub, "failures", help="failure datasets")
    fsub = fl.add_subparsers(dest="failures_command", required=True)
    fv = _sub(fsub, "verify", help="restore every record and check it is bit-exact")
    fv.add_argument("dir", type=Path)
    fv.add_argument("--json", action="store_true", help="print one JSON object")
    fv.set_defaults(func=cmd_failures_verify)

    r = _sub(sub,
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

    t = _sub(sub, "train", help="train a recovery policy (PPO): rc, lazy-rc, pp, rlr")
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

    cf = _sub(sub,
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

    x = _sub(sub, "export", help="a trained run as plain arrays for rc_bullet.runtime")
    x.add_argument("run", type=Path, help="a complete run directory (rc, lazy-rc or rlr)")
    x.add_argument("--out", type=Path, required=True, help="the export file (.npz)")
    x.add_argument("--json", action="store_true", help="print one JSON object")
    x.set_defaults(func=cmd_export)
    e = _sub(sub, "evaluate", help="Nom + recovery success on fresh random episodes")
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

    sw = _sub(sub, "sweep", help="train and evaluate the tasks x methods x seeds matrix")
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

    rp = _sub(sub, "report", help="Table I (Markdown, CSV) and the plots of a sweep")
    rp.add_argument(
        "runs_dir", type=Path, nargs="+", help="a sweep's or archive's directory, or several"
    )
    rp.add_argument("--out", type=Path, default=None, help="default: RUNS_DIR/report")
    rp.set_defaults(func=cmd_report)

    ar = _sub(sub,
        "archive", help="copy a sweep's plain result files (what report reads) to commit them"
    )
    ar.add_argument("runs_dir", type=Path)
    ar.add_argument("dest", type=Path)
    ar.add_argument("--models", action="store_true", help="also the models (what evaluate needs)")
    ar.set_defaults(func=cmd_archive)
    return p


def reference_markdown() -> str:
    """The command-line reference page (docs/cli.md), generated from the parser."""
    parser = build_parser()
    out = [
        "# Command line",
        "",
        "Generated from the parser by `python tools/gen_cli_docs.py`; `rc-bullet COMMAND "
        "--help` prints the same.",
        "",
        "```text",
        parser.format_help().rstrip(),
        "```",
    ]

    def walk(p: argparse.ArgumentParser, words: list[str]) -> None:
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, child in action.choices.items():
                    if any(isinstance(a, argparse._SubParsersAction) for a in child._actions):
                        walk(child, [*words, name])
                        continue
                    out.extend(["", f"## {' '.join([*words, name])}", "", "```text"])
                    out.extend([child.format_help().rstrip(), "```"])

    walk(parser, [])
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, SceneError, FileExistsError, FileNotFoundError, ValueError) as e:
        print(f"rc-bullet {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
