import numpy as np
import pytest

from rc_bullet.scene import SceneSpec
from rc_bullet.tasks import sample_scene


@pytest.fixture(scope="session")
def shelf_scene() -> SceneSpec:
    return sample_scene(np.random.default_rng(0), "shelf")


@pytest.fixture(scope="session")
def cluttered_scene() -> SceneSpec:
    return sample_scene(np.random.default_rng(1), "cluttered-shelf")


@pytest.fixture(scope="session")
def datasets(tmp_path_factory) -> dict:
    """A tiny failure dataset per task."""
    from rc_bullet.discovery import discover
    from rc_bullet.registration import task_names

    root = tmp_path_factory.mktemp("failures")
    sizes = {"shelf": 6}  # every other registered task: 3
    out = {}
    for task in task_names():
        n = sizes.get(task, 3)
        discover(task, n, 0, root / task, max_runs=200)
        out[task] = root / task
    return out
