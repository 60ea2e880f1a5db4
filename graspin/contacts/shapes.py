"""Shapes of grasped objects (and of fingertips): spheres, boxes, cylinders and capsules.

A shape has a pose in the hand's base frame and answers what :func:`graspin.contacts.finder.
find_contacts` needs: a coal collision geometry, and at a point of its surface the outward
normal and the curvature. Curvatures are given as the shape operator S (3, 3) [1/m] in base
axes: S t is the rate at which the outward normal turns as the point moves along a tangent t,
positive for a convex surface (a sphere of radius r: S = (I − n nᵗ)/r; a cylinder's side: 1/r
across the axis, 0 along it; a flat face: 0). Cylinders and capsules have their axis along the
shape's local z, as in URDF and coal.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin

from graspin.exceptions import InvalidInputError
from graspin.validation import finite_array, positive, readonly

if TYPE_CHECKING:
    import yourdfpy
    from numpy.typing import ArrayLike

#: Points this close to an edge [m, relative to the shape's size] count as on the edge.
EDGE_TOLERANCE = 1e-9


def pose_matrix(name: str, pose: pin.SE3 | ArrayLike | None) -> np.ndarray:
    """A 4×4 homogeneous transform from a pin.SE3, a 4×4 matrix, a position (3,) or None."""
    if pose is None:
        return np.eye(4)
    if isinstance(pose, pin.SE3):
        return np.array(pose.homogeneous)
    array = finite_array(name, pose)
    if array.shape == (3,):
        T = np.eye(4)
        T[:3, 3] = array
        return T
    if array.shape != (4, 4):
        raise InvalidInputError(
            f"{name} must be a pin.SE3, a 4x4 homogeneous matrix or a position (3,), "
            f"got shape {array.shape}"
        )
    R = array[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
        raise InvalidInputError(
            f"{name}'s rotation block must be a rotation matrix, got {R.tolist()}"
        )
    if not np.allclose(array[3], [0, 0, 0, 1]):
        raise InvalidInputError(f"{name}'s last row must be [0, 0, 0, 1], got {array[3].tolist()}")
    return array


@dataclass(frozen=True, eq=False)
class Shape:
    """Base class of the shapes; ``pose`` places the shape's frame in the hand's base frame.

    Attributes:
        pose: the shape's placement (4, 4) in the base frame (read-only); a pin.SE3, a 4×4
            matrix or a position (3,) on input, identity by default.
    """

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(
            np.array_equal(getattr(self, k), getattr(other, k)) for k in self.__dataclass_fields__
        )

    __hash__ = None

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "pose", readonly(pose_matrix(f"{type(self).__name__} pose", self.pose))
        )

    @property
    def rotation(self) -> np.ndarray:
        """Rotation (3, 3) of the shape's frame in base axes."""
        return self.pose[:3, :3]

    @property
    def position(self) -> np.ndarray:
        """Origin (3,) of the shape's frame in the base frame [m]."""
        return self.pose[:3, 3]

    @property
    def scale(self) -> float:
        """A length scale of the shape [m] (for tolerances)."""
        raise NotImplementedError

    def coal_geometry(self) -> coal.CollisionGeometry:
        """The coal collision geometry, in the shape's own frame."""
        raise NotImplementedError

    def coal_transform(self) -> coal.Transform3s:
        """The shape's pose as a coal transform."""
        return coal.Transform3s(np.array(self.rotation), np.array(self.position))

    def moved(self, pose: pin.SE3 | ArrayLike | None) -> Shape:
        """This shape with its pose premultiplied by ``pose`` (e.g. a link's placement)."""
        fields = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "pose"}
        return type(self)(**fields, pose=pose_matrix("pose", pose) @ self.pose)

    def surface(self, point: ArrayLike) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Outward normal (3,) and shape operator S (3, 3) [1/m] at a surface ``point`` [m].

        Both are in base axes; both are None where the surface is not smooth (an edge or a
        corner), where neither is defined.
        """
        x = self.rotation.T @ (finite_array("surface point", point, (3,)) - self.position)
        normal, S = self._surface_local(x)
        if normal is None:
            return None, None
        R = self.rotation
        return R @ normal, R @ S @ R.T

    def _surface_local(self, x: np.ndarray):
        raise NotImplementedError


@dataclass(frozen=True, eq=False)
class Sphere(Shape):
    """A sphere of ``radius`` [m] centred on the pose's origin."""

    radius: float
    pose: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", positive("Sphere radius [m]", self.radius))
        super().__post_init__()

    @property
    def scale(self) -> float:  # noqa: D102
        return self.radius

    def coal_geometry(self) -> coal.CollisionGeometry:  # noqa: D102
        return coal.Sphere(self.radius)

    def _surface_local(self, x):
        n = x / np.linalg.norm(x)
        return n, (np.eye(3) - np.outer(n, n)) / self.radius


