"""A backend-neutral 3-D scene of a grasp: triangle meshes, arrows, ellipsoids and panel numbers.

Everything is in the hand's base frame [m]. The scene is plain data: :mod:`graspin.view.html`
writes it as a self-contained HTML file and :mod:`graspin.view.live` sends it to a meshcat
session. Primitives are tessellated with trimesh.

What is drawn (Cutkosky & Wright's quantities):

- the hand at q, with its visual meshes where its description has them, else its collision
  primitives; the object when given;
- at each contact its frame (l, m, n), its friction cone of half-angle atan μ about −n (the
  forces the finger may apply, opening into the translucent object, since the finger fills the
  space outside), and the contact force f (finger on object) as an arrow from the contact point
  along f, of length ``force_scale``·‖f‖, coloured by the used friction α (Section 2.1) with
  :func:`alpha_color`; rolling contacts draw their fingertip sphere, soft ones their pad;
- the compliance at O: the ellipsoids of the translational and rotational blocks of K⁻¹ on the
  resisted motions (:attr:`graspin.GraspStiffness.compliance`), with semi-axes along the
  eigenvectors of each block's symmetric part; free motions as arrows (translations) or arcs
  about their axis (rotations), rigidly blocked ones as flat discs;
- the object frame's axes at O and a ghost of the object and of those axes displaced along the
  softest mode (the axes show a rotation that leaves a ball looking the same).
"""

from __future__ import annotations

import importlib.metadata
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin
import trimesh

from graspin import (
    Box,
    Capsule,
    Cylinder,
    GraspinError,
    InvalidInputError,
    RollingContact,
    SingularGraspError,
    SoftCurvedContact,
    SoftFinger,
    Sphere,
    friction_used,
    passive_slip,
)

if TYPE_CHECKING:
    from graspin import Grasp, GraspStiffness, Hand

__all__ = [
    "Arrow",
    "Ellipsoid",
    "Mesh",
    "Scene",
    "alpha_color",
    "build_scene",
    "compliance_ellipsoids",
    "force_scale",
    "hand_meshes",
]

