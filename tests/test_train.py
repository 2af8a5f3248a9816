"""Training, evaluation, report and sweep on tiny budgets (learn a few hundred steps)."""

import json
import os
import platform
import shutil
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import yaml

from rc_bullet.cli import main
from rc_bullet.config import PPOConfig, TaskConfig, TrainConfig
from rc_bullet.curves import lazy_savings, steps_to_reach
from rc_bullet.discovery import FailureDataset
from rc_bullet.evaluate import evaluate, load_policy
from rc_bullet.files import json_digest, manifest_digest
from rc_bullet.report import (
    archive,
    collect,
    recovery_by_type,
    wall_times,
    write_report,
)
from rc_bullet.rundir import is_complete
from rc_bullet.schema import ConfigError, load_yaml, to_dict
from rc_bullet.software import KERNEL_ENV, differences, versions
from rc_bullet.stats import mean_ci, wilson
from rc_bullet.sweep import plan_jobs, run_job
from rc_bullet.train import train

TINY = PPOConfig(n_envs=2, n_steps=4, batch_size=8, n_epochs=2)


def tiny(datasets, method, **kw) -> TrainConfig:
    base = dict(
        task="shelf", method=method, failures=str(datasets["shelf"]), timesteps=256,
        eval_every=10_000, checkpoint_every=10_000, ppo=TINY,
    )  # fmt: skip
    return TrainConfig(**{**base, **kw})


@pytest.mark.parametrize("method", ["rc", "lazy-rc", "pp", "rlr"])
def test_train_each_method_writes_a_complete_run(datasets, tmp_path, method):
    run = tmp_path / method
    result = train(tiny(datasets, method), run, progress=False)
    assert result["complete"] and result["sim_steps"] >= 256 and is_complete(run)
    for f in ("config.yaml", "policy.pth", "normalizer.npz", "curve.json", "checkpoint"):
        assert (run / f).exists(), f
    assert any((run / "tb").rglob("events.*"))
    assert load_yaml(TrainConfig, run / "config.yaml") == tiny(datasets, method)
    assert (run / "preconditions").exists() == (method == "pp")
    policy = load_policy(run)
    n = {"rc": 15, "lazy-rc": 15, "pp": 12, "rlr": 14}[method]
    assert policy.model.action_space.n == n


def test_same_seed_same_run(datasets, tmp_path):
    a = train(tiny(datasets, "rc", timesteps=400), tmp_path / "a", progress=False)
    b = train(tiny(datasets, "rc", timesteps=400), tmp_path / "b", progress=False)
    assert a["sim_steps"] == b["sim_steps"] and a["actions"] == b["actions"]
    assert (tmp_path / "a" / "progress.jsonl").read_text() != ""

    def rows(run):
        lines = (tmp_path / run / "progress.jsonl").read_text().splitlines()
        return [{k: v for k, v in json.loads(x).items() if k != "wall_s"} for x in lines]

    assert rows("a") == rows("b")


def test_kept_worlds_change_speed_not_results(datasets, tmp_path):
    # every reset rebuilds the world (1 kept) or restores into a kept one (48): same run
    for n in (1, 48):
        train(tiny(datasets, "rlr", timesteps=400, max_worlds=n), tmp_path / f"w{n}",
              progress=False)  # fmt: skip

    def rows(run):
        lines = (tmp_path / run / "progress.jsonl").read_text().splitlines()
        return [{k: v for k, v in json.loads(x).items() if k != "wall_s"} for x in lines]

    assert len(rows("w1")) >= 3 and rows("w1") == rows("w48")
    # and a run may be resumed with another value
    again = train(tiny(datasets, "rlr", timesteps=600, max_worlds=8), tmp_path / "w1",
                  resume=True, progress=False)  # fmt: skip
    assert again["sim_steps"] >= 600


