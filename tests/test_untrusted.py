"""Files from elsewhere: a run directory never unpickles (a payload planted where a pickle
used to be never runs), and 0.1.0's pickled runs are refused by name."""

import base64
import io
import json
import os
import pickle
import re
import shutil
import zipfile

import numpy as np
import pytest
import torch

from rc_bullet.cli import main
from rc_bullet.config import PPOConfig, TrainConfig
from rc_bullet.train import train
from rc_bullet.vocab import FAILURE_TYPES

TINY = PPOConfig(n_envs=2, n_steps=4, batch_size=8, n_epochs=2)


class Payload:
    """Unpickling this creates the marker file: proof that code ran."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _zip_with_payload(path, payload: bytes) -> None:
    """An SB3-style model.zip whose data names a serialized (pickled) entry."""
    entry = {":type:": "<class 'function'>", ":serialized:": base64.b64encode(payload).decode()}
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", json.dumps({"lr_schedule": entry, "policy_class": entry}))
        z.writestr("policy.pth", b"")


def _plant_legacy(directory, marker) -> None:
    payload = pickle.dumps(Payload(marker))
    _zip_with_payload(directory / "model.zip", payload)
    (directory / "vecnormalize.pkl").write_bytes(payload)


@pytest.fixture(scope="module")
def run(datasets, tmp_path_factory):
    out = tmp_path_factory.mktemp("untrusted") / "run"
    cfg = TrainConfig(task="shelf", method="rc", failures=str(datasets["shelf"]), timesteps=256,
                      eval_every=10_000, checkpoint_every=10_000, ppo=TINY)  # fmt: skip
    train(cfg, out, progress=False)
    return out


def test_the_payload_is_live(tmp_path):
    # the planted bytes do run code when unpickled: the tests below would see it
    marker = tmp_path / "ran"
    pickle.loads(pickle.dumps(Payload(marker)))
    assert marker.exists()


def test_no_command_unpickles_what_a_run_directory_holds(run, tmp_path, capsys):
    marker = tmp_path / "ran"
    victim = tmp_path / "victim"
    shutil.copytree(run, victim)
    _plant_legacy(victim, marker)
    _plant_legacy(victim / "checkpoint", marker)
    commands = [
        ["evaluate", "--task", "shelf", "--policy", str(victim), "--episodes", "2", "--seed", "1",
         "--quiet"],
        ["render", "--task", "shelf", "--policy", str(victim), "--seed", "1", "--out",
         str(tmp_path / "r.png")],
        ["export", str(victim), "--out", str(tmp_path / "x.npz")],
        ["train", "--resume", str(victim), "--timesteps", "400", "--quiet"],
    ]  # fmt: skip
    for argv in commands:
        assert main(argv) == 0, (argv, capsys.readouterr().err)
        assert not marker.exists(), argv


def test_crafted_weights_or_normalisation_are_refused_without_running(run, tmp_path, capsys):
    marker = tmp_path / "ran"
    argv = ["evaluate", "--task", "shelf", "--episodes", "1", "--seed", "1", "--quiet"]
    bad_weights = tmp_path / "w"
    shutil.copytree(run, bad_weights)
    buf = io.BytesIO()
    torch.save({"action_net.weight": Payload(marker)}, buf)  # a torch file that pickles code
    (bad_weights / "policy.pth").write_bytes(buf.getvalue())
    assert main([*argv, "--policy", str(bad_weights)]) == 2
    assert "policy.pth: not a torch state dict of plain tensors" in capsys.readouterr().err
    bad_norm = tmp_path / "n"
    shutil.copytree(run, bad_norm)
    arrays = dict(np.load(run / "normalizer.npz"))
    arrays["obs_mean"] = np.array([Payload(marker)], dtype=object)
    np.savez(bad_norm / "normalizer.npz", **arrays)
    assert main([*argv, "--policy", str(bad_norm)]) == 2
    assert "normalizer.npz: not a normalisation file" in capsys.readouterr().err
    assert not marker.exists()


def test_a_0_1_0_run_is_refused_by_name_and_converted_only_on_trust(run, tmp_path, capsys):
    marker = tmp_path / "ran"
    old = tmp_path / "old"
    shutil.copytree(run, old)
    for d in (old, old / "checkpoint"):
        for name in ("policy.pth", "normalizer.npz", "optimizer.pth"):
            (d / name).unlink(missing_ok=True)
        _plant_legacy(d, marker)
    argv = ["evaluate", "--task", "shelf", "--policy", str(old), "--episodes", "1", "--seed", "1"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "a run of rc_bullet 0.1.0" in err
    assert f"rc-bullet convert-run {old} --trust-pickle" in err
    assert main(["convert-run", str(old)]) == 2  # without the flag: nothing is loaded
    assert "runs any code they hold" in capsys.readouterr().err
    assert not marker.exists()


def test_converting_a_trusted_0_1_0_run_keeps_its_policy_to_the_bit(run, tmp_path):
    from rc_bullet.evaluate import evaluate
    from rc_bullet.legacy import convert_run
    from rc_bullet.policy import load_policy

    policy = load_policy(run)
    old = tmp_path / "old"
    shutil.copytree(run, old)
    (old / "policy.pth").unlink()
    (old / "normalizer.npz").unlink()
    policy.model.save(old / "model.zip")  # 0.1.0's format, written by SB3 itself
    policy.normalizer.save(str(old / "vecnormalize.pkl"))
    assert convert_run(old, trust_pickle=True) == [old]
    assert (old / "policy.pth").read_bytes() == (run / "policy.pth").read_bytes()
    a = evaluate("shelf", [run], 6, seed=3, save=False)["runs"][0]["failures_detail"]
    b = evaluate("shelf", [old], 6, seed=3, save=False)["runs"][0]["failures_detail"]
    assert a == b


def _mutated(datasets, tmp_path, change):
    """A copy of the shelf dataset with ``change(manifest, root)`` applied."""
    root = tmp_path / "ds"
    shutil.copytree(datasets["shelf"], root)
    meta = json.loads((root / "manifest.json").read_text())
    change(meta, root)
    (root / "manifest.json").write_text(json.dumps(meta))
    return root


def _rec(meta, **fields):
    meta["records"][0].update(fields)


def _other_type(meta):
    return next(t for t in FAILURE_TYPES if t != meta["records"][0]["type"])


def _link_out(meta, root):
    outside = root.parent / "elsewhere"
    shutil.move(root / "failures" / "0000", outside)
    (root / "failures" / "0000").symlink_to(outside)


@pytest.mark.parametrize(
    "change, says",
    [
        (lambda m, r: _rec(m, id="../../x"), r"records\[0\]\.id: must be a plain name"),
        (lambda m, r: _rec(m, id="/etc"), r"records\[0\]\.id: must be a plain name"),
        (lambda m, r: _rec(m, id=7), r"records\[0\]\.id"),
        (lambda m, r: _rec(m, type="meteor"), r"records\[0\]\.type"),
        (lambda m, r: m.update(sha256={}), "checksum mismatch"),
        (lambda m, r: m["sha256"].update({"failures/0000/state.bullet": "../../x"}), "mismatch"),
        (lambda m, r: m["records"].append(dict(m["records"][0])), "duplicate ids"),
        (lambda m, r: m["split"].update(test=m["split"]["train"]), "train and test share"),
        (lambda m, r: m.pop("split"), "split: must map exactly"),
        (lambda m, r: m.update(records="abc"), "records: must be a non-empty list"),
        (_link_out, "a link or path out of the dataset"),
        (lambda m, r: _rec(m, type=_other_type(m)), r"records\[0\]\.type: differs from .*0000/re"),
        (lambda m, r: _rec(m, skill="Fly"), r"records\[0\]\.skill: differs from"),
        (lambda m, r: m["obs_fields"][0].__setitem__(1, "3"), "obs_fields: must be a list of"),
        (lambda m, r: m.update(runs=-1), "runs: must be a count"),
        (lambda m, r: m.update(skill_names=[]), "skill_names: must be a non-empty list"),
    ],
)
def test_a_malformed_dataset_is_one_error_naming_the_file_and_field(datasets, tmp_path, change,
                                                                    says):
    from rc_bullet.discovery import DatasetError, FailureDataset

    root = _mutated(datasets, tmp_path, change)
    with pytest.raises(DatasetError, match=says):
        FailureDataset(root)


def _resigned_trajectories(datasets, tmp_path, change):
    """A copy of the shelf dataset whose trajectories.npz is ``change(arrays)`` (or, given
    bytes, those bytes), re-signed in the manifest."""
    import hashlib

    root = tmp_path / "ds"
    shutil.copytree(datasets["shelf"], root)
    path = root / "trajectories.npz"
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    out = change(arrays)
    if isinstance(out, bytes):
        path.write_bytes(out)
    else:
        np.savez(path, **arrays)
    meta = json.loads((root / "manifest.json").read_text())
    meta["sha256"]["trajectories.npz"] = hashlib.sha256(path.read_bytes()).hexdigest()
    (root / "manifest.json").write_text(json.dumps(meta))
    return root


@pytest.mark.parametrize(
    "change, says",
    [
        (lambda a: a.pop("obs_run"), r"arrays \[.*\], expected"),
        (lambda a: a["obs"].__setitem__((0, 0), np.nan), "obs: non-finite values"),
        (lambda a: a.update(obs=a["obs"][:, :-1]), r"obs: float64 \(\d+, \d+\), expected"),
        (lambda a: a.update(state=a["state"].astype(int)), "state: int64"),
        (lambda a: a["start_run"].__setitem__(0, 10**6), r"start_run: values outside \[0, "),
        (lambda a: a["obs_skill"].__setitem__(0, -5), r"obs_skill: values outside \[-1, "),
        (lambda a: b"not a zip", "not readable as plain arrays"),
    ],
)
def test_malformed_trajectories_are_one_error_naming_the_array(datasets, tmp_path, change, says):
    from rc_bullet.discovery import DatasetError, FailureDataset

    ds = FailureDataset(_resigned_trajectories(datasets, tmp_path, change))
    with pytest.raises(DatasetError, match="trajectories.npz: " + says):
        ds.trajectories()


def test_a_resigned_state_npz_of_another_world_is_named_by_verify(datasets, tmp_path):
    import hashlib

    from rc_bullet.discovery import DatasetError, verify

    root = tmp_path / "ds"
    shutil.copytree(datasets["shelf"], root)
    path = root / "failures" / "0000" / "state.npz"
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files[1:]}  # one array fewer
    np.savez(path, **arrays)
    meta = json.loads((root / "manifest.json").read_text())
    meta["sha256"]["failures/0000/state.npz"] = hashlib.sha256(path.read_bytes()).hexdigest()
    (root / "manifest.json").write_text(json.dumps(meta))
    with pytest.raises(DatasetError, match=r"0000/state\.npz: not this record's state"):
        verify(root)


def _move_to_test(meta, root):
    meta["split"]["test"].append(meta["split"]["train"].pop())
    meta["split"]["test"].sort()


@pytest.mark.parametrize(
    "change",
    [
        _move_to_test,
        lambda m, r: m.update(seed=m["seed"] + 1),
        lambda m, r: m["task_config"].update(noise_period=m["task_config"]["noise_period"] + 1),
        lambda m, r: m.update(runs=m["runs"] + 1),
    ],
)
def test_the_dataset_digest_changes_with_any_part_of_its_manifest(datasets, tmp_path, change):
    from rc_bullet.discovery import FailureDataset

    changed = FailureDataset(_mutated(datasets, tmp_path, change))
    assert changed.digest != FailureDataset(datasets["shelf"]).digest


def test_the_dataset_digest_ignores_only_the_software_that_wrote_it(datasets, tmp_path):
    from rc_bullet.discovery import FailureDataset

    here = FailureDataset(datasets["shelf"]).digest
    moved = FailureDataset(_mutated(datasets, tmp_path, lambda m, r: m["software"].clear()))
    assert moved.digest == here  # informational: the same files and manifest otherwise
    _mutate_state(moved.path, np.random.default_rng(0))  # a record's bytes, re-signed
    assert FailureDataset(moved.path).digest != here


def test_export_refuses_a_run_with_non_finite_weights(run, tmp_path, capsys):
    bad = tmp_path / "nan"
    shutil.copytree(run, bad)
    weights = torch.load(bad / "policy.pth", weights_only=True)
    weights["action_net.bias"][0] = float("nan")
    torch.save(weights, bad / "policy.pth")
    assert main(["export", str(bad), "--out", str(tmp_path / "x.npz")]) == 2
    assert "non-finite values in ['action_b']" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()


def _mutate_state(root, rng, record="0000"):
    """Flip a few bytes of a record's state.bullet and re-sign it (snapshot.json and the
    dataset manifest), as a reviewer with a crafted file would."""
    import hashlib

    state = root / "failures" / record / "state.bullet"
    data = bytearray(state.read_bytes())
    for i in rng.integers(0, len(data), int(rng.integers(1, 9))):
        data[i] = int(rng.integers(0, 256))
    if rng.random() < 0.3:
        data = data[: int(rng.integers(1, len(data)))]  # truncated too
    state.write_bytes(bytes(data))
    digest = hashlib.sha256(bytes(data)).hexdigest()
    snap_meta = root / "failures" / record / "snapshot.json"
    meta = json.loads(snap_meta.read_text())
    meta["sha256"]["state.bullet"] = digest
    snap_meta.write_text(json.dumps(meta, sort_keys=True, indent=1))
    manifest = json.loads((root / "manifest.json").read_text())
    manifest["sha256"][f"failures/{record}/state.bullet"] = digest
    manifest["sha256"][f"failures/{record}/snapshot.json"] = hashlib.sha256(
        snap_meta.read_bytes()
    ).hexdigest()
    (root / "manifest.json").write_text(json.dumps(manifest))


def _verify_and_train(root, tmp_path, k):
    """Exit codes and stderr of ``failures verify`` and ``train`` on ``root``, in their own
    processes (a crash there would show as a negative exit code)."""
    import subprocess
    import sys

    out = []
    for argv in (["failures", "verify", str(root)],
                 ["train", "--task", "shelf", "--failures", str(root), "--timesteps", "60",
                  "--out", str(tmp_path / f"run{k}"), "--quiet"]):  # fmt: skip
        r = subprocess.run([sys.executable, "-m", "rc_bullet", *argv], capture_output=True,
                           text=True, timeout=600)  # fmt: skip
        out.append((r.returncode, r.stderr))
    return out


def _check_mutations(datasets, tmp_path, n, seed) -> int:
    """Mutate ``n`` copies; returns how many crashes the check process caught."""
    rng = np.random.default_rng(seed)
    caught = 0
    for k in range(n):
        root = tmp_path / f"ds{k}"
        shutil.copytree(datasets["shelf"], root)
        _mutate_state(root, rng)
        for code, err in _verify_and_train(root, tmp_path, k):
            assert code >= 0, f"mutation {k}: died by signal {-code}"
            if code != 0:  # a bad file is named; a harmless mutation may pass
                assert "failures/0000/state.bullet" in err, err
                caught += "crashed the check process" in err
    return caught


def test_a_crafted_state_file_never_crashes_verify_or_train(datasets, tmp_path):
    # these mutations include states PyBullet segfaults on (signal 11 in the check process)
    assert _check_mutations(datasets, tmp_path, 3, seed=5) >= 1


@pytest.mark.slow
def test_forty_crafted_state_files_never_crash_verify_or_train(datasets, tmp_path):
    assert _check_mutations(datasets, tmp_path, 40, seed=1) >= 1


@pytest.fixture(scope="module")
def lazy_run(datasets, tmp_path_factory):
    out = tmp_path_factory.mktemp("untrusted_lazy") / "run"
    cfg = TrainConfig(
        task="shelf", method="lazy-rc", failures=str(datasets["shelf"]), timesteps=128,
        eval_every=10_000, checkpoint_every=10_000, ppo=TINY,
    )  # fmt: skip
    train(cfg, out, progress=False)
    return out


def _edit_json(path, change):
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


@pytest.mark.parametrize(
    "change, says",
    [
        (lambda d: _edit_json(d / "checkpoint" / "state.json", lambda s: s.update(sim_steps="9")),
         r"state\.json: sim_steps: must be a count, got '9'"),
        (lambda d: _edit_json(d / "checkpoint" / "state.json", lambda s: s.pop("curve")),
         r"state\.json: curve: must be a list"),
        (lambda d: (d / "checkpoint" / "state.json").write_text("{"), r"state\.json: corrupt"),
        (lambda d: (d / "checkpoint" / "lazy.npz").write_bytes(b"PK junk"),
         r"lazy\.npz: not Lazy RC's data"),
        (lambda d: _edit_json(d / "checkpoint" / "lazy.json", lambda s: s.update(stats=[1])),
         r"lazy\.json: not Lazy RC's counters"),
    ],
)  # fmt: skip
def test_a_corrupt_checkpoint_is_named_and_the_run_left_as_it_was(lazy_run, tmp_path, capsys,
                                                                    change, says):
    bad = tmp_path / "run"
    shutil.copytree(lazy_run, bad)
    change(bad)
    before = {p.relative_to(bad): p.read_bytes() for p in bad.rglob("*") if p.is_file()}
    assert main(["train", "--resume", str(bad), "--timesteps", "256", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert re.search(says, err), err
    after = {p.relative_to(bad): p.read_bytes() for p in bad.rglob("*") if p.is_file()}
    assert {k: v for k, v in after.items() if k.name != ".lock"} == {
        k: v for k, v in before.items() if k.name != ".lock"
    }  # still complete, its files untouched
