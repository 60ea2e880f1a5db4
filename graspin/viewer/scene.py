"""A backend-neutral 3-D scene of a grasp: triangle meshes, arrows, ellipsoids and panel numbers.

Everything is in the hand's base frame [m]. The scene is plain data: :mod:`graspin.viewer.html`
writes it as a self-contained HTML file and :mod:`graspin.viewer.live` sends it to a meshcat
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

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import trimesh
from numpy.typing import ArrayLike

from graspin import RollingContact, SingularGraspError, SoftCurvedContact, SoftFinger, friction_used
from graspin.tolerances import DEFAULT_BALANCE_TOL
from graspin.viewer.compliance import (
    axes_arrows,
    compliance_ellipsoids,
    free_arrows,
    rigid_markers,
    softest_mode_ghost,
)
from graspin.viewer.panel import panel_lines
from graspin.viewer.parts import COLORS, Arrow, Ellipsoid, Mesh, alpha_color
from graspin.viewer.tessellation import hand_surfaces, shape_surface

if TYPE_CHECKING:
    from graspin import Grasp, GraspStiffness, Hand
    from graspin.contacts.shapes import Shape

__all__ = ["ARROW_FRACTION", "Scene", "build_scene", "force_scale", "hand_meshes"]

#: The longest force arrow is this fraction of the grasp's size (grasp.link_size).
ARROW_FRACTION = 0.8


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
        view_direction: unit vector (3,) from O toward the viewer's eye: from the hand toward
            the object (the view into the palm), raised and turned a little to the side.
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
    view_direction: np.ndarray = field(default_factory=lambda: np.array([1.0, 1.0, 1.0]) / 3**0.5)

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


def force_scale(grasp: Grasp, forces: ArrayLike) -> float | None:
    """Arrow length per newton [m/N]: the largest contact force draws ARROW_FRACTION·L.

    L is ``grasp.link_size``; None when every contact force is zero.
    """
    f = np.asarray(forces, dtype=float)
    largest = max(float(np.linalg.norm(_contact_force(c, f[s]))) for c, s in _pairs(grasp))
    if largest == 0.0:
        return None
    return ARROW_FRACTION * grasp.link_size / largest


# -- the hand --------------------------------------------------------------------------------
def hand_meshes(hand: Hand, q: ArrayLike, *, visual: bool = True) -> list[Mesh]:
    """The hand's geometry at configuration q as meshes (kind "hand").

    See :func:`graspin.viewer.tessellation.hand_surfaces`: the visual geometry where the hand's
    file has it (and ``visual``), else the collision geometry.
    """
    return [
        Mesh(f"hand/{name}", "hand", vertices, faces, COLORS["hand"], 1.0, text)
        for name, text, vertices, faces in hand_surfaces(hand, q, visual=visual)
    ]


# -- the scene -------------------------------------------------------------------------------
def build_scene(
    grasp: Grasp,
    forces: ArrayLike | None = None,
    *,
    stiffness: GraspStiffness | None = None,
    external_wrench: ArrayLike | None = None,
    balance_tol: float = DEFAULT_BALANCE_TOL,
    object: Shape | trimesh.Trimesh | None = None,  # noqa: A002 (the grasp file's name)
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
        vertices, faces = shape_surface(object)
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
    meshes += rigid_markers(stiffness, size)
    arrows += free_arrows(stiffness, size)
    arrows += axes_arrows("O", origin, np.eye(3), size, "axes", "object frame O")
    if stiffness.modes.shape[1]:
        if proxy is None:
            box = trimesh.creation.box(extents=[0.8 * size] * 3)
            proxy = (np.asarray(box.vertices) + origin, np.asarray(box.faces))
        ghost, ghost_axes = softest_mode_ghost(proxy, stiffness.modes[:, 0], origin, size)
        meshes.append(ghost)
        arrows += ghost_axes
    if scale is not None:
        legend.insert(0, ("force arrows", f"1 N = {1000 * scale:.3g} mm"))
    legend.append(("used friction α", "green 0, yellow 0.5, red 1, purple > 1"))
    panel = panel_lines(grasp, f, stiffness, external_wrench, balance_tol, alphas, slip) + panel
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
        _view_direction(meshes, origin),
    )


def _view_direction(meshes, origin) -> np.ndarray:
    """From the hand's centroid toward O, turned 30° about z and raised 25° (unit, (3,))."""
    hand = [m.vertices for m in meshes if m.kind == "hand"]
    v = origin - np.vstack(hand).mean(axis=0) if hand else np.array([1.0, 0.0, 0.0])
    v = np.array([v[0], v[1], 0.0])
    if np.linalg.norm(v) < 1e-12:  # the object straight above or below the hand
        v = np.array([1.0, 0.0, 0.0])
    v /= np.linalg.norm(v)
    side = np.cross([0.0, 0.0, 1.0], v)
    d = np.cos(np.radians(25)) * (np.cos(np.radians(30)) * v + np.sin(np.radians(30)) * side)
    return d + [0.0, 0.0, np.sin(np.radians(25))]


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
                radius=0.01 * size,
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
                radius=0.035 * size,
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