def test_resume_continues_and_refuses_a_different_config(datasets, tmp_path):
    run = tmp_path / "r"
    first = train(tiny(datasets, "lazy-rc"), run, progress=False)
    with pytest.raises(FileExistsError, match="--resume"):
        train(tiny(datasets, "lazy-rc"), run, progress=False)
    with pytest.raises(ValueError, match="different config"):
        train(tiny(datasets, "lazy-rc", seed=3), run, resume=True, progress=False)
    # the same dataset named by another path is the same config
    same = tiny(datasets, "lazy-rc", timesteps=600, failures=str(datasets["shelf"]) + "/.")
    assert same.failures != tiny(datasets, "lazy-rc").failures
    again = train(same, run, resume=True, progress=False)
    assert again["sim_steps"] >= 600 > first["sim_steps"]
    assert json.loads((run / "checkpoint" / "state.json").read_text())["resumes"] == 1
    assert (first["resumes"], again["resumes"]) == (0, 1)


def test_a_resume_drops_the_progress_rows_logged_after_its_checkpoint(datasets, tmp_path):
    run = tmp_path / "r"
    train(tiny(datasets, "rc"), run, progress=False)
    ckpt = json.loads((run / "checkpoint" / "state.json").read_text())["sim_steps"]
    with open(run / "progress.jsonl", "a") as fh:  # a rollout logged, then the process died
        fh.write(json.dumps({"sim_steps": ckpt + 77, "lost": True}) + "\n")
    again = train(tiny(datasets, "rc", timesteps=600), run, resume=True, progress=False)
    rows = [json.loads(x) for x in (run / "progress.jsonl").read_text().splitlines()]
    steps = [r["sim_steps"] for r in rows]
    assert not any(r.get("lost") for r in rows) and steps == sorted(set(steps))
    assert steps[-1] > ckpt and again["sim_steps"] >= 600


def test_a_run_of_another_task_version_is_refused(datasets, tmp_path):
    run = tmp_path / "v"
    train(tiny(datasets, "rc"), run, progress=False)
    assert json.loads((run / "task.json").read_text())["task"] == "shelf"
    (run / "task.json").unlink()  # as written before task versions were recorded
    with pytest.raises(ValueError, match="task version 0"):
        load_policy(run)
    with pytest.raises(ValueError, match="task version 0"):
        train(tiny(datasets, "rc", timesteps=600), run, resume=True, progress=False)