#: Colours of the scene's parts ("#rrggbb").
COLORS = {
    "hand": "#b9c0cc",
    "object": "#4f8fd6",
    "ghost": "#e08a3c",
    "l": "#d62728",
    "m": "#2ca02c",
    "n": "#1f5fbf",
    "translation": "#7f3fbf",
    "rotation": "#d6609e",
    "free": "#ff7f0e",
    "rigid": "#333333",
    "tip": "#9aa3b0",
    "pad": "#c49a6c",
}
#: The used-friction colour map: α = 0 green, 0.5 yellow, 1 red (at the cone's edge).
ALPHA_STOPS = ((0.0, (26, 152, 80)), (0.5, (254, 224, 139)), (1.0, (215, 48, 39)))
#: Colour of a contact outside its friction limits (α > 1) or pulling (α = inf).
SLIPPING_COLOR = "#7b3294"
#: The longest force arrow is this fraction of the grasp's size (grasp.link_size).
ARROW_FRACTION = 0.6
#: The largest semi-axis of each compliance ellipsoid is this fraction of the grasp's size.
ELLIPSOID_FRACTION = 0.5
#: The ghost's largest displacement (|δp| + size·|δθ|) as a fraction of the grasp's size.
GHOST_FRACTION = 0.3
#: The load directions of the panel's slip margins (label, wrench [N; N·m about O]).
SLIP_DIRECTIONS = (
    ("force +x", (1, 0, 0, 0, 0, 0)),
    ("force -x", (-1, 0, 0, 0, 0, 0)),
    ("force +y", (0, 1, 0, 0, 0, 0)),
    ("force -y", (0, -1, 0, 0, 0, 0)),
    ("force +z", (0, 0, 1, 0, 0, 0)),
    ("force -z", (0, 0, -1, 0, 0, 0)),
    ("moment x", (0, 0, 0, 1, 0, 0)),
    ("moment y", (0, 0, 0, 0, 1, 0)),
    ("moment z", (0, 0, 0, 0, 0, 1)),
)


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh in the hand's base frame.

    Attributes:
        name: a unique name, e.g. "hand/link_3.0_tip_0" or "contact 0/cone".
        kind: what it shows: "hand", "object", "ghost", "cone", "tip", "pad", "ellipsoid",
            "rigid", "free", "arrow".
        vertices: (n, 3) [m].
        faces: (t, 3) vertex indices.
        color: "#rrggbb".
        opacity: 0 (invisible) to 1 (opaque).
        text: hover text.
    """

    name: str
    kind: str
    vertices: np.ndarray
    faces: np.ndarray
    color: str
    opacity: float = 1.0
    text: str = ""


@dataclass(frozen=True, eq=False)
class Arrow:
    """An arrow from ``start`` to ``start + vector`` [m].

    Attributes:
        name: a unique name, e.g. "contact 0/force".
        kind: "force", "frame" (contact frames), "axes" (O's frame), "ghost" (O's frame
            displaced along the softest mode) or "free".
        start: tail (3,) [m].
        vector: tail to tip (3,) [m].
        color: "#rrggbb".
        text: hover text.
        radius: shaft radius [m].
        both_ends: a head at each end (a free direction, either sense).
    """

    name: str
    kind: str
    start: np.ndarray
    vector: np.ndarray
    color: str
    text: str = ""
    radius: float = 1e-3
    both_ends: bool = False

    def mesh(self) -> Mesh:
        """The arrow tessellated: a cylinder shaft and a cone head (one at each end)."""
        return Mesh(
            self.name,
            self.kind,
            *_arrow_mesh(self.start, self.vector, self.radius, self.both_ends),
            self.color,
            1.0,
            self.text,
        )


@dataclass(frozen=True, eq=False)
class Ellipsoid:
    """A compliance ellipsoid at O.

    Attributes:
        name: "translational compliance" or "rotational compliance".
        kind: "translation" or "rotation".
        center: O (3,) [m].
        axes: unit principal directions (3, 3), one per column (eigenvectors of the block's
            symmetric part, ascending eigenvalues).
        compliance: the block's eigenvalues (3,) [m/N] or [rad/(N·m)], ascending.
        load: the load the ellipsoid shows the response to [N] or [N·m].
        semi_axes: the drawn semi-axes (3,) [m]: the displacement compliance·load [m], or for
            rotations the angle compliance·load [rad] times the grasp's size (an arc length);
            at least 2 % of the grasp's size, so that a zero axis still draws.
    """

    name: str
    kind: str
    center: np.ndarray
    axes: np.ndarray
    compliance: np.ndarray
    load: float
    semi_axes: np.ndarray

    def mesh(self, opacity: float | None = None) -> Mesh:
        """The ellipsoid tessellated (an icosphere stretched along its axes)."""
        if opacity is None:  # the rotational one is drawn fainter: it often holds the other
            opacity = 0.5 if self.kind == "translation" else 0.2
        sphere = trimesh.creation.icosphere(subdivisions=3)
        vertices = (sphere.vertices * self.semi_axes) @ self.axes.T + self.center
        unit = "m/N" if self.kind == "translation" else "rad/(N·m)"
        values = ", ".join(f"{v:.3g}" for v in self.compliance)
        return Mesh(
            self.name,
            "ellipsoid",
            vertices,
            np.asarray(sphere.faces),
            COLORS[self.kind],
            opacity,
            f"{self.name}: eigenvalues {values} {unit}",
        )


@dataclass(frozen=True, eq=False)
class Scene:
    """What the view shows, backend-neutral.

    Attributes:
        meshes: the triangle meshes (hand, object, ghost, cones, tips, pads, markers).
        arrows: the contact frames, the contact forces and the free directions.
        ellipsoids: the compliance ellipsoids (none without a stiffness).
        panel: the side panel's lines, (label, value) pairs.
        legend: the scales, (label, value) pairs.
        alphas: used friction α per contact (Cutkosky & Wright, Section 2.1); empty without
            forces.
        force_scale: arrow length per newton [m/N], None without forces.
        size: the grasp's size L [m] (``grasp.link_size``) that sets the drawn sizes.
        origin: O (3,) [m].
        title: a one-line title.
    """

    meshes: tuple[Mesh, ...]
    arrows: tuple[Arrow, ...]
    ellipsoids: tuple[Ellipsoid, ...]
    panel: tuple[tuple[str, str], ...]
    legend: tuple[tuple[str, str], ...]
    alphas: tuple[float, ...]
    force_scale: float | None
    size: float
    origin: np.ndarray
    title: str = "graspin"

    def all_meshes(self) -> list[Mesh]:
        """Every part as a triangle mesh: the meshes, the arrows and the ellipsoids."""
        return (
            list(self.meshes)
            + [a.mesh() for a in self.arrows]
            + [e.mesh() for e in self.ellipsoids]
        )

    def bounds(self) -> np.ndarray:
        """The box (2, 3) [m] holding every vertex: minimum row, maximum row."""
        points = np.vstack([m.vertices for m in self.all_meshes()] + [self.origin[None]])
        return np.array([points.min(axis=0), points.max(axis=0)])

    def kinds(self) -> set[str]:
        """The kinds of the meshes and arrows present."""
        return {m.kind for m in self.meshes} | {a.kind for a in self.arrows}


# -- colours and scales ----------------------------------------------------------------------
def alpha_color(alpha: float) -> str:
    """The colour "#rrggbb" of a used friction α: green at 0, yellow at 0.5, red at 1.

    Linear in RGB between the stops of :data:`ALPHA_STOPS`; α > 1 (outside the friction
    limits) and α = inf or NaN (a contact that does not press) give :data:`SLIPPING_COLOR`.
    """
    a = float(alpha)
    if not 0.0 <= a <= 1.0 + 1e-9:
        return SLIPPING_COLOR
    a = min(a, 1.0)
    for (a0, c0), (a1, c1) in zip(ALPHA_STOPS[:-1], ALPHA_STOPS[1:]):
        if a <= a1:
            t = (a - a0) / (a1 - a0)
            rgb = [round(x0 + t * (x1 - x0)) for x0, x1 in zip(c0, c1)]
            return "#{:02x}{:02x}{:02x}".format(*rgb)
    raise AssertionError("unreachable: α ≤ 1 lies within the stops")


def force_scale(grasp: Grasp, forces) -> float | None:
    """Arrow length per newton [m/N]: the largest contact force draws ARROW_FRACTION·L.

    L is ``grasp.link_size``; None when every contact force is zero.
    """
    f = np.asarray(forces, dtype=float)
    largest = max(float(np.linalg.norm(_contact_force(c, f[s]))) for c, s in _pairs(grasp))
    if largest == 0.0:
        return None
    return ARROW_FRACTION * grasp.link_size / largest


def compliance_ellipsoids(stiffness: GraspStiffness, size: float) -> tuple[Ellipsoid, ...]:
    """The translational and rotational compliance ellipsoids at O.

    The compliance C = K⁻¹ on the resisted motions (zero on the rigid and free ones,
    :attr:`graspin.GraspStiffness.compliance`); each 3×3 diagonal block's symmetric part gives
    the axes (eigenvectors) and the compliances (eigenvalues). The load is chosen so that the
    largest semi-axis draws ELLIPSOID_FRACTION·size.

    Args:
        stiffness: the grasp's stiffness.
        size: the grasp's size L [m].

    Raises:
        SingularGraspError: K is singular on the resisted motions (no compliance).
    """
    C = stiffness.compliance
    out = []
    for kind, block, unit_length in (
        ("translation", C[:3, :3], 1.0),
        ("rotation", C[3:, 3:], size),  # a rotation θ draws as the arc size·θ
    ):
        values, vectors = np.linalg.eigh(0.5 * (block + block.T))
        largest = float(np.max(np.abs(values)))
        load = ELLIPSOID_FRACTION * size / (largest * unit_length) if largest > 0 else 0.0
        semi = np.maximum(np.abs(values) * load * unit_length, 0.02 * size)
        name = f"{'translational' if kind == 'translation' else 'rotational'} compliance"
        out.append(
            Ellipsoid(name, kind, np.array(stiffness.origin, float), vectors, values, load, semi)
        )
    return tuple(out)


# -- the hand --------------------------------------------------------------------------------
def hand_meshes(hand: Hand, q, *, visual: bool = True) -> list[Mesh]:
    """The hand's geometry at configuration q as meshes (kind "hand").

    With ``visual``, the visual geometry of the hand's file (URDF or MJCF) where it loads
    (meshes found through the folders above the file, which resolves ``package://`` paths of
    example-robot-data); otherwise, or when it does not load, the collision geometry
    ``hand.geometry_model``.
    """
    q = hand.check_configuration(q)
    geometry = _visual_geometry(hand) if visual else None
    if geometry is None:
        geometry = hand.geometry_model
    data = hand.model.createData()
    geometry_data = geometry.createData()
    pin.updateGeometryPlacements(hand.model, data, geometry, geometry_data, q)
    meshes = []
    for i, g in enumerate(geometry.geometryObjects):
        tessellated = _tessellate_geometry(g)
        if tessellated is None:
            continue
        vertices, faces = tessellated
        pose = geometry_data.oMg[i]
        frame = hand.model.frames[g.parentFrame].name
        meshes.append(
            Mesh(
                f"hand/{g.name}",
                "hand",
                vertices @ pose.rotation.T + pose.translation,
                faces,
                COLORS["hand"],
                1.0,
                f"{frame} ({g.name})",
            )
        )
    return meshes


_VISUAL_CACHE: dict[tuple[str, int], pin.GeometryModel | None] = {}


def _visual_geometry(hand: Hand) -> pin.GeometryModel | None:
    """The visual geometry of the hand's URDF or MJCF file, or None where there is none."""
    path = Path(str(hand.path))
    key = (str(path), id(hand.model))
    if key in _VISUAL_CACHE:
        return _VISUAL_CACHE[key]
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
    _VISUAL_CACHE[key] = geometry
    return geometry


