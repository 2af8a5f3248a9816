"""Table I, the learning curves and the nominal-option counts of a sweep directory.

Reads ``RUNS_DIR/<task>/<method>/seed<S>/`` (eval.json, curve.json, progress.jsonl,
result.json; see rc_bullet.sweep) and writes the files below. :func:`archive` copies those
plain files (no models) of a sweep elsewhere, to be committed and reported from.

- ``table1.md`` / ``table1.csv``: overall success per task of Nom, Nom+RC, Nom+Lazy RC,
  Nom+PP, Nom+RLR; mean over seeds with a 95 % Student-t interval (Nom: the Wilson interval
  over the evaluation episodes, which every run of a task shares), plus Lazy RC's savings
  and the wall time each method's runs took (training, curve scoring, evaluation);
- ``curves_<task>.png``: test-split recovery success vs simulated control steps, mean and
  min-max over seeds;
- ``options_<task>.png``: the paper's Fig. 8, how often RC picks each nominal option in each
  120-action rollout, mean over seeds.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import yaml

from rc_bullet import rundir
from rc_bullet.curves import BOOTSTRAP_DRAWS, curve_grid, lazy_savings
from rc_bullet.files import atomic_write, json_digest, manifest_digest
from rc_bullet.registration import task_names
from rc_bullet.software import differences
from rc_bullet.stats import mean_ci, wilson
from rc_bullet.vocab import METHODS

LABELS = {
    "rc": "Nom+RC",
    "lazy-rc": "Nom+Lazy RC",
    "pp": "Nom+PP",
    "rlr": "Nom+RLR",
    "rc-release": "Nom+RC-release",
}
COLORS = {"rc": "C0", "lazy-rc": "C1", "pp": "C2", "rlr": "C3", "rc-release": "C4"}


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def collect(*roots: str | Path) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """{task: {method: [run, ...]}} of every run directory with a complete training, over one
    or more roots (a sweep's or an archive's); a run found under two roots is an error."""
    found: dict[str, dict[str, list[dict[str, Any]]]] = {}
    seen: dict[tuple[str, str, str], Path] = {}
    for task in task_names():
        for method in METHODS:
            runs = [
                r for root in map(Path, roots) for r in sorted((root / task / method).glob("seed*"))
            ]
            for run in sorted(runs, key=lambda r: _seed_order(r.name)):
                result = _read_json(run / rundir.RESULT)
                if not result or not result.get("complete"):
                    continue
                if (task, method, run.name) in seen:
                    raise ValueError(
                        f"{task} {method} {run.name} is in two of the roots "
                        f"({seen[task, method, run.name]} and {run}): report one of them"
                    )
                seen[task, method, run.name] = run
                progress = rundir.read_progress(run)
                found.setdefault(task, {}).setdefault(method, []).append(
                    {
                        "dir": run,
                        "result": result,
                        "eval": rundir.read_eval(run),
                        "curve": _read_json(run / rundir.CURVE) or [],
                        "progress": progress,
                    }
                )
    return found


def _seed_order(name: str) -> tuple[int, str]:
    """seed2 before seed10; other names after, alphabetically."""
    digits = name.removeprefix("seed")
    return (int(digits), "") if digits.isdigit() else (1 << 30, name)


def table(found: dict[str, dict[str, list[dict[str, Any]]]]) -> list[dict[str, Any]]:
    rows = []
    for task, methods in found.items():
        evals = [r["eval"] for runs in methods.values() for r in runs if r["eval"]]
        if not evals:
            continue
        episodes = evals[0]["episodes"]
        nom = float(np.mean([e["nominal_success"] for e in evals]))
        lo, hi = wilson(round(nom * episodes), episodes)
        rows.append(
            {
                "task": task,
                "entry": "Nom",
                "mean": nom,
                "lo": lo,
                "hi": hi,
                "seeds": len(evals),
                "episodes": episodes,
            }
        )
        for method in METHODS:
            ev = [r["eval"] for r in methods.get(method, []) if r["eval"]]
            if not ev:
                continue
            m, lo, hi = mean_ci([e["overall_success"] for e in ev], bounds=(0.0, 1.0))
            if len(ev) == 1:  # one seed: the binomial interval over its episodes
                lo, hi = ev[0]["ci95"]
            rows.append(
                {
                    "task": task,
                    "entry": LABELS[method],
                    "mean": m,
                    "lo": lo,
                    "hi": hi,
                    "seeds": len(ev),
                    "episodes": ev[0]["episodes"],
                }
            )
    return rows


def _signed(saving: float | None) -> str:
    """A relative saving in words; None (the level never reached) is "never"."""
    if saving is None:
        return "never"
    return f"{100 * saving:.0f} % fewer" if saving >= 0 else f"{-100 * saving:.0f} % more"


def _relative(saving: float | None) -> str:
    return "" if saving is None else f" ({_signed(saving)})"


def _markdown(rows: list[dict[str, Any]], found: dict[str, Any]) -> str:
    entries = ["Nom", *[LABELS[m] for m in METHODS]]
    out = io.StringIO()
    out.write("| task | " + " | ".join(entries) + " |\n")
    out.write("|---" * (len(entries) + 1) + "|\n")
    for task in found:
        cells = []
        for e in entries:
            r = next((x for x in rows if x["task"] == task and x["entry"] == e), None)
            if r is None:
                cells.append("-")
                continue
            pct = f"{100 * r['mean']:.1f} [{100 * r['lo']:.1f}, {100 * r['hi']:.1f}]"
            n = f"{r['episodes']} ep." if e == "Nom" else f"n={r['seeds']}"
            cells.append(f"{pct} ({n})")
        out.write(f"| {task} | " + " | ".join(cells) + " |\n")
    out.write(
        "\nOverall success (%) on fresh random episodes: the nominal plan, then the recovery "
        "policy from the live failure. Mean over seeds [95 % Student-t interval over seeds] "
        "(n = seeds; with one seed, and for Nom, the Wilson interval over the evaluation "
        "episodes, which every run of a task shares).\n"
    )
    out.write(_software_note(found))
    out.write(_resume_note(found))
    out.write(_dataset_note(found))
    out.write(_time_note(found))
    for task, methods in found.items():
        s = lazy_savings(methods)
        if s is None:
            continue
        out.write(f"\n### Lazy RC on {task}\n\n")
        lz = "not reached" if s["lazy_steps"] is None else f"{s['lazy_steps']:.0f}"
        fewer = s["saving"]
        if s["rc_steps"] is not None:  # RC's curve always reaches its own final, if any
            reach = (
                f"RC's mean curve first reaches it at {s['rc_steps']:.0f} control steps, Lazy "
                f"RC's at {lz}{_relative(fewer)}"
            )
            if s["saving_ci95"] is not None:
                reach += (
                    f"; resampling each method's seeds ({BOOTSTRAP_DRAWS} draws), the saving's "
                    f"95 % interval is {_signed(s['saving_ci95'][0])} to "
                    f"{_signed(s['saving_ci95'][1])}"
                )
                if s["saving_unreached"]:
                    reach += (
                        f" (in {100 * s['saving_unreached']:.0f} % of the draws Lazy RC's curve "
                        "never reaches the level)"
                    )
        else:
            reach = "RC learned nothing on the test split, so there is no level to reach"
        out.write(
            f"RC's final mean test-split recovery success is {100 * s['rc_final_test_success']:.1f}"
            f" % (budget {s['rc_budget']:.0f} control steps); {reach}. Lazy RC's own final: "
            f"{100 * s['lazy_final_test_success']:.1f} %. Averaged over the whole budget (the "
            f"area under the mean curve), RC scores {100 * s['rc_mean_test_success']:.1f} % and "
            f"Lazy RC {100 * s['lazy_mean_test_success']:.1f} %. The curves are measured on the "
            "dataset's test failures only, so one failure is several points.\n\n"
        )
        lazy_runs = [r for r in methods["lazy-rc"] if r["result"].get("lazy")]
        stats = [r["result"]["lazy"] for r in lazy_runs]
        if stats:
            names = _skill_names(lazy_runs[0]["dir"], task)
            out.write(
                "| option | outcomes seen | first in use at | precision | recall | lazy-hit rate "
                "| steps saved | active seeds |\n"
            )
            out.write("|---|---|---|---|---|---|---|---|\n")
            for k in range(len(stats[0])):
                col = [s[k] for s in stats]
                judged = [c for c in col if c["threshold"] is not None]

                def mean_of(key: str, judged: list = judged) -> str:
                    return f"{np.mean([c[key] for c in judged]):.3f}" if judged else "-"

                first = [f for f in (_first_active(r["progress"], k) for r in lazy_runs) if f]
                first_at = f"{np.median(first):.0f} ({len(first)}/{len(col)})" if first else "never"
                name = f"{k} {names[k]}" if k < len(names) else str(k)
                out.write(
                    f"| {name} | {np.mean([c['outcomes'] for c in col]):.0f} | {first_at} | "
                    f"{mean_of('precision')} | {mean_of('recall')} | "
                    f"{np.mean([c['hit_rate'] for c in col]):.3f} | "
                    f"{np.mean([c['steps_saved'] for c in col]):.0f} | "
                    f"{sum(bool(c['active']) for c in col)}/{len(col)} |\n"
                )
            out.write(
                "\nPer option at the end of training: outcomes seen (real rollouts it learned "
                "from, mean over seeds); first in use at = the control steps at which its "
                "classifier first became confident enough to be used (median over the seeds "
                "where it did, and how many did); precision and recall on the confirmation "
                "split (mean over the seeds whose calibration split gave a threshold; '-' if "
                "none did), lazy-hit rate = lazy rewards / times chosen and steps saved = control "
                "steps not simulated (means over all seeds), seeds whose classifier was in use "
                "at the end.\n"
            )
    return out.getvalue()


def wall_times(found: dict[str, Any]) -> list[dict[str, Any]]:
    """Per task and method of the runs :func:`collect` found: the mean wall
    seconds of training, learning-curve scoring and evaluation (None where no run recorded
    one: only a sweep times its evaluation), and their sum over the runs, from the split
    :func:`rc_bullet.rundir.record_evaluation_wall` completes in each ``result.json`` (it
    adds up the processes of a resumed run; runs without a split are left out)."""
    rows = []
    for task, methods in found.items():
        for method in METHODS:
            walls = [r["result"].get("wall") for r in methods.get(method, [])]
            walls = [w for w in walls if w and "training_s" in w]
            if not walls:
                continue
            parts = {
                "training_s": [w["training_s"] for w in walls],
                "curve_s": [w.get("curve_s", 0.0) for w in walls],
                "evaluation_s": [e for e in map(rundir.evaluation_s, walls) if e is not None],
            }
            total = float(sum(map(sum, parts.values())))
            rows.append(
                {"task": task, "method": method, "runs": len(walls), "total_s": total}
                | {k: sum(v) / len(v) if v else None for k, v in parts.items()}
            )
    return rows


def _time_note(found: dict[str, Any]) -> str:
    rows = wall_times(found)
    if not rows:
        return ""
    out = ["\n### Where the time went\n\n"]
    out.append("| task | method | runs | training | curve scoring | evaluation | all its runs |\n")
    out.append("|---|---|---|---|---|---|---|\n")
    for r in rows:
        ev = "-" if r["evaluation_s"] is None else f"{r['evaluation_s']:.0f} s"
        out.append(
            f"| {r['task']} | {r['method']} | {r['runs']} | {r['training_s']:.0f} s | "
            f"{r['curve_s']:.0f} s | {ev} | {r['total_s'] / 3600:.2f} h |\n"
        )
    hours = sum(r["total_s"] for r in rows) / 3600
    n = sum(r["runs"] for r in rows)
    total = (
        f"All {n} runs: {hours:.2f} h of one worker each, so at least {hours / 2:.2f} h on two"
        if n > 1
        else f"The run: {hours:.2f} h"
    )
    out.append(
        "\nWall time of a run, mean over the seeds, as each run recorded it (a resumed run's "
        f"processes added up; '-': no evaluation timed, as outside a sweep). {total}; the "
        "failure datasets' discovery and the shared nominal prefixes come on top, once per "
        "task.\n"
    )
    return "".join(out)


def _software_note(found: dict[str, Any]) -> str:
    """The packages the runs were trained with (``result.json``'s ``software``): one line
    when they agree, else per task the runs grouped by the versions of the packages that
    differ."""
    runs = [r for methods in found.values() for rs in methods.values() for r in rs]
    if not runs:
        return ""
    records = [r["result"].get("software") for r in runs]
    diff = differences(records)
    if not diff:
        if not records[0]:
            return "\nSoftware: not recorded by these runs.\n"
        listed = ", ".join(f"{k} {v}" for k, v in records[0].items())
        return f"\nSoftware (every run): {listed}.\n"
    out = [
        "\n**The runs were trained with different software** (a seed's result can differ "
        f"between them: {', '.join(diff)}):\n"
    ]
    for task, methods in found.items():
        groups: dict[str, list[str]] = {}
        for method, rs in methods.items():
            for r in rs:
                sw = r["result"].get("software")
                key = (
                    ", ".join(f"{k} {sw.get(k, 'unrecorded')}" for k in diff)
                    if sw
                    else "not recorded"
                )
                groups.setdefault(key, []).append(f"{method}/{Path(r['dir']).name}")
        if len(groups) > 1:
            for key, names in groups.items():
                out.append(f"- {task}, {key}: {' '.join(names)}\n")
    return "".join(out)


def _resume_note(found: dict[str, Any]) -> str:
    """The runs that were resumed from a checkpoint (``result.json``'s ``resumes``), and how
    many of the others did not record it: a resume draws fresh episodes, so such a run is not
    bit-identical to an uninterrupted one of the same seed."""
    resumed, unrecorded = [], 0
    for task, methods in found.items():
        for method, rs in methods.items():
            for r in rs:
                n = r["result"].get("resumes")
                if n is None:
                    unrecorded += 1
                elif n:
                    resumed.append(f"{task} {method}/{Path(r['dir']).name} ({n}x)")
    if not resumed and not unrecorded:
        return "\nEvery run trained uninterrupted (none resumed from a checkpoint).\n"
    out = "\nResumed from a checkpoint, so not bit-identical to an uninterrupted run: "
    out += ", ".join(resumed) if resumed else "none recorded"
    if unrecorded:
        out += f" ({unrecorded} runs did not record whether they were resumed)"
    return out + ".\n"


def _dataset_note(found: dict[str, Any]) -> str:
    """Per task whose runs were not all trained on one failure dataset, the runs grouped by
    dataset (``result.json``'s ``dataset``, :attr:`FailureDataset.digest`; for a run from
    before it was recorded, the digest of the manifest beside it, marked *; a digest in
    0.2.0's form, of the checksums alone, is matched to the manifest beside it). Empty when
    they agree."""
    out = []
    for task, methods in found.items():
        groups: dict[str | None, list[str]] = {}
        for method, rs in methods.items():
            for r in rs:
                name = f"{method}/{Path(r['dir']).name}"
                digest = r["result"].get("dataset")
                beside = _manifest(r["dir"], task)
                name += "*" if digest is None else ""
                # 0.2.0 and earlier recorded the checksums' digest alone: the same dataset
                if beside and digest in (None, json_digest(beside[1].get("sha256"), 16)):
                    digest = manifest_digest(beside[1])
                groups.setdefault(digest, []).append(name)
        if len(groups) < 2:
            continue
        out.append(f"\n**{task}'s runs were trained on different failure datasets** (*: not")
        out.append(" recorded by the run; the manifest beside it):\n")
        for digest, names in groups.items():
            out.append(f"- {f'dataset {digest}' if digest else 'unknown'}: {' '.join(names)}\n")
    return "".join(out)


def _manifest(run: Path, task: str) -> tuple[Path, dict[str, Any]] | None:
    """A run's failure dataset manifest and its path (the sweep's layout
    RUNS_DIR/failures/<task>/, or the path its config names); None when neither is readable."""
    cfg = _read_yaml(run / rundir.CONFIG) or {}
    for ds in (run.parents[2] / "failures" / task, Path(str(cfg.get("failures", "")))):
        manifest = _read_json(ds / "manifest.json")
        if manifest and manifest.get("skill_names"):
            return ds / "manifest.json", manifest
    return None


def _skill_names(run: Path, task: str) -> list[str]:
    """The option names of a run, from its failure dataset's manifest; [] if unreadable."""
    found = _manifest(run, task)
    return list(found[1]["skill_names"]) if found else []


def _read_yaml(path: Path) -> Any:
    try:
        return yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError):
        return None


def _first_active(progress: list[dict[str, Any]], option: int) -> int | None:
    """Control steps of the first rollout after which ``option``'s classifier was in use."""
    for row in progress:
        lazy = row.get("lazy")
        if lazy and option < len(lazy) and lazy[option].get("active"):
            return int(row["sim_steps"])
    return None


def _plot_curves(task: str, methods: dict[str, list[dict[str, Any]]], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6, 4))
    for method in METHODS:
        runs = [r for r in methods.get(method, []) if r["curve"]]
        if not runs:
            continue
        grid, v = curve_grid(runs)
        ax.plot(
            grid, v.mean(0), color=COLORS[method], label=f"{LABELS[method][4:]} (n={len(runs)})"
        )
        ax.fill_between(grid, v.min(0), v.max(0), color=COLORS[method], alpha=0.2)
    ax.set_xlabel("simulated control steps")
    ax.set_ylabel("recovery success (test failures)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"{task}: learning curves (mean, min-max over seeds)")
    ax.legend()
    _save(fig, path)


def _plot_options(task: str, runs: list[dict[str, Any]], names: list[str], path: Path) -> None:
    rows = [r["progress"] for r in runs if r["progress"]]
    fig, ax = plt.subplots(figsize=(6, 4))
    if rows:
        n = min(len(p) for p in rows)
        counts = np.array([[row["options"] for row in p[:n]] for p in rows], dtype=float)
        for k in range(counts.shape[2]):
            label = names[k] if k < len(names) else f"option {k}"
            ax.plot(np.arange(1, n + 1), counts[:, :, k].mean(0), label=label)
    ax.set_xlabel("rollout (120 actions each)")
    ax.set_ylabel("times chosen per rollout")
    ax.set_title(f"{task}: nominal options chosen by RC (mean over {len(rows)} seeds)")
    if rows:
        ax.legend()
    _save(fig, path)


def recovery_by_type(methods: dict[str, list[dict[str, Any]]]) -> dict[str, dict[str, list[int]]]:
    """{method: {failure type: [failures, recovered]}} summed over the runs' evaluations."""
    out: dict[str, dict[str, list[int]]] = {}
    for method in METHODS:
        for run in methods.get(method, []):
            for kind, (n, rec) in ((run["eval"] or {}).get("by_failure_type") or {}).items():
                acc = out.setdefault(method, {}).setdefault(kind, [0, 0])
                acc[0] += int(n)
                acc[1] += int(rec)
    return out


def _plot_by_type(task: str, methods: dict[str, list[dict[str, Any]]], path: Path) -> None:
    counts = recovery_by_type(methods)
    kinds = sorted({k for per in counts.values() for k in per})
    fig, ax = plt.subplots(figsize=(6, 4))
    width = 0.8 / max(1, len(counts))
    for i, (method, per) in enumerate(counts.items()):
        x = np.arange(len(kinds)) + (i - (len(counts) - 1) / 2) * width
        n = np.array([per.get(k, [0, 0])[0] for k in kinds], dtype=float)
        rec = np.array([per.get(k, [0, 0])[1] for k in kinds], dtype=float)
        share = np.divide(rec, n, out=np.zeros_like(rec), where=n > 0)
        seeds = len(methods[method])
        bars = ax.bar(
            x, share, width, color=COLORS[method], label=f"{LABELS[method][4:]} (n={seeds})"
        )
        labels = [f"{int(r)}/{int(t)}" for r, t in zip(rec, n, strict=True)]
        ax.bar_label(bars, labels=labels, fontsize=7, padding=1)
    ax.set_xticks(np.arange(len(kinds)), kinds)
    ax.set_ylim(0, 1.1)
    ax.set_ylabel("share of failures recovered")
    ax.set_title(f"{task}: recovery by failure type (recovered/failures, all seeds)")
    ax.legend(fontsize=8)
    _save(fig, path)


def _save(fig: Any, path: Path) -> None:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write(path, buf.getvalue())


def write_report(root: str | Path | list[str | Path], out: str | Path) -> list[Path]:
    """Write Table I (Markdown, CSV) and the plots of the runs under ``root`` (one directory,
    or a list of them whose runs are reported together); returns the files written."""
    from rc_bullet.tasks import TASK_CLASSES

    roots = list(root) if isinstance(root, list) else [root]
    found = collect(*roots)
    if not found:
        where = ", ".join(map(str, roots))
        raise FileNotFoundError(f"{where}: no complete runs (RUNS_DIR/<task>/<method>/seed<S>)")
    out = Path(out)
    rows = table(found)
    files = [out / "table1.md", out / "table1.csv"]
    atomic_write(files[0], _markdown(rows, found).encode())
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=["task", "entry", "mean", "lo", "hi", "seeds", "episodes"])
    w.writeheader()
    w.writerows(rows)
    atomic_write(files[1], buf.getvalue().encode())
    for task, methods in found.items():
        files.append(out / f"curves_{task}.png")
        _plot_curves(task, methods, files[-1])
        if recovery_by_type(methods):
            files.append(out / f"by_failure_type_{task}.png")
            _plot_by_type(task, methods, files[-1])
        if methods.get("rc"):
            files.append(out / f"options_{task}.png")
            _plot_options(task, methods["rc"], list(TASK_CLASSES[task].skill_names), files[-1])
    return files


