"""Scene specs: sampling, validation, JSON round trip, URDF files, the generator tool."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rc_bullet.control import ArmController
from rc_bullet.scene import BoxObject, SceneError, SceneSpec, Shelf, validate
from rc_bullet.scenegen import generate_scenes, load_manifest
from rc_bullet.schema import ConfigError
from rc_bullet.sim import World
from rc_bullet.tasks import sample_scene
from rc_bullet.urdfgen import write_urdfs

ROOT = Path(__file__).resolve().parents[1]
CASES = [(task, "box") for task in ("shelf", "cluttered-shelf", "pick-place")] + [
    ("shelf", s) for s in ("can", "bottle", "mustard")
]


@pytest.mark.parametrize("layout, shape", CASES)
def test_sampled_scenes_round_trip_and_build(layout, shape):
    keys = {"target_shape": shape} if layout != "pick-place" else {}
    spec = sample_scene(np.random.default_rng(3), layout, keys)
    assert SceneSpec.from_json(spec.to_json()) == spec
    with World(spec) as world:
        assert world.body_names == ["assista", *spec.body_names()]
        ArmController(world).step(20)  # 1 s holding home: objects stay where they were put
        for obj in spec.objects:
            moved = world.base_pose(obj.name).position - np.asarray(obj.position)
            assert np.linalg.norm(moved) < 5e-3, f"{obj.name} moved {moved}"


def test_sampling_is_deterministic_and_randomized():
    a = [sample_scene(np.random.default_rng(5), "cluttered-shelf") for _ in range(2)]
    assert a[0] == a[1]
    heights = {
        sample_scene(np.random.default_rng(s), "shelf").fixture("shelf").interior[2]
        for s in range(20)
    }
    assert len(heights) == 20 and min(heights) >= 0.21 and max(heights) <= 0.30


def test_shelf_geometry_is_five_walls_open_towards_the_robot(shelf_scene):
    shelf = shelf_scene.fixture("shelf")
    assert 0.05 <= shelf.elevation <= 0.10  # five walls on a pedestal (the authors' 5-10 cm)
    assert len(shelf.pieces()) == 6
    d, w, _ = shelf.interior
    assert (d, w) == (0.20, 0.30) and shelf.wall == 0.01
    centers = np.array([p.center for p in shelf.pieces()])
    assert centers[:, 0].min() > -d / 2 - 1e-9  # nothing in front of the opening (-x)


def test_same_scene_same_urdf_bytes(tmp_path):
    spec = sample_scene(np.random.default_rng(2), "shelf", {"target_shape": "bottle"})
    a = write_urdfs(spec, tmp_path / "a")
    b = write_urdfs(spec, tmp_path / "b")
    assert a.keys() == b.keys()
    for path in sorted((tmp_path / "a").iterdir()):
        assert path.read_bytes() == (tmp_path / "b" / path.name).read_bytes()


def test_the_mustard_bottle_is_ycbs_flattened_body_and_the_round_bottle_unchanged():
    spec = sample_scene(np.random.default_rng(2), "shelf", {"target_shape": "mustard"})
    (mustard,) = spec.objects
    assert mustard.name == "mustard" and mustard.size == pytest.approx((0.095, 0.058, 0.19))
    body = mustard.hulls()[0]
    lo, hi = body.bounds
    assert lo == pytest.approx((-0.0475, -0.029, -0.095)) and hi[:2] == pytest.approx(
        (0.0475, 0.029)
    )
    # the sides across the jaws are flat over the 3.7 cm between the end caps
    side = body.vertices[np.isclose(body.vertices[:, 1], 0.029)]
    assert np.ptp(side[:, 0]) == pytest.approx(0.037)
    # a round bottle's scene is the one of before: no new key in its JSON, the same draws
    round_ = sample_scene(np.random.default_rng(2), "shelf", {"target_shape": "bottle"})
    assert round_.objects[0].flat == 0.0 and '"flat"' not in round_.to_json()
    with pytest.raises(SceneError, match="flat must be >= 0"):
        validate(_with_object(spec, flat=-0.01))
    with pytest.raises(ConfigError, match=r"mustard_size: depth 0\.05 m < width 0\.058 m"):
        sample_scene(
            np.random.default_rng(2),
            "shelf",
            {"target_shape": "mustard", "mustard_size": [0.05, 0.058, 0.19]},
        )


def _with_object(spec, **changes):
    objs = (dataclasses.replace(spec.objects[0], **changes), *spec.objects[1:])
    return dataclasses.replace(spec, objects=objs)


def test_impossible_geometry_is_a_clear_error(shelf_scene, cluttered_scene):
    with pytest.raises(SceneError, match="positive"):
        validate(_with_object(shelf_scene, size=(0.12, -0.04, 0.16)))
    with pytest.raises(SceneError, match="does not fit through the opening"):
        validate(_with_object(shelf_scene, size=(0.12, 0.04, 0.40), position=(0.5, -0.15, 0.2)))
    c0, c1 = cluttered_scene.objects[1:3]
    overlapping = dataclasses.replace(c1, position=c0.position)
    with pytest.raises(SceneError, match="clutter0 and clutter1 overlap"):
        validate(
            dataclasses.replace(
                cluttered_scene, objects=(*cluttered_scene.objects[:2], overlapping)
            )
        )
    shelf = cluttered_scene.fixture("shelf")
    into_wall = dataclasses.replace(c0, position=(shelf.position[0] + 0.1, *c0.position[1:]))
    with pytest.raises(SceneError, match="overlap"):
        validate(
            dataclasses.replace(cluttered_scene, objects=(cluttered_scene.objects[0], into_wall))
        )
    with pytest.raises(SceneError, match="below the table"):
        validate(_with_object(shelf_scene, position=(0.5, -0.15, 0.0)))


def test_malformed_specs_are_rejected_with_the_field_named(shelf_scene):
    d = shelf_scene.to_dict()
    d["objects"][0]["colour"] = "red"
    with pytest.raises(SceneError, match="colour"):
        SceneSpec.from_dict(d)
    d = shelf_scene.to_dict()
    d["fixtures"][0]["type"] = "cupboard"
    with pytest.raises(SceneError, match="fixtures\\[0\\]"):
        SceneSpec.from_dict(d)
    d = shelf_scene.to_dict()
    d["format_version"] = 99
    with pytest.raises(SceneError, match="format_version"):
        SceneSpec.from_dict(d)
    with pytest.raises(SceneError, match="not valid JSON"):
        SceneSpec.from_json("{")


def test_unknown_task_and_scene_keys_are_errors():
    with pytest.raises(ValueError, match="unknown task 'kitchen'"):
        sample_scene(np.random.default_rng(0), "kitchen")
    unknown = r"TaskConfig\.scene \(pick-place\): unknown key\(s\) \['bred_size'\]"
    with pytest.raises(ConfigError, match=unknown):
        sample_scene(np.random.default_rng(0), "pick-place", {"bred_size": [0.1, 0.1, 0.1]})
    # 0.1.0 wrote every task's scene keys: another task's key loads at its 0.1.0 default
    sample_scene(np.random.default_rng(0), "pick-place", {"shelf_width": 0.30})
    with pytest.raises(ConfigError, match=r"shelf_width was removed in rc_bullet 0\.2\.0"):
        sample_scene(np.random.default_rng(0), "pick-place", {"shelf_width": 0.40})


def test_box_of_the_paper_is_the_default(shelf_scene):
    box = shelf_scene.object("box")
    assert isinstance(box, BoxObject) and sorted(box.size) == [0.04, 0.12, 0.16]
    assert 200 <= box.density <= 300
    assert isinstance(shelf_scene.fixture("shelf"), Shelf)


def test_gen_shelves_tool_is_byte_identical_per_seed(tmp_path):
    for out in ("a", "b"):
        r = subprocess.run(
            [
                sys.executable,
                str(ROOT / "tools" / "gen_shelves.py"),
                "--n",
                "2",
                "--seed",
                "11",
                "--out",
                str(tmp_path / out),
                "--json",
            ],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["scenes"] == ["scene_000", "scene_001"]
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*"))
    assert Path("scene_000.png") in files and Path("manifest.json") in files
    for f in files:
        if (tmp_path / "a" / f).is_file():
            assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    specs = load_manifest(tmp_path / "a")
    assert [s.name for s in specs] == ["scene_000", "scene_001"] and specs[0] != specs[1]


def test_generation_never_overwrites_and_leaves_nothing_half_written(tmp_path):
    out = tmp_path / "scenes"
    generate_scenes(1, 0, out, previews=False)
    before = (out / "manifest.json").read_bytes()
    with pytest.raises(FileExistsError):
        generate_scenes(1, 1, out, previews=False)
    assert (out / "manifest.json").read_bytes() == before
    with pytest.raises(SceneError):
        generate_scenes(0, 0, tmp_path / "bad")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["scenes"]
