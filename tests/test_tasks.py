"""Tasks, nominal skills and the failure detector (DIRECT mode, fast)."""

import dataclasses

import numpy as np
import pytest

from rc_bullet.config import TaskConfig
from rc_bullet.episodes import episode_rng
from rc_bullet.registration import task_names
from rc_bullet.schema import ConfigError
from rc_bullet.sim import physics_state
from rc_bullet.skills import PRIMITIVE_NAMES, Move, primitive_target, run_plan, run_skill
from rc_bullet.snapshot import SnapshotError, max_state_difference
from rc_bullet.tasks import TASK_CLASSES, make_task
from rc_bullet.types import Pose, norm, quat_to_matrix

NOISE_FREE = TaskConfig(obs_noise_std=(0.0, 0.0, 0.0), obs_yaw_noise_std=0.0)
# unperturbed: no observation noise, and clutter standing clear of the box's path
UNPERTURBED = TaskConfig(obs_noise_std=(0.0, 0.0, 0.0), obs_yaw_noise_std=0.0)


def unperturbed(name: str) -> TaskConfig:
    """``name``'s config with its perturbations removed (the clutter clear of the path)."""
    cfg = UNPERTURBED
    if name == "cluttered-shelf":
        cfg = dataclasses.replace(cfg, scene={"clutter_y": (0.075, 0.13)})
    return TASK_CLASSES[name].unperturbed(cfg)


@pytest.mark.parametrize("name", task_names())
def test_reset_is_deterministic_per_seed(name):
    with make_task(name) as a, make_task(name) as b:
        obs_a = a.reset(episode_rng(5, 0))
        obs_b = b.reset(episode_rng(5, 0))
        assert a.scene == b.scene
        np.testing.assert_array_equal(obs_a, obs_b)
        assert obs_a.shape == (a.obs_size,)
        obs_c = b.reset(episode_rng(5, 1))
        assert a.scene != b.scene and not np.array_equal(obs_a, obs_c)
        # resetting back into the first scene reproduces it exactly
        np.testing.assert_array_equal(b.reset(episode_rng(5, 0)), obs_a)


@pytest.mark.parametrize("name", task_names())
def test_each_skill_reaches_its_subgoal_unperturbed(name):
    # seed 1: a start away from the bin walls (pick-place); no observation noise anywhere
    with make_task(name, unperturbed(name)) as task:
        task.reset(episode_rng(1, 0))
        for skill in task.plan():
            out = run_skill(task, skill)
            assert out.status in ("done", "goal"), (skill.name, out, task.failure)
            assert skill.achieved(task), skill.name
        assert task.goal_reached() and task.failure is None


def test_shelf_goal_needs_the_hand_withdrawn():
    with make_task("shelf", unperturbed("shelf")) as task:
        task.reset(episode_rng(1, 0))
        assert run_plan(task).success
        away = float(
            np.linalg.norm(task.controller.tcp_pose().position - task.target_pose().position)
        )
        assert away >= 0.15  # GOAL_RETRACTED
        # the hand back at the box: not the goal, though the box stands where it should
        tcp = task.controller.tcp_pose()
        toward = task.target_pose().position - tcp.position
        task.controller.set_goal(Pose(tcp.position + toward * (1 - 0.1 / away), tcp.quat))
        task.controller.step(20)
        assert not task.goal_reached()


@pytest.mark.parametrize("name", task_names())
def test_plan_suffixes_run_from_any_state(name):
    with make_task(name, unperturbed(name)) as task:
        task.reset(episode_rng(1, 0))
        first = run_skill(task, task.plan()[0])
        assert first.status == "done"
        snap = task.save()
        full = run_plan(task, 1)  # the rest of the plan from here: an RC nominal option
        assert full.success and [o.skill for o in full.outcomes] == list(task.skill_names[1:])
        task.restore(snap)
        last = run_plan(task, len(task.skill_names) - 1)  # skip straight to the last skill
        assert not last.success
        with pytest.raises(IndexError, match="out of range"):
            run_plan(task, len(task.skill_names))