@dataclass(frozen=True, eq=False)
class Box(Shape):
    """A box of side lengths ``size`` = (x, y, z) [m] centred on the pose's origin."""

    size: tuple[float, float, float]
    pose: np.ndarray | None = None

    def __post_init__(self) -> None:
        sides = finite_array("Box size [m]", self.size, (3,))
        if np.any(sides <= 0):
            raise InvalidInputError(f"Box size must be three lengths > 0 [m], got {sides.tolist()}")
        object.__setattr__(self, "size", tuple(float(s) for s in sides))
        super().__post_init__()

    @property
    def half_sides(self) -> np.ndarray:
        """Half side lengths (3,) [m]."""
        return 0.5 * np.array(self.size)

    @property
    def scale(self) -> float:  # noqa: D102
        return max(self.size)

    def coal_geometry(self) -> coal.CollisionGeometry:  # noqa: D102
        return coal.Box(*self.size)

    def _surface_local(self, x):
        a = self.half_sides
        on_face = np.abs(np.abs(x) - a) <= EDGE_TOLERANCE * (1.0 + a.max())
        if on_face.sum() != 1:
            return None, None  # an edge or a corner (or not on the surface)
        i = int(np.argmax(on_face))
        return np.sign(x[i]) * np.eye(3)[i], np.zeros((3, 3))


@dataclass(frozen=True, eq=False)
class Cylinder(Shape):
    """A cylinder of ``radius`` and ``length`` [m], axis along local z, centred on the origin."""

    radius: float
    length: float
    pose: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", positive("Cylinder radius [m]", self.radius))
        object.__setattr__(self, "length", positive("Cylinder length [m]", self.length))
        super().__post_init__()

    @property
    def scale(self) -> float:  # noqa: D102
        return max(self.radius, self.length)

    def coal_geometry(self) -> coal.CollisionGeometry:  # noqa: D102
        return coal.Cylinder(self.radius, self.length)

    def _surface_local(self, x):
        tol = EDGE_TOLERANCE * (1.0 + self.scale)
        rho, half = float(np.hypot(x[0], x[1])), 0.5 * self.length
        on_side = abs(rho - self.radius) <= tol and abs(x[2]) < half - tol
        on_cap = abs(abs(x[2]) - half) <= tol and rho < self.radius - tol
        if on_side:
            n = np.array([x[0], x[1], 0.0]) / rho
            across = np.array([-n[1], n[0], 0.0])  # tangent across the axis: curvature 1/r
            return n, np.outer(across, across) / self.radius
        if on_cap:
            return np.array([0.0, 0.0, np.sign(x[2])]), np.zeros((3, 3))
        return None, None  # on a rim


@dataclass(frozen=True, eq=False)
class Capsule(Shape):
    """A capsule: the points within ``radius`` [m] of a segment of ``length`` [m] along local z.

    ``length`` is that of the cylindrical part (coal's convention), between the centres of the
    two hemispherical caps.
    """

    radius: float
    length: float
    pose: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", positive("Capsule radius [m]", self.radius))
        object.__setattr__(self, "length", positive("Capsule length [m]", self.length))
        super().__post_init__()

    @property
    def scale(self) -> float:  # noqa: D102
        return self.radius + 0.5 * self.length

    def coal_geometry(self) -> coal.CollisionGeometry:  # noqa: D102
        return coal.Capsule(self.radius, self.length)

    def _surface_local(self, x):
        half = 0.5 * self.length
        axis_point = np.array([0.0, 0.0, np.clip(x[2], -half, half)])
        n = (x - axis_point) / np.linalg.norm(x - axis_point)
        if abs(x[2]) < half:  # the cylindrical part
            across = np.array([-n[1], n[0], 0.0]) / np.hypot(n[0], n[1])
            return n, np.outer(across, across) / self.radius
        return n, (np.eye(3) - np.outer(n, n)) / self.radius  # a hemispherical cap


