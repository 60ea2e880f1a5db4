"""The parts of a scene: triangle meshes, arrows and ellipsoids, their colours and α's colour map.

Everything is in the hand's base frame [m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from graspin.viewer.tessellation import arrow_surface

__all__ = ["ALPHA_STOPS", "COLORS", "SLIPPING_COLOR", "Arrow", "Ellipsoid", "Mesh", "alpha_color"]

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
            *arrow_surface(self.start, self.vector, self.radius, self.both_ends),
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
