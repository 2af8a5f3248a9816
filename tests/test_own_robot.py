"""Another arm through ``TaskConfig.robot``: plain data, the same code path, refused where its
snapshots do not belong."""

import dataclasses
import shutil

import numpy as np
import pytest
import yaml

from rc_bullet.assets import RobotDescription, assista
from rc_bullet.config import ConfigError, TaskConfig, from_dict, to_dict
from rc_bullet.rollout import episode_rng, outcome_label
from rc_bullet.skills import run_plan
from rc_bullet.snapshot import SnapshotError, load_snapshot
from rc_bullet.tasks import ShelfTask, make_task


@pytest.fixture()
def copied(tmp_path):
    """The Assista described as a user would describe an arm of their own: a URDF file of
    theirs, the description in YAML, the shelf's start pose given by name."""
    urdf = tmp_path / "my_arm.urdf"
    shutil.copy(assista().urdf, urdf)
    plain = {**to_dict(assista()), "urdf": str(urdf), "start_q": {"shelf": list(ShelfTask.start_q)}}
    return yaml.safe_dump({"robot": plain})


def test_the_default_config_is_unchanged():
    assert "robot" not in to_dict(TaskConfig())  # the digests of data on disk stay valid


def test_a_described_arm_runs_the_same_episode_as_the_default(copied):
    cfg = from_dict(TaskConfig, yaml.safe_load(copied))
    assert isinstance(cfg.robot, RobotDescription)
    assert from_dict(TaskConfig, yaml.safe_load(yaml.safe_dump(to_dict(cfg)))) == cfg
    runs = []
    for task_cfg in (TaskConfig(), cfg):
        with make_task("shelf", task_cfg) as task:
            task.reset(episode_rng(0, 0))
            result = run_plan(task)
            obs = task.observation().tolist()
            runs.append((outcome_label(result), result.steps, obs, task.world.key))
    assert runs[0] == runs[1]  # the same URDF bytes and start pose: the same world, to the bit


def test_a_changed_urdf_refuses_the_default_arms_snapshots(copied, tmp_path):
    cfg = from_dict(TaskConfig, yaml.safe_load(copied))
    urdf = tmp_path / "my_arm.urdf"
    text = urdf.read_text()
    assert '<mass value="5.679"/>' in text
    urdf.write_text(text.replace('<mass value="5.679"/>', '<mass value="6.0"/>', 1))
    with make_task("shelf", TaskConfig()) as default:
        default.reset(episode_rng(0, 1))
        saved = load_snapshot(default.world.save_to_disk(tmp_path / "snap"))
    with make_task("shelf", cfg) as task:
        with pytest.raises(SnapshotError, match="cannot be restored"):
            task.restore(saved)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"wrist": "x"}, r"unknown key\(s\) \['wrist'\]"),
        ({"home": [0.0, 0.1]}, r"robot: RobotDescription.home must be 6 finite angles"),
        ({"start_q": {"shelf": [0.0] * 5}}, r"start_q\['shelf'\] must be 6 finite angles"),
    ],
)
def test_bad_descriptions_are_config_errors_naming_the_key(copied, change, message):
    data = yaml.safe_load(copied)
    data["robot"].update(change)
    with pytest.raises(ConfigError, match=message):
        from_dict(TaskConfig, data)


def test_a_joint_the_urdf_lacks_is_named(copied):
    cfg = from_dict(TaskConfig, yaml.safe_load(copied))
    arm = ("my_joint1", *cfg.robot.arm_joints[1:])
    bad = dataclasses.replace(cfg, robot=dataclasses.replace(cfg.robot, arm_joints=arm))
    with make_task("shelf", bad) as task:
        with pytest.raises(
            LookupError, match="has no joint 'my_joint1'; joints: \\['assista_joint1'"
        ):
            task.reset(np.random.default_rng(0))
