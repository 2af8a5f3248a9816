"""A run killed (SIGKILL) at any point of its final save: never complete over torn files, and
always resumable into the run an uninterrupted training gives."""

import json
import subprocess
import sys

import pytest
import torch
import yaml

from rc_bullet.config import PPOConfig, TrainConfig
from rc_bullet.evaluate import load_policy
from rc_bullet.rundir import is_complete
from rc_bullet.schema import to_dict
from rc_bullet.train import train

TINY = PPOConfig(n_envs=2, n_steps=4, batch_size=8, n_epochs=2)

# Runs a training in this child process and kills it with SIGKILL just before the KILL_AT-th
# rename once the budget is reached (the checkpoint at the budget, the last curve point, the
# final checkpoint, then policy.pth, normalizer.npz and result.json): a rename is where a file
# or directory becomes visible, so killing before each one visits every state the run
# directory can be left in. Each rename's target goes to stderr first.
_CHILD = """
import os, signal, sys
from pathlib import Path
from rc_bullet import train as tr
from rc_bullet.config import TrainConfig
from rc_bullet.schema import load_yaml

cfg = load_yaml(TrainConfig, Path(sys.argv[1]))
kill_at = int(sys.argv[3])
real_replace, real_checkpoint = os.replace, tr.Trainer.checkpoint
final, renames = [False], [0]

def checkpoint(self):
    final[0] = final[0] or self.sim_steps >= self.cfg.timesteps
    real_checkpoint(self)

def replace(src, dst, *a, **kw):
    if final[0]:
        renames[0] += 1
        if renames[0] == kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
        print("rename", Path(src).name, "->", Path(dst).relative_to(sys.argv[2]), file=sys.stderr,
              flush=True)
    real_replace(src, dst, *a, **kw)

tr.Trainer.checkpoint = checkpoint
os.replace = replace
tr.train(cfg, Path(sys.argv[2]), resume=True, progress=False)
"""


def _cfg(datasets, method: str) -> TrainConfig:
    # one checkpoint before the final one, so the final save swaps an old checkpoint out
    return TrainConfig(
        task="shelf", method=method, failures=str(datasets["shelf"]), timesteps=128,
        eval_every=10_000, checkpoint_every=64, ppo=TINY,
    )  # fmt: skip


def _child(cfg: TrainConfig, run, kill_at: int, tmp_path) -> subprocess.CompletedProcess:
    cfg_file = tmp_path / f"{run.name}.yaml"
    cfg_file.write_text(yaml.safe_dump(to_dict(cfg)))
    return subprocess.run(
        [sys.executable, "-c", _CHILD, str(cfg_file), str(run), str(kill_at)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip


def _weights(run) -> dict:
    return {k: v.numpy().tobytes() for k, v in load_policy(run).model.policy.state_dict().items()}


@pytest.fixture(scope="module")
def reference(datasets, tmp_path_factory):
    """An uninterrupted run through the same child, and the renames of its final save."""
    tmp = tmp_path_factory.mktemp("killed_save")
    run = tmp / "reference"
    proc = _child(_cfg(datasets, "rc"), run, 0, tmp)
    assert proc.returncode == 0, proc.stderr
    renames = [x.split(" ", 1)[1] for x in proc.stderr.splitlines() if x.startswith("rename ")]
    return run, renames


def test_the_final_save_renames_what_the_format_says_in_order(reference):
    _, renames = reference
    targets = [r.split(" -> ")[1] for r in renames]
    # the checkpoint is assembled aside and swapped in, then the policy, then the result
    assert targets[-3:] == ["policy.pth", "normalizer.npz", "result.json"]
    assert "checkpoint" in targets and targets.index("checkpoint") < len(targets) - 3
    assert any(t.startswith(".checkpoint.old") for t in targets)  # the old one moved aside


def _kill_and_resume(datasets, reference, tmp_path, kill_at: int):
    ref, renames = reference
    cfg = _cfg(datasets, "rc")
    run = tmp_path / f"kill{kill_at}"
    proc = _child(cfg, run, kill_at, tmp_path)
    assert proc.returncode == -9, proc.stderr  # killed by the signal, not an error
    assert not is_complete(run)  # result.json is written last: never complete over torn files
    result = train(cfg, run, resume=True, progress=False)
    assert result["complete"] and is_complete(run) and result["sim_steps"] >= cfg.timesteps
    assert not [p.name for p in run.iterdir() if ".tmp" in p.name or ".old" in p.name]
    swapped_in = [r.split(" -> ")[1] for r in renames].index("checkpoint")  # 0-based
    if kill_at - 1 > swapped_in:
        # a checkpoint at the budget was in place: the resumed run is the uninterrupted one
        assert _weights(run) == _weights(ref)
        assert json.loads((run / "curve.json").read_text()) == json.loads(
            (ref / "curve.json").read_text()
        )
    else:
        # it resumes from the checkpoint before (64 steps) and trains the rest again
        assert result["resumes"] == 1
    load_policy(run)  # whole
    for name in ("policy.pth", "normalizer.npz"):
        assert (run / name).stat().st_size > 0
    torch.load(run / "policy.pth", weights_only=True)


def _points(renames: list[str]) -> dict[str, int]:
    """Kill points (1-based: killed before that rename) by what they interrupt."""
    targets = [r.split(" -> ")[1] for r in renames]
    swaps = [i for i, t in enumerate(targets) if t == "checkpoint"]
    return {
        "assembling the checkpoint": 2,
        "between a swap's two renames": swaps[0] + 1,
        "between the final swap's two renames": swaps[-1] + 1,
        "between policy.pth and normalizer.npz": targets.index("normalizer.npz") + 1,
        "before result.json": targets.index("result.json") + 1,
    }


@pytest.mark.parametrize(
    "where",
    [
        "assembling the checkpoint",
        "between a swap's two renames",
        "between the final swap's two renames",
        "between policy.pth and normalizer.npz",
        "before result.json",
    ],
)
def test_a_run_killed_in_its_final_save_resumes_whole(datasets, reference, tmp_path, where):
    _kill_and_resume(datasets, reference, tmp_path, _points(reference[1])[where])


@pytest.mark.slow
def test_a_run_killed_before_any_rename_of_its_final_save_resumes_whole(
    datasets, reference, tmp_path
):
    for kill_at in range(1, len(reference[1]) + 1):
        _kill_and_resume(datasets, reference, tmp_path, kill_at)
