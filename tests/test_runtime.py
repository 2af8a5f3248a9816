"""The runtime: an exported policy runs with NumPy only and reproduces the evaluation."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rc_bullet.config import PPOConfig, TrainConfig
from rc_bullet.evaluate import evaluate
from rc_bullet.export import export_policy
from rc_bullet.runtime import ExportError, Recoverer
from rc_bullet.train import train

TINY = PPOConfig(n_envs=2, n_steps=4, batch_size=8, n_epochs=2)
ROOT = Path(__file__).resolve().parents[1]


def _run(datasets, root, method):
    out = root / method
    cfg = TrainConfig(
        task="shelf", method=method, failures=str(datasets["shelf"]), timesteps=256,
        eval_every=10_000, checkpoint_every=10_000, ppo=TINY,
    )  # fmt: skip
    train(cfg, out, progress=False)
    return out


@pytest.fixture(scope="module")
def exported(datasets, tmp_path_factory):
    root = tmp_path_factory.mktemp("runtime")
    run = _run(datasets, root, "rc")
    export_policy(run, root / "rc.npz")
    return run, root / "rc.npz"


def _deploy_module():
    spec = importlib.util.spec_from_file_location("deploy_loop", ROOT / "tools" / "deploy_loop.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_deploy_loop_reproduces_evaluate(exported):
    run, npz = exported
    ev = evaluate("shelf", [run], 6, seed=3, save=False)
    dep = _deploy_module().deploy(str(npz), 6, 3)
    assert ev["failures"] >= 1
    assert dep["failures_detail"] == ev["runs"][0]["failures_detail"]
    assert dep["overall_success"] == ev["overall_success"]


def test_the_runtime_imports_no_simulator_and_no_sb3(exported):
    _, npz = exported
    code = (
        "import sys, numpy as np; from rc_bullet.runtime import Recoverer; "
        f"r = Recoverer.load({str(npz)!r}); a = r.act(np.zeros(r.obs_size)); "
        "print(a.name, sorted(m for m in ('pybullet', 'stable_baselines3', 'torch', "
        "'pinocchio', 'lightgbm') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().endswith("[]"), out.stdout


BLOCKER = """
import importlib.abc, sys
HEAVY = {"gymnasium", "pybullet", "pybullet_utils", "stable_baselines3", "torch", "pinocchio",
         "lightgbm", "scipy", "yaml", "trimesh", "yourdfpy", "matplotlib"}
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in HEAVY:
            raise ModuleNotFoundError(f"No module named {name!r} (blocked)", name=name)
