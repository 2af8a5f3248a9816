"""The Assista URDF: loads cleanly everywhere, and its kinematics are the reference arm's."""

import shutil
import subprocess
import sys

import numpy as np
import pytest
import yourdfpy

from rc_bullet.assets import assista
from rc_bullet.robot import ArmModel
from rc_bullet.sim import World
from rc_bullet.tasks import sample_scene

DESC = assista()
HOME = np.array(DESC.home)


def test_check_urdf_accepts_it():
    exe = shutil.which("check_urdf")
    assert exe, "check_urdf (Debian package liburdfdom-tools) is needed; .ci/run installs it"
    out = subprocess.run([exe, str(DESC.urdf)], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "Successfully Parsed XML" in out.stdout


def test_pybullet_loads_it_without_warnings():
    code = (
        "import pybullet as p; p.connect(p.DIRECT); "
        f"p.loadURDF({str(DESC.urdf)!r}, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    text = (out.stdout + out.stderr).lower()
    assert "warning" not in text and "error" not in text, text


def test_yourdfpy_validates_it():
    urdf = yourdfpy.URDF.load(str(DESC.urdf))
    assert urdf.validate()
    assert urdf.actuated_joint_names == [*DESC.arm_joints, *DESC.finger_joints]


def test_gripper_stroke_and_symmetry():
    urdf = yourdfpy.URDF.load(str(DESC.urdf))
    left, right = (urdf.joint_map[j] for j in DESC.finger_joints)
    for j in (left, right):
        assert j.type == "prismatic" and j.limit.lower == 0.0
    assert left.limit.upper + right.limit.upper >= 0.06  # total stroke
    np.testing.assert_allclose(left.axis, -right.axis)


def test_inertial_coms_lie_inside_their_collision_shapes():
    urdf = yourdfpy.URDF.load(str(DESC.urdf))
    for link in urdf.robot.links:
        if not link.collisions:
            continue
        com = link.inertial.origin[:3, 3]
        boxes = []
        for c in link.collisions:
            g = c.geometry
            if g.box is not None:
                half = np.asarray(g.box.size) / 2
            else:
                r, length = g.cylinder.radius, g.cylinder.length
                half = np.array([r, r, length / 2])
            local = np.linalg.inv(c.origin) @ np.append(com, 1.0)
            boxes.append(np.all(np.abs(local[:3]) <= half + 1e-9))
        assert any(boxes), f"{link.name}: COM {com} outside its collision shapes"


def test_pinocchio_model_is_six_revolute_joints():
    arm = ArmModel()
    assert arm.nq == arm.model.nv == 6
    np.testing.assert_allclose(arm.upper, [4.1886, 2.583, 2.6179, 3.4906, 2.0943, 3.4906])


def test_reference_poses_hold():
    arm = ArmModel()
    zero = arm.frame_pose(np.zeros(6), "assista_flange")
    np.testing.assert_allclose(zero.position, [0.0, 0.0, 1.289], atol=1e-6)
    np.testing.assert_allclose(zero.rotation[:, 2], [0, 0, 1], atol=1e-6)
    home = arm.frame_pose(HOME, "assista_flange")
    np.testing.assert_allclose(home.position, [0.512, 0.005, 0.585], atol=2e-3)
    assert home.rotation[2, 2] < -0.99  # pointing down
    wrist = arm.frame_pose(np.zeros(6), "assista_wrist").position
    j2 = arm.frame_pose(np.zeros(6), "assista_upperarm").position
    assert wrist[2] - j2[2] == pytest.approx(0.91, abs=1e-6)  # the published reach


def test_forward_kinematics_agree_in_pybullet_pinocchio_and_yourdfpy():
    arm = ArmModel()
    urdf = yourdfpy.URDF.load(str(DESC.urdf))
    rng = np.random.default_rng(0)
    with World(sample_scene(rng, "shelf")) as world:
        rid = world.robot
        arm_idx = world.joint_indices(rid, DESC.arm_joints)
        fingers = world.joint_indices(rid, DESC.finger_joints)
        for _ in range(20):
            q = rng.uniform(arm.lower, arm.upper)
            world.reset_joints(rid, arm_idx, q)
            world.reset_joints(rid, fingers, [DESC.gripper_open] * 2)
            urdf.update_cfg(np.concatenate([q, [DESC.gripper_open] * 2]))
            for frame in ("assista_wrist", "assista_flange", "tcp", "wsg_finger_left"):
                pin_pose = arm.frame_pose(q, frame)
                pb_pose = world.link_pose(rid, frame)
                yd = urdf.get_transform(frame)
                np.testing.assert_allclose(pb_pose.position, pin_pose.position, atol=1e-6)
                np.testing.assert_allclose(pb_pose.rotation, pin_pose.rotation, atol=1e-6)
                np.testing.assert_allclose(yd[:3, 3], pin_pose.position, atol=1e-6)
                np.testing.assert_allclose(yd[:3, :3], pin_pose.rotation, atol=1e-6)
