"""Procedural scenes as plain data: sampling, validation and JSON round-trip.

A :class:`SceneSpec` is the complete, simulator-independent description of one scene: the
table, the fixtures (shelves, bins) and the movable objects (boxes, cans, bottles). It is what a
failure record stores so the exact scene can be rebuilt in another process before a physics
snapshot is restored into it.

Frames and units: metres, radians, kg/m^3, all in the robot base frame (z up, the table top at
z = 0, +x away from the robot). A shelf's frame sits at the centre of its interior floor (top
surface), x into the shelf; its open side faces -x. A bin's frame sits at the centre of its
inner floor. Object positions are the centre of the object's bounding box.

Geometry first: every fixture is a list of boxes, every object a primitive or a set of convex
pieces (trimesh hulls), so collision shapes stay simple and deterministic in PyBullet;
:mod:`rc_bullet.urdfgen` writes a spec's bodies as URDF.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
import trimesh

from rc_bullet.schema import LATER, ConfigError, from_dict, to_dict
from rc_bullet.types import Pose
from rc_bullet.vocab import ObjectRole

FORMAT_VERSION = 1
# the kind of scene a task builds (a task's ``layout``: the built-in tasks' names)
Layout = str
Vec3 = tuple[float, float, float]
RGBA = tuple[float, float, float, float]


class SceneError(ValueError):
    """A scene spec is malformed or physically impossible; the message says what and where."""


# ---------------------------------------------------------------------------------------------
# Plain-data specs


@dataclass(frozen=True)
class BoxPiece:
    """One box of a fixture: full ``size`` (m) and ``center`` in the fixture frame."""

    size: Vec3
    center: Vec3


@dataclass(frozen=True)
class Table:
    """A static slab whose top surface is the plane z = 0."""

    name: str = "table"
    size: Vec3 = (1.6, 1.4, 0.05)
    center_xy: tuple[float, float] = (0.35, 0.0)
    rgba: RGBA = (0.55, 0.45, 0.35, 1.0)

    def pieces(self) -> list[BoxPiece]:
        return [BoxPiece(self.size, (0.0, 0.0, -self.size[2] / 2))]

    def pose(self) -> Pose:
        return Pose.from_xyz_rpy((*self.center_xy, 0.0))


@dataclass(frozen=True)
class Shelf:
    """Five walls (floor, top, back, left, right), open towards -x of its frame.

    ``interior`` is (depth along x, width along y, height along z) of the free space;
    ``elevation`` raises the shelf's floor slab above the table on a solid pedestal.
    """

    name: str
    position: tuple[float, float]
    interior: Vec3
    wall: float = 0.01
    elevation: float = 0.0
    yaw: float = 0.0
    rgba: RGBA = (0.80, 0.78, 0.72, 1.0)

    def pieces(self) -> list[BoxPiece]:
        d, w, h = self.interior
        t = self.wall
        full_y = w + 2 * t
        slab_x = (d + t, full_y)
        cx = t / 2  # slabs run from the opening (x = -d/2) to the back of the back wall
        out = [
            BoxPiece((*slab_x, t), (cx, 0.0, -t / 2)),  # floor
            BoxPiece((*slab_x, t), (cx, 0.0, h + t / 2)),  # top
            BoxPiece((t, full_y, h), (d / 2 + t / 2, 0.0, h / 2)),  # back
            BoxPiece((d, t, h), (0.0, w / 2 + t / 2, h / 2)),  # left (+y)
            BoxPiece((d, t, h), (0.0, -(w / 2 + t / 2), h / 2)),  # right (-y)
        ]
        if self.elevation > 0:
            out.append(BoxPiece((*slab_x, self.elevation), (cx, 0.0, -t - self.elevation / 2)))
        return out

    def pose(self) -> Pose:
        return Pose.from_xyz_rpy((*self.position, self.elevation + self.wall), (0, 0, self.yaw))


@dataclass(frozen=True)
class Bin:
    """An open box: a floor and four walls; ``inner`` is the free floor size (x, y)."""

    name: str
    position: tuple[float, float]
    inner: tuple[float, float]
    wall_height: float = 0.08
    wall: float = 0.01
    yaw: float = 0.0
    rgba: RGBA = (0.45, 0.55, 0.70, 1.0)

    def pieces(self) -> list[BoxPiece]:
        lx, ly = self.inner
        t, hw = self.wall, self.wall_height
        return [
            BoxPiece((lx + 2 * t, ly + 2 * t, t), (0.0, 0.0, -t / 2)),
            BoxPiece((t, ly + 2 * t, hw), (lx / 2 + t / 2, 0.0, hw / 2)),
            BoxPiece((t, ly + 2 * t, hw), (-(lx / 2 + t / 2), 0.0, hw / 2)),
            BoxPiece((lx, t, hw), (0.0, ly / 2 + t / 2, hw / 2)),
            BoxPiece((lx, t, hw), (0.0, -(ly / 2 + t / 2), hw / 2)),
        ]

    def pose(self) -> Pose:
        return Pose.from_xyz_rpy((*self.position, self.wall), (0, 0, self.yaw))


@dataclass(frozen=True)
class BoxObject:
    """A movable box: full ``size`` (x, y, z in its own frame), centre ``position``, ``yaw``."""

    name: str
    size: Vec3
    position: Vec3
    yaw: float = 0.0
    density: float = 250.0
    role: ObjectRole = "target"
    rgba: RGBA = (0.85, 0.25, 0.20, 1.0)

    @property
    def height(self) -> float:
        return self.size[2]

    def footprint(self) -> np.ndarray:
        hx, hy = self.size[0] / 2, self.size[1] / 2
        return np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])


@dataclass(frozen=True)
class CylinderObject:
    """A can-like upright cylinder; ``position`` is its centre."""

    name: str
    radius: float
    height: float
    position: Vec3
    yaw: float = 0.0
    density: float = 300.0
    role: ObjectRole = "target"
    rgba: RGBA = (0.75, 0.75, 0.80, 1.0)

    @property
    def size(self) -> Vec3:
        return (2 * self.radius, 2 * self.radius, self.height)

    def footprint(self) -> np.ndarray:
        return _circle(self.radius)


@dataclass(frozen=True)
class BottleObject:
    """A bottle-like body of two convex pieces: a shouldered body and a neck.

    The body's cross-section is a stadium: two half-circles of ``radius`` joined by flat sides
    of length ``flat`` along the object's x axis (``flat`` 0: a round bottle; the YCB mustard
    bottle's flattened body, 5.8 x 9.5 cm, is ``radius`` 0.029, ``flat`` 0.037). It keeps that
    section up to 70 % of ``height`` and tapers to a round neck of ``neck_radius`` at 85 %; the
    neck continues to the full height. ``position`` is the bounding-box centre.
    """

    name: str
    radius: float
    height: float
    neck_radius: float
    position: Vec3
    yaw: float = 0.0
    density: float = 400.0
    role: ObjectRole = "target"
    rgba: RGBA = (0.95, 0.75, 0.15, 1.0)
    flat: float = field(default=0.0, metadata=LATER)

    @property
    def size(self) -> Vec3:
        return (2 * self.radius + self.flat, 2 * self.radius, self.height)

    def footprint(self) -> np.ndarray:
        return _stadium(self.radius, self.flat)

    def hulls(self) -> list[trimesh.Trimesh]:
        """The two convex pieces, in the object frame (bounding-box centre at the origin)."""
        h, rn = self.height, self.neck_radius

        def ring(section: np.ndarray, z: float) -> np.ndarray:
            return np.column_stack([section, np.full(len(section), z - h / 2)])

        body_section, neck_section = _stadium(self.radius, self.flat, 24), _circle(rn, 24)
        body = np.vstack(
            [ring(body_section, 0.0), ring(body_section, 0.70 * h), ring(neck_section, 0.85 * h)]
        )
        neck = np.vstack([ring(neck_section, 0.85 * h), ring(neck_section, h)])
        return [trimesh.convex.convex_hull(body), trimesh.convex.convex_hull(neck)]


Fixture = Shelf | Bin
SceneObject = BoxObject | CylinderObject | BottleObject
_FIXTURES: dict[str, type] = {"shelf": Shelf, "bin": Bin}
_OBJECTS: dict[str, type] = {"box": BoxObject, "cylinder": CylinderObject, "bottle": BottleObject}


@dataclass(frozen=True)
class SceneSpec:
    """One complete scene. Body names are unique and are how the simulator addresses bodies."""

    name: str
    layout: Layout
    table: Table
    fixtures: tuple[Fixture, ...]
    objects: tuple[SceneObject, ...]

    def body_names(self) -> list[str]:
        """Names in creation order (the order PyBullet bodies are created in)."""
        return [self.table.name] + [f.name for f in self.fixtures] + [o.name for o in self.objects]

    def fixture(self, name: str) -> Fixture:
        for f in self.fixtures:
            if f.name == name:
                return f
        raise KeyError(f"scene {self.name!r} has no fixture {name!r}")

    def object(self, name: str) -> SceneObject:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(f"scene {self.name!r} has no object {name!r}")

    def to_dict(self) -> dict[str, Any]:
        def tagged(kinds: dict[str, type], item: Any) -> dict[str, Any]:
            kind = next(k for k, c in kinds.items() if isinstance(item, c))
            return {"type": kind, **to_dict(item)}

        return {
            "format_version": FORMAT_VERSION,
            "name": self.name,
            "layout": self.layout,
            "table": to_dict(self.table),
            "fixtures": [tagged(_FIXTURES, f) for f in self.fixtures],
            "objects": [tagged(_OBJECTS, o) for o in self.objects],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SceneSpec:
        """Parse and validate; every problem is a :class:`SceneError` naming the field."""
        if not isinstance(data, dict):
            raise SceneError("scene spec: expected a JSON object")
        data = dict(data)
        version = data.pop("format_version", None)
        if version != FORMAT_VERSION:
            raise SceneError(
                f"scene spec: format_version {version!r} is not supported "
                f"(this rc_bullet reads {FORMAT_VERSION})"
            )
        expected = {"name", "layout", "table", "fixtures", "objects"}
        if set(data) != expected:
            raise SceneError(
                f"scene spec: keys {sorted(data)} do not match the expected {sorted(expected)}"
            )

        def parse(kinds: dict[str, type], item: Any, where: str) -> Any:
            if not isinstance(item, dict) or item.get("type") not in kinds:
                raise SceneError(f"{where}: 'type' must be one of {sorted(kinds)}")
            body = {k: v for k, v in item.items() if k != "type"}
            return from_dict(kinds[item["type"]], body, where)

        layout = data["layout"]
        if not isinstance(data["name"], str) or not (isinstance(layout, str) and layout):
            raise SceneError(
                f"scene spec: name and layout must be strings (a layout like "
                f"'shelf'), got {data['name']!r}, {layout!r}"
            )
        if not isinstance(data["fixtures"], list) or not isinstance(data["objects"], list):
            raise SceneError("scene spec: fixtures and objects must be lists")
        try:
            spec = cls(
                name=data["name"],
                layout=data["layout"],
                table=from_dict(Table, data["table"], "table"),
                fixtures=tuple(
                    parse(_FIXTURES, f, f"fixtures[{i}]") for i, f in enumerate(data["fixtures"])
                ),
                objects=tuple(
                    parse(_OBJECTS, o, f"objects[{i}]") for i, o in enumerate(data["objects"])
                ),
            )
        except ConfigError as e:
            raise SceneError(f"scene spec: {e}") from None
        validate(spec)
        return spec

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True) + "\n"

    @classmethod
    def from_json(cls, text: str) -> SceneSpec:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise SceneError(f"scene spec: not valid JSON ({e})") from None
        return cls.from_dict(data)


# ---------------------------------------------------------------------------------------------
# Validation


def _circle(radius: float, n: int = 16) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return radius * np.stack([np.cos(a), np.sin(a)], axis=1)


def _stadium(radius: float, flat: float, n: int = 16) -> np.ndarray:
    """A circle of ``n`` points cut across x and its halves moved ``flat`` apart: flat sides
    along x (across y), half-circles at the ends; ``flat`` 0 is the circle."""
    pts = _circle(radius, n)
    if flat > 0:
        # both half-circles keep their y = 0 points: the end caps stay whole
        right = pts[pts[:, 0] > 1e-12] + [flat / 2, 0.0]
        left = pts[pts[:, 0] < -1e-12] - [flat / 2, 0.0]
        top = np.array([[flat / 2, radius], [-flat / 2, radius]])
        bottom = np.array([[-flat / 2, -radius], [flat / 2, -radius]])
        pts = np.vstack([right[right[:, 1] >= 0], top, left, bottom, right[right[:, 1] < 0]])
    return pts


def _place(poly: np.ndarray, xy: tuple[float, float], yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return poly @ np.array([[c, s], [-s, c]]) + np.asarray(xy)


def _overlap_2d(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    """Separating-axis test of two convex polygons; True if they overlap by more than ``tol``."""
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        for ex, ey in edges:
            axis = np.array([-ey, ex]) / math.hypot(ex, ey)
            pa, pb = a @ axis, b @ axis
            if pa.max() - tol <= pb.min() or pb.max() - tol <= pa.min():
                return False
    return True


def _solids(spec: SceneSpec) -> list[tuple[str, np.ndarray, float, float]]:
    """(label, world footprint polygon, z min, z max) of every fixture box and object."""
    out = []
    for f in spec.fixtures:
        pose = f.pose()
        for i, p in enumerate(f.pieces()):
            hx, hy = p.size[0] / 2, p.size[1] / 2
            rect = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) + np.array(p.center[:2])
            z0 = pose.position[2] + p.center[2]
            out.append(
                (
                    f"{f.name}[{i}]",
                    _place(rect, (float(pose.position[0]), float(pose.position[1])), f.yaw),
                    z0 - p.size[2] / 2,
                    z0 + p.size[2] / 2,
                )
            )
    for o in spec.objects:
        z = o.position[2]
        out.append(
            (
                o.name,
                _place(o.footprint(), o.position[:2], o.yaw),
                z - o.height / 2,
                z + o.height / 2,
            )
        )
    return out


def validate(spec: SceneSpec, tol: float = 1e-4) -> None:
    """Raise :class:`SceneError` on impossible geometry.

    Checks: unique, non-empty body names; positive sizes, densities and wall thicknesses; a
    shelf's target object fits through its opening; no two solids (fixture walls, objects)
    interpenetrate by more than ``tol`` (m); every object rests on or above the table.
    """
    names = spec.body_names()
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup or any(not n for n in names):
        raise SceneError(f"scene {spec.name!r}: body names must be unique and non-empty: {dup}")
    if any(s <= 0 for s in spec.table.size):
        raise SceneError(f"scene {spec.name!r}: table size must be positive, got {spec.table.size}")
    for f in spec.fixtures:
        dims = f.interior if isinstance(f, Shelf) else (*f.inner, f.wall_height)
        if any(s <= 0 for s in dims) or f.wall <= 0:
            raise SceneError(f"{f.name}: sizes and wall thickness must be positive, got {dims}")
        if isinstance(f, Shelf) and f.elevation < 0:
            raise SceneError(f"{f.name}: elevation must be >= 0, got {f.elevation}")
    for o in spec.objects:
        if any(s <= 0 for s in o.size) or o.density <= 0:
            raise SceneError(
                f"{o.name}: size and density must be positive, got size {o.size}, "
                f"density {o.density}"
            )
        if isinstance(o, BottleObject) and not 0 < o.neck_radius < o.radius:
            raise SceneError(f"{o.name}: neck_radius must be in (0, radius)")
        if isinstance(o, BottleObject) and not o.flat >= 0:
            raise SceneError(f"{o.name}: flat must be >= 0 m, got {o.flat}")
        if o.position[2] - o.height / 2 < -tol:
            raise SceneError(
                f"{o.name}: its bottom (z = {o.position[2] - o.height / 2:.3f} m) "
                "is below the table top"
            )
    shelves = [f for f in spec.fixtures if isinstance(f, Shelf)]
    targets = [o for o in spec.objects if o.role == "target"]
    for shelf in shelves:
        d, w, h = shelf.interior
        for o in targets:
            # the object goes in upright: its height under the shelf's, its footprint inside
            small, large = sorted(o.size[:2])
            if o.height >= h or small >= w or large >= max(d, w):
                raise SceneError(
                    f"{o.name} (size {tuple(round(s, 4) for s in o.size)}) does not fit through "
                    f"the opening of {shelf.name} (depth {d}, width {w}, height {h})"
                )
    solids = _solids(spec)
    for i in range(len(solids)):
        for j in range(i + 1, len(solids)):
            na, pa, za0, za1 = solids[i]
            nb, pb, zb0, zb1 = solids[j]
            if na.split("[")[0] == nb.split("[")[0]:
                continue  # pieces of one fixture touch by construction
            if min(za1, zb1) - max(za0, zb0) > tol and _overlap_2d(pa, pb, tol):
                raise SceneError(f"scene {spec.name!r}: {na} and {nb} overlap")


# ---------------------------------------------------------------------------------------------
# Sampling


def uniform(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    """A draw from U(lo, hi), rounded to 10 um (so specs print and compare cleanly)."""
    return round(float(rng.uniform(*lo_hi)), 5)


def jitter(
    rng: np.random.Generator, xy: tuple[float, float], j: tuple[float, float]
) -> tuple[float, float]:
    """``xy`` plus a uniform jitter of +-``j`` per axis, rounded as :func:`uniform`."""
    return (
        round(xy[0] + float(rng.uniform(-j[0], j[0])), 5),
        round(xy[1] + float(rng.uniform(-j[1], j[1])), 5),
    )


def check_scene_values(cfg: Any, ranges: tuple[str, ...]) -> None:
    """A task's scene parameters: sizes, densities and counts not negative (positions, the
    fields ending in ``_xy``, ``_x`` or ``_y``, may be), each of ``ranges`` low <= high."""
    for f in fields(cfg):
        v = getattr(cfg, f.name)
        vals = v if isinstance(v, tuple) else (v,)
        if not f.name.endswith(("_xy", "_x", "_y")) and any(
            isinstance(x, (int, float)) and x < 0 for x in vals
        ):
            raise ConfigError(f"{type(cfg).__name__}.{f.name} must not be negative, got {v}")
        if f.name in ranges and v[0] > v[1]:
            raise ConfigError(f"{type(cfg).__name__}.{f.name}: low {v[0]} > high {v[1]}")


# 0.1.0's one flat scene schema, at its defaults, as every dataset, cache and run of 0.1.0
# records it; each task's scene parameters accept the other tasks' keys at these values
SCENE_0_1_0: dict[str, Any] = {
    "shelf_height": [0.21, 0.30],
    "shelf_width": 0.30,
    "shelf_depth": 0.20,
    "shelf_wall": 0.01,
    "shelf_elevation": [0.05, 0.10],
    "shelf_xy": [0.90, 0.20],
    "shelf_jitter": [0.03, 0.03],
    "box_size": [0.12, 0.04, 0.16],
    "box_density": [200.0, 300.0],
    "box_xy": [0.74, -0.15],
    "box_jitter": [0.03, 0.03],
    "target_shape": "box",
    "can_radius": [0.030, 0.035],
    "can_height": [0.11, 0.13],
    "bottle_radius": [0.030, 0.036],
    "bottle_height": [0.16, 0.19],
    "mustard_size": [0.095, 0.058, 0.19],
    "clutter_count": 2,
    "clutter_thickness": 0.04,
    "clutter_width": [0.10, 0.12],
    "clutter_height": [0.12, 0.14],
    "clutter_density": [90.0, 110.0],
    "clutter_y": [-0.13, 0.13],
    "clutter_x": [-0.02, 0.03],
    "bin_outer": [0.39, 0.49],
    "bin_wall": 0.01,
    "bin_wall_height": 0.12,
    "source_bin_xy": [0.55, -0.26],
    "target_bin_xy": [0.55, 0.26],
    "bread_size": [0.06, 0.06, 0.06],
    "bread_density": [120.0, 180.0],
    "bread_margin": 0.005,
}


def other_scene_keys(cls: type) -> dict[str, Any]:
    """The keys of :data:`SCENE_0_1_0` that the scene parameters ``cls`` do not have, at their
    0.1.0 defaults: ``cls.REMOVED`` (:mod:`rc_bullet.schema`)."""
    own = {f.name for f in fields(cls)}
    return {k: v for k, v in SCENE_0_1_0.items() if k not in own}


def body_pose(spec: SceneSpec, name: str) -> Pose:
    """World placement (base frame) of body ``name`` as built by :func:`write_urdfs`."""
    if name == spec.table.name:
        return spec.table.pose()
    for f in spec.fixtures:
        if f.name == name:
            return f.pose()
    o = spec.object(name)
    return Pose.from_xyz_rpy(o.position, (0.0, 0.0, o.yaw))


def is_static(spec: SceneSpec, name: str) -> bool:
    return name == spec.table.name or any(f.name == name for f in spec.fixtures)