SHAPES = {"sphere": Sphere, "box": Box, "cylinder": Cylinder, "capsule": Capsule}


def shape_from_urdf(geometry: yourdfpy.Geometry, origin: ArrayLike | None = None) -> Shape:
    """The shape of a URDF collision ``geometry`` (yourdfpy) placed at ``origin`` (4×4) in its link.

    Raises:
        InvalidInputError: a mesh (not supported) or an empty geometry.
    """
    if geometry.sphere is not None:
        return Sphere(geometry.sphere.radius, pose=origin)
    if geometry.box is not None:
        return Box(tuple(geometry.box.size), pose=origin)
    if geometry.cylinder is not None:
        return Cylinder(geometry.cylinder.radius, geometry.cylinder.length, pose=origin)
    kind = "a mesh" if getattr(geometry, "mesh", None) is not None else "no primitive"
    raise InvalidInputError(
        f"URDF collision geometry is {kind}; graspin finds contacts on spheres, boxes and "
        "cylinders only"
    )


def shape_from_mapping(table: Mapping) -> Shape:
    """A shape from a table such as a grasp file's ``[object]``.

    Keys: ``shape`` ("sphere", "box", "cylinder", "capsule"); ``radius`` [m] (sphere, cylinder,
    capsule); ``size`` [x, y, z] [m] (box); ``length`` [m] (cylinder, capsule); optional
    ``position`` [x, y, z] [m] and at most one of ``rpy`` [roll, pitch, yaw] [rad] (URDF's
    fixed-axis convention) and ``quaternion`` [x, y, z, w], all in the hand's base frame.
    Other keys are errors.

    Example: ``{"shape": "sphere", "radius": 0.04, "position": [0.0, 0.0, 0.1]}``.
    """
    if not isinstance(table, Mapping):
        raise InvalidInputError(f"an object must be a table of keys, got {table!r}")
    kind = table.get("shape")
    if not isinstance(kind, str) or kind not in SHAPES:
        raise InvalidInputError(f"object shape must be one of {sorted(SHAPES)}, got {kind!r}")
    params = {
        "sphere": ("radius",),
        "box": ("size",),
        "cylinder": ("radius", "length"),
        "capsule": ("radius", "length"),
    }[kind]
    allowed = {"shape", "position", "rpy", "quaternion", *params}
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise InvalidInputError(
            f"unknown keys {unknown} for a {kind} object; expected some of {sorted(allowed)}"
        )
    missing = [p for p in params if p not in table]
    if missing:
        raise InvalidInputError(f"a {kind} object needs {missing}, got keys {sorted(table)}")
    if "rpy" in table and "quaternion" in table:
        raise InvalidInputError("give an object's orientation as rpy or quaternion, not both")
    pose = np.eye(4)
    pose[:3, 3] = finite_array("object position [m]", table.get("position", np.zeros(3)), (3,))
    if "rpy" in table:
        pose[:3, :3] = pin.rpy.rpyToMatrix(finite_array("object rpy [rad]", table["rpy"], (3,)))
    elif "quaternion" in table:
        xyzw = finite_array("object quaternion [x, y, z, w]", table["quaternion"], (4,))
        if np.linalg.norm(xyzw) < 1e-12:
            raise InvalidInputError("object quaternion must be non-zero, got [0, 0, 0, 0]")
        pose[:3, :3] = pin.Quaternion(xyzw / np.linalg.norm(xyzw)).toRotationMatrix()
    return SHAPES[kind](*(table[p] for p in params), pose=pose)
