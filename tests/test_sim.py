"""The simulator wrapper: names, commands, readings and exact snapshots."""

import json
import subprocess
import sys

import numpy as np
import pytest

from rc_bullet.config import SimConfig
from rc_bullet.control import ArmController
from rc_bullet.sim import SimError, World, physics_state
from rc_bullet.snapshot import SnapshotError, load_snapshot, max_state_difference
from rc_bullet.types import Pose


def _moving_world(scene):
    world = World(scene)
    ctl = ArmController(world)
    ctl.set_goal(Pose(ctl.goal.position + np.array([0.05, 0.10, -0.20]), ctl.goal.quat))
    ctl.step(5)  # mid-motion: velocities and contacts are non-trivial
    return world, ctl


def _run(world, ctl, n_control=17):
    """200+ physics steps with the commands fixed by the controller's goal."""
    states = []
    for _ in range(n_control):
        ctl.step(1)
        states.append(physics_state(world))
    return states


def _max_diff(a, b):
    return max(max_state_difference(x, y) for x, y in zip(a, b, strict=True))


def test_world_settings():
    cfg = SimConfig()
    assert cfg.substeps * cfg.time_step == pytest.approx(1 / 20)


def test_bodies_links_and_joints_by_name(shelf_scene):
    with World(shelf_scene) as world:
        assert world.body_names == ["assista", "table", "shelf", "box"]
        assert world.link("assista", "tcp") >= 0 and world.link("box", "box") == -1
        with pytest.raises(LookupError, match="no body named 'cupboard'"):
            world.body("cupboard")
        with pytest.raises(LookupError, match="no joint 'assista_joint7'"):
            world.joint("assista", "assista_joint7")
        with pytest.raises(SimError, match="finite"):
            world.set_torques("assista", [0, 1], np.array([0.0, np.nan]))


def test_save_step_restore_is_bit_identical(cluttered_scene):
    world, ctl = _moving_world(cluttered_scene)
    snap = world.save()
    first = _run(world, ctl)
    assert first[0]["assista"].shape[0] > 12 and world.sim_steps >= 5 * 12 + 200
    ctl.set_goal(Pose(np.zeros(3)))  # a different command: the snapshot must bring it back
    world.restore(snap)
    assert _max_diff(first, _run(world, ctl)) == 0.0
    world.close()


def test_snapshot_restores_python_side_state(shelf_scene):
    world, ctl = _moving_world(shelf_scene)
    goal, steps = ctl.goal, world.sim_steps
    snap = world.save()
    ctl.close_gripper()
    ctl.set_goal(Pose(np.ones(3)))
    ctl.step(3)
    world.restore(snap)
    assert ctl.goal == goal and world.sim_steps == steps
    assert ctl.gripper_target == ctl.model.desc.gripper_open
    world.close()


def test_disk_snapshot_restores_bit_identically_in_a_fresh_process(cluttered_scene, tmp_path):
    world, ctl = _moving_world(cluttered_scene)
    path = world.save_to_disk(tmp_path / "snap")
    expected = _run(world, ctl)
    code = f"""
import json, sys
import numpy as np
from rc_bullet.control import ArmController
from rc_bullet.sim import World, physics_state
from rc_bullet.snapshot import load_snapshot
snap = load_snapshot({str(path)!r})
world = World(snap.scene)
ctl = ArmController(world)
world.restore(snap)
out = []
for _ in range({len(expected)}):
    ctl.step(1)
    out.append({{k: v.tolist() for k, v in physics_state(world).items()}})
json.dump(out, sys.stdout)
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    got = [{k: np.array(v) for k, v in s.items()} for s in json.loads(r.stdout)]
    assert _max_diff(expected, got) == 0.0
    world.close()


def test_snapshot_of_another_scene_is_refused(shelf_scene, cluttered_scene, tmp_path):
    with World(shelf_scene) as a, World(cluttered_scene) as b:
        with pytest.raises(SnapshotError, match="cannot be restored into this world"):
            b.restore(a.save())
        with pytest.raises(SnapshotError, match="rebuild that scene first"):
            b.restore(load_snapshot(a.save_to_disk(tmp_path / "a")))


def test_corrupt_or_missing_snapshot_files_are_named(shelf_scene, tmp_path):
    with World(shelf_scene) as world:
        path = world.save_to_disk(tmp_path / "snap")
        with pytest.raises(SnapshotError, match="already exists"):
            world.save_to_disk(path)
    bullet = path / "state.bullet"
    data = bullet.read_bytes()
    bullet.write_bytes(data[: len(data) // 2])
    with pytest.raises(SnapshotError, match=r"state\.bullet: checksum mismatch"):
        load_snapshot(path)
    bullet.write_bytes(data)
    load_snapshot(path)
    (path / "python_state.json").unlink()
    with pytest.raises(SnapshotError, match=r"python_state\.json: missing"):
        load_snapshot(path)
    with pytest.raises(SnapshotError, match=r"snapshot\.json: missing"):
        load_snapshot(tmp_path)


def test_worlds_kept_alive_reset_into_their_snapshots_exactly(shelf_scene, cluttered_scene):
    snaps, refs = {}, {}
    for scene in (shelf_scene, cluttered_scene):
        world = World(scene)
        ctl = ArmController(world)
        ctl.step(2)
        snaps[scene.name + scene.layout] = (world, ctl, world.save())
        refs[scene.name + scene.layout] = _run(world, ctl, 3)
    for key in [*snaps, *snaps]:
        world, ctl, snap = snaps[key]
        world.restore(snap)
        assert _max_diff(refs[key], _run(world, ctl, 3)) == 0.0
    for world, _, _ in snaps.values():
        world.close()


def test_wrist_wrench_and_contact_forces(shelf_scene):
    with World(shelf_scene) as world:
        ctl = ArmController(world)
        ctl.step(10)
        box = shelf_scene.object("box")
        weight = box.density * np.prod(box.size) * 9.81
        assert world.contact_force("box", "table") == pytest.approx(weight, rel=0.02)
        # at rest in free space the F/T joint carries the gripper's weight (0.55 kg)
        force = np.linalg.norm(world.joint_wrench("assista", "ft_sensor_joint").force)
        assert force == pytest.approx(0.551 * 9.81, rel=0.05)
        assert world.contact_force("assista") == 0.0
