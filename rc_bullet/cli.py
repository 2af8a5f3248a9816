"""The ``rc-bullet`` command line: its parser, its reference page and its entry point; what each
subcommand does is in :mod:`rc_bullet.commands`."""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rc_bullet.commands import (
    cmd_archive,
    cmd_config,
    cmd_convert_run,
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
from rc_bullet.files import InUse
from rc_bullet.registration import task_names
from rc_bullet.scene import SceneError
from rc_bullet.schema import ConfigError
from rc_bullet.vocab import METHODS, OBJECT_SHAPES


def _int_in(lo: int, hi: int | None = None, what: str = "an integer") -> Any:
    """An argparse type: an integer in [lo, hi] (an error naming the flag otherwise)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if value < lo or (hi is not None and value > hi):
            bounds = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
            raise argparse.ArgumentTypeError(f"must be {bounds}, got {value}")
        return value

    parse.__name__ = what  # argparse names the type in its messages
    return parse


SEED = _int_in(0, 2**32 - 1, "a seed")
COUNT = _int_in(1, what="a positive integer")
INDEX = _int_in(0, what="a non-negative integer")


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
    from rc_bullet import __version__

    p = argparse.ArgumentParser(
        prog="rc-bullet",
        description="rc_bullet: learn and run recovery policies for model-based manipulation "
        "(RecoveryChaining in PyBullet). Each subcommand has its own --help. Tasks of other "
        f"packages join through the entry-point group {ENTRY_POINTS!r} or --import MODULE "
        "(before the subcommand).",
        formatter_class=_Help,
    )
    p.add_argument("--version", action="version", version=f"rc-bullet {__version__}")
    p.add_argument(
        "--import",
        metavar="MODULE",
        dest="imports",
        action="append",
        help="import MODULE first, so the tasks it registers are known (repeatable)",
    )
    sub = p.add_subparsers(dest="command", required=True)

    d = _sub(sub, "demo", help="the pipeline, small, on shelf: discover, train, evaluate")
    d.add_argument("--seed", type=SEED, default=0)
    d.add_argument("--failures", type=COUNT, default=40, help="failures to discover")
    d.add_argument("--timesteps", type=COUNT, default=50_000, help="RC training control steps")
    d.add_argument("--episodes", type=COUNT, default=50, help="evaluation episodes")
    d.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output directory (default: ./rc_bullet_demo, or -2, -3, ... if it exists)",
    )
    d.set_defaults(func=cmd_demo)

    s = _sub(sub, "scenes", help="generate random scenes (URDFs, manifest, previews)")
    s.add_argument("--n", type=COUNT, required=True, help="number of scenes")
    s.add_argument("--seed", type=SEED, required=True)
    s.add_argument("--out", type=Path, required=True, help="new output directory")
    s.add_argument("--task", choices=task_names(), default="shelf", help="whose scenes")
    s.add_argument(
        "--shape",
        choices=OBJECT_SHAPES,
        default=None,
        help="the object to shelve (default: the config's, a box)",
    )
    s.add_argument("--config", type=Path, default=None, help="YAML file of the task's scene keys")
    s.add_argument("--no-preview", action="store_true", help="skip the PNG previews")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=cmd_scenes)

    def task_args(q: argparse.ArgumentParser) -> None:
        q.add_argument("--task", choices=task_names(), required=True)
        q.add_argument("--seed", type=SEED, required=True)
        q.add_argument("--config", type=Path, default=None, help="YAML file of TaskConfig keys")

    n = _sub(sub, "nominal", help="nominal success rate over fresh random episodes")
    task_args(n)
    n.add_argument("--episodes", type=COUNT, required=True)
    n.add_argument("--json", action="store_true", help="print one JSON object")
    n.add_argument("--quiet", action="store_true", help="no progress on stderr")
    n.set_defaults(func=cmd_nominal)

    dc = _sub(sub, "discover", help="record nominal failures into a dataset")
    task_args(dc)
    dc.add_argument("--failures", type=COUNT, required=True, help="failures to record")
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

    r = _sub(sub, "render", help="render a nominal or recovery episode headless (.gif, .mp4, .png)")
    task_args(r)
    r.add_argument("--out", type=Path, required=True)
    r.add_argument(
        "--policy",
        type=Path,
        default=None,
        help="a run: render evaluation episode --episode of --seed (as rc-bullet evaluate "
        "draws it) with this policy recovering from its failure; .png gives a contact sheet",
    )
    r.add_argument("--episode", type=INDEX, default=0, help="episode index within the seed")
    r.add_argument("--every", type=COUNT, default=2, help="control steps per frame")
    r.set_defaults(func=cmd_render)

    t = _sub(
        sub,
        "train",
        help="train a recovery policy (PPO): rc, lazy-rc, pp, rlr",
        description="Train a recovery policy with PPO. A new run needs --out and --failures "
        "(and takes --task, --method, --seed, --timesteps, --config, else the config's "
        "defaults); --resume RUN continues a run from its checkpoint, with --timesteps to "
        "train longer.",
    )
    t.add_argument("--task", choices=task_names(), default=None, help="(new run; default shelf)")
    t.add_argument("--method", choices=METHODS, default=None, help="(new run; default rc)")
    t.add_argument(
        "--failures", type=Path, default=None, help="failure dataset directory (new run: needed)"
    )
    t.add_argument(
        "--timesteps", type=COUNT, default=None, help="simulated control steps (default 200000)"
    )
    t.add_argument("--seed", type=SEED, default=None, help="(new run; default 0)")
    t.add_argument("--out", type=Path, default=None, help="new run directory (new run: needed)")
    t.add_argument("--resume", type=Path, default=None, help="continue this run directory")
    t.add_argument("--config", type=Path, default=None, help="YAML file of TrainConfig keys")
    t.add_argument("--json", action="store_true", help="print one JSON object")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_train)

    cf = _sub(
        sub,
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
    cv = _sub(
        sub,
        "convert-run",
        help="convert a run of rc_bullet 0.1.0 (pickled model.zip) to the plain formats",
        description="Convert a run of rc_bullet 0.1.0: load its model.zip and vecnormalize.pkl "
        "(pickle: loading one runs whatever code it holds) and write policy.pth and "
        "normalizer.npz beside them. Only for runs you trust; needs --trust-pickle.",
    )
    cv.add_argument("run", type=Path, help="the run directory")
    cv.add_argument(
        "--trust-pickle",
        action="store_true",
        help="load the pickles: you trust where the run came from",
    )
    cv.set_defaults(func=cmd_convert_run)

    e = _sub(sub, "evaluate", help="Nom + recovery success on fresh random episodes")
    e.add_argument("--task", choices=task_names(), required=True)
    e.add_argument("--policy", type=Path, nargs="+", required=True, help="run directories")
    e.add_argument("--episodes", type=COUNT, required=True)
    e.add_argument("--seed", type=SEED, required=True)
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
    sw.add_argument("--seeds", type=SEED, nargs="+", required=True)
    sw.add_argument("--timesteps", type=COUNT, required=True, help="control steps per run")
    sw.add_argument("--out", type=Path, required=True, help="RUNS_DIR (reused: runs resume)")
    sw.add_argument("--episodes", type=COUNT, default=200, help="evaluation episodes per run")
    sw.add_argument("--eval-seed", type=SEED, default=1)
    sw.add_argument("--failures", type=COUNT, default=100, help="failures discovered per task")
    sw.add_argument("--workers", type=COUNT, default=None, help="local processes (default: cores)")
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

    ar = _sub(
        sub, "archive", help="copy a sweep's plain result files (what report reads) to commit them"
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


ENTRY_POINTS = "rc_bullet.tasks"
"""The entry-point group a package's tasks join the CLI by: each entry point names a module
(or a callable) that registers its tasks (:func:`rc_bullet.registration.register_task`)."""


def load_task_modules(argv: list[str]) -> list[str]:
    """Import the modules that register tasks before the parser lists them: every entry point
    of :data:`ENTRY_POINTS`, then each ``--import MODULE`` of ``argv``. Returns ``argv``
    without the ``--import`` options."""
    import importlib
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINTS):
        loaded = ep.load()
        if callable(loaded):
            loaded()
    rest, i = [], 0
    while i < len(argv):
        word = argv[i]
        if word == "--import" or word.startswith("--import="):
            module = word.partition("=")[2] if "=" in word else None
            if module is None:
                if i + 1 >= len(argv):
                    raise SystemExit("rc-bullet: error: argument --import: expected a module")
                module, i = argv[i + 1], i + 1
            try:
                importlib.import_module(module)
            except ImportError as e:
                raise SystemExit(f"rc-bullet: error: argument --import: {e}") from None
        else:
            rest.append(word)
        i += 1
    return rest


def _resume_hint(args: argparse.Namespace) -> str:
    """What resumes an interrupted command, where something does."""
    if args.command == "train":
        run = args.resume or args.out
        return f"; resume with: rc-bullet train --resume {run}" if run else ""
    if args.command == "sweep":
        return "; run the same command again: finished runs are skipped, the others resume"
    if args.command == "demo":
        return "; what it finished is on disk, rerun it with --out to start afresh"
    return "; nothing half-written is left"


def _one_line(command: str, default: Callable[..., None]) -> Callable[..., None]:
    """rc_bullet's own warnings as one line naming the command (not Python's two lines with
    the source of the line that warned); other packages' warnings as they come."""
    package = Path(__file__).resolve().parent

    def show(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: Any = None,
        line: str | None = None,
    ) -> None:
        if Path(filename).resolve().is_relative_to(package):
            print(f"rc-bullet {command}: warning: {message}", file=sys.stderr)
        else:
            default(message, category, filename, lineno, file, line)

    return show


def main(argv: list[str] | None = None) -> int:
    argv = load_task_modules(list(sys.argv[1:] if argv is None else argv))
    args = build_parser().parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _one_line(args.command, warnings.showwarning)
            return args.func(args)
    except (ConfigError, SceneError, FileExistsError, FileNotFoundError, ValueError, InUse) as e:
        print(f"rc-bullet {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\nrc-bullet {args.command}: interrupted{_resume_hint(args)}", file=sys.stderr)
        sys.stdout.flush()
        sys.stderr.flush()
        # skip the interpreter's teardown: PyBullet's clients and SB3's loggers raise from
        # their finalizers then, and every file rc_bullet writes is already whole on disk
        os._exit(130)


if __name__ == "__main__":
    sys.exit(main())