def test_detector_fires_on_a_staged_collision_and_stops_the_robot():
    with make_task("shelf", NOISE_FREE) as task:
        task.reset(episode_rng(0, 0))
        ctl = task.controller
        down = ctl.tcp_pose().position - [0.0, 0.0, 0.40]  # well into the table
        ctl.set_goal(Pose(down, ctl.goal.quat))
        event = None
        for _ in range(100):
            event = task.control_step()
            if event is not None:
                break
        assert event is not None and event.type == "collision", event
        assert float(event.detail.split()[2]) > 30.0
        assert task.failure == event
        # stopped: the goal is now where the TCP was when it fired
        assert np.linalg.norm(ctl.goal.position - ctl.tcp_pose().position) < 0.01


def test_detector_reports_a_grasp_on_nothing_once():
    with make_task("pick-place") as task:
        task.reset(episode_rng(0, 0))
        task.controller.close_gripper()  # in free air
        events = [task.control_step() for _ in range(20)]
        fired = [e for e in events if e is not None]
        assert fired and fired[0].type == "missed"
        # re-armed from this state (as a recovery starts), the lasting condition stays quiet
        task.failure = None
        task.detector.rearm()
        assert all(task.control_step() is None for _ in range(10))


# None: the task's default, the monitor on for the shelf tasks (v3), off for pick-place
@pytest.mark.parametrize(
    "name, slip_alone, fires",
    [
        ("shelf", False, False),
        ("shelf", True, True),
        ("shelf", None, True),
        ("cluttered-shelf", None, True),
        ("cluttered-shelf", False, False),
        ("pick-place", None, False),
        ("pick-place", True, True),
    ],
)
def test_detector_reports_a_turn_in_the_hand_alone_only_when_asked(name, slip_alone, fires):
    cfg = dataclasses.replace(
        NOISE_FREE, detector=dataclasses.replace(NOISE_FREE.detector, slip_alone=slip_alone)
    )
    with make_task(name, cfg) as task:
        assert task.cfg.detector.slip_alone is fires  # resolved, as runs record it
        task.reset(episode_rng(0, 0))
        det = task.detector
        task.controller.close_gripper()  # in free air: "missed" once the fingers have closed
        # as if the target had been grasped 20 deg turned from how it sits in the hand now
        now = det.in_hand()
        turn = Pose([0.0, 0.0, 0.0], [np.sin(np.radians(10.0)), 0.0, 0.0, np.cos(np.radians(10.0))])
        det.held, det._grasp = True, Pose(now.position, (now @ turn).quat)
        first = next(e for e in (task.control_step() for _ in range(40)) if e is not None)
        if fires:
            assert first.type == "slip" and first.control_step == 1, first
            assert 19.0 < float(first.detail.split()[2]) < 21.0
        else:
            assert first.type == "missed", first


@pytest.mark.parametrize("name", task_names())
def test_clean_run_raises_no_failure(name):
    with make_task(name, unperturbed(name)) as task:
        task.reset(episode_rng(1, 0))
        result = run_plan(task)
        assert result.success and result.failure is None


@pytest.mark.parametrize("name", ["shelf", "pick-place"])
def test_task_state_travels_with_snapshots(name):
    with make_task(name) as task:  # with noise: its generator must be restored too
        task.reset(episode_rng(2, 0))
        run_skill(task, task.plan()[0])
        snap = task.save()
        ref = []
        for _ in range(45):  # crosses two noise resamplings
            task.control_step()
            ref.append((task.observation(), physics_state(task.world)))
        task.restore(snap)
        for obs, phys in ref:
            task.control_step()
            np.testing.assert_array_equal(task.observation(), obs)
            assert max_state_difference(phys, physics_state(task.world)) == 0.0


def test_noise_is_resampled_once_a_second():
    with make_task("shelf") as task:
        task.reset(episode_rng(0, 0))
        seen = []
        for _ in range(60):
            task.control_step()
            seen.append(task.observed_target_position() - task.target_pose().position)
        changed = [k + 1 for k in range(59) if not np.allclose(seen[k], seen[k + 1], atol=1e-9)]
        assert changed == [19, 39, 59]  # new samples after steps 20, 40 and 60
        assert np.all(np.array(seen)[:, 1] == 0.0)  # none across the jaws (y)
        assert np.all(np.array(seen)[:, [0, 2]] != 0.0)  # along the approach and vertical
        assert task.cfg.obs_noise_std == (0.01, 0.0, 0.02)


