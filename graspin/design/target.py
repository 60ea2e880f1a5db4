"""What stiffness a design asks for: a full K, a compliance, a compliance centre, or directions.

A target is a set of object motions D (6 × d, columns of unit length, [m; rad]) and the
stiffness wanted on them, K_d = Dᵗ K D (d × d). D = I asks for the whole 6 × 6 K; fewer columns
leave the other motions to the designer. The compliance centre (Whitney's remote centre of
compliance) is the point c about which translations and rotations decouple: K_c =
diag(R diag(k_t) Rᵗ, R diag(k_r) Rᵗ). About the object origin O it is Aᵗ K_c A with
A = [[I, −[c − O]×], [0, I]] (a twist about O moves the point c by δp − [c − O]× δθ).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from graspin.exceptions import InvalidInputError
from graspin.spatial import skew
from graspin.validation import finite_array, readonly

#: Names of the six object motions (twist components about O, world axes).
MOTION_NAMES = ("x", "y", "z", "θx", "θy", "θz")


def point_transform(point: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """A (6, 6): the twist about ``point`` of the rigid motion with twist δx about ``origin``."""
    A = np.eye(6)
    A[:3, 3:] = -skew(np.asarray(point, dtype=float) - np.asarray(origin, dtype=float))
    return A


def stiffness_about(K_point: np.ndarray, point: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """K about ``origin`` of a stiffness ``K_point`` (6, 6) given about ``point``."""
    A = point_transform(point, origin)
    return A.T @ K_point @ A


def compliance_centre(K: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, float]:
    """The point where K (about ``origin``) comes nearest to decoupling, and what coupling is left.

    About c = O + r the coupling block of K is K_tt [r]× + K_tr (see :func:`stiffness_about`);
    r minimises its Frobenius norm (a linear least-squares problem in r).

    Returns:
        (c, coupling): the point [m] (3,), and the coupling left there, ‖K_tr(c)‖ /
        sqrt(‖K_tt‖ ‖K_rr‖) (0 for an exact compliance centre; nan when K_tt or K_rr is zero).
    """
    K = np.asarray(K, dtype=float)
    Ktt, Ktr, Krr = K[:3, :3], K[:3, 3:], K[3:, 3:]
    # column j of K_tt [r]× is K_tt (r × e_j) = −K_tt [e_j]× r
    A = np.vstack([-Ktt @ skew(e) for e in np.eye(3)])
    b = -np.concatenate([Ktr[:, j] for j in range(3)])
    r = np.linalg.lstsq(A, b, rcond=None)[0]
    scale = np.sqrt(np.linalg.norm(Ktt) * np.linalg.norm(Krr))
    left = Ktt @ skew(r) + Ktr
    coupling = float(np.linalg.norm(left) / scale) if scale > 0 else float("nan")
    return np.asarray(origin, dtype=float) + r, coupling


@dataclass(frozen=True)
class StiffnessTarget:
    """The stiffness a design asks for: K_d = Dᵗ K D on the object motions D.

    Build it with :meth:`full`, :meth:`from_compliance`, :meth:`centre` or
    :meth:`directions`. A target given about a point (:meth:`centre`) is moved to the grasp's
    object origin by :meth:`about`.

    Attributes:
        directions: D (6, d), unit columns [m; rad] (twists about O, world axes).
        stiffness: K_d (d, d), the wanted stiffness on them (mixed units, as K).
        labels: a name per direction (``x`` … ``θz`` for the full K).
        point: the point the target was given about, or None for the object origin.
    """

    directions: np.ndarray
    stiffness: np.ndarray
    labels: tuple[str, ...]
    point: np.ndarray | None = None

    @classmethod
    def full(cls, K: ArrayLike) -> StiffnessTarget:
        """The whole 6 × 6 stiffness K about the object origin [N/m, N, N·m/rad]."""
        K = finite_array("target stiffness", K, (6, 6))
        return cls(readonly(np.eye(6)), readonly(K), MOTION_NAMES)

    @classmethod
    def from_compliance(cls, compliance: ArrayLike) -> StiffnessTarget:
        """The stiffness whose inverse is ``compliance`` (6, 6, invertible) about O."""
        C = finite_array("target compliance", compliance, (6, 6))
        s = np.linalg.svd(C, compute_uv=False)
        if not s[-1] > 1e-12 * s[0]:
            raise InvalidInputError(
                f"target compliance must be invertible, got singular values {s.tolist()}; "
                "give the stiffness on the directions that matter (StiffnessTarget.directions)"
            )
        return cls.full(np.linalg.inv(C))

    @classmethod
    def centre(
        cls,
        point: ArrayLike,
        translational: ArrayLike,
        rotational: ArrayLike,
        axes: ArrayLike | None = None,
    ) -> StiffnessTarget:
        """A compliance centre at ``point`` with principal stiffnesses along ``axes``.

        Args:
            point: the compliance centre c [m] (3,).
            translational: the principal translational stiffnesses (3,) [N/m], > 0.
            rotational: the principal rotational stiffnesses (3,) [N·m/rad], > 0.
            axes: rotation matrix (3, 3) whose columns are the principal axes (default: world).
        """
        c = finite_array("compliance centre", point, (3,))
        kt = finite_array("translational stiffnesses", translational, (3,))
        kr = finite_array("rotational stiffnesses", rotational, (3,))
        for name, k in (("translational", kt), ("rotational", kr)):
            if not np.all(k > 0):
                raise InvalidInputError(
                    f"{name} stiffnesses of a compliance centre must be > 0, got {k.tolist()}"
                )
        R = np.eye(3) if axes is None else finite_array("axes", axes, (3, 3))
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise InvalidInputError(f"axes must be a rotation matrix, got {R.tolist()}")
        K = np.zeros((6, 6))
        K[:3, :3] = R @ np.diag(kt) @ R.T
        K[3:, 3:] = R @ np.diag(kr) @ R.T
        return cls(readonly(np.eye(6)), readonly(K), MOTION_NAMES, readonly(c))

    @classmethod
    def directions_of(
        cls, directions: ArrayLike, stiffness: ArrayLike, labels: tuple[str, ...] | None = None
    ) -> StiffnessTarget:
        """The stiffness (d, d) wanted on d object motions ``directions`` (6, d); others free."""
        D = np.atleast_2d(finite_array("target directions", directions))
        if D.shape[0] != 6 and D.shape[-1] == 6:
            D = D.T
        if D.ndim != 2 or D.shape[0] != 6 or not 1 <= D.shape[1] <= 6:
            raise InvalidInputError(
                f"target directions must have shape (6, d) with 1 <= d <= 6, got {D.shape}"
            )
        norms = np.linalg.norm(D, axis=0)
        if not np.all(norms > 0):
            raise InvalidInputError("target directions must be nonzero motions [m; rad]")
        D = D / norms
        if np.linalg.matrix_rank(D, tol=1e-9) < D.shape[1]:
            raise InvalidInputError("target directions must be independent motions")
        d = D.shape[1]
        Kd = finite_array("target stiffness", stiffness)
        if Kd.shape != (d, d):
            raise InvalidInputError(
                f"target stiffness on {d} directions must have shape ({d}, {d}), got {Kd.shape}"
            )
        if labels is None:
            labels = tuple(f"d{i}" for i in range(d))
        if len(labels) != d:
            raise InvalidInputError(f"need {d} labels for {d} directions, got {len(labels)}")
        return cls(readonly(D), readonly(Kd), tuple(labels))

    def about(self, origin: ArrayLike) -> StiffnessTarget:
        """The same target with its stiffness about ``origin`` (the grasp's object origin)."""
        if self.point is None:
            return self
        K = stiffness_about(np.asarray(self.stiffness), self.point, np.asarray(origin))
        return StiffnessTarget(readonly(np.eye(6)), readonly(K), MOTION_NAMES, None)

    @property
    def size(self) -> int:
        """The number d of target directions."""
        return int(self.directions.shape[1])
