"""Cartesian impedance control and the gripper."""

import numpy as np
import pytest

from rc_bullet.control import ArmController
from rc_bullet.scene import BoxObject, SceneSpec, Table
from rc_bullet.sim import SimError, World
from rc_bullet.types import Pose, rotation_angle


def test_impedance_reaches_50_random_goals(shelf_scene):
    rng = np.random.default_rng(4)
    with World(shelf_scene) as world:
        ctl = ArmController(world)
        home = world.save()
        lo, hi = ctl.model.lower + 0.15, ctl.model.upper - 0.15
        for _ in range(50):
            world.restore(home)
            q_goal = np.clip(ctl.q() + rng.uniform(-0.35, 0.35, 6), lo, hi)
            goal = ctl.model.tcp_pose(q_goal)
            ctl.set_goal(goal)
            for _ in range(40):  # 2 s of simulated time
                ctl.step(1)
                assert ctl.model.within_limits(ctl.q())
            tcp = ctl.tcp_pose()
            assert np.linalg.norm(tcp.position - goal.position) < 5e-3
            assert rotation_angle(tcp.rotation, goal.rotation) < np.radians(3.0)


def test_grasped_box_slips_less_than_5mm_over_30cm():
    size, mass = (0.04, 0.05, 0.12), 0.25
    box = BoxObject("box", size, (0.5, 0.0, size[2] / 2), 0.0, mass / np.prod(size))
    spec = SceneSpec("grasp", "shelf", Table(), (), (box,))
    with World(spec) as world:
        ctl = ArmController(world)
        down = ctl.goal.rotation

        def go(xyz, steps):
            ctl.set_goal(Pose.from_matrix(down, np.asarray(xyz)))
            ctl.step(steps)

        go([0.5, 0.0, 0.25], 30)
        go([0.5, 0.0, 0.09], 30)
        ctl.close_gripper()
        ctl.step(20)
        assert 0.015 < ctl.gripper_opening() < 0.025  # stopped by the 4 cm box, not closed
        grasp = ctl.tcp_pose().inverse() @ world.base_pose("box")
        go([0.5, 0.0, 0.20], 30)
        start, end = np.array([0.5, 0.0, 0.20]), np.array([0.5, 0.30, 0.20])
        for k in range(1, 61):  # 0.1 m/s, a skill's speed
            ctl.set_goal(Pose.from_matrix(down, start + (end - start) * k / 60))
            ctl.step(1)
        ctl.step(10)
        assert np.linalg.norm(ctl.tcp_pose().position - end) < 5e-3
        held = ctl.tcp_pose().inverse() @ world.base_pose("box")
        assert np.linalg.norm(held.position - grasp.position) < 5e-3
        assert world.base_pose("box").position[2] > 0.15  # carried, not dropped


def test_gripper_and_goal_inputs_are_checked(shelf_scene):
    with World(shelf_scene) as world:
        ctl = ArmController(world)
        with pytest.raises(SimError, match="gripper opening"):
            ctl.set_gripper(0.5)
        with pytest.raises(SimError, match="gripper opening"):
            ctl.set_gripper(float("nan"))
        with pytest.raises(TypeError, match="Pose"):
            ctl.set_goal([0.5, 0.0, 0.3])


def test_position_stiffness_is_validated_and_restored_exactly():
    with World(SceneSpec("empty", "shelf", Table(), (), ())) as world:
        ctl = ArmController(world)
        k = ctl.gains.stiffness_position
        before = (ctl._k.copy(), ctl._sqrt_k.copy(), ctl._max_position_error)
        ctl.set_position_stiffness((300.0, k, k))
        assert ctl.position_stiffness.tolist() == [300.0, k, k]
        # the error clip grows as the spring softens: the same bound on the force
        assert ctl._max_position_error == pytest.approx(ctl.gains.max_position_error * k / 300.0)
        for bad in ((0.0, k, k), (float("nan"), k, k), (300.0, k)):
            with pytest.raises(SimError, match="stiffness"):
                ctl.set_position_stiffness(bad)
        ctl.set_position_stiffness(None)
        after = (ctl._k, ctl._sqrt_k, ctl._max_position_error)
        assert after[0].tolist() == before[0].tolist() and after[1].tolist() == before[1].tolist()
        assert after[2] == before[2]
