"""Another arm through ``TaskConfig.robot``: plain data, the same code path, refused where its
snapshots do not belong."""

import dataclasses
import importlib.util
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from rc_bullet.assets import RobotDescription, assista
from rc_bullet.config import ImpedanceConfig, TaskConfig
from rc_bullet.control import ArmController
from rc_bullet.episodes import episode_rng, outcome_label
from rc_bullet.robot import ArmModel
from rc_bullet.schema import ConfigError, from_dict, load_yaml, to_dict
from rc_bullet.sim import World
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


def _panda_tool():
    path = Path(__file__).resolve().parents[1] / "tools" / "panda.py"
    spec = importlib.util.spec_from_file_location("panda_tool", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_a_seven_joint_arm_from_pybullet_data_runs_pick_place(tmp_path, monkeypatch, capsys):
    tool = _panda_tool()
    desc = tool.panda()
    assert len(desc.start_q["pick-place"]) == 7  # IK found the Assista's start TCP pose
    out = tmp_path / "panda.yaml"
    argv = ["panda.py", "--task", "pick-place", "--episodes", "1", "--write", str(out)]
    monkeypatch.setattr(sys, "argv", argv)
    tool.main()
    summary = json.loads(capsys.readouterr().out.splitlines()[-1])["nominal"]
    assert summary["episodes"] == 1 and summary["task"] == "pick-place"
    cfg = load_yaml(TaskConfig, out)  # the written description is a valid task config
    assert cfg.robot == desc
    with make_task("pick-place", cfg) as task:
        task.reset(episode_rng(0, 0))
        tcp = task.controller.tcp_pose()
        assert np.allclose(
            tcp.position, ArmModel().tcp_pose(np.array(task.start_q)).position, atol=1e-3
        )


def test_a_seven_joint_arms_elbow_returns_to_home_and_the_tcp_stays(shelf_scene):
    desc = _panda_tool().panda()
    home = np.array(desc.home)

    def offset_after_2s(null_frequency):
        """Start with the elbow turned 0.3 rad through the null space at home; return how
        far the arm is from home through that direction, and how far the TCP moved, after 2 s."""
        gains = ImpedanceConfig(null_frequency=null_frequency)
        with World(shelf_scene, robot=desc) as world:
            ctl = ArmController(world, gains=gains)
            jac = ctl.model.jacobian(home)
            null = np.linalg.svd(jac)[2][-1]  # the unit joint motion the TCP does not feel
            arm = world.joint_indices(world.robot, desc.arm_joints)
            world.reset_joints(world.robot, arm, home + 0.3 * null)
            ctl.set_goal(ctl.tcp_pose())
            start = ctl.tcp_pose().position
            ctl.step(40)
            return abs(float(null @ (ctl.q() - home))), np.linalg.norm(
                ctl.tcp_pose().position - start
            )

    held, tcp_held = offset_after_2s(10.0)
    free, tcp_free = offset_after_2s(0.0)
    assert free > 0.25  # nothing pulls the elbow back without the term
    assert held < 0.1 * free
    assert tcp_held < 5e-3 and tcp_free < 5e-3
