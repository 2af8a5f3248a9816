"""The run directory: one writer at a time, a torn progress line, complete only when whole."""

import json
import signal
import subprocess
import sys
import time

import pytest

from rc_bullet import rundir
from rc_bullet.cli import main
from rc_bullet.files import InUse, locked


def test_a_second_writer_is_refused_naming_the_holder_and_a_dead_ones_lock_is_free(tmp_path):
    run = tmp_path / "run"
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time; from rc_bullet.files import locked\n"
         f"with locked({str(run)!r}):\n    print('held', flush=True); time.sleep(600)"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert holder.stdout.readline().strip() == "held"
    with pytest.raises(InUse, match=rf"run directory is in use by pid {holder.pid} on "):
        with locked(run):
            pass
    holder.send_signal(signal.SIGKILL)  # a crash: the OS frees its lock
    holder.wait()
    with locked(run):  # taken over at once
        assert f"pid {__import__('os').getpid()}" in (run / ".lock").read_text()


def test_two_trainings_into_one_directory_the_second_refused_at_once(datasets, tmp_path, capsys):
    out = tmp_path / "run"
    first = subprocess.Popen(
        [sys.executable, "-m", "rc_bullet", "train", "--task", "shelf", "--failures",
         str(datasets["shelf"]), "--timesteps", "100000", "--out", str(out), "--quiet"],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not (out / "config.yaml").exists():  # training has begun, under the lock
        assert first.poll() is None and time.monotonic() < deadline
        time.sleep(0.2)
    argv = ["train", "--task", "shelf", "--failures", str(datasets["shelf"]), "--seed", "1",
            "--timesteps", "300", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 2
    assert f"in use by pid {first.pid}" in capsys.readouterr().err
    first.send_signal(signal.SIGINT)
    first.communicate(timeout=120)
    assert rundir.read_config(out).seed == 0  # the second changed nothing


def test_a_torn_last_progress_line_is_dropped_with_a_warning(tmp_path):
    rows = [{"sim_steps": 100, "x": 1}, {"sim_steps": 200, "x": 2}]
    text = "".join(json.dumps(r) + "\n" for r in rows)
    (tmp_path / rundir.PROGRESS).write_text(text + '{"sim_steps": 3')  # died mid-write
    with pytest.warns(UserWarning, match=r"progress\.jsonl: dropped a torn last line"):
        rundir.drop_progress_after(tmp_path, 150)
    assert rundir.read_progress(tmp_path) == rows[:1]
    (tmp_path / rundir.PROGRESS).write_text('{"sim_steps": 3\n' + text)
    with pytest.raises(ValueError, match=r"progress\.jsonl, line 1: not a progress row"):
        rundir.drop_progress_after(tmp_path, 150)


def test_a_run_trained_further_is_not_complete_until_its_files_are(datasets, tmp_path):
    out = tmp_path / "run"
    base = ["train", "--task", "shelf", "--failures", str(datasets["shelf"]), "--quiet"]
    assert main([*base, "--timesteps", "120", "--out", str(out)]) == 0
    assert rundir.is_complete(out)
    rundir.mark_incomplete(out)  # what training further does first
    assert not rundir.is_complete(out) and rundir.read_result(out)["sim_steps"] >= 120
    assert main(["train", "--resume", str(out), "--timesteps", "240", "--quiet"]) == 0
    assert rundir.is_complete(out) and rundir.read_result(out)["sim_steps"] >= 240


def test_the_cli_gives_a_warning_in_one_line_naming_the_file(datasets, tmp_path, capsys):
    out = tmp_path / "run"
    base = ["train", "--task", "shelf", "--failures", str(datasets["shelf"]), "--quiet"]
    assert main([*base, "--timesteps", "120", "--out", str(out)]) == 0
    with open(out / rundir.PROGRESS, "a") as fh:
        fh.write('{"sim_steps": 3')  # the process died mid-write
    capsys.readouterr()
    assert main(["train", "--resume", str(out), "--timesteps", "240", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert f"rc-bullet train: warning: {out / rundir.PROGRESS}: dropped a torn last line\n" in err
    assert "warnings.warn" not in err and "UserWarning" not in err
