"""K(Kq): the grasp stiffness as a function of the joint stiffness, with its exact derivative.

K = P (PᵗL_xxP − [PᵗL_xq, PᵗAxᵗ] M⁻¹ [L_qx P; Ax P]) Pᵗ with M = [[Kq + L_qq⁰, Aqᵗ], [Aq, −C]]
(:mod:`graspin.mechanics.equations`): only M depends on Kq, and through its top-left block, so
with Y = M⁻¹ [L_qx P; Ax P] and Z = [PᵗL_xq, PᵗAxᵗ] M⁻¹, both from one LU factorisation,

    ∂K/∂Kq[i, j] = P Z[:, i] Y[j, :] Pᵗ.

The constraints, the geometric terms and the rigid/free motions do not depend on Kq and are
computed once. Kq is linear in the design parameters θ (:class:`Structure`): Kq = Σ θ_p B_p.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from graspin.exceptions import InvalidInputError, SingularGraspError
from graspin.mechanics.equations import kkt_matrix, null_space, reduce_constraints
from graspin.mechanics.geometric import geometric_terms, hand_jacobian

if TYPE_CHECKING:
    from graspin.grasp import Grasp

#: The structures of Kq a design can choose from.
STRUCTURES = ("diagonal", "block", "full")


@dataclass(frozen=True)
class Structure:
    """Which entries of Kq are design parameters: Kq[I_p, J_p] = Kq[J_p, I_p] = θ_p.

    Attributes:
        name: ``diagonal``, ``block`` (per finger) or ``full``.
        rows, cols: the index pairs (I_p ≤ J_p), shape (p,) each.
    """

    name: str
    rows: np.ndarray
    cols: np.ndarray

    @classmethod
    def of(cls, name: str, grasp: Grasp) -> Structure:
        """The parameters of structure ``name`` for ``grasp``'s hand (block: per finger)."""
        nv = grasp.hand.nv
        if name == "diagonal":
            pairs = [(i, i) for i in range(nv)]
        elif name == "full":
            pairs = [(i, j) for i in range(nv) for j in range(i, nv)]
        elif name == "block":
            group = {i: (i,) for i in range(nv)}  # a joint on no finger keeps its own gain
            for finger in grasp.hand.fingers:
                for i in finger.velocity_indices:
                    group[i] = tuple(sorted(finger.velocity_indices))
            pairs = sorted({(i, j) for g in group.values() for i in g for j in g if i <= j})
        else:
            raise InvalidInputError(f"structure must be one of {STRUCTURES}, got {name!r}")
        rows, cols = (np.array(v, dtype=int) for v in zip(*pairs))
        return cls(name, rows, cols)

    @property
    def size(self) -> int:
        """The number of parameters."""
        return int(self.rows.size)

    @property
    def diagonal(self) -> np.ndarray:
        """Boolean mask (p,): the parameters on Kq's diagonal."""
        return self.rows == self.cols

    def matrix(self, theta: np.ndarray, nv: int) -> np.ndarray:
        """Kq (nv, nv) of the parameters θ (p,)."""
        Kq = np.zeros((nv, nv))
        Kq[self.rows, self.cols] = theta
        Kq[self.cols, self.rows] = theta
        return Kq

    def parameters(self, Kq: np.ndarray) -> np.ndarray:
        """θ (p,): the entries of Kq that this structure keeps."""
        return np.asarray(Kq)[self.rows, self.cols].copy()


def force_terms(
    grasp: Grasp, forces: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The geometric blocks (L_qq⁰, L_xq, L_qx, L_xx) at ``forces``; zero blocks without forces."""
    if forces is not None and np.any(forces != 0):
        return geometric_terms(grasp, forces)
    nv = grasp.hand.nv
    return np.zeros((nv, nv)), np.zeros((6, nv)), np.zeros((nv, 6)), np.zeros((6, 6))


class StiffnessMap:
    """K(Kq) of one grasp at fixed contact forces, restricted to target directions D.

    Args:
        grasp: the grasp (its Kq is not used).
        forces: checked contact forces (nc,) or None.
        directions: D (6, d): :meth:`evaluate` returns Dᵗ K D and its derivatives.
    """

    def __init__(self, grasp: Grasp, forces: np.ndarray | None, directions: np.ndarray) -> None:
        self.nv = grasp.hand.nv
        # a zero-length spring's finger point moves with the forces (graspin.mechanics.geometric)
        self.cons = reduce_constraints(
            hand_jacobian(grasp, forces), -grasp.G.T, grasp.compliance, grasp.rigid_components
        )
        self.free = null_space(grasp.G.T)
        self.Lqq0, Lxq, Lqx, Lxx = force_terms(grasp, forces)
        P = self.cons.feasible
        self.D = np.asarray(directions, dtype=float)
        self.DP = self.D.T @ P  # (d, m)
        self.right = np.vstack([Lqx @ P, self.cons.Ax @ P])  # (n, m)
        self.left = np.hstack([P.T @ Lxq, P.T @ self.cons.Ax.T])  # (m, n)
        self.Kxx = self.DP @ (P.T @ Lxx @ P) @ self.DP.T

    def evaluate(
        self, Kq: np.ndarray, structure: Structure | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Dᵗ K D (d, d) at Kq and, with a structure, its derivatives (p, d, d) in θ.

        Raises:
            SingularGraspError: the linearised equations are singular at this Kq.
        """
        # scipy.linalg is imported on the first evaluation, not on ``import graspin``
        import scipy.linalg

        M = kkt_matrix(Kq + self.Lqq0, self.cons.Aq, self.cons.C)
        try:
            lu = scipy.linalg.lu_factor(M, check_finite=False)
        except (ValueError, np.linalg.LinAlgError) as exc:  # pragma: no cover - LAPACK detail
            raise SingularGraspError(f"the linearised grasp equations are singular: {exc}") from exc
        if not np.all(np.isfinite(lu[0])) or np.min(np.abs(np.diag(lu[0]))) == 0:
            raise SingularGraspError(
                "the linearised grasp equations are singular at this joint stiffness (a "
                "finger is singular or its contact forces make it buckle)"
            )
        Y = scipy.linalg.lu_solve(lu, self.right, check_finite=False)  # (n, m)
        Z = scipy.linalg.lu_solve(lu, self.left.T, trans=1, check_finite=False).T  # (m, n)
        K = self.Kxx - self.DP @ (self.left @ Y) @ self.DP.T
        if structure is None:
            return K, None
        ZD = self.DP @ Z[:, : self.nv]  # (d, nv)
        YD = Y[: self.nv] @ self.DP.T  # (nv, d)
        rows, cols = structure.rows, structure.cols
        dK = np.einsum("ap,pb->pab", ZD[:, rows], YD[cols])
        off = rows != cols  # Kq[i, j] and Kq[j, i] are one parameter
        dK[off] += np.einsum("ap,pb->pab", ZD[:, cols[off]], YD[rows[off]])
        return K, dK
