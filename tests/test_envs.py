import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from rc_bullet import discovery
from rc_bullet.envs import ENV_IDS, RecoveryEnv
from rc_bullet.sim import physics_state
from rc_bullet.snapshot import max_state_difference

SAFE = [0, 1, 2, 3]  # +x, -x, +y, -y: small moves


@pytest.mark.parametrize("task", list(ENV_IDS))
def test_check_env_every_id(task, datasets):
    env = gym.make(ENV_IDS[task], failures=datasets[task])
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=False)
    k = len(env.unwrapped.task.skill_names)
    assert env.action_space == gym.spaces.Discrete(12 + k)
    env.close()


def test_mode_action_spaces(datasets):
    prim = RecoveryEnv("shelf", datasets["shelf"], mode="primitives")
    rlr = RecoveryEnv("shelf", datasets["shelf"], mode="rlr")
    assert prim.action_space.n == 12 and rlr.action_space.n == 14
    assert rlr.mdp.max_primitives == 100 and prim.mdp.max_primitives == 10
    prim.close()
    rlr.close()


def test_rc_release_has_the_gripper_then_the_options(datasets):
    env = RecoveryEnv("shelf", datasets["shelf"], mode="rc-release")
    names = env.mdp.action_names
    assert env.action_space.n == 17 and env.mdp.max_primitives == 10
    assert names[12:] == ("open", "close", "option:Pick", "option:Move", "option:Place")
    env.reset(seed=0)
    closed = env.task.controller.gripper_opening()
    _, _, _, _, info = env.step(12)  # open: a primitive of the budget, the hand lets go
    assert info["kind"] == "gripper" and env.task.controller.gripper_opening() > closed + 0.005
    _, _, terminated, _, info = env.step(14)  # option:Pick, terminal as in RC
    assert terminated and info["option"] == 0
    env.close()


@pytest.mark.parametrize("task", list(ENV_IDS))
def test_same_seed_same_trajectory(task, datasets):
    a, b = (RecoveryEnv(task, datasets[task]) for _ in range(2))
    rng = np.random.default_rng(3)
    actions = [int(x) for x in rng.integers(0, a.action_space.n, 12)]
    for env_seed in (0, 5):
        oa, _ = a.reset(seed=env_seed)
        ob, _ = b.reset(seed=env_seed)
        assert np.array_equal(oa, ob)
        for act in actions:
            ra, rb = a.step(act), b.step(act)
            assert np.array_equal(ra[0], rb[0]) and ra[1:4] == rb[1:4]
            if ra[2] or ra[3]:
                break
    a.close()
    b.close()


def test_reset_restores_the_recorded_failure_exactly(datasets):
    env = RecoveryEnv("shelf", datasets["shelf"], split="all")
    for k in range(len(env.records)):
        env.reset(seed=0, options={"record": k})
        with np.load(env.records[k].path / "state.npz") as z:
            saved = {n: z[n] for n in z.files}
        assert max_state_difference(saved, physics_state(env.task.world)) == 0.0
        assert env.task.failure is None and env.task.actions == 0
    env.close()


@pytest.mark.parametrize(
    "bad", [15, -1, 2.5, float("nan"), np.array([1, 2]), "3", None, np.float64(np.inf)]
)
def test_bad_action_raises(datasets, bad):
    env = RecoveryEnv("shelf", datasets["shelf"])
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(bad)
    env.close()


def test_primitive_moves_in_end_effector_frame(datasets):
    env = RecoveryEnv("shelf", datasets["shelf"])
    env.reset(seed=0)
    ctl = env.task.controller
    before = ctl.goal
    _, _, term, _, info = env.step(4)  # +z of the TCP frame
    assert info["sim_steps"] == 10 or term
    moved = ctl.goal.position - before.position
    assert np.allclose(moved, before.rotation[:, 2] * 0.02, atol=1e-9)
    env.close()


def test_truncation_after_ten_primitives(datasets):
    env = RecoveryEnv("shelf", datasets["shelf"])
    env.reset(seed=1)
    for i in range(10):
        _, r, term, trunc, info = env.step(SAFE[i % 2])
        if term:
            assert "is_success" in info
            break
        assert trunc == (i == 9)
    if not term:
        assert trunc and info["is_success"] is False and r == 0.0
    env.close()


def test_option_is_terminal(datasets):
    env = RecoveryEnv("shelf", datasets["shelf"])
    env.reset(seed=2)
    _, r, term, trunc, info = env.step(12 + 2)  # the Place suffix
    assert term and not trunc and info["kind"] == "option" and info["sim_steps"] > 0
    assert r == float(info["is_success"])
    env.close()


class _SureOracle:
    def __init__(self):
        self.records = []

    def lazy_success(self, option, obs, rng):
        return option == 0

    def record(self, option, obs, success, steps):
        self.records.append((option, success, steps))