@pytest.mark.parametrize("name", task_names())
def test_privileged_state_is_the_observation_then_the_true_target_pose(name):
    with make_task(name) as task:
        task.reset(episode_rng(0, 0))
        for _ in range(30):
            task.control_step()
        state, obs = task.privileged_state(), task.observation()
        assert state.shape == (sum(n for _, n, _ in task.state_fields),)
        np.testing.assert_array_equal(state[: task.obs_size], obs)
        target, tcp = task.target_pose(), task.controller.tcp_pose()
        true_pos, rot, in_tcp = np.split(state[task.obs_size :], [3, 9])
        np.testing.assert_array_equal(true_pos, target.position)
        np.testing.assert_array_equal(rot, target.rotation[:, :2].T.ravel())
        np.testing.assert_allclose(tcp.position + tcp.rotation @ in_tcp, target.position)
        if name in ("shelf", "cluttered-shelf"):  # the noise the observation carries is not here
            assert not np.allclose(task.observed_target_position(), true_pos)


def test_task_defaults_and_config_override():
    with make_task("pick-place") as pp, make_task("shelf") as sh:
        assert pp.cfg.detector.force_threshold == 50.0
        assert sh.cfg.detector.force_threshold == 30.0
        # pick-place is fully observable (the paper's y = {}); the error is opt-in
        assert pp.cfg.obs_noise_std == (0.0, 0.0, 0.0) and pp.cfg.obs_yaw_noise_std == 0.0
        assert sh.cfg.obs_noise_std == (0.01, 0.0, 0.02) and sh.cfg.obs_yaw_noise_std == 0.0
        assert "yaw_noise" not in sh.get_state()  # shelf snapshots are as before
        # version 2's Place: a compliant push whose goal is set at once
        assert sh.params.push_stiffness == 300.0
        # the resolved config names every param in force
        assert sh.cfg.params == {"push_stiffness": 300.0}
    det = dataclasses.replace(TaskConfig().detector, force_threshold=12.0)
    with make_task("shelf", TaskConfig(detector=det)) as t:
        assert t.cfg.detector.force_threshold == 12.0
    with pytest.raises(ValueError, match="unknown task"):
        make_task("stacks")
    with pytest.raises(ConfigError, match="takes no params"):
        make_task("pick-place", TaskConfig(params={"base_height": [0.1, 0.1]}))
    with pytest.raises(ConfigError, match=r"unknown key.*push_stiffness"):
        make_task("shelf", TaskConfig(params={"base_height": [0.1, 0.1]}))
    for bad in (0.0, -5.0, float("nan")):
        with pytest.raises(ConfigError, match="push_stiffness"):
            make_task("shelf", TaskConfig(params={"push_stiffness": bad}))
    # 0.1.0's trial params: accepted at the value now built in, refused otherwise
    removed = r"push_goal was removed in rc_bullet 0\.2\.0"
    with pytest.raises(ConfigError, match=removed):
        make_task("shelf", TaskConfig(params={"push_goal": "path"}))
    old_shelf = {"observe_relative": True, "opening_tolerance": 0.003, "push_goal": "step"}
    with make_task("shelf", TaskConfig(params=old_shelf)) as t:
        assert t.cfg.params == {"push_stiffness": 300.0}
    with pytest.raises(ConfigError, match="observe_relative was removed"):
        make_task("cluttered-shelf", TaskConfig(params={"observe_relative": True}))
    with make_task("cluttered-shelf", TaskConfig(params={"observe_relative": False})) as t:
        assert not t.relative_observation
    with pytest.raises(ConfigError, match="base_hieght"):
        make_task("stack", TaskConfig(params={"base_hieght": [0.1, 0.1]}))


def test_primitives_move_in_the_end_effector_frame():
    start = Pose.from_matrix(np.array([[0, 0, 1], [0, -1, 0], [1, 0, 0]], float), np.zeros(3))
    plus_z = primitive_target(start, PRIMITIVE_NAMES.index("+z"), 0.02, np.pi / 2)
    np.testing.assert_allclose(plus_z.position, [0.02, 0.0, 0.0], atol=1e-12)  # TCP z = world x
    minus_y = primitive_target(start, PRIMITIVE_NAMES.index("-y"), 0.02, np.pi / 2)
    np.testing.assert_allclose(minus_y.position, [0.0, 0.02, 0.0], atol=1e-12)
    yaw = primitive_target(start, PRIMITIVE_NAMES.index("+yaw"), 0.02, np.pi / 2)
    np.testing.assert_allclose(yaw.rotation[:, 2], start.rotation[:, 2], atol=1e-12)  # about z
    np.testing.assert_allclose(yaw.rotation[:, 0], start.rotation[:, 1], atol=1e-12)
    with pytest.raises(IndexError):
        primitive_target(start, 12, 0.02, 1.0)