def test_train_config_yaml_rejects_unknown_keys(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("ppo:\n  n_steps: 12\n  n_stepz: 3\n")
    with pytest.raises(ConfigError, match="n_stepz"):
        load_yaml(TrainConfig, f)
    with pytest.raises(ConfigError, match="multiple of batch_size"):
        replace(TINY, batch_size=7)


def test_evaluate_report_and_cli(datasets, tmp_path, capsys):
    root = tmp_path / "sweep"
    runs = []
    for method, seed in (("rc", 0), ("rc", 1), ("lazy-rc", 0)):
        run = root / "shelf" / method / f"seed{seed}"
        train(tiny(datasets, method, seed=seed), run, progress=False)
        runs.append(run)
    res = evaluate("shelf", runs[:2], 4, seed=5)
    assert set(res) >= {"task", "episodes", "nominal_success", "overall_success",
                        "recovery_success", "ci95"}  # fmt: skip
    assert res["overall_success"] >= res["nominal_success"]
    assert res["ci95"][0] <= res["overall_success"] <= res["ci95"][1]
    assert json.loads((runs[0] / "eval.json").read_text())["episodes"] == 4
    evaluate("shelf", runs[:1], 3, seed=5)  # other settings: eval.json is kept
    assert json.loads((runs[0] / "eval.json").read_text())["episodes"] == 4
    assert json.loads((runs[0] / "eval-n3-seed5.json").read_text())["episodes"] == 3
    assert main(["evaluate", "--task", "shelf", "--policy", str(runs[2]), "--episodes", "4",
                 "--seed", "5", "--json", "--quiet"]) == 0  # fmt: skip
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["nominal_success"] == res["nominal_success"]  # the same fresh episodes
    files = write_report(root, tmp_path / "report")
    names = {f.name for f in files}
    assert {"table1.md", "table1.csv", "curves_shelf.png", "options_shelf.png"} <= names
    assert "by_failure_type_shelf.png" in names
    by_type = recovery_by_type(collect(root)["shelf"])
    rc_eval = json.loads((runs[0] / "eval.json").read_text())["by_failure_type"]
    assert by_type["rc"] == {  # summed over the two RC seeds' evaluations
        k: [v[0] + w[0], v[1] + w[1]]
        for (k, v), w in zip(
            rc_eval.items(),
            json.loads((runs[1] / "eval.json").read_text())["by_failure_type"].values(),
            strict=True,
        )
    }
    table = (tmp_path / "report" / "table1.md").read_text()
    assert "| shelf |" in table and "(n=2)" in table
    # the Lazy RC table names each option (from the dataset) and what it learned from
    assert "| option | outcomes seen | first in use at |" in table
    assert "| 0 Pick |" in table and "| 2 Place |" in table
    assert "Averaged over the whole budget (the area under the mean curve), RC scores" in table
    assert "### Where the time went" in table and "| shelf | rc | 2 | " in table
    # the software each run was trained with: one line while the runs agree
    result0 = json.loads((runs[0] / "result.json").read_text())
    assert result0["software"] == versions() and set(versions()) >= {"torch", "numpy"}
    assert json.loads((runs[0] / "eval.json").read_text())["software"] == versions()
    assert "Every run trained uninterrupted (none resumed from a checkpoint)." in table
    assert result0["dataset"] == FailureDataset(datasets["shelf"]).digest
    assert "trained on different failure datasets" not in table
    line = next(x for x in table.splitlines() if x.startswith("Software (every run): "))
    assert f"python {platform.python_version()}" in line and f"torch {versions()['torch']}" in line
    with pytest.raises(FileNotFoundError, match="no complete runs"):
        write_report(tmp_path / "empty", tmp_path / "r2")
    # the archive (plain files, no models) reports the same tables; --models adds the models
    assert main(["archive", str(root), str(tmp_path / "archive")]) == 0
    arch = tmp_path / "archive"
    assert not list(arch.rglob("policy.pth"))
    assert (arch / "failures" / "shelf" / "manifest.json").exists()
    write_report(arch, tmp_path / "r3")
    assert (tmp_path / "r3" / "table1.md").read_text() == table
    archive(root, arch, models=True)
    assert evaluate("shelf", [arch / "shelf" / "rc" / "seed0"], 4, seed=5, save=False)[
        "overall_success"] == res["runs"][0]["overall_success"]  # fmt: skip
    with pytest.raises(ValueError, match="another directory"):
        archive(root, root)
    # a run trained with another numpy is named
    other = json.loads((runs[1] / "result.json").read_text())
    other["software"]["numpy"] = "0.0"
    other["resumes"] = 2
    other["dataset"] = "0" * 16
    (runs[1] / "result.json").write_text(json.dumps(other))
    write_report(root, tmp_path / "r4")
    mixed = (tmp_path / "r4" / "table1.md").read_text()
    assert "**The runs were trained with different software**" in mixed
    assert "- shelf, numpy 0.0: rc/seed1\n" in mixed
    assert "not bit-identical to an uninterrupted run: shelf rc/seed1 (2x).\n" in mixed
    here = FailureDataset(datasets["shelf"]).digest
    assert "**shelf's runs were trained on different failure datasets** (*: not" in mixed
    assert f"- dataset {here}: rc/seed0 lazy-rc/seed0\n" in mixed
    assert f"- dataset {'0' * 16}: rc/seed1\n" in mixed
    del other["dataset"]  # as a run from before datasets were recorded: the manifest beside it
    (runs[1] / "result.json").write_text(json.dumps(other))
    write_report(root, tmp_path / "r5")
    assert "different failure datasets" not in (tmp_path / "r5" / "table1.md").read_text()
    # a run trained by 0.2.0 recorded the digest of the checksums alone: the same dataset
    other["dataset"] = json_digest(json.loads(
        (datasets["shelf"] / "manifest.json").read_text())["sha256"], 16)  # fmt: skip
    (runs[1] / "result.json").write_text(json.dumps(other))
    write_report(root, tmp_path / "r6")
    assert "different failure datasets" not in (tmp_path / "r6" / "table1.md").read_text()
    assert f"- shelf, numpy {np.__version__}: rc/seed0 lazy-rc/seed0\n" in mixed


def test_archives_of_other_datasets_stay_apart_and_report_together(datasets, tmp_path):
    root = tmp_path / "runs"
    for seed in (0, 1):
        run = root / "shelf" / "rc" / f"seed{seed}"
        train(tiny(datasets, "rc", seed=seed), run, progress=False)
        evaluate("shelf", [run], 2, seed=5)
    (root / "failures").mkdir()
    shutil.copytree(datasets["shelf"], root / "failures" / "shelf")
    arch, other = tmp_path / "arch", tmp_path / "other"
    archive(root, arch)
    # another archive: seed 1 as if trained on another dataset, with that dataset's manifest
    shutil.copytree(arch, other)
    shutil.rmtree(other / "shelf" / "rc" / "seed0")
    shutil.rmtree(arch / "shelf" / "rc" / "seed1")
    manifest = other / "failures" / "shelf" / "manifest.json"
    meta = json.loads(manifest.read_text())
    meta["sha256"]["trajectories.npz"] = "0" * 64
    manifest.write_text(json.dumps(meta))
    result = other / "shelf" / "rc" / "seed1" / "result.json"
    rec = json.loads(result.read_text())
    del rec["dataset"]  # a run from before datasets were recorded: the manifest beside it
    result.write_text(json.dumps(rec))
    # archiving seed 0's dataset over the other archive would orphan its seed 1
    with pytest.raises(ValueError, match=r"its shelf runs rc/seed1 were trained on another"):
        archive(arch, other)
    with pytest.raises(ValueError, match=r"shelf rc seed0 is in two of the roots"):
        write_report([arch, root], tmp_path / "r0")
    assert main(["report", str(arch), str(other), "--out", str(tmp_path / "r")]) == 0
    table = (tmp_path / "r" / "table1.md").read_text()
    assert "| shelf |" in table and "(n=2)" in table
    digest = FailureDataset(datasets["shelf"]).digest
    assert f"- dataset {digest}: rc/seed0\n" in table
    assert f"- dataset {manifest_digest(meta)}: rc/seed1*\n" in table
    with pytest.raises(SystemExit, match="give --out"):
        main(["report", str(arch), str(other)])


def test_software_records_the_cpu_and_numpys_simd_level():
    # NumPy and OpenBLAS pick kernels by CPU, so results are bit-identical per CPU kind only
    v = versions()
    assert v["cpu"].strip() == v["cpu"] != ""
    from numpy._core._multiarray_umath import __cpu_baseline__, __cpu_dispatch__

    assert v["numpy-simd"] in [*__cpu_dispatch__, *__cpu_baseline__, "none", "unknown"]
    # the BLAS kernels chosen for this process: forced ones are what it records
    code = "from rc_bullet.software import versions; print(versions()['blas'])"
    forced = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, "OPENBLAS_CORETYPE": "Sandybridge"}, capture_output=True, text=True,
        check=True,
    )  # fmt: skip
    assert forced.stdout.startswith("openblas ") and forced.stdout.strip().endswith(" Sandybridge")
    assert v["blas"].startswith("openblas ")  # NumPy's wheels bring OpenBLAS