def _package_dirs() -> list[str]:
    """example-robot-data's share folder, where ``package://example-robot-data/`` lies."""
    try:
        share = Path(str(importlib.metadata.distribution("example-robot-data").locate_file("")))
    except importlib.metadata.PackageNotFoundError:
        return []
    return [str(share / "cmeel.prefix" / "share")]


def _tessellate_geometry(g: pin.GeometryObject):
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


# -- the object ------------------------------------------------------------------------------
def object_mesh(shape) -> tuple[np.ndarray, np.ndarray]:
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


# -- the scene -------------------------------------------------------------------------------
def build_scene(
    grasp: Grasp,
    forces=None,
    *,
    stiffness: GraspStiffness | None = None,
    external_wrench=None,
    balance_tol: float = 1e-6,
    object=None,  # noqa: A002 (the grasp file's name for it)
    visual: bool = True,
    slip: bool = True,
    title: str | None = None,
) -> Scene:
    """The scene of a grasp: hand, object, contacts, forces, compliance and panel numbers.

    Args:
        grasp: the grasp.
        forces: contact forces (nc,) [N, N·m] in the column order of ``grasp.G``, or None.
        stiffness: the grasp's stiffness; default ``grasp.stiffness(forces,
            external_wrench=...)``.
        external_wrench: the wrench the world applies to the object [N; N·m about O].
        balance_tol: relative tolerance of the forces' balance check (see
            :meth:`graspin.Grasp.contact_forces`).
        object: the object: a graspin shape (``Sphere``, ``Box``, ``Cylinder``, ``Capsule``,
            posed in the hand's base frame, as ``GraspSpec.object``), a ``trimesh.Trimesh``
            in that frame, or None (a box of the grasp's size then stands in for it in the
            softest mode's ghost).
        visual: draw the visual meshes of the hand's file where it has them.
        slip: compute the passive slip margins for the panel (needs forces).
        title: the title; default the hand's file name and the number of contacts.

    Returns:
        The :class:`Scene`.
    """
    f = None
    if forces is not None:
        f = grasp.contact_forces(forces, external_wrench=external_wrench, balance_tol=balance_tol)
    if stiffness is None:
        stiffness = grasp.stiffness(f, external_wrench=external_wrench, balance_tol=balance_tol)
    size = grasp.link_size
    origin = np.array(grasp.object_origin, float)
    meshes = hand_meshes(grasp.hand, grasp.q, visual=visual)
    proxy = None
    if object is not None:
        vertices, faces = object_mesh(object)
        meshes.append(Mesh("object", "object", vertices, faces, COLORS["object"], 0.35, "object"))
        proxy = (vertices, faces)
    arrows: list[Arrow] = []
    scale = force_scale(grasp, f) if f is not None else None
    alphas: list[float] = []
    for i, (c, s) in enumerate(_pairs(grasp)):
        alpha = friction_used(c.model, f[s]) if f is not None else None
        if alpha is not None:
            alphas.append(float(alpha))
        meshes_i, arrows_i = _contact_parts(
            i, c, f[s] if f is not None else None, alpha, scale, size
        )
        meshes += meshes_i
        arrows += arrows_i
    panel: list[tuple[str, str]] = []
    legend: list[tuple[str, str]] = []
    ellipsoids: tuple[Ellipsoid, ...] = ()
    try:
        ellipsoids = compliance_ellipsoids(stiffness, size)
    except SingularGraspError:
        panel.append(("compliance", "none: K is singular on the resisted motions"))
    for e in ellipsoids:
        unit, drawn = ("N", "displacement") if e.kind == "translation" else ("N·m", "rotation×L")
        legend.append((e.name, f"{drawn} under {e.load:.3g} {unit}"))
    meshes += _rigid_markers(stiffness, size)
    arrows += _free_arrows(stiffness, size)
    arrows += _axes("O", origin, np.eye(3), size, "axes", "object frame O")
    if stiffness.modes.shape[1]:
        if proxy is None:
            box = trimesh.creation.box(extents=[0.8 * size] * 3)
            proxy = (np.asarray(box.vertices) + origin, np.asarray(box.faces))
        ghost, ghost_axes = _ghost(proxy, stiffness.modes[:, 0], origin, size)
        meshes.append(ghost)
        arrows += ghost_axes
    if scale is not None:
        legend.insert(0, ("force arrows", f"1 N = {1000 * scale:.3g} mm"))
    legend.append(("used friction α", "green 0, yellow 0.5, red 1, purple > 1"))
    panel = _panel(grasp, f, stiffness, external_wrench, balance_tol, alphas, slip) + panel
    if title is None:
        title = f"{Path(str(grasp.hand.path)).name}: {len(grasp.contacts)} contacts"
    return Scene(
        tuple(meshes),
        tuple(arrows),
        ellipsoids,
        tuple(panel),
        tuple(legend),
        tuple(alphas),
        scale,
        size,
        origin,
        title,
    )


