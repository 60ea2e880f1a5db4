"""Triangle surfaces of the view's parts: the hand's geometry, the object, arrows (trimesh).

Every function returns vertices (n, 3) [m] and faces (t, 3) (vertex indices), posed in the
hand's base frame unless it says otherwise.
"""

from __future__ import annotations

import importlib.metadata
import warnings
import weakref
from pathlib import Path
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin
import trimesh
from numpy.typing import ArrayLike

from graspin import Box, Capsule, Cylinder, GraspinWarning, InvalidInputError, Sphere

if TYPE_CHECKING:
    from graspin import Hand
    from graspin.contacts.shapes import Shape

__all__ = [
    "arrow_surface",
    "frame_along",
    "geometry_surface",
    "hand_surfaces",
    "shape_surface",
    "visual_geometry",
]

#: (name, hover text, vertices (n, 3) [m], faces (t, 3)) of one part of the hand.
Surface = tuple[str, str, np.ndarray, np.ndarray]


def hand_surfaces(hand: Hand, q: ArrayLike, *, visual: bool = True) -> list[Surface]:
    """The hand's geometry at configuration q: (name, text, vertices, faces) per part [m].

    With ``visual``, the visual geometry of the hand's file (URDF or MJCF) where it loads
    (meshes found through the folders above the file, which resolves ``package://`` paths of
    example-robot-data); otherwise, or when it does not load, the collision geometry
    ``hand.geometry_model``.
    """
    with warnings.catch_warnings():
        # a q outside the joint limits was the grasp's to warn about: draw it as it is
        warnings.simplefilter("ignore", GraspinWarning)
        q = hand.check_configuration(q)
    geometry = visual_geometry(hand) if visual else None
    if geometry is None:
        geometry = hand.geometry_model
    data = hand.model.createData()
    geometry_data = geometry.createData()
    pin.updateGeometryPlacements(hand.model, data, geometry, geometry_data, q)
    meshes = []
    for i, g in enumerate(geometry.geometryObjects):
        tessellated = geometry_surface(g)
        if tessellated is None:
            continue
        vertices, faces = tessellated
        pose = geometry_data.oMg[i]
        frame = hand.model.frames[g.parentFrame].name
        meshes.append(
            (g.name, f"{frame} ({g.name})", vertices @ pose.rotation.T + pose.translation, faces)
        )
    return meshes


#: Each hand's visual geometry, loaded once (its meshes take a while to read).
_VISUAL_CACHE: weakref.WeakKeyDictionary[Hand, pin.GeometryModel | None] = (
    weakref.WeakKeyDictionary()
)


def visual_geometry(hand: Hand) -> pin.GeometryModel | None:
    """The visual geometry of the hand's URDF or MJCF file, or None where there is none."""
    if hand in _VISUAL_CACHE:
        return _VISUAL_CACHE[hand]
    path = Path(str(hand.path))
    geometry = None
    if hand.format in ("urdf", "mjcf") and path.is_file():
        try:
            if hand.format == "urdf":
                # package://pkg/... resolves against every folder above the file, and
                # against example-robot-data's share folder (its meshes)
                package_dirs = [str(p) for p in path.resolve().parents] + _package_dirs()
                geometry = pin.buildGeomFromUrdf(
                    hand.model, str(path), pin.GeometryType.VISUAL, package_dirs=package_dirs
                )
            else:
                geometry = pin.buildGeomFromMJCF(hand.model, str(path), pin.GeometryType.VISUAL)
        except (RuntimeError, ValueError, OSError):
            geometry = None  # a missing mesh file or an unknown link: draw the collision shapes
        if geometry is not None and geometry.ngeoms == 0:
            geometry = None
    _VISUAL_CACHE[hand] = geometry
    return geometry


def _package_dirs() -> list[str]:
    """example-robot-data's share folder, where ``package://example-robot-data/`` lies."""
    try:
        share = Path(str(importlib.metadata.distribution("example-robot-data").locate_file("")))
    except importlib.metadata.PackageNotFoundError:
        return []
    return [str(share / "cmeel.prefix" / "share")]


