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


def test_default_failures_are_discovered_once_and_cached(tmp_path, monkeypatch):
    monkeypatch.setenv("RC_BULLET_CACHE", str(tmp_path))
    monkeypatch.setattr(discovery, "DEFAULT_FAILURES", 2)
    env = gym.make("rc_bullet/ShelfRecovery-v4")
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    path = discovery.default_failures("shelf")
    stamp = (path / "manifest.json").stat().st_mtime_ns
    env.close()
    env = gym.make("rc_bullet/ShelfRecovery-v4")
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
