"""Shared nominal prefixes: the cached evaluation is the uncached one, and a cache from other
settings is refused."""

import dataclasses
import json
import shutil
import warnings

import pytest

from rc_bullet.config import PPOConfig, TaskConfig, TrainConfig
from rc_bullet.evaluate import evaluate
from rc_bullet.prefixes import NominalPrefixes, PrefixError, prefix_dir_name
from rc_bullet.software import versions
from rc_bullet.tasks import make_task
from rc_bullet.train import train

TINY = PPOConfig(n_envs=2, n_steps=4, batch_size=8, n_epochs=2)


@pytest.fixture(scope="module")
def run(datasets, tmp_path_factory):
    out = tmp_path_factory.mktemp("prefix_run") / "rc"
    cfg = TrainConfig(
        task="shelf", method="rc", failures=str(datasets["shelf"]), timesteps=256,
        eval_every=10_000, checkpoint_every=10_000, ppo=TINY,
    )  # fmt: skip
    train(cfg, out, progress=False)
    return out


def test_cached_and_uncached_evaluations_are_identical(run, tmp_path):
    cache = tmp_path / "prefixes"
    plain = evaluate("shelf", [run], 6, seed=3, save=False)
    built = evaluate("shelf", [run], 6, seed=3, save=False, prefixes=cache)
    reused = evaluate("shelf", [run], 6, seed=3, save=False, prefixes=cache)
    assert plain["failures"] >= 1  # otherwise there is no recovery to compare
    for res in (built, reused):
        assert res["nominal_success"] == plain["nominal_success"]
        assert res["failures"] == plain["failures"]
        # per failure: the same episode, type, outcome, control steps and actions
        assert res["runs"][0]["failures_detail"] == plain["runs"][0]["failures_detail"]
    assert reused["runs"][0]["wall_s"]["prefix_cache"]
    manifest = json.loads((cache / "manifest.json").read_text())
    assert len(manifest["outcomes"]) == 6 and manifest["seed"] == 3


def test_a_cache_from_other_settings_or_altered_is_refused(run, tmp_path):
    cache = tmp_path / "prefixes"
    evaluate("shelf", [run], 4, seed=3, save=False, prefixes=cache)
    with pytest.raises(PrefixError, match="seed: cache 3, needed 4"):
        evaluate("shelf", [run], 4, seed=4, save=False, prefixes=cache)
    with pytest.raises(PrefixError, match="episodes: cache 4, needed 5"):
        evaluate("shelf", [run], 5, seed=3, save=False, prefixes=cache)
    with pytest.raises(PrefixError, match="task: cache 'shelf', needed 'pick-place'"):
        NominalPrefixes(cache, "pick-place", TaskConfig(), 3, 4)
    with make_task("shelf") as task:  # the cache holds the task's resolved config
        resolved = task.cfg
    assert len(NominalPrefixes(cache, "shelf", resolved, 3, 4)) == 4
    with pytest.raises(PrefixError, match=r"task_config\.noise_period: cache 20, needed 10"):
        NominalPrefixes(cache, "shelf", dataclasses.replace(resolved, noise_period=10), 3, 4)
    # a key added later is left out at its default (caches built before it stay valid), an
    # explicit default matches, and another value is refused
    path = cache / "manifest.json"
    meta = json.loads(path.read_text())
    assert "null_frequency" not in meta["task_config"]["impedance"]
    for value, ok in ((10.0, True), (5.0, False)):
        meta["task_config"]["impedance"]["null_frequency"] = value
        path.write_text(json.dumps(meta))
        if ok:
            assert len(NominalPrefixes(cache, "shelf", resolved, 3, 4)) == 4
        else:
            with pytest.raises(PrefixError, match=r"impedance\.null_frequency: in the cach"):
                NominalPrefixes(cache, "shelf", resolved, 3, 4)
    del meta["task_config"]["impedance"]["null_frequency"]
    path.write_text(json.dumps(meta))
    # a cache from another install is used, with a warning naming the packages that differ
    assert meta["software"] == versions()
    meta["software"]["pybullet"] = "0.0"
    path.write_text(json.dumps(meta))
    with pytest.warns(UserWarning, match=r"built with other software \(pybullet\)"):
        assert len(NominalPrefixes(cache, "shelf", resolved, 3, 4)) == 4
    # an entry the record gained after the cache was built is unknown there, not different
    meta["software"]["pybullet"] = versions()["pybullet"]
    del meta["software"]["kernel-env"], meta["software"]["torch-cpu"]
    path.write_text(json.dumps(meta))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert len(NominalPrefixes(cache, "shelf", resolved, 3, 4)) == 4
    bullet = next(cache.glob("failures/*/state.bullet"))
    bullet.write_bytes(bullet.read_bytes()[:-7])
    with pytest.raises(PrefixError, match="checksum"):
        evaluate("shelf", [run], 4, seed=3, save=False, prefixes=cache)


