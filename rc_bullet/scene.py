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
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

from rc_bullet.config import SceneConfig
from rc_bullet.schema import LATER, ConfigError, from_dict, to_dict
from rc_bullet.types import Pose
from rc_bullet.vocab import ObjectRole

FORMAT_VERSION = 1
# the layouts sample_scene draws; a task of its own may build scenes of another layout name
Layout = str
LAYOUTS: tuple[str, ...] = ("shelf", "cluttered-shelf", "pick-place")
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
                f"{list(LAYOUTS)}), got {data['name']!r}, {layout!r}"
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


def _u(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return round(float(rng.uniform(*lo_hi)), 5)


def _jitter(rng: np.random.Generator, xy: tuple[float, float], j: tuple[float, float]):
    return (
        round(xy[0] + float(rng.uniform(-j[0], j[0])), 5),
        round(xy[1] + float(rng.uniform(-j[1], j[1])), 5),
    )


def sample_scene(
    rng: np.random.Generator,
    layout: Layout = "shelf",
    cfg: SceneConfig | None = None,
    name: str = "scene",
) -> SceneSpec:
    """Draw a valid scene of ``layout`` from ``rng``; the same generator state, the same spec."""
    if layout not in LAYOUTS:
        raise SceneError(f"unknown layout {layout!r}; choose one of {list(LAYOUTS)}")
    cfg = cfg or SceneConfig()
    table = Table()
    if layout == "pick-place":
        fixtures, objects = _sample_pick_place(rng, cfg)
    else:
        fixtures, objects = _sample_shelf(rng, cfg, clutter=layout == "cluttered-shelf")
    spec = SceneSpec(name=name, layout=layout, table=table, fixtures=fixtures, objects=objects)
    validate(spec)
    return spec


def _sample_shelf(rng: np.random.Generator, cfg: SceneConfig, clutter: bool):
    shelf = Shelf(
        name="shelf",
        position=_jitter(rng, cfg.shelf_xy, cfg.shelf_jitter),
        interior=(cfg.shelf_depth, cfg.shelf_width, _u(rng, cfg.shelf_height)),
        wall=cfg.shelf_wall,
        elevation=round(_u(rng, cfg.shelf_elevation), 5),
    )
    bx, by = _jitter(rng, cfg.box_xy, cfg.box_jitter)
    target: SceneObject
    if cfg.target_shape == "box":
        size = cfg.box_size
        target = BoxObject("box", size, (bx, by, size[2] / 2), 0.0, _u(rng, cfg.box_density))
    elif cfg.target_shape == "can":
        r, h = _u(rng, cfg.can_radius), _u(rng, cfg.can_height)
        target = CylinderObject("can", r, h, (bx, by, h / 2), 0.0, _u(rng, (250.0, 350.0)))
    elif cfg.target_shape == "mustard":
        d, w, h = cfg.mustard_size
        if d < w:
            raise SceneError(f"SceneConfig.mustard_size: depth {d} m < width {w} m across the jaws")
        r = w / 2
        target = BottleObject("mustard", r, h, round(0.4 * r, 5), (bx, by, h / 2), flat=d - w)
    else:
        r, h = _u(rng, cfg.bottle_radius), _u(rng, cfg.bottle_height)
        target = BottleObject("bottle", r, h, round(0.4 * r, 5), (bx, by, h / 2))
    objects: list[SceneObject] = [target]
    if clutter:
        floor_z = shelf.elevation + shelf.wall
        c, s = math.cos(shelf.yaw), math.sin(shelf.yaw)
        gap = cfg.clutter_thickness + 0.01
        for _ in range(1000):  # uniform across the width, the boxes clear of each other
            across = [_u(rng, cfg.clutter_y) for _ in range(cfg.clutter_count)]
            if all(abs(a - b) >= gap for i, a in enumerate(across) for b in across[:i]):
                break
        else:
            raise SceneError(f"no room for {cfg.clutter_count} clutter boxes in {cfg.clutter_y}")
        for k, ly in enumerate(across):
            w, h = _u(rng, cfg.clutter_width), _u(rng, cfg.clutter_height)
            lx = _u(rng, cfg.clutter_x)
            x = shelf.position[0] + c * lx - s * ly
            y = shelf.position[1] + s * lx + c * ly
            objects.append(
                BoxObject(
                    f"clutter{k}",
                    (w, cfg.clutter_thickness, h),
                    (round(x, 5), round(y, 5), round(floor_z + h / 2, 5)),
                    shelf.yaw,
                    _u(rng, cfg.clutter_density),
                    role="clutter",
                    rgba=(0.25, 0.55, 0.30, 1.0),
                )
            )
    return (shelf,), tuple(objects)


def _sample_pick_place(rng: np.random.Generator, cfg: SceneConfig):
    inner = (cfg.bin_outer[0] - 2 * cfg.bin_wall, cfg.bin_outer[1] - 2 * cfg.bin_wall)
    source = Bin("source_bin", cfg.source_bin_xy, inner, cfg.bin_wall_height, cfg.bin_wall)
    target = Bin(
        "target_bin",
        cfg.target_bin_xy,
        inner,
        cfg.bin_wall_height,
        cfg.bin_wall,
        rgba=(0.40, 0.65, 0.45, 1.0),
    )
    m, size = cfg.bread_margin, cfg.bread_size
    half = (inner[0] / 2 - m, inner[1] / 2 - m)
    if min(half) <= max(size[:2]) / 2:
        raise SceneError(f"bread_margin {m} leaves no room in a bin of inner size {inner}")
    # uniform over the poses whose footprint keeps the margin to every wall (rejection)
    for _ in range(1000):
        yaw = float(rng.uniform(-np.pi, np.pi))
        c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
        ex = (c * size[0] + s * size[1]) / 2  # half extents of the rotated footprint
        ey = (s * size[0] + c * size[1]) / 2
        dx = float(rng.uniform(-half[0], half[0]))
        dy = float(rng.uniform(-half[1], half[1]))
        if abs(dx) + ex <= half[0] and abs(dy) + ey <= half[1]:
            break
    else:  # pragma: no cover - needs an absurd margin, rejected above
        raise SceneError("could not place the bread in its bin")
    x, y = cfg.source_bin_xy[0] + dx, cfg.source_bin_xy[1] + dy
    size = cfg.bread_size
    bread = BoxObject(
        "bread",
        size,
        (round(x, 5), round(y, 5), round(cfg.bin_wall + size[2] / 2, 5)),
        round(yaw, 5),
        _u(rng, cfg.bread_density),
        rgba=(0.80, 0.60, 0.30, 1.0),
    )
    return (source, target), (bread,)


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