def _pairs(grasp: Grasp):
    return list(zip(grasp.contacts, grasp.slices))


def _contact_force(contact, components) -> np.ndarray:
    """The force part (3,) [N] of a contact's transmitted components, in base axes."""
    full = contact.model.selection.T @ np.asarray(components, float)
    return contact.rotation @ full[:3]


def _contact_parts(i, c, components, alpha, scale, size):
    """The meshes and arrows of contact i: frame, friction cone, force, tip sphere or pad."""
    p, R = np.asarray(c.point, float), np.asarray(c.rotation, float)
    n = R[:, 2]
    color = alpha_color(alpha) if alpha is not None else "#999999"
    label = f"contact {i} on {c.link} ({type(c.model).__name__}, μ = {c.model.mu:g})"
    if alpha is not None:
        label += f", α = {alpha:.3g}"
    meshes, arrows = [], []
    height = 0.35 * size
    cone = trimesh.creation.cone(radius=c.model.mu * height, height=height, sections=32)
    # trimesh's cone has its base at z = 0 and apex at z = height: shifted down by its
    # height, the apex sits on the contact point and the cone opens along −n (into the object)
    vertices = np.asarray(cone.vertices) - [0, 0, height]
    meshes.append(
        Mesh(
            f"contact {i}/cone",
            "cone",
            vertices @ R.T + p,
            np.asarray(cone.faces),
            color,
            0.3,
            f"{label}: friction cone",
        )
    )
    for axis, name in enumerate("lmn"):
        arrows.append(
            Arrow(
                f"contact {i}/{name}",
                "frame",
                p,
                0.2 * size * R[:, axis],
                COLORS[name],
                f"{label}: axis {name}",
                radius=0.006 * size,
            )
        )
    if components is not None and scale is not None:
        force = _contact_force(c, components)
        # from the contact point into the object: the finger pushes the object along f
        arrows.append(
            Arrow(
                f"contact {i}/force",
                "force",
                p,
                scale * force,
                color,
                f"{label}: |f| = {np.linalg.norm(force):.3g} N, f_n = {-components[2]:.3g} N",
                radius=0.015 * size,
            )
        )
    if isinstance(c.model, RollingContact):
        # the fingertip's centre of curvature lies at p + r_f n (RollingContact)
        r = 1.0 / float(np.max(np.linalg.eigvalsh(c.model.finger_curvature)))
        sphere = trimesh.creation.icosphere(subdivisions=3, radius=r)
        meshes.append(
            Mesh(
                f"contact {i}/tip",
                "tip",
                np.asarray(sphere.vertices) + p + r * n,
                np.asarray(sphere.faces),
                COLORS["tip"],
                0.3,
                f"{label}: fingertip radius {1000 * r:.3g} mm",
            )
        )
    if isinstance(c.model, (SoftFinger, SoftCurvedContact)) or c.model.stiffness is not None:
        pad = trimesh.creation.cylinder(radius=0.15 * size, height=0.02 * size, sections=32)
        meshes.append(
            Mesh(
                f"contact {i}/pad",
                "pad",
                np.asarray(pad.vertices) @ R.T + p + 0.01 * size * n,
                np.asarray(pad.faces),
                COLORS["pad"],
                0.6,
                f"{label}: soft pad",
            )
        )
    return meshes, arrows


