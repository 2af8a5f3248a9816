"""A scene's bodies as URDF files (yourdfpy), meshes and inertia from trimesh.

Every body is written at its own origin, byte-identical for the same spec;
:func:`rc_bullet.scene.body_pose` gives where to place it. Fixtures become boxes, objects a
primitive or a set of convex hulls, with mass and inertia computed from the geometry.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
import yourdfpy

from rc_bullet.scene import RGBA, BoxObject, BoxPiece, CylinderObject, SceneObject, SceneSpec, Vec3
from rc_bullet.types import rpy_to_matrix


def _origin(center: Vec3, rpy: Vec3 = (0.0, 0.0, 0.0)) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rpy_to_matrix(*rpy)
    t[:3, 3] = center
    return t


def _material(name: str, rgba: RGBA) -> yourdfpy.Material:
    return yourdfpy.Material(name=f"{name}_color", color=yourdfpy.Color(rgba=np.array(rgba)))


def _box_inertia(m: float, size: Vec3) -> np.ndarray:
    x, y, z = size
    return np.diag([m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12])


def _fixture_robot(name: str, pieces: list[BoxPiece], rgba: RGBA) -> yourdfpy.Robot:
    mat = _material(name, rgba)
    visuals, collisions = [], []
    for i, p in enumerate(pieces):
        geom = yourdfpy.Geometry(box=yourdfpy.Box(size=np.array(p.size)))
        visuals.append(yourdfpy.Visual(f"{name}_v{i}", _origin(p.center), geom, mat))
        collisions.append(yourdfpy.Collision(f"{name}_c{i}", _origin(p.center), geom))
    # mass 0: a static body in PyBullet; still a valid URDF for yourdfpy and urdfdom
    inertial = yourdfpy.Inertial(origin=np.eye(4), mass=0.0, inertia=np.zeros((3, 3)))
    link = yourdfpy.Link(name=name, inertial=inertial, visuals=visuals, collisions=collisions)
    return yourdfpy.Robot(name=name, links=[link], materials=[mat])


def _object_robot(obj: SceneObject, mesh_dir: Path) -> yourdfpy.Robot:
    mat = _material(obj.name, obj.rgba)
    if isinstance(obj, BoxObject):
        geoms = [yourdfpy.Geometry(box=yourdfpy.Box(size=np.array(obj.size)))]
        mass = obj.density * float(np.prod(obj.size))
        com, inertia = np.zeros(3), _box_inertia(mass, obj.size)
    elif isinstance(obj, CylinderObject):
        geoms = [
            yourdfpy.Geometry(cylinder=yourdfpy.Cylinder(radius=obj.radius, length=obj.height))
        ]
        mass = obj.density * math.pi * obj.radius**2 * obj.height
        ixx = mass * (3 * obj.radius**2 + obj.height**2) / 12
        com, inertia = np.zeros(3), np.diag([ixx, ixx, mass * obj.radius**2 / 2])
    else:
        hulls = obj.hulls()
        geoms = []
        for i, hull in enumerate(hulls):
            fname = f"{obj.name}_hull{i}.obj"
            (mesh_dir / fname).write_text(trimesh.exchange.obj.export_obj(hull, header=None))
            geoms.append(yourdfpy.Geometry(mesh=yourdfpy.Mesh(filename=fname)))
        whole: Any = trimesh.util.concatenate(hulls)  # one Trimesh (typed as any Geometry)
        whole.density = obj.density
        mass = float(obj.density * sum(h.volume for h in hulls))
        com = np.asarray(whole.center_mass)
        origin = _origin((float(com[0]), float(com[1]), float(com[2])))
        inertia = obj.density * sum(
            (h.moment_inertia_frame(origin) for h in hulls), np.zeros((3, 3))
        )
    visuals = [yourdfpy.Visual(f"{obj.name}_v{i}", np.eye(4), g, mat) for i, g in enumerate(geoms)]
    colls = [yourdfpy.Collision(f"{obj.name}_c{i}", np.eye(4), g) for i, g in enumerate(geoms)]
    # rounded so that float dust (1e-21 products of inertia) does not reach the files
    inertial = yourdfpy.Inertial(
        origin=_origin(tuple(np.round(com, 9))), mass=round(mass, 9), inertia=np.round(inertia, 12)
    )
    link = yourdfpy.Link(name=obj.name, inertial=inertial, visuals=visuals, collisions=colls)
    return yourdfpy.Robot(name=obj.name, links=[link], materials=[mat])


def write_urdfs(spec: SceneSpec, out_dir: str | Path) -> dict[str, Path]:
    """Write one URDF per body (and mesh files) into ``out_dir``; returns name -> URDF path.

    Bodies are written at the origin; :func:`body_pose` gives where to place them. The same
    spec always gives byte-identical files. Not atomic by itself: callers write into a fresh
    directory (a world's private temp dir, or a batch assembled aside and renamed).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    robots = [_fixture_robot(spec.table.name, spec.table.pieces(), spec.table.rgba)]
    robots += [_fixture_robot(f.name, f.pieces(), f.rgba) for f in spec.fixtures]
    robots += [_object_robot(o, out) for o in spec.objects]
    paths = {}
    for robot in robots:
        path = out / f"{robot.name}.urdf"
        xml = yourdfpy.URDF(
            robot=robot,
            build_scene_graph=False,
            load_meshes=False,
            filename_handler=yourdfpy.filename_handler_null,
        )
        path.write_bytes(xml.write_xml_string())
        paths[robot.name] = path
    return paths


__all__ = ["write_urdfs"]