def test_pose_list_round_trip_is_exact():
    # snapshots store poses as JSON lists; restoring must give back the same bits
    rng = np.random.default_rng(0)
    for _ in range(500):
        q = rng.normal(size=4)
        p = Pose(rng.normal(size=3), q / np.linalg.norm(q))
        back = Pose.from_list(p.to_list())
        assert back == p and Pose.from_list(back.to_list()) == back


def test_hot_path_norm_equals_numpy_to_the_bit():
    # the detector, the skills and Pose use types.norm in place of np.linalg.norm: the same
    # bits, so thresholds and the quaternion round trips see exactly the same numbers
    rng = np.random.default_rng(1)
    for n in (2, 3, 4, 6):
        for _ in range(2000):
            v = rng.normal(size=2 * n) * 10 ** rng.uniform(-6, 3)
            for w in (v[:n], v[::2]):  # contiguous and strided
                assert norm(w) == np.linalg.norm(w)


def test_pose_rotation_is_computed_once_and_read_only():
    rng = np.random.default_rng(2)
    q = rng.normal(size=4)
    p = Pose(rng.normal(size=3), q / np.linalg.norm(q))
    r = p.rotation
    assert p.rotation is r and np.array_equal(r, quat_to_matrix(p.quat))
    with pytest.raises(ValueError):
        r[0, 0] = 2.0  # a shared cache: writing to it would corrupt the pose
    with pytest.raises(ValueError):
        p.quat[3] = 0.0  # the cache follows the quaternion, so it is read-only too
    assert (p @ p.inverse()).position == pytest.approx(np.zeros(3), abs=1e-12)


def test_only_pick_reads_the_shelf_estimate():
    # Move and Place plan from the shelf's pose and the hand pose, never from the noisy box
    with make_task("shelf") as task:
        task.reset(episode_rng(0, 0))
        run_skill(task, task.plan()[0])
        move, place = task.plan()[1:]
        before = (move.phases(task), place.phases(task))
        task._noise = task._noise + np.array([0.03, 0.0, -0.04])  # a very different estimate
        assert (move.phases(task), place.phases(task)) == before
        pick_before = task.plan()[0].phases(task)
        task._noise = task._noise + np.array([0.0, 0.0, 0.02])
        assert task.plan()[0].phases(task) != pick_before


def test_place_is_relative_to_the_hand_and_keeps_its_orientation():
    with make_task("shelf", NOISE_FREE) as task:
        task.reset(episode_rng(0, 0))
        ctl = task.controller
        place = task.plan()[2]
        a = [p.pose for p in place.phases(task) if hasattr(p, "pose")]
        turned = primitive_target(ctl.goal, PRIMITIVE_NAMES.index("+roll"), 0.02, 0.3)
        ctl.set_goal(Pose(turned.position + np.array([0.0, 0.0, 0.02]), turned.quat))
        b = [p.pose for p in place.phases(task) if hasattr(p, "pose")]
        for pa, pb in zip(a, b, strict=True):
            np.testing.assert_allclose(pb.position - pa.position, [0.0, 0.0, 0.02], atol=1e-12)
            assert pb.quat.tolist() == turned.quat.tolist()  # the hand's orientation kept


def test_pick_place_grasp_follows_the_hand_yaw():
    # the jaws close across the pair of sides nearest the hand's yaw: a quarter turn of the
    # hand before GoToGrasp makes it grasp across the other pair
    with make_task("pick-place") as task:
        task.reset(episode_rng(0, 0))
        ctl = task.controller

        def yaw(p: Pose) -> float:
            return float(np.arctan2(p.rotation[1, 0], p.rotation[0, 0]))

        first = task.grasp_pose(0.0)
        assert abs((yaw(first) - yaw(ctl.goal) + np.pi) % (2 * np.pi) - np.pi) <= np.pi / 4 + 1e-9
        ctl.set_goal(primitive_target(ctl.goal, PRIMITIVE_NAMES.index("+yaw"), 0.02, np.pi / 2))
        second = task.grasp_pose(0.0)
        turn = (yaw(second) - yaw(first)) % np.pi
        assert turn == pytest.approx(np.pi / 2, abs=1e-9)
        np.testing.assert_allclose(second.position, first.position)


