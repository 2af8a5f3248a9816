import numpy as np
import pytest

from rc_bullet.scene import SceneSpec, sample_scene


@pytest.fixture(scope="session")
def shelf_scene() -> SceneSpec:
    return sample_scene(np.random.default_rng(0), "shelf")


@pytest.fixture(scope="session")
def cluttered_scene() -> SceneSpec:
    return sample_scene(np.random.default_rng(1), "cluttered-shelf")
