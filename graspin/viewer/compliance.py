"""The grasp's compliance drawn at O: ellipsoids, rigid and free directions, the softest mode.

Cutkosky & Wright's compliance is K⁻¹ on the resisted motions
(:attr:`graspin.GraspStiffness.compliance`, zero on the rigidly blocked and free ones): its
translational and rotational 3×3 blocks give the ellipsoids; the free motions are drawn as
double arrows (translations) or an axis with an arc (rotations), the rigid ones as flat discs;
a ghost shows the object moved along the softest mode.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
import trimesh
from numpy.typing import ArrayLike

from graspin.viewer.parts import COLORS, Arrow, Ellipsoid, Mesh
from graspin.viewer.tessellation import frame_along

if TYPE_CHECKING:
    from graspin import GraspStiffness

__all__ = [
    "axes_arrows",
    "compliance_ellipsoids",
    "free_arrows",
    "rigid_markers",
    "softest_mode_ghost",
]

#: The largest semi-axis of each compliance ellipsoid is this fraction of the grasp's size.
ELLIPSOID_FRACTION = 0.5
#: The ghost's largest displacement (|δp| + size·|δθ|) as a fraction of the grasp's size.
GHOST_FRACTION = 0.3


def compliance_ellipsoids(stiffness: GraspStiffness, size: float) -> tuple[Ellipsoid, ...]:
    """The translational and rotational compliance ellipsoids at O.

    The compliance C = K⁻¹ on the resisted motions (zero on the rigid and free ones,
    :attr:`graspin.GraspStiffness.compliance`); each 3×3 diagonal block's symmetric part gives
    the axes (eigenvectors) and the compliances (eigenvalues). The load is chosen so that the
    largest semi-axis draws ELLIPSOID_FRACTION·size. A block that is zero (every translation, or
    every rotation, rigid or free) gives no ellipsoid: its compliance compared as the motion of a
    point at distance ``size`` (λ_t against λ_r·size²) is below 1e-9 of the other block's, which
    leaves out rounding noise.

    Args:
        stiffness: the grasp's stiffness.
        size: the grasp's size L [m].

    Raises:
        SingularGraspError: K is singular on the resisted motions (no compliance).
    """
    C = stiffness.compliance
    blocks = []
    for kind, block, unit_length in (
        ("translation", C[:3, :3], 1.0),
        ("rotation", C[3:, 3:], size),  # a rotation θ draws as the arc size·θ
    ):
        values, vectors = np.linalg.eigh(0.5 * (block + block.T))
        blocks.append((kind, values, vectors, unit_length))
    # a point at distance size moves λ_t F under a force F and λ_r size² F under the moment F·size
    reach = [float(np.max(np.abs(v))) * u**2 for _, v, _, u in blocks]
    out = []
    for (kind, values, vectors, unit_length), r in zip(blocks, reach):
        if not r > 1e-9 * max(reach):
            continue
        largest = float(np.max(np.abs(values)))
        load = ELLIPSOID_FRACTION * size / (largest * unit_length)
        semi = np.maximum(np.abs(values) * load * unit_length, 0.02 * size)
        name = f"{'translational' if kind == 'translation' else 'rotational'} compliance"
        out.append(
            Ellipsoid(name, kind, np.array(stiffness.origin, float), vectors, values, load, semi)
        )
    return tuple(out)


def rigid_markers(stiffness: GraspStiffness, size: float) -> list[Mesh]:
    """Flat discs at O across each rigidly blocked direction (translation or rotation part)."""
    out = []
    for j, w in enumerate(np.asarray(stiffness.rigid).T):
        direction, what = _dominant(w, size)
        disc = trimesh.creation.cylinder(radius=0.3 * size, height=0.01 * size, sections=32)
        R = frame_along(direction)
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


def free_arrows(stiffness: GraspStiffness, size: float) -> list[Arrow]:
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
    R = frame_along(axis)
    angles = np.linspace(0.0, 1.5 * np.pi, 13)
    points = [center + radius * (R[:, 0] * np.cos(a) + R[:, 1] * np.sin(a)) for a in angles]
    return [
        Arrow(
            f"{name}/arc {k}", "free", a, b - a, COLORS["free"], "free rotation", radius=thickness
        )
        for k, (a, b) in enumerate(zip(points[:-1], points[1:]))
    ]


def softest_mode_ghost(
    proxy: tuple[np.ndarray, np.ndarray], mode: ArrayLike, origin: ArrayLike, size: float
) -> tuple[Mesh, list[Arrow]]:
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
    mesh = Mesh("softest mode", "ghost", moved, faces, COLORS["ghost"], 0.15, f"object {text}")
    return mesh, axes_arrows("softest mode", origin + eps * mode[:3], R, size, "ghost", f"O {text}")


def axes_arrows(
    name: str, origin: ArrayLike, R: np.ndarray, size: float, kind: str, text: str
) -> list[Arrow]:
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