def test_failures_name_the_bodies_touched():
    from rc_bullet.episodes import run_nominal

    with make_task("pick-place") as task:
        summary = run_nominal(task, 11, 0)
    assert summary["mean_steps"] is not None and summary["mean_steps"] > 0
    n_failed = sum(summary["failures"].values())
    assert n_failed > 0  # episode 10 of seed 0 puts a finger on the source bin wall
    assert summary["failure_contacts"].get("source_bin", 0) >= 1
    assert all(v <= n_failed for v in summary["failure_contacts"].values())


def test_task_keeps_worlds_per_scene_and_refuses_a_snapshot_of_a_dropped_one():
    with make_task("shelf", NOISE_FREE, max_worlds=2) as task:
        snaps = []
        for i in range(3):
            task.reset(episode_rng(i, 0))
            snaps.append((task.save(), task.observation()))
        assert task.builds == 3
        snap, obs = snaps[2]
        np.testing.assert_array_equal(task.restore(snap), obs)
        snap, obs = snaps[1]  # kept: a restore, no rebuild
        np.testing.assert_array_equal(task.restore(snap), obs)
        assert task.builds == 3
        with pytest.raises(SnapshotError, match="no longer kept"):
            task.restore(snaps[0][0])  # its world was closed to keep two


def test_compliant_push_is_soft_along_the_approach_during_the_push_only():
    # params.push_stiffness: Place pushes in at that stiffness along x, stiff across and up;
    # every other control step, and the controller afterwards, uses the robot's own
    with make_task("shelf", NOISE_FREE) as task:
        task.reset(episode_rng(0, 0))
        stiff = task.cfg.impedance.stiffness_position
        seen: list[tuple[str, tuple[float, ...]]] = []
        task.observers.append(
            lambda t: seen.append((t.current_skill, tuple(t.controller.position_stiffness)))
        )
        result = run_plan(task)
        assert result.success  # noise-free, the compliant plan still places the box
        place = [k for s, k in seen if s == "Place"]
        assert (300.0, stiff, stiff) in place and place[-1] == (stiff,) * 3
        assert all(k == (stiff,) * 3 for s, k in seen if s != "Place")
        assert task.controller.position_stiffness.tolist() == [stiff] * 3


def test_compliant_move_restores_the_stiffness_when_stopped():
    # a compliant move cut short (here by the skill budget) still restores the stiffness, and
    # the goal takes the measured TCP along the softened axis only
    cfg = dataclasses.replace(NOISE_FREE, skills=dataclasses.replace(NOISE_FREE.skills, budget=3))
    with make_task("shelf", cfg) as task:
        task.reset(episode_rng(0, 0))
        ctl = task.controller
        far = Pose(ctl.goal.position + np.array([0.10, 0.0, 0.0]), ctl.goal.quat)

        class Push:
            name = "Push"

            def phases(self, task):
                return [Move(far, 0.2, (200.0, 1500.0, 1500.0))]

            def achieved(self, task):
                return False

        out = run_skill(task, Push())
        assert out.status == "budget"
        assert ctl.position_stiffness.tolist() == [task.cfg.impedance.stiffness_position] * 3
        tcp = ctl.tcp_pose().position
        assert ctl.goal.position[0] == tcp[0]  # x: where the hand is
        assert ctl.goal.position[0] < far.position[0] - 0.05
        assert ctl.goal.position[1:].tolist() == far.position[1:].tolist()  # y, z: kept


@pytest.mark.parametrize("path", [True, False])
def test_a_step_move_sets_its_goal_at_once(path):
    # Move(path=False) is an absolute OSC goal: set on the first control step, then held;
    # the default moves the goal along the straight path at the move's speed
    with make_task("shelf", NOISE_FREE) as task:
        task.reset(episode_rng(0, 0))
        ctl = task.controller
        start = ctl.goal.position.copy()
        far = Pose(start + np.array([0.10, 0.0, 0.0]), ctl.goal.quat)
        goals: list[np.ndarray] = []
        task.observers.append(lambda t: goals.append(t.controller.goal.position.copy()))

        class Push:
            name = "Push"

            def phases(self, task):
                return [Move(far, 0.2, (300.0, 1500.0, 1500.0), path=path)]

            def achieved(self, task):
                return False

        run_skill(task, Push())
        first = goals[0] - start
        if path:
            assert 0.0 < first[0] <= 0.2 / task.control_hz + 1e-9  # one step along the path
        else:
            np.testing.assert_array_equal(goals[0], far.position)


