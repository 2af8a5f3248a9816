"""The shelf tasks' scenes: their parameters (``TaskConfig.scene``) and their sampler.

Frames and units: metres, radians, kg/m^3, in the robot base frame (the table top at z = 0,
+x away from the robot). Positions are nominal values plus a uniform jitter of +-the given
amount.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar

import numpy as np

from rc_bullet.scene import (
    BottleObject,
    BoxObject,
    CylinderObject,
    SceneError,
    SceneObject,
    SceneSpec,
    Shelf,
    Table,
    check_scene_values,
    jitter,
    other_scene_keys,
    uniform,
    validate,
)
from rc_bullet.schema import ConfigError
from rc_bullet.vocab import ObjectShape

Range = tuple[float, float]


@dataclasses.dataclass(frozen=True)
class ShelfScene:
    """The shelf task's scene: a five-wall shelf open towards the robot (-x) on a pedestal,
    and the object to shelve on the table.

    ``shelf_height`` and ``shelf_elevation`` (m) are ranges drawn from; the shelf's
    ``shelf_xy`` (m) is jittered by ``shelf_jitter``. The object stands at ``box_xy``
    (jittered by ``box_jitter``); ``target_shape`` picks it: the box (``box_size`` m,
    ``box_density``), a can (``can_radius``, ``can_height``), a round bottle
    (``bottle_radius``, ``bottle_height``) or YCB's flat-sided mustard bottle
    (``mustard_size``: along the approach, across the jaws, height, m).
    """

    shelf_height: Range = (0.21, 0.30)
    shelf_width: float = 0.30
    shelf_depth: float = 0.20
    shelf_wall: float = 0.01
    # the authors' shelf stands on a 5-10 cm pedestal, so its floor has a front edge
    shelf_elevation: Range = (0.05, 0.10)
    shelf_xy: tuple[float, float] = (0.90, 0.20)
    shelf_jitter: tuple[float, float] = (0.03, 0.03)
    box_size: tuple[float, float, float] = (0.12, 0.04, 0.16)
    box_density: Range = (200.0, 300.0)
    box_xy: tuple[float, float] = (0.74, -0.15)
    box_jitter: tuple[float, float] = (0.03, 0.03)
    target_shape: ObjectShape = "box"
    can_radius: Range = (0.030, 0.035)
    can_height: Range = (0.11, 0.13)
    bottle_radius: Range = (0.030, 0.036)
    bottle_height: Range = (0.16, 0.19)
    mustard_size: tuple[float, float, float] = (0.095, 0.058, 0.19)

    RANGES: ClassVar[tuple[str, ...]] = (
        "shelf_height",
        "shelf_elevation",
        "box_density",
        "can_radius",
        "can_height",
        "bottle_radius",
        "bottle_height",
        "clutter_width",
        "clutter_height",
        "clutter_density",
        "clutter_y",
        "clutter_x",
    )
    REMOVED: ClassVar[dict[str, Any]]  # set below: the other tasks' 0.1.0 keys

    def __post_init__(self) -> None:
        check_scene_values(self, self.RANGES)
        d, w, _ = self.mustard_size
        if d < w:
            raise ConfigError(
                f"{type(self).__name__}.mustard_size: depth {d} m < width {w} m across the jaws"
            )


@dataclasses.dataclass(frozen=True)
class ClutteredShelfScene(ShelfScene):
    """The cluttered shelf's scene: the shelf's, and ``clutter_count`` clutter boxes
    (``clutter_thickness`` x ``clutter_width`` x ``clutter_height`` m, ``clutter_density``)
    standing on the shelf floor, anywhere across its width (centre ``clutter_y``, shelf
    frame: the authors' scenes do not avoid the box's path), ``clutter_x`` from its centre."""

    clutter_count: int = 2
    clutter_thickness: float = 0.04
    clutter_width: Range = (0.10, 0.12)
    clutter_height: Range = (0.12, 0.14)
    clutter_density: Range = (90.0, 110.0)  # the authors' 100 kg/m^3
    clutter_y: Range = (-0.13, 0.13)
    clutter_x: Range = (-0.02, 0.03)


ShelfScene.REMOVED = other_scene_keys(ShelfScene)
ClutteredShelfScene.REMOVED = other_scene_keys(ClutteredShelfScene)


def sample_shelf_scene(
    rng: np.random.Generator, cfg: ShelfScene, layout: str, name: str
) -> SceneSpec:
    """Draw a valid shelf scene (clutter when ``cfg`` is a :class:`ClutteredShelfScene`)."""
    shelf = Shelf(
        name="shelf",
        position=jitter(rng, cfg.shelf_xy, cfg.shelf_jitter),
        interior=(cfg.shelf_depth, cfg.shelf_width, uniform(rng, cfg.shelf_height)),
        wall=cfg.shelf_wall,
        elevation=round(uniform(rng, cfg.shelf_elevation), 5),
    )
    bx, by = jitter(rng, cfg.box_xy, cfg.box_jitter)
    target: SceneObject
    if cfg.target_shape == "box":
        size = cfg.box_size
        target = BoxObject("box", size, (bx, by, size[2] / 2), 0.0, uniform(rng, cfg.box_density))
    elif cfg.target_shape == "can":
        r, h = uniform(rng, cfg.can_radius), uniform(rng, cfg.can_height)
        target = CylinderObject("can", r, h, (bx, by, h / 2), 0.0, uniform(rng, (250.0, 350.0)))
    elif cfg.target_shape == "mustard":
        d, w, h = cfg.mustard_size
        r = w / 2
        target = BottleObject("mustard", r, h, round(0.4 * r, 5), (bx, by, h / 2), flat=d - w)
    else:
        r, h = uniform(rng, cfg.bottle_radius), uniform(rng, cfg.bottle_height)
        target = BottleObject("bottle", r, h, round(0.4 * r, 5), (bx, by, h / 2))
    objects: list[SceneObject] = [target]
    if isinstance(cfg, ClutteredShelfScene):
        objects += _clutter(rng, cfg, shelf)
    spec = SceneSpec(name=name, layout=layout, table=Table(), fixtures=(shelf,),
                     objects=tuple(objects))  # fmt: skip
    validate(spec)
    return spec


def _clutter(rng: np.random.Generator, cfg: ClutteredShelfScene, shelf: Shelf) -> list[BoxObject]:
    floor_z = shelf.elevation + shelf.wall
    c, s = math.cos(shelf.yaw), math.sin(shelf.yaw)
    gap = cfg.clutter_thickness + 0.01
    for _ in range(1000):  # uniform across the width, the boxes clear of each other
        across = [uniform(rng, cfg.clutter_y) for _ in range(cfg.clutter_count)]
        if all(abs(a - b) >= gap for i, a in enumerate(across) for b in across[:i]):
            break
    else:
        raise SceneError(f"no room for {cfg.clutter_count} clutter boxes in {cfg.clutter_y}")
    boxes = []
    for k, ly in enumerate(across):
        w, h = uniform(rng, cfg.clutter_width), uniform(rng, cfg.clutter_height)
        lx = uniform(rng, cfg.clutter_x)
        x = shelf.position[0] + c * lx - s * ly
        y = shelf.position[1] + s * lx + c * ly
        boxes.append(
            BoxObject(
                f"clutter{k}",
                (w, cfg.clutter_thickness, h),
                (round(x, 5), round(y, 5), round(floor_z + h / 2, 5)),
                shelf.yaw,
                uniform(rng, cfg.clutter_density),
                role="clutter",
                rgba=(0.25, 0.55, 0.30, 1.0),
            )
        )
    return boxes


__all__ = ["ClutteredShelfScene", "ShelfScene", "sample_shelf_scene"]
