"""Pinocchio model: IK reaches what is reachable and says so when it is not."""

import numpy as np
import pytest

from rc_bullet.config import IKConfig
from rc_bullet.robot import ArmModel
from rc_bullet.types import Pose, rotation_angle


@pytest.fixture(scope="module")
def arm():
    return ArmModel()


def test_ik_reaches_100_random_reachable_poses(arm):
    rng = np.random.default_rng(0)
    cfg = IKConfig()
    home = np.array(arm.desc.home)
    for _ in range(100):
        target = arm.tcp_pose(rng.uniform(arm.lower, arm.upper))
        res = arm.ik(target, home, cfg, rng=rng)
        assert res.success, res
        assert arm.within_limits(res.q)
        got = arm.tcp_pose(res.q)  # checked independently of the solver's own numbers
        assert np.linalg.norm(got.position - target.position) <= 1e-3
        assert rotation_angle(got.rotation, target.rotation) <= np.radians(1.0)


def test_ik_reports_failure_for_unreachable_poses(arm):
    rng = np.random.default_rng(1)
    home = np.array(arm.desc.home)
    for target in (Pose(np.array([1.5, 0.0, 0.3])), Pose(np.array([0.0, 0.0, 1.6]))):
        res = arm.ik(target, home, rng=rng)
        assert not res.success and res.position_error > 0.15  # reach ends at 1.414 m up
        assert arm.within_limits(res.q)


def test_bad_inputs_are_clear_errors(arm):
    with pytest.raises(ValueError, match="6 finite joint angles"):
        arm.tcp_pose(np.array([0.0, np.nan, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="finite"):
        Pose(np.array([np.nan, 0.0, 0.0]))


def test_gravity_holds_the_home_pose_exactly(shelf_scene):
    from rc_bullet.control import ArmController
    from rc_bullet.sim import World

    with World(shelf_scene) as world:
        ctl = ArmController(world)
        start = ctl.q()
        ctl.step(40)
        np.testing.assert_allclose(ctl.q(), start, atol=1e-6)


def test_poses_from_the_model_do_not_alias_its_data():
    # Pinocchio hands out views of its data: a Pose keeping one would follow later evaluations
    arm = ArmModel()
    home = np.array(arm.desc.home)
    first = arm.tcp_pose(home)
    kept = first.position.copy()
    arm.tcp_pose(home + 0.2)
    assert np.array_equal(first.position, kept)


def test_the_control_pass_and_forward_kinematics_place_the_tcp_alike():
    # task_state (Jacobian pass) and tcp_pose (kinematics pass) each update the TCP frame
    # alone; both must give its exact placement, whatever was evaluated before
    arm = ArmModel()
    rng = np.random.default_rng(3)
    goal = arm.tcp_pose(np.array(arm.desc.home))
    for _ in range(200):
        q = rng.uniform(arm.lower, arm.upper)
        arm.frame_pose(rng.uniform(arm.lower, arm.upper), arm.desc.gripper_links[1])
        e_pos, _, jac, _ = arm.task_state(q, goal.position, goal.rotation)
        tcp = arm.tcp_pose(q)
        assert np.array_equal(e_pos, goal.position - tcp.position)
        np.testing.assert_allclose(jac, arm.jacobian(q), atol=1e-12)  # another Pinocchio pass