def _world_frame(task):
    """The task's observation with the relative one switched off on this instance: the
    cluttered shelf's (version 3's) layout of the same state."""
    task.relative_observation, task.opening_band = False, 0.0
    try:
        return task.observation()
    finally:
        del task.relative_observation, task.opening_band


def test_shelf_observes_relative_to_the_plan_and_the_cluttered_shelf_does_not():
    with make_task("shelf") as task, make_task("cluttered-shelf") as cluttered:
        assert task.version == 4 and task.relative_observation and task.opening_band == 0.003
        names = [n for n, _, _ in task.obs_fields]
        assert names[:3] == ["tcp_from_place", "tcp_rotation", "opening_over_hold"]
        assert cluttered.version == 3 and not cluttered.relative_observation
        names = [n for n, _, _ in cluttered.obs_fields]
        assert names[:3] == ["tcp_position", "tcp_rotation", "gripper_opening"]


@pytest.mark.parametrize("shape", ["box", "can"])
def test_shelf_relative_observation_is_the_full_one_less_the_plan(shape):
    # the same layout; the TCP, opening and target less the nominal model's place TCP, held
    # half-width and place target for the object in the scene
    scene = {"target_shape": shape}
    with make_task("shelf", TaskConfig(scene=scene)) as task:
        obs = task.reset(episode_rng(0, 3))
        full = _world_frame(task)
        names = [n for n, _, _ in task.obs_fields]
        assert "target_position_observed" not in names and "target_from_place" in names
        offset = np.zeros(task.obs_size)
        offset[:3] = task.place_tcp()
        offset[10:13] = task.place_target()
        np.testing.assert_allclose(np.delete(obs, 9), np.delete(full - offset, 9), atol=1e-12)
        over = full[9] - task.target_size[1] / 2  # the opening less the held half-width
        assert obs[9] == pytest.approx(np.sign(over) * max(abs(over) - 0.003, 0.0), abs=1e-12)


def _field_start(task, name: str) -> int:
    """Where the observation field ``name`` starts in the observation vector."""
    names = [n for n, _, _ in task.obs_fields]
    return sum(n for _, n, _ in task.obs_fields[: names.index(name)])


@pytest.mark.parametrize("shape", ["box", "can", "bottle", "mustard"])
def test_shelf_opening_band_reads_held_as_zero_and_open_beyond(shape):
    # a 3 mm dead band: a held object of any model width reads exactly 0; the open hand on
    # the 4 cm box reads its 14 mm of slack less the band
    scene = {"target_shape": shape}
    cfg = dataclasses.replace(NOISE_FREE, scene=scene)
    with make_task("shelf", cfg) as task:
        at = _field_start(task, "opening_over_hold")
        open_hand = task.reset(episode_rng(0, 3))[at]
        slack = task.controller.gripper_opening() - task.target_size[1] / 2
        assert open_hand == pytest.approx(np.sign(slack) * max(abs(slack) - 0.003, 0.0))
        if shape == "box":
            assert open_hand > 0.007
        assert run_skill(task, task.plan()[0]).status != "failed"
        assert task.detector.held
        assert task.observation()[at] == 0.0


@pytest.mark.parametrize("shape", ["box", "mustard"])
def test_a_held_flat_sided_object_meets_each_pad_at_several_points(shape):
    # the mustard bottle's flat sides meet the pads as the box's faces do, in a patch that
    # resists turning about the jaw axis (a round can meets a pad at one or two points)
    scene = {"target_shape": shape}
    with make_task("shelf", dataclasses.replace(NOISE_FREE, scene=scene)) as task:
        task.reset(episode_rng(0, 3))
        assert run_skill(task, task.plan()[0]).status != "failed"
        target = task.detector.target
        links = [
            link for link, other, _, _ in task.world.contacts(task.world.robot) if other == target
        ]
        per_pad = {link: links.count(link) for link in set(links)}
        assert len(per_pad) == 2 and min(per_pad.values()) >= 3, per_pad