def test_software_records_torchs_kernels_and_the_variables_that_force_kernels():
    # torch's ATen kernels and its static MKL change PPO's bits too; only their level and the
    # forcing variables can be read
    v = versions()
    assert v["torch-cpu"] not in ("", "unknown", "DEFAULT")
    env = {k: x for k, x in os.environ.items() if k not in KERNEL_ENV}
    assert versions_in(env)["kernel-env"] == "none"
    forced = versions_in({**env, "ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "AUTO"})
    assert forced["torch-cpu"] == "DEFAULT"
    assert forced["kernel-env"] == "MKL_CBWR=AUTO ATEN_CPU_CAPABILITY=default"
    assert differences([v, forced]).keys() >= {"torch-cpu", "kernel-env"}


def versions_in(env: dict[str, str]) -> dict[str, str]:
    """``versions()`` in a fresh interpreter with environment ``env``."""
    code = "import json; from rc_bullet.software import versions; print(json.dumps(versions()))"
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout)


def test_software_differences_name_unrecorded_runs():
    a = {"python": "3.11.7", "numpy": "2.4.6"}
    assert differences([a, dict(a)]) == {}
    assert differences([a, {**a, "numpy": "2.0.0"}]) == {"numpy": ["2.0.0", "2.4.6"]}
    assert differences([a, None]) == {
        "numpy": ["2.4.6", "unrecorded"], "python": ["3.11.7", "unrecorded"]
    }  # fmt: skip


def test_sweep_jobs_are_seed_major_and_skip_when_done(datasets, tmp_path):
    jobs = plan_jobs(tmp_path, ["shelf"], ["rc", "pp"], [0, 1], 256, 2, 1)
    assert [(j.cfg.method, j.cfg.seed) for j in jobs] == [
        ("rc", 0), ("pp", 0), ("rc", 1), ("pp", 1)
    ]  # fmt: skip
    job = jobs[0]
    job = replace(job, cfg=replace(job.cfg, failures=str(datasets["shelf"]), ppo=TINY,
                                   eval_every=10_000))  # fmt: skip
    first = run_job(job)
    assert not first["skipped"] and (tmp_path / "shelf" / "rc" / "seed0" / "eval.json").exists()
    assert run_job(job)["skipped"]


def test_intervals():
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0
    lo, hi = wilson(50, 100)
    assert lo < 0.5 < hi and hi - lo == pytest.approx(0.19, abs=0.01)
    m, lo, hi = mean_ci([0.8, 0.9, 1.0])
    assert m == pytest.approx(0.9) and lo < 0.9 < hi
    assert mean_ci([0.7]) == (0.7, 0.7, 0.7)
    m, lo, hi = mean_ci([0.96, 0.98])  # two seeds: t = 12.7, the raw interval passes 1
    assert hi > 1.0 and mean_ci([0.96, 0.98], bounds=(0.0, 1.0)) == (m, lo, 1.0)
    grid = np.array([0.0, 10.0, 20.0])
    assert steps_to_reach(grid, np.array([0.0, 0.5, 1.0]), 0.75) == pytest.approx(15.0)
    assert steps_to_reach(grid, np.array([0.0, 0.5, 0.6]), 0.75) is None
    # a level met to interpolation's rounding is reached there; a point short of it is not
    assert steps_to_reach(grid, np.array([0.0, 0.5, 0.74998]), 0.75) == 20.0
    assert steps_to_reach(grid, np.array([0.0, 0.5, 0.748]), 0.75) is None


def _curve_run(points):
    return {"curve": [{"sim_steps": x, "test_success": y} for x, y in points]}


def test_lazy_savings_compares_crossings_only_where_rc_learned_something():
    rc = [_curve_run([(0, 0.0), (100, 0.4), (200, 0.8)])]
    lazy = [_curve_run([(0, 0.0), (100, 0.8), (200, 0.9)])]
    s = lazy_savings({"rc": rc, "lazy-rc": lazy})
    assert s["rc_steps"] == pytest.approx(200.0) and s["lazy_steps"] == pytest.approx(100.0)
    assert s["saving"] == pytest.approx(0.5)
    flat = [_curve_run([(0, 0.0), (100, 0.05), (200, 0.0)])]
    s = lazy_savings({"rc": flat, "lazy-rc": lazy})
    assert s["rc_steps"] is None and s["lazy_steps"] is None and s["saving"] is None
    assert s["rc_mean_test_success"] > 0  # the area is still reported


def test_lazy_savings_interval_resamples_the_seeds():
    rc = [_curve_run([(0, 0.0), (100, 0.4), (200, 0.8)])] * 3
    lazy = [_curve_run([(0, 0.0), (100, 0.8), (200, 0.9)])] * 3
    s = lazy_savings({"rc": rc, "lazy-rc": lazy})
    assert s["saving_ci95"] == pytest.approx((0.5, 0.5)) and s["saving_unreached"] == 0.0
    # one Lazy RC seed of three never learns: a draw holding it twice or more (7/27 of them)
    # never reaches RC's level, one holding it once saves 0.625, none 0.75
    rc = [_curve_run([(0, 0.0), (100, 0.25), (200, 0.5)])] * 3
    good, flat = _curve_run([(0, 0.0), (100, 1.0), (200, 1.0)]), _curve_run([(0, 0.0), (200, 0.0)])
    s = lazy_savings({"rc": rc, "lazy-rc": [good, good, flat]}, rng=np.random.default_rng(1))
    assert s["saving"] == pytest.approx(0.625)
    assert s["saving_ci95"][0] is None and s["saving_ci95"][1] == pytest.approx(0.75)
    assert s["saving_unreached"] == pytest.approx(7 / 27, abs=0.03)


def test_wall_times_add_up_each_runs_split_and_skip_runs_without_one():
    def run(training, curve=0.0, evaluation=None):
        wall = {"training_s": training, "curve_s": curve}
        if evaluation is not None:
            wall |= {"evaluation_nominal_s": 1.0, "evaluation_recovery_s": evaluation - 1.0}
        return {"result": {"wall": wall}}

    found = {
        "shelf": {
            "rc": [run(600.0, 40.0, 20.0), run(800.0, 60.0, 30.0), {"result": {}}],
            "pp": [run(100.0)],  # trained outside a sweep: no evaluation timed
        }
    }
    rows = {r["method"]: r for r in wall_times(found)}
    assert set(rows) == {"rc", "pp"}  # a run without a split is left out
    rc = rows["rc"]
    assert rc["runs"] == 2 and rc["training_s"] == 700.0 and rc["curve_s"] == 50.0
    assert rc["evaluation_s"] == 25.0 and rc["total_s"] == 1550.0
    assert rows["pp"]["total_s"] == 100.0 and rows["pp"]["evaluation_s"] is None


def test_cli_train_json_and_config_errors(datasets, tmp_path, capsys):
    cfg = tmp_path / "t.yaml"
    cfg.write_text("eval_every: 10000\nppo: {n_envs: 2, n_steps: 4, batch_size: 8, n_epochs: 1}\n")
    data = str(datasets["shelf"])
    args = ["train", "--task", "shelf", "--method", "rc", "--failures", data, "--timesteps",
            "200", "--seed", "0", "--config", str(cfg), "--json", "--quiet"]  # fmt: skip
    assert main([*args, "--out", str(tmp_path / "run")]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["complete"] and out["sim_steps"] >= 200 and out["method"] == "rc"
    cfg.write_text("eval_evry: 10\n")
    assert main([*args, "--out", str(tmp_path / "run2")]) == 2
    assert "eval_evry" in capsys.readouterr().err
    assert not (tmp_path / "run2").exists()


def test_sweep_progress_in_a_log_and_wall_time_split(datasets, tmp_path, capsys):
    from rc_bullet.sweep import sweep

    root = tmp_path / "sweep"
    (root / "failures").mkdir(parents=True)
    shutil.copytree(datasets["shelf"], root / "failures" / "shelf")
    base = replace(tiny(datasets, "rc"), failures="")
    lines = []
    sweep(root, ["shelf"], ["rc"], [0, 1], 256, episodes=3, workers=1, base=base,
          progress=lines.append, poll_s=0.5)  # fmt: skip
    err = capsys.readouterr().err
    assert "\r" not in err  # not a terminal: plain lines, no carriage-return updates
    bar = [x for x in err.splitlines() if x.startswith("sweep:")]
    assert bar and bar[-1].startswith("sweep: 512/512 step (100%)") and "ETA" in bar[-1]
    assert any(x.startswith("nominal prefixes shelf:") for x in lines)
    assert sum(x.startswith("[") for x in lines) == 2
    wall = json.loads((root / "shelf" / "rc" / "seed0" / "result.json").read_text())["wall"]
    assert set(wall) == {"training_s", "curve_s", "evaluation_nominal_s",
                         "evaluation_recovery_s", "evaluation_prefix_cache"}  # fmt: skip
    assert wall["evaluation_prefix_cache"] and wall["training_s"] > 0
    assert len(list((root / "nominal").iterdir())) == 1  # simulated once for both runs
    asked = json.loads((root / "sweeps.jsonl").read_text().splitlines()[-1])
    assert asked["seeds"] == [0, 1] and asked["task_config"] is None  # the default


def test_evaluate_with_an_unseen_object(datasets, tmp_path, capsys):
    run = tmp_path / "rc"
    train(tiny(datasets, "rc"), run, progress=False)
    res = evaluate("shelf", [run], 3, seed=2, target_object="can")
    assert res["object"] == "can" and 0.0 <= res["overall_success"] <= 1.0
    assert not (run / "eval.json").exists()  # the run's own evaluation is not replaced
    argv = ["evaluate", "--task", "shelf", "--policy", str(run), "--episodes", "2", "--seed",
            "2", "--object", "mug"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].endswith("unknown object 'mug'; known objects: box, can, bottle, mustard")
    with pytest.raises(ValueError, match="shelf tasks"):
        evaluate("pick-place", [], 1, seed=0, target_object="can")


def test_evaluate_under_config_overrides(datasets, tmp_path, capsys):
    run = tmp_path / "rc"
    train(tiny(datasets, "rc"), run, progress=False)
    over = tmp_path / "torsion.yaml"
    over.write_text("sim: {object_friction: 0.5}\n")
    argv = ["evaluate", "--task", "shelf", "--policy", str(run), "--episodes", "2", "--seed",
            "2", "--object", "can", "--json", "--quiet", "--config", str(over)]  # fmt: skip
    assert main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["config_overrides"] == {"sim": {"object_friction": 0.5}}
    assert res["object"] == "can" and res["episodes"] == 2
    assert not (run / "eval.json").exists()  # a mismatched evaluation never replaces it
    over.write_text("sim: {object_frction: 0.5}\n")
    assert main(argv) == 2
    assert "object_frction" in capsys.readouterr().err
    clutter = tmp_path / "cluttered"
    train(tiny(datasets, "rc", task="cluttered-shelf", failures=str(datasets["cluttered-shelf"])),
          clutter, progress=False)  # fmt: skip
    with pytest.raises(ValueError, match=r"observes 26 values.*observes 22: an override"):
        over = {"scene": {"clutter_count": 1}}  # one clutter box fewer to observe
        evaluate("cluttered-shelf", [clutter], 1, seed=2, config_overrides=over)


def test_a_failing_run_does_not_stop_the_sweep(datasets, tmp_path):
    from rc_bullet.sweep import SweepError, sweep

    root = tmp_path / "sweep"
    (root / "failures").mkdir(parents=True)
    shutil.copytree(datasets["shelf"], root / "failures" / "shelf")
    base = replace(tiny(datasets, "rc"), failures="")
    clash = root / "shelf" / "rc" / "seed0"  # holds a run of another config: refused
    clash.mkdir(parents=True)
    other = replace(base, seed=0, timesteps=256, eval_every=999,
                    failures=str(root / "failures" / "shelf"))  # fmt: skip
    (clash / "config.yaml").write_text(yaml.safe_dump(to_dict(other), sort_keys=False))
    lines = []
    with pytest.raises(SweepError, match=r"1 of 2 runs failed:\n.*shelf rc seed 0: FAILED"):
        sweep(root, ["shelf"], ["rc"], [0, 1], 256, episodes=2, workers=1, base=base,
              progress=lines.append, poll_s=0.5, show_bar=False)  # fmt: skip
    assert any("seed 0: FAILED (ValueError" in x for x in lines)
    assert (root / "shelf" / "rc" / "seed1" / "eval.json").exists()  # the other run completed


def test_sweep_discovers_under_its_task_config_and_refuses_another(datasets, tmp_path, capsys):
    from rc_bullet.rundir import failures_dir
    from rc_bullet.sweep import SweepError, check_datasets, discover_job

    # a softer push into the shelf than the default
    world = TaskConfig(params={"push_stiffness": 200.0})
    root = tmp_path / "sweep"
    discover_job("shelf", 1, 0, str(failures_dir(root, "shelf")), world)
    assert FailureDataset(failures_dir(root, "shelf")).task_config.params == world.params
    check_datasets(root, ["shelf"], world)  # the same config: accepted
    with pytest.raises(SweepError, match=r"another task config \(keys differing: params\)"):
        check_datasets(root, ["shelf"], None)
    # a default-config sweep directory refuses a task config, from the CLI too, before any run
    other = tmp_path / "other"
    (other / "failures").mkdir(parents=True)
    shutil.copytree(datasets["shelf"], other / "failures" / "shelf")
    cfg = tmp_path / "world.yaml"
    cfg.write_text(yaml.safe_dump(to_dict(world)))
    argv = ["sweep", "--tasks", "shelf", "--methods", "rc", "--seeds", "0", "--timesteps",
            "256", "--out", str(other), "--task-config", str(cfg)]  # fmt: skip
    assert main(argv) == 1
    assert "discovered under another task config" in capsys.readouterr().err
    assert not (other / "shelf").exists()