sys.meta_path.insert(0, Block())
"""


def test_the_runtime_works_where_only_numpy_is_installed(exported):
    _, npz = exported
    code = BLOCKER + (
        "import numpy as np\nfrom rc_bullet.runtime import Recoverer\n"
        f"r = Recoverer.load({str(npz)!r})\nprint(r.act(np.zeros(r.obs_size)).kind)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() in ("primitive", "option")


def test_recoverer_api_and_bad_observations(exported):
    _, npz = exported
    rec = Recoverer.load(npz, task="shelf")
    assert rec.option_names == ("Pick", "Move", "Place")
    assert [f[0] for f in rec.observation_fields][-1] == "actions"
    assert rec.action(14).name == "option Place" and rec.action(14).terminal
    up = rec.action(0)
    assert up.kind == "primitive" and np.allclose(up.translation, [0.02, 0, 0])
    assert up.duration_s == pytest.approx(0.5)
    with pytest.raises(ValueError, match=f"expected {rec.obs_size}"):
        rec.act(np.zeros(rec.obs_size + 1))
    obs = np.zeros(rec.obs_size)
    obs[-1] = np.nan
    with pytest.raises(ValueError, match="'actions' is not finite"):
        rec.act(obs)
    rec.reset()
    for _ in range(rec.max_primitives):
        rec.action(0)
    with pytest.raises(RuntimeError, match="primitives"):
        rec.act(np.zeros(rec.obs_size))


def test_tampered_truncated_and_other_version_exports_are_refused(exported, tmp_path):
    _, npz = exported
    data = npz.read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ExportError, match="not a readable export"):
        Recoverer.load(tmp_path / "cut.npz")
    with np.load(npz) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["action_b"] = arrays["action_b"] + 1.0
    np.savez(tmp_path / "edit.npz", **arrays)
    with pytest.raises(ExportError, match="checksum"):
        Recoverer.load(tmp_path / "edit.npz")
    meta = json.loads(str(arrays["meta_json"]))
    v = meta["task_version"]
    with pytest.raises(ExportError, match=f"shelf version {v}, this needs version {v + 1}"):
        Recoverer.load(npz, task="shelf", task_version=v + 1)
    with pytest.raises(ExportError, match="not 'pick-place'"):
        Recoverer.load(npz, task="pick-place")


def test_pp_is_not_exported(datasets, tmp_path):
    run = _run(datasets, tmp_path, "pp")
    with pytest.raises(ValueError, match="PP cannot be exported"):
        export_policy(run, tmp_path / "pp.npz")
    assert not (tmp_path / "pp.npz").exists()


def test_an_rc_release_run_exports_its_gripper_and_options(datasets, tmp_path):
    run = _run(datasets, tmp_path, "rc-release")
    meta = export_policy(run, tmp_path / "rel.npz")
    assert meta["method"] == "rc-release" and meta["gripper_names"] == ["open", "close"]
    rec = Recoverer.load(tmp_path / "rel.npz")
    kinds = {rec.action(i).kind for i in range(len(rec.action_names))}
    assert kinds == {"primitive", "gripper", "option"}
    assert rec.action(12).gripper == "open" and rec.action(14).skill == "Pick"
    ev = evaluate("shelf", [run], 6, seed=3, save=False)
    dep = _deploy_module().deploy(str(tmp_path / "rel.npz"), 6, 3)
    assert dep["failures_detail"] == ev["runs"][0]["failures_detail"]


def _resigned(npz, tmp_path, change, name="bad.npz"):
    """A copy of the export with ``change(arrays, meta)`` applied and the checksum recomputed
    (a crafted file: a checksum is integrity, not authenticity)."""
    from rc_bullet.runtime import export_digest

    with np.load(npz, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta_json"]))
    change(arrays, meta)
    arrays["meta_json"] = np.array(json.dumps(meta))
    arrays["sha256"] = np.array(export_digest(arrays))
    out = tmp_path / name
    np.savez(out, **arrays)
    return out


def _set(key, value):
    return lambda a, m: m.__setitem__(key, value)


def _arr(key, fn):
    return lambda a, m: a.__setitem__(key, fn(a[key]))


@pytest.mark.parametrize(
    "change, says",
    [
        (_arr("pi_w0", lambda w: np.where(np.arange(w.size).reshape(w.shape) == 0, np.nan, w)),
         "array pi_w0: not finite"),
        (_arr("obs_var", lambda v: -np.abs(v) - 1), "array obs_var: must be"),
        (_arr("primitive_translation", lambda t: t * 10_000), "moves more than 0.1"),
        (_set("primitive_duration_s", -0.5), "meta.primitive_duration_s"),
        (_set("primitive_duration_s", float("nan")), "meta.primitive_duration_s"),
        (_set("max_primitives", 10**12), "meta.max_primitives"),
        (lambda a, m: m["option_names"].append("Extra"), "meta.action_names"),
        (_set("observation_fields", "abc"), "meta.observation_fields"),
        (_set("hidden_layers", 3), "array pi_w2: missing"),
        (_arr("action_w", lambda w: w.astype(np.int64)), "array action_w: missing or not floating"),
        (lambda a, m: m.pop("task"), "meta.task"),
    ],
)  # fmt: skip
def test_a_crafted_export_is_refused_whole_naming_the_field(exported, tmp_path, change, says):
    _, npz = exported
    with pytest.raises(ExportError, match=says.replace(".", r"\.").replace("(", r"\(")):
        Recoverer.load(_resigned(npz, tmp_path, change))


def test_an_export_bomb_or_a_fifo_is_refused_before_anything_is_read(tmp_path):
    import os

    bomb = tmp_path / "bomb.npz"
    np.savez_compressed(bomb, big=np.zeros(80 * 2**20, np.uint8))  # 80 MB of zeros
    assert bomb.stat().st_size < 2**20
    with pytest.raises(ExportError, match="bytes declared"):
        Recoverer.load(bomb)
    fifo = tmp_path / "fifo.npz"
    os.mkfifo(fifo)
    with pytest.raises(ExportError, match="not a regular file"):
        Recoverer.load(fifo)
    (tmp_path / "junk.npz").write_bytes(b"PK\x03\x04 not really")
    with pytest.raises(ExportError, match="truncated or corrupt"):
        Recoverer.load(tmp_path / "junk.npz")