def test_cache_names_differ_with_the_settings():
    a = prefix_dir_name("shelf", TaskConfig(), 1, 200)
    assert a != prefix_dir_name("shelf", TaskConfig(), 2, 200)
    assert a != prefix_dir_name("shelf", TaskConfig(), 1, 100)
    assert a != prefix_dir_name("pick-place", TaskConfig(), 1, 200)


def test_a_cache_whose_outcomes_were_edited_is_refused(run, tmp_path):
    # editing the outcomes to "success" would otherwise write Nom 100 % into eval.json
    cache = tmp_path / "prefixes"
    evaluate("shelf", [run], 4, seed=3, save=False, prefixes=cache)
    path = cache / "manifest.json"
    meta = json.loads(path.read_text())
    meta["outcomes"] = [{"outcome": "success"} for _ in meta["outcomes"]]
    path.write_text(json.dumps(meta))
    with pytest.raises(PrefixError, match="outcomes do not match their checksum"):
        evaluate("shelf", [run], 4, seed=3, save=False, prefixes=cache)
    from rc_bullet.prefixes import outcomes_digest

    meta["outcomes"][0] = {"outcome": "collision", "noise_seed": 1, "snapshot": "../../x"}
    meta["outcomes_sha256"] = outcomes_digest(meta["outcomes"])  # re-signed: still confined
    path.write_text(json.dumps(meta))
    with pytest.raises(PrefixError, match=r"outcomes\[0\] is malformed"):
        evaluate("shelf", [run], 4, seed=3, save=False, prefixes=cache)


def test_a_crafted_state_in_a_cache_is_named_and_never_parsed_here(run, tmp_path):
    # the states are restored in a child process first: were one parsed in this process, a
    # mutation PyBullet crashes on would kill the test run itself
    import numpy as np
    from test_untrusted import _mutate_state

    cache = tmp_path / "prefixes"
    evaluate("shelf", [run], 6, seed=3, save=False, prefixes=cache)
    meta = json.loads((cache / "manifest.json").read_text())
    failed = next(r["snapshot"] for r in meta["outcomes"] if "snapshot" in r)
    with make_task("shelf") as task:
        resolved = task.cfg
    rng, crashed = np.random.default_rng(5), 0
    for k in range(6):
        copy = tmp_path / f"c{k}"
        shutil.copytree(cache, copy)
        _mutate_state(copy, rng, record=failed.split("/")[1])
        try:
            prefixes = NominalPrefixes(copy, "shelf", resolved, 3, 6)
        except PrefixError as e:
            assert f"{copy / failed / 'state.bullet'}: restoring it" in str(e), e
            crashed += "crashed the check process" in str(e)
            continue
        with make_task("shelf", resolved) as task:  # passed the child: safe to restore here
            for prefix in prefixes:
                if prefix.failed:
                    task.restore(prefix.load())
    assert crashed >= 1  # the crash path is exercised, not only PyBullet's own errors