def _refuse_other_datasets(found: dict[str, Any], dest: Path) -> None:
    """An archive keeps one failure manifest per task: refuse to replace it with another
    dataset's while ``dest`` holds runs of that task that this archive does not replace."""
    for task, methods in found.items():
        first = next(r for rs in methods.values() for r in rs)
        new = _manifest(first["dir"], task)
        old = _read_json(dest / "failures" / task / "manifest.json")
        if not new or not old or manifest_digest(old) == manifest_digest(new[1]):
            continue
        incoming = {(m, Path(r["dir"]).name) for m, rs in methods.items() for r in rs}
        kept = [
            f"{m}/{r['dir'].name}"
            for m, rs in collect(dest).get(task, {}).items()
            for r in rs
            if (m, r["dir"].name) not in incoming
        ]
        if kept:
            raise ValueError(
                f"{dest}: its {task} runs {' '.join(kept)} were trained on another failure "
                f"dataset than {new[0]}; archive into another directory and report both "
                "(rc-bullet report DIR DIR ...)"
            )


def archive(root: str | Path, dest: str | Path, models: bool = False) -> list[Path]:
    """Copy the plain result files of every complete run under ``root`` (the sweep layout) to
    ``dest`` in the same layout, so a sweep's results can be committed and reported from
    there (``rc-bullet report DEST`` gives the same tables and plots). Copied: the files of
    ``RESULT_FILES``, every ``eval*.json`` and each task's failure manifest; with ``models``
    also ``policy.pth``, ``normalizer.npz`` and PP's ``preconditions/`` (what ``rc-bullet
    evaluate`` needs). Files are written atomically and replace older copies; the failure
    manifest of a task is not replaced by another dataset's while ``dest`` keeps runs trained
    on the old one (archive into another directory, report both). Returns the files
    written."""
    root, dest = Path(root), Path(dest)
    if root.resolve() == dest.resolve():
        raise ValueError(f"{dest}: the archive must be another directory than {root}")
    found = collect(root)
    if not found:
        raise FileNotFoundError(f"{root}: no complete runs (RUNS_DIR/<task>/<method>/seed<S>)")
    _refuse_other_datasets(found, dest)
    copies: dict[Path, Path] = {}  # target -> source
    for task, methods in found.items():
        for runs in methods.values():
            for r in runs:
                run: Path = r["dir"]
                # what a report reads (and failures/<task>/manifest.json for option names);
                # the models, what makes a sweep large, only when asked for
                names = list(rundir.RESULT_FILES) + (list(rundir.MODEL_FILES) if models else [])
                files = [run / n for n in names] + sorted(run.glob("eval*.json"))
                if models:
                    files += sorted((run / rundir.PRECONDITIONS).glob("*"))
                copies.update({dest / f.relative_to(root): f for f in files if f.is_file()})
                manifest = _manifest(run, task)
                if manifest:
                    copies.setdefault(dest / "failures" / task / "manifest.json", manifest[0])
    for target, src in copies.items():
        atomic_write(target, src.read_bytes())
    return list(copies)


__all__ = [
    "archive",
    "collect",
    "recovery_by_type",
    "table",
    "wall_times",
    "write_report",
]