def _rigid_markers(stiffness, size) -> list[Mesh]:
    """Flat discs at O across each rigidly blocked direction (translation or rotation part)."""
    out = []
    for j, w in enumerate(np.asarray(stiffness.rigid).T):
        direction, what = _dominant(w, size)
        disc = trimesh.creation.cylinder(radius=0.3 * size, height=0.01 * size, sections=32)
        R = _frame_along(direction)
        out.append(
            Mesh(
                f"rigid {j}",
                "rigid",
                np.asarray(disc.vertices) @ R.T + stiffness.origin,
                np.asarray(disc.faces),
                COLORS["rigid"],
                0.5,
                f"rigid {what} along {np.round(direction, 3).tolist()}",
            )
        )
    return out


def _free_arrows(stiffness, size) -> list[Arrow]:
    """Double arrows along free translations; for free rotations the axis with an arc."""
    out = []
    for j, w in enumerate(np.asarray(stiffness.free).T):
        t, r = w[:3], w[3:]
        if np.linalg.norm(r) > 1e-9:
            axis = r / np.linalg.norm(r)
            # a twist [v; ω] rotates about the line through O + ω×v/|ω|² along ω
            point = stiffness.origin + np.cross(r, t) / float(r @ r)
            out.append(
                Arrow(
                    f"free {j}",
                    "free",
                    point - 0.6 * size * axis,
                    1.2 * size * axis,
                    COLORS["free"],
                    f"free rotation about {np.round(axis, 3).tolist()}",
                    radius=0.01 * size,
                    both_ends=True,
                )
            )
            out += _arc(f"free {j}", point, axis, 0.35 * size, 0.008 * size)
        else:
            axis = t / np.linalg.norm(t)
            out.append(
                Arrow(
                    f"free {j}",
                    "free",
                    stiffness.origin - 0.6 * size * axis,
                    1.2 * size * axis,
                    COLORS["free"],
                    f"free translation along {np.round(axis, 3).tolist()}",
                    radius=0.01 * size,
                    both_ends=True,
                )
            )
    return out


