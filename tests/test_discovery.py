"""Failure discovery: deterministic datasets that restore bit-exactly, and refuse corruption."""

import json

import numpy as np
import pytest

from rc_bullet import cli
from rc_bullet.discovery import DatasetError, FailureDataset, discover, verify
from rc_bullet.software import versions
from rc_bullet.tasks import make_task


def _tree(root):
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "shelf"
    manifest = discover("shelf", 3, seed=3, out=out)
    return out, manifest


def test_discovery_is_deterministic_and_round_trips(dataset, tmp_path):
    out, manifest = dataset
    again = tmp_path / "again"
    discover("shelf", 3, seed=3, out=again)
    assert _tree(out) == _tree(again)  # byte for byte, .bullet files included
    assert manifest["failures"] == 3 and manifest["runs"] >= 3
    assert manifest["software"] == versions()  # the install whose bits these are
    assert sum(manifest["counts"].values()) == 3
    assert sorted(manifest["split"]["train"] + manifest["split"]["test"]) == [
        "0000",
        "0001",
        "0002",
    ]
    ds = FailureDataset(out)
    assert len(ds.subset("train")) == 2 and len(ds.subset("test")) == 1
    traj = ds.trajectories()
    assert traj["obs"].shape[1] == sum(n for _, n, _ in ds.manifest["obs_fields"])
    # the privileged states (PP's inputs) of the same states: the observation, then more
    d = traj["obs"].shape[1]
    assert traj["state"].shape == (len(traj["obs"]), d + 12) == (
        len(traj["obs"]), sum(n for _, n, _ in ds.manifest["state_fields"]))  # fmt: skip
    assert np.array_equal(traj["state"][:, :d], traj["obs"])
    assert np.array_equal(traj["start_state"][:, :d], traj["start_obs"])
    assert len(traj["run_success"]) == manifest["runs"]
    assert set(traj["start_skill"].tolist()) <= {0, 1, 2}
    rec = json.loads((out / "failures" / "0000" / "record.json").read_text())
    assert rec["type"] == ds.records[0].type and rec["skill"] in ("Pick", "Move", "Place")
    result = verify(out)
    assert result == {"records": 3, "restored": 3, "max_state_error": 0.0}


def test_restored_failure_replays_like_the_original(dataset):
    out, _ = dataset
    rec = FailureDataset(out).records[0]
    snap = rec.load()
    with make_task("shelf") as a, make_task("shelf") as b:
        for t in (a, b):
            t.restore(snap)
            assert t.failure is not None and t.failure.type == rec.type
        for _ in range(30):
            a.control_step()
            b.control_step()
        np.testing.assert_array_equal(a.observation(), b.observation())


@pytest.mark.parametrize(
    "victim", ["failures/0001/state.bullet", "trajectories.npz", "manifest.json"]
)
def test_verify_names_a_truncated_or_altered_file(dataset, tmp_path, victim, capsys):
    out, _ = dataset
    bad = tmp_path / "bad"
    for rel, data in _tree(out).items():
        (bad / rel).parent.mkdir(parents=True, exist_ok=True)
        (bad / rel).write_bytes(data)
    target = bad / victim
    target.write_bytes(target.read_bytes()[:-7])
    before = _tree(bad)
    with pytest.raises(DatasetError, match=victim.split("/")[-1]):
        verify(bad)
    assert cli.main(["failures", "verify", str(bad), "--json"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and victim.split("/")[-1] in err
    assert _tree(bad) == before  # verify never writes into the dataset


def test_discover_refuses_an_existing_dir_and_leaves_no_partial_dataset(dataset, tmp_path):
    out, _ = dataset
    with pytest.raises(FileExistsError):
        discover("shelf", 1, seed=0, out=out)
    target = tmp_path / "interrupted"

    def boom(n, runs):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        discover("shelf", 5, seed=0, out=target, progress=boom)
    assert not target.exists() and list(tmp_path.iterdir()) == []


def test_cli_nominal_and_discover_print_one_json_object(tmp_path, capsys):
    assert cli.main(["nominal", "--task", "shelf", "--episodes", "2", "--seed", "0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    keys = {"task", "episodes", "success_rate", "mean_steps", "failures", "failure_contacts"}
    assert set(out) == {*keys, "seed"}
    assert out["episodes"] == 2 and 0.0 <= out["success_rate"] <= 1.0
    d = tmp_path / "ds"
    args = ["discover", "--task", "shelf", "--failures", "1", "--seed", "3", "--out", str(d)]
    assert cli.main([*args, "--json", "--quiet"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got == {"task": "shelf", "failures": 1, "runs": got["runs"], "out": str(d)}


def test_a_dataset_of_another_task_version_is_refused(dataset, tmp_path):
    import shutil

    out, _ = dataset
    old = tmp_path / "old"
    shutil.copytree(out, old)
    manifest = json.loads((old / "manifest.json").read_text())
    del manifest["task_version"]  # as written before task versions were recorded
    (old / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(DatasetError, match="'shelf' task version 0, but this rc_bullet has"):
        FailureDataset(old)
