"""Batches of random scenes on disk: URDFs, a JSON manifest of their specs, preview PNGs.

Scene ``i`` of a batch is drawn from its own generator, spawned from the batch seed, so it does
not depend on how many scenes the batch holds; the same seed gives byte-identical files.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from rc_bullet.config import SimConfig, TaskConfig
from rc_bullet.files import assembled_dir
from rc_bullet.scene import SceneError, SceneSpec
from rc_bullet.sim import World
from rc_bullet.types import Camera
from rc_bullet.urdfgen import write_urdfs

MANIFEST_FORMAT = 1


def png_bytes(rgb: np.ndarray) -> bytes:
    """Encode an RGB uint8 image as PNG (no timestamps: same pixels, same bytes)."""
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb)).save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def render_scene(spec: SceneSpec, sim: SimConfig | None = None) -> np.ndarray:
    """Build ``spec`` with the robot at home and render it headless (RGB, uint8)."""
    with World(spec, sim) as world:
        return world.render(Camera())


def generate_scenes(
    n: int,
    seed: int,
    out: str | Path,
    task: str = "shelf",
    scene: dict[str, Any] | None = None,
    previews: bool = True,
) -> dict[str, Any]:
    """Write ``n`` scenes of ``task`` (its scene parameters with ``scene`` laid over them)
    into the new directory ``out``; returns the manifest.

    Layout of ``out``: ``manifest.json``, and per scene ``scene_XXX/`` (one URDF per body, mesh
    files) and ``scene_XXX.png``. The directory appears whole or not at all: it is assembled
    in a temporary sibling and renamed. An existing ``out`` is never touched.
    """
    if n < 1:
        raise SceneError(f"--n must be >= 1, got {n}")
    from rc_bullet.tasks import make_task

    sampler = make_task(task, TaskConfig(scene=scene or {}))  # checks the task and the keys
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out} already exists; choose a new output directory")
    with assembled_dir(out) as tmp:
        scenes = []
        for i, child in enumerate(np.random.SeedSequence(seed).spawn(n)):
            name = f"scene_{i:03d}"
            spec = sampler.sample_scene(np.random.default_rng(child), name)
            write_urdfs(spec, tmp / name)
            entry: dict[str, Any] = {"name": name, "dir": name, "spec": spec.to_dict()}
            if previews:
                (tmp / f"{name}.png").write_bytes(png_bytes(render_scene(spec)))
                entry["preview"] = f"{name}.png"
            scenes.append(entry)
        manifest = {
            "format_version": MANIFEST_FORMAT,
            "seed": seed,
            "layout": sampler.layout,
            "task": task,
            "count": n,
            "scenes": scenes,
        }
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return manifest


def load_manifest(path: str | Path) -> list[SceneSpec]:
    """The scene specs of a directory written by :func:`generate_scenes` (validated)."""
    path = Path(path)
    file = path / "manifest.json" if path.is_dir() else path
    try:
        data = json.loads(file.read_text())
    except FileNotFoundError:
        raise SceneError(f"{file}: missing") from None
    except json.JSONDecodeError as e:
        raise SceneError(f"{file}: not valid JSON ({e})") from None
    if data.get("format_version") != MANIFEST_FORMAT:
        raise SceneError(f"{file}: unsupported manifest format {data.get('format_version')!r}")
    return [SceneSpec.from_dict(s["spec"]) for s in data["scenes"]]