def _arc(name, center, axis, radius, thickness) -> list[Arrow]:
    """A 3/4 circle about ``axis`` drawn as short arrows, the last with a head."""
    R = _frame_along(axis)
    angles = np.linspace(0.0, 1.5 * np.pi, 13)
    points = [center + radius * (R[:, 0] * np.cos(a) + R[:, 1] * np.sin(a)) for a in angles]
    return [
        Arrow(
            f"{name}/arc {k}", "free", a, b - a, COLORS["free"], "free rotation", radius=thickness
        )
        for k, (a, b) in enumerate(zip(points[:-1], points[1:]))
    ]


def _ghost(proxy, mode, origin, size) -> tuple[Mesh, list[Arrow]]:
    """The object (or its stand-in) and O's axes displaced along the softest mode [δp; δθ].

    The displacement is scaled to GHOST_FRACTION·size (|δp| + size·|δθ|); the rotation is
    applied exactly, exp(ε δθ), about O.
    """
    vertices, faces = proxy
    mode = np.asarray(mode, float)
    eps = GHOST_FRACTION * size / (np.linalg.norm(mode[:3]) + size * np.linalg.norm(mode[3:]))
    R = pin.exp3(eps * mode[3:])
    moved = origin + eps * mode[:3] + (vertices - origin) @ R.T
    text = f"displaced along the softest mode {np.round(mode, 3).tolist()}"
    mesh = Mesh("softest mode", "ghost", moved, faces, COLORS["ghost"], 0.2, f"object {text}")
    return mesh, _axes("softest mode", origin + eps * mode[:3], R, size, "ghost", f"O {text}")


