"""The command line as a user meets it: version, help, input errors, Ctrl-C, other packages'
tasks, the demo's output directory."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rc_bullet import __version__
from rc_bullet.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "rc_bullet", *args],
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
        timeout=300,
    )


def test_python_m_is_the_cli_and_prints_its_version_without_a_banner():
    r = _run("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"rc-bullet {__version__}"
    r = _run("config", "--task", "stack", "--of", "task")
    assert r.returncode == 0 and "pybullet" not in r.stdout + r.stderr
    assert r.stdout.startswith("scene: {}")


def test_every_subcommand_has_a_description_and_shows_its_defaults():
    parser = build_parser()
    (sub,) = [a for a in parser._actions if a.dest == "command"]
    for name, child in sub.choices.items():
        assert child.description, name
    help_text = sub.choices["demo"].format_help()
    assert "(default: 40)" in help_text and "(default: 50000)" in help_text
    assert "(default: 200)" in sub.choices["sweep"].format_help()


@pytest.mark.parametrize(
    "argv, says",
    [
        (["nominal", "--task", "shelf", "--seed", "-1", "--episodes", "1"], "argument --seed"),
        (["render", "--task", "shelf", "--seed", "0", "--every", "0", "--out", "x.gif"],
         "argument --every: must be >= 1"),
        (["sweep", "--tasks", "shelf", "--methods", "rc", "--seeds", "0", "--timesteps", "9",
          "--workers", "0", "--out", "sw"], "argument --workers"),
    ],
)  # fmt: skip
def test_bad_flags_are_one_line_naming_the_flag_exit_2(argv, says, capsys):
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == 2
    assert says in capsys.readouterr().err


def test_bad_files_and_matrices_are_refused_before_anything_is_created(tmp_path, capsys):
    os.chdir(tmp_path)
    for config, says in ((ROOT / "docs", "a directory"), (ROOT / "docs" / "scenes.png", "text")):
        argv = ["nominal", "--task", "shelf", "--seed", "0", "--episodes", "1"]
        assert main([*argv, "--config", str(config)]) == 2
        err = capsys.readouterr().err
        assert says in err and str(config) in err and len(err.strip().splitlines()) == 1
    argv = ["sweep", "--tasks", "shelf", "--methods", "rc", "--seeds", "0", "--timesteps", "9",
            "--failures", "2", "--episodes", "1", "--out", "sw"]  # fmt: skip
    assert main(argv) == 2
    assert "failures 2: at least 3" in capsys.readouterr().err
    assert not (tmp_path / "sw").exists()


def test_resume_refuses_a_task_or_method_the_run_does_not_have(tmp_path, datasets, capsys):
    run = tmp_path / "run"
    base = ["train", "--task", "shelf", "--method", "rc", "--failures", str(datasets["shelf"])]
    assert main([*base, "--timesteps", "120", "--out", str(run), "--quiet"]) == 0
    for flag, value in (("--task", "pick-place"), ("--method", "rlr"), ("--seed", "3")):
        assert main(["train", "--resume", str(run), flag, value, "--quiet"]) == 2
        assert f"{flag} {value} contradicts the run's" in capsys.readouterr().err


def test_ctrl_c_ends_with_one_line_and_exit_130(tmp_path):
    out = tmp_path / "data"
    proc = subprocess.Popen(
        [sys.executable, "-m", "rc_bullet", "discover", "--task", "shelf", "--failures", "500",
         "--seed", "0", "--out", str(out), "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not any(p.name.startswith(".data.tmp") for p in tmp_path.iterdir()):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.2)  # until discovery is assembling its directory
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130
    assert "Traceback" not in stderr and "Exception ignored" not in stderr
    assert stderr.strip().splitlines()[-1] == (
        "rc-bullet discover: interrupted; nothing half-written is left"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # the half-built dataset is gone


def test_a_task_registered_by_another_package_is_known_to_the_cli(tmp_path):
    (tmp_path / "my_tasks.py").write_text(
        "from rc_bullet.registration import register_task\n"
        "from rc_bullet.tasks.stack import StackTask\n\n\n"
        "class TallStack(StackTask):\n"
        "    name = 'tall-stack'\n\n\n"
        "register_task('tall-stack', 'my_tasks:TallStack', version=1)\n"
    )
    env = {"PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    r = _run("--import", "my_tasks", "config", "--task", "tall-stack", "--of", "task", env=env)
    assert r.returncode == 0, r.stderr
    assert "model_base_height: 0.08" in r.stdout
    r = _run("config", "--task", "tall-stack", env=env)  # not imported: not known
    assert r.returncode == 2 and "invalid choice: 'tall-stack'" in r.stderr
    r = _run("--import", "no_such_module", "config", "--task", "shelf", env=env)
    assert r.returncode != 0 and "No module named 'no_such_module'" in r.stderr


@pytest.mark.parametrize("of", ["train", "task"])
def test_config_prints_what_its_flag_reads_back_unchanged(of, tmp_path, capsys):
    flag = "--config" if of == "train" else "--task-config"
    argv = ["config", "--task", "cluttered-shelf", "--of", of]
    assert main(argv) == 0
    first = capsys.readouterr().out
    assert "force_threshold: 30.0" in first or "eval_every: 20000" in first  # defaults in force
    (tmp_path / "c.yaml").write_text(first)
    assert main([*argv, flag, str(tmp_path / "c.yaml")]) == 0
    assert capsys.readouterr().out == first