def geometry_surface(g: pin.GeometryObject) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices, faces) of a geometry object in its own frame [m], or None if not drawable."""
    shape = g.geometry
    if isinstance(shape, coal.Box):
        mesh = trimesh.creation.box(extents=2 * np.asarray(shape.halfSide))
    elif isinstance(shape, coal.Sphere):
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=shape.radius)
    elif isinstance(shape, coal.Capsule):
        mesh = trimesh.creation.capsule(height=2 * shape.halfLength, radius=shape.radius)
    elif isinstance(shape, coal.Cylinder):
        mesh = trimesh.creation.cylinder(radius=shape.radius, height=2 * shape.halfLength)
    elif isinstance(shape, coal.Cone):
        mesh = trimesh.creation.cone(radius=shape.radius, height=2 * shape.halfLength)
        mesh.apply_translation([0, 0, -shape.halfLength])
    elif isinstance(shape, coal.Ellipsoid):
        mesh = trimesh.creation.icosphere(subdivisions=2)
        mesh.apply_scale(np.asarray(shape.radii))
    elif g.meshPath and Path(g.meshPath).is_file():
        mesh = trimesh.load(g.meshPath, force="mesh")
        mesh.apply_scale(np.asarray(g.meshScale))
    else:
        return None
    return np.asarray(mesh.vertices, float), np.asarray(mesh.faces)


def shape_surface(shape: Shape | trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of a graspin shape (posed in the hand's base frame) or a trimesh."""
    if isinstance(shape, trimesh.Trimesh):
        return np.asarray(shape.vertices, float), np.asarray(shape.faces)
    if isinstance(shape, Sphere):
        mesh = trimesh.creation.icosphere(subdivisions=3, radius=shape.radius)
    elif isinstance(shape, Box):
        mesh = trimesh.creation.box(extents=np.asarray(shape.size, float))
    elif isinstance(shape, Capsule):
        mesh = trimesh.creation.capsule(height=shape.length, radius=shape.radius, count=[24, 24])
    elif isinstance(shape, Cylinder):
        mesh = trimesh.creation.cylinder(radius=shape.radius, height=shape.length, sections=48)
    else:
        raise InvalidInputError(
            f"object must be a graspin Sphere, Box, Cylinder or Capsule or a trimesh.Trimesh, "
            f"got {shape!r}"
        )
    vertices = np.asarray(mesh.vertices) @ shape.rotation.T + shape.position
    return vertices, np.asarray(mesh.faces)


def frame_along(z: ArrayLike) -> np.ndarray:
    """A rotation (3, 3) whose third column is the unit vector z."""
    z = np.asarray(z, float) / np.linalg.norm(z)
    helper = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def arrow_surface(
    start: ArrayLike, vector: ArrayLike, radius: float, both_ends: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """An arrow from ``start`` to ``start + vector`` [m]: a shaft of ``radius``, a cone head.

    The head is 2.5 radii wide and 10 radii long (at most 40 % of the arrow); ``both_ends``
    puts one at each end. A zero vector gives a small sphere at ``start``.
    """
    start, vector = np.asarray(start, float), np.asarray(vector, float)
    length = float(np.linalg.norm(vector))
    if length == 0.0:
        sphere = trimesh.creation.icosphere(subdivisions=1, radius=radius)
        return np.asarray(sphere.vertices) + start, np.asarray(sphere.faces)
    R = frame_along(vector)
    head = min(4 * radius * 2.5, 0.4 * length)
    parts = []
    shaft_from = head if both_ends else 0.0
    shaft = trimesh.creation.cylinder(
        radius=radius, segment=[[0, 0, shaft_from], [0, 0, length - head]], sections=12
    )
    parts.append(shaft)
    tip = trimesh.creation.cone(radius=2.5 * radius, height=head, sections=12)
    tip.apply_translation([0, 0, length - head])
    parts.append(tip)
    if both_ends:
        tail = trimesh.creation.cone(radius=2.5 * radius, height=head, sections=12)
        tail.apply_transform(np.diag([1.0, 1.0, -1.0, 1.0]))
        tail.invert()
        tail.apply_translation([0, 0, head])
        parts.append(tail)
    mesh = trimesh.util.concatenate(parts)
    return np.asarray(mesh.vertices) @ R.T + start, np.asarray(mesh.faces)
