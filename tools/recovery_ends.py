"""How the evaluated recoveries ended, per task and method: a diagnosis of a sweep's runs.

Reads the plain files of a sweep or an archive (``eval.json``, ``progress.jsonl``,
``curve.json``, ``config.yaml`` of ``RUNS_DIR/<task>/<method>/seed<S>/``; no models, no
simulation) and sorts every evaluated failure by how its recovery episode ended:

- ``recovered``: the task goal held at the end;
- ``option failed``: the last action was a nominal option (RC, Lazy RC), which ran to its
  end without the goal (or met a failure on the way);
- ``primitive met a failure``: a primitive (or RLR's gripper action) ended the episode
  before the primitive budget, which only a detected failure does when the goal does not
  hold: the policy's own action caused a new failure;
- ``budget used up``: all ``max_primitives`` primitives taken without the goal (PP then runs
  the plan suffix its preconditions rate best, which failed).

Beside it, each method's training success (mean of the last 10 rollouts' real success rate,
stochastic actions, training failures) and its final test-split success (deterministic, the
dataset's test failures): a gap between the two is a policy that does not carry over from
the failures it trained on.

    python tools/recovery_ends.py docs/results/runs/cluttered-v3 docs/results/runs/v3 --markdown
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rc_bullet import rundir
from rc_bullet.envs import GRIPPER_NAMES
from rc_bullet.report import LABELS, collect
from rc_bullet.skills import PRIMITIVE_NAMES
from rc_bullet.vocab import GRIPPER_MODES, METHOD_MODES, OPTION_MODES

ENDS = ("recovered", "option failed", "primitive met a failure", "budget used up")


def end_of(detail: dict[str, Any], first_option: int | None, max_primitives: int) -> str:
    """How one evaluated recovery ended (one of ``ENDS``). ``first_option``: the index of the
    first option in the run's action space (None: no options); ``max_primitives``: its
    primitive budget."""
    actions = detail["actions"]
    if detail["recovered"]:
        return "recovered"
    if not actions:
        raise ValueError(f"episode {detail.get('episode')}: a recovery with no action")
    if first_option is not None and actions[-1] >= first_option:
        return "option failed"
    if len(actions) < max_primitives:
        return "primitive met a failure"
    return "budget used up"


def _run_layout(run: dict[str, Any], method: str) -> tuple[int | None, int]:
    """A run's first option index (None: no options) and primitive budget, from its config."""
    env = yaml.safe_load((Path(run["dir"]) / rundir.CONFIG).read_text()).get("env") or {}
    mode = METHOD_MODES[method]  # type: ignore[index]
    if mode == "rlr":  # primitives and the gripper, no options
        return None, int(env.get("rlr_max_primitives", 100))
    gripper = len(GRIPPER_NAMES) if mode in GRIPPER_MODES else 0
    first = len(PRIMITIVE_NAMES) + gripper if mode in OPTION_MODES else None
    return first, int(env.get("max_primitives", 10))


def _training_success(progress: list[dict[str, Any]], last: int = 10) -> float | None:
    rows = progress[-last:]
    if not rows:
        return None
    return float(np.mean([r.get("real_success_rate", r["success_rate"]) for r in rows]))


def recovery_ends(*roots: str | Path) -> list[dict[str, Any]]:
    """One row per (task, method): failures evaluated over its seeds, each end's count, and
    the mean training and final test-split success over the seeds."""
    rows = []
    for task, methods in collect(*roots).items():
        for method, runs in methods.items():
            counts = dict.fromkeys(ENDS, 0)
            train, test = [], []
            for run in runs:
                if not run["eval"]:
                    continue
                first, budget = _run_layout(run, method)
                for d in run["eval"]["failures_detail"]:
                    counts[end_of(d, first, budget)] += 1
                t = _training_success(run["progress"])
                if t is not None:
                    train.append(t)
                if run["curve"]:
                    test.append(float(run["curve"][-1]["test_success"]))
            rows.append(
                {
                    "task": task,
                    "method": method,
                    "seeds": len(runs),
                    "failures": sum(counts.values()),
                    **counts,
                    "training_success": float(np.mean(train)) if train else None,
                    "test_success": float(np.mean(test)) if test else None,
                }
            )
    return rows


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.0f} %"


def markdown(rows: list[dict[str, Any]]) -> str:
    head = ["task", "method", "failures (all seeds)", *ENDS, "training success", "test split"]
    out = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for r in rows:
        n = r["failures"]
        ends = [f"{r[e]} ({100 * r[e] / n:.0f} %)" if n else "0" for e in ENDS]
        label = LABELS[r["method"]].removeprefix("Nom+")
        out.append(
            f"| {r['task']} | {label} (n={r['seeds']}) | {n} | " + " | ".join(ends) + " | "
            f"{_pct(r['training_success'])} | {_pct(r['test_success'])} |"
        )
    return "\n".join(out) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="sweep or archive directories (RUNS_DIR)")
    ap.add_argument("--markdown", action="store_true", help="print a table, not JSON")
    args = ap.parse_args()
    rows = recovery_ends(*args.runs)
    if not rows:
        raise SystemExit(f"{', '.join(args.runs)}: no complete runs")
    print(markdown(rows) if args.markdown else json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
