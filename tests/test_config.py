import math

import pytest

from rc_bullet.config import ImpedanceConfig, LazyConfig, SimConfig, TaskConfig
from rc_bullet.schema import ConfigError, from_dict, load_yaml, to_dict, with_overrides
from rc_bullet.tasks.shelf_scene import ClutteredShelfScene


def test_unknown_key_is_an_error_naming_it():
    with pytest.raises(ConfigError, match="stiffnes_position"):
        from_dict(ImpedanceConfig, {"stiffnes_position": 10.0})


@pytest.mark.parametrize(
    "data, match",
    [
        ({"stiffness_position": "high"}, "expected a number"),
        ({"stiffness_position": math.nan}, "finite"),
        ({"stiffness_position": -1.0}, "positive"),
        ({"max_torque": 0.0}, "positive"),
    ],
)
def test_bad_values_are_errors(data, match):
    with pytest.raises(ConfigError, match=match):
        from_dict(ImpedanceConfig, data)


def test_control_step_must_be_whole_physics_steps():
    assert SimConfig().substeps == 12
    with pytest.raises(ConfigError, match="integer"):
        SimConfig(time_step=1 / 240, control_hz=7.0)
    with pytest.raises(ConfigError, match="1/240"):
        SimConfig(time_step=1 / 100)


def test_yaml_round_trip_with_overrides(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text("shelf_height: [0.22, 0.25]\ntarget_shape: can\n")
    cfg = load_yaml(ClutteredShelfScene, path, {"clutter_count": 1})
    assert cfg.shelf_height == (0.22, 0.25) and cfg.target_shape == "can"
    assert cfg.clutter_count == 1
    assert from_dict(ClutteredShelfScene, to_dict(cfg)) == cfg


def test_yaml_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("target_shape: sphere\n")
    with pytest.raises(ConfigError, match="sphere"):
        load_yaml(ClutteredShelfScene, bad)
    with pytest.raises(ConfigError, match="not found"):
        load_yaml(ClutteredShelfScene, tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match=r"low 0\.3 > high 0\.2"):
        ClutteredShelfScene(shelf_height=(0.3, 0.2))


def test_overrides_lay_nested_keys_over_a_config():
    base = TaskConfig(obs_noise_std=(0.01, 0.0, 0.02))
    cfg = with_overrides(base, {"sim": {"object_friction": 0.5}})
    assert cfg.sim.object_friction == 0.5
    assert cfg.obs_noise_std == (0.01, 0.0, 0.02)  # the rest is the base's
    assert cfg.sim.finger_friction == base.sim.finger_friction
    assert with_overrides(base, {}) == base
    # a key added later is left out of the plain form at its default: digests of the data
    # written before it existed do not change
    assert "null_frequency" not in to_dict(base)["impedance"]
    assert to_dict(cfg)["sim"]["object_friction"] == 0.5
    for c in (base, cfg):
        assert from_dict(TaskConfig, to_dict(c)) == c
    with pytest.raises(ConfigError, match=r"object_frction"):
        with_overrides(base, {"sim": {"object_frction": 0.5}}, where="my.yaml")
    with pytest.raises(ConfigError, match=r"finger_spinning_friction must be >= 0"):
        with_overrides(base, {"sim": {"finger_spinning_friction": -0.1}})


@pytest.mark.parametrize(
    "cls, key, builtin, other",
    [
        (SimConfig, "object_spinning_friction", 0.0, 0.03),
        (ImpedanceConfig, "model_every", 1, 12),
        (ImpedanceConfig, "torque_every", 1, 2),
        (LazyConfig, "threshold_z", 1.0, 0.0),
    ],
)
def test_a_removed_key_loads_at_its_built_in_value_and_is_refused_otherwise(
    cls, key, builtin, other
):
    # old run directories and datasets wrote these keys at the value now built in
    assert from_dict(cls, {key: builtin}) == cls()
    with pytest.raises(ConfigError, match=rf"{key} was removed in rc_bullet 0\.2\.0"):
        from_dict(cls, {key: other})


@pytest.mark.parametrize(
    "data, key",
    [
        ({"ppo": {"gamma": -3}}, "PPOConfig.gamma"),
        ({"ppo": {"clip_range": -1}}, "PPOConfig.clip_range"),
        ({"ppo": {"max_grad_norm": -1}}, "PPOConfig.max_grad_norm"),
        ({"ppo": {"gae_lambda": 5}}, "PPOConfig.gae_lambda"),
        ({"ppo": {"n_envs": 10**6}}, "PPOConfig.n_envs"),
        ({"ppo": {"net_arch": [10**9]}}, "PPOConfig.net_arch"),
        ({"seed": 2**40}, "TrainConfig.seed"),
        ({"env": {"step": 5.0}}, "EnvConfig.step"),
    ],
)
def test_training_values_out_of_range_are_refused_naming_the_key(data, key):
    from rc_bullet.config import TrainConfig

    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        from_dict(TrainConfig, data)


def test_a_yaml_float_without_a_dot_is_a_number(tmp_path):
    from rc_bullet.config import TrainConfig

    path = tmp_path / "train.yaml"
    path.write_text("ppo:\n  learning_rate: 1e-3\n")  # YAML 1.1 reads this as a string
    assert load_yaml(TrainConfig, path).ppo.learning_rate == 0.001
    path.write_text("ppo:\n  learning_rate: fast\n")
    with pytest.raises(ConfigError, match="expected a number, got 'fast'"):
        load_yaml(TrainConfig, path)