def test_lazy_oracle_skips_the_rollout(datasets):
    oracle = _SureOracle()
    env = RecoveryEnv("shelf", datasets["shelf"], oracle=oracle)
    env.reset(seed=0)
    steps = env.task.steps
    _, r, term, _, info = env.step(12)
    assert (r, term, info["kind"], info["sim_steps"]) == (1.0, True, "lazy", 0)
    assert env.task.steps == steps and oracle.records == []
    env.reset(seed=0)
    _, r, _, _, info = env.step(13)  # not confident: simulated and recorded
    assert info["kind"] == "option" and oracle.records[0][0] == 1
    env.close()


def test_default_failures_are_discovered_once_and_cached(tmp_path, monkeypatch, capsys):
    assert discovery.DEFAULT_FAILURES == 30  # a test split of 6: enough to mean something
    monkeypatch.setenv("RC_BULLET_CACHE", str(tmp_path))
    monkeypatch.setattr(discovery, "DEFAULT_FAILURES", 2)
    env = gym.make("rc_bullet/ShelfRecovery-v4")
    said = capsys.readouterr().err
    assert said.count("discovering shelf's default failure set (2 failures, seed 0)") == 1
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    path = discovery.default_failures("shelf")
    stamp = (path / "manifest.json").stat().st_mtime_ns
    env.close()
    env = gym.make("rc_bullet/ShelfRecovery-v4")
    assert "discovering" not in capsys.readouterr().err  # cached: no word
    assert (path / "manifest.json").stat().st_mtime_ns == stamp
    assert len(env.unwrapped.dataset) == 2
    env.close()


def test_wrong_dataset_task_is_refused(datasets):
    with pytest.raises(ValueError, match="not 'pick-place'"):
        RecoveryEnv("pick-place", datasets["shelf"])


def test_env_ids_carry_the_task_version():
    from rc_bullet.tasks import TASK_CLASSES

    for task, env_id in ENV_IDS.items():
        assert env_id.endswith(f"-v{TASK_CLASSES[task].version}")


def _drive(env, actions: list[int]) -> list[np.ndarray]:
    """The observations of ``actions`` (stopping at the episode's end)."""
    out = []
    for a in actions:
        obs, _, terminated, truncated, _ = env.step(a)
        out.append(obs)
        if terminated or truncated:
            break
    return out


def _unpickle_and_drive(blob: bytes, actions: list[int]) -> list[np.ndarray]:
    import pickle

    env = pickle.loads(blob)
    try:
        return _drive(env, actions)
    finally:
        env.close()


@pytest.mark.parametrize("task", list(ENV_IDS))
def test_a_copied_env_is_independent_and_in_the_same_state(task, datasets):
    import copy

    env = gym.make(ENV_IDS[task], failures=datasets[task])
    ref = gym.make(ENV_IDS[task], failures=datasets[task])
    first, then = [0, 2, 1], [3, 0, 3, 1, 12]  # small moves, then an option
    for e in (env, ref):
        e.reset(seed=3)
        _drive(e, first)
    twin = copy.deepcopy(env)
    assert twin.unwrapped.task.world.client is not env.unwrapped.task.world.client
    mine, yours, theirs = _drive(env, then), _drive(twin, then), _drive(ref, then)
    assert len(mine) == len(yours) == len(theirs) >= 2
    for a, b, c in zip(mine, yours, theirs, strict=True):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)
    twin.close()  # closing one leaves the other working
    obs, _ = env.reset(seed=4)
    assert env.step(0)[0].shape == obs.shape
    env.close()
    ref.close()


@pytest.mark.parametrize("task", list(ENV_IDS))
def test_an_env_pickled_into_another_process_continues_the_same(task, datasets):
    import multiprocessing
    import pickle

    env = RecoveryEnv(task, datasets[task])
    env.reset(seed=2)
    _drive(env, [0, 2])
    blob = pickle.dumps(env)
    then = [1, 3, 0, 12]
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        theirs = pool.apply(_unpickle_and_drive, (blob, then))
    mine = _drive(env, then)
    assert len(mine) == len(theirs) >= 2
    for a, b in zip(mine, theirs, strict=True):
        np.testing.assert_array_equal(a, b)
    env.close()


def test_rgb_array_list_holds_the_frames_of_a_whole_option(datasets):
    env = RecoveryEnv("shelf", datasets["shelf"], render_mode="rgb_array_list")
    _, info = env.reset(seed=0)
    assert info["obs_fields"][0] == "tcp_from_place" and len(info["obs_fields"]) == 7
    (first,) = env.render()  # the failure the recovery starts from
    assert first.ndim == 3 and first.dtype == np.uint8
    _, _, terminated, _, info = env.step(12)  # option Pick: the whole plan, run to its end
    frames = env.render()
    assert terminated and info["sim_steps"] > 20
    assert abs(len(frames) - info["sim_steps"] / 2) <= 1  # every FRAME_EVERY = 2 control steps
    assert env.render() == []  # what was returned is gone
    assert env.metadata["render_fps"] == 10
    with pytest.raises(ValueError, match="render_mode 'human'"):
        RecoveryEnv("shelf", datasets["shelf"], render_mode="human")
    env.close()