def _axes(name, origin, R, size, kind, text) -> list[Arrow]:
    """Three arrows along the columns x, y, z of R from ``origin``, 0.5·size long."""
    return [
        Arrow(
            f"{name}/{axis}",
            kind,
            np.asarray(origin, float),
            0.5 * size * R[:, j],
            COLORS["ghost"] if kind == "ghost" else COLORS["lmn"[j]],
            f"{text}: axis {axis}",
            radius=0.008 * size,
        )
        for j, axis in enumerate("xyz")
    ]


def _dominant(w, size) -> tuple[np.ndarray, str]:
    """The translation or rotation part of a motion, whichever moves points at L more."""
    t, r = w[:3], w[3:]
    if np.linalg.norm(t) >= size * np.linalg.norm(r):
        return t / np.linalg.norm(t), "translation"
    return r / np.linalg.norm(r), "rotation"


def _frame_along(z) -> np.ndarray:
    """A rotation (3, 3) whose third column is the unit vector z."""
    z = np.asarray(z, float) / np.linalg.norm(z)
    helper = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _arrow_mesh(start, vector, radius, both_ends) -> tuple[np.ndarray, np.ndarray]:
    start, vector = np.asarray(start, float), np.asarray(vector, float)
    length = float(np.linalg.norm(vector))
    if length == 0.0:
        sphere = trimesh.creation.icosphere(subdivisions=1, radius=radius)
        return np.asarray(sphere.vertices) + start, np.asarray(sphere.faces)
    R = _frame_along(vector)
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


# -- the panel -------------------------------------------------------------------------------
def _panel(
    grasp, f, stiffness, external_wrench, balance_tol, alphas, slip
) -> list[tuple[str, str]]:
    lines = [
        ("hand", f"{Path(str(grasp.hand.path)).name} ({grasp.hand.nv} joints)"),
        (
            "contacts",
            ", ".join(sorted({type(c.model).__name__ for c in grasp.contacts}))
            + f" × {len(grasp.contacts)}, {grasp.nc} components",
        ),
        ("object origin O [m]", np.array2string(np.asarray(grasp.object_origin), precision=4)),
        ("stability", "stable" if stiffness.is_stable else "UNSTABLE"),
    ]
    try:
        lines.append(("critical load factor", f"{stiffness.critical_load:.4g}"))
    except GraspinError as exc:
        lines.append(("critical load factor", f"not computed ({type(exc).__name__})"))
    if stiffness.eigenvalues.size:
        mode = np.round(stiffness.modes[:, 0], 3).tolist()
        lines.append(("softest eigenvalue", f"{stiffness.eigenvalues[0]:.4g} along {mode}"))
    lines.append(
        ("rigid / free directions", f"{stiffness.rigid.shape[1]} / {stiffness.free.shape[1]}")
    )
    for i, a in enumerate(alphas):
        lines.append((f"contact {i} used friction α", f"{a:.3g}"))
    if f is not None and slip:
        for label, d in SLIP_DIRECTIONS:
            try:
                result = passive_slip(
                    grasp,
                    f,
                    np.array(d, float),
                    external_wrench=external_wrench,
                    balance_tol=balance_tol,
                )
                unit = "N" if label.startswith("force") else "N·m"
                value = (
                    "never slips"
                    if math.isinf(result.load)
                    else f"{result.load:.4g} {unit} (contact {result.contact}, {result.event})"
                )
            except SingularGraspError:
                value = "not resisted"
            except GraspinError as exc:
                value = f"not computed ({type(exc).__name__})"
            lines.append((f"slip margin {label}", value))
    return lines
