"""The result of a stiffness design: Kq, the K it gives, and what it could not reach and why."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspin.design.target import StiffnessTarget
from graspin.mechanics.stiffness import GraspStiffness


@dataclass(frozen=True)
class Unreached:
    """A target component that the design misses, with the reason.

    Attributes:
        component: e.g. ``K[θx,θx]`` (entry of Dᵗ K D between two target directions), or
            ``Kq`` for a joint stiffness that is not positive definite.
        target: the wanted value (nan for ``Kq``).
        achieved: the value reached (the smallest eigenvalue for ``Kq``).
        reason: why no joint stiffness of the structure reaches it.
    """

    component: str
    target: float
    achieved: float
    reason: str


@dataclass(frozen=True)
class StiffnessDesign:
    """Joint stiffness designed for a target grasp stiffness.

    What :func:`graspin.design_joint_stiffness` returns.

    Attributes:
        joint_stiffness: the designed Kq (nv, nv) [N·m/rad, N/m].
        joint_names: the hand's joint names, in Kq's order.
        target: the target, about the grasp's object origin.
        achieved: Dᵗ K D (d, d) with the designed Kq.
        residual: achieved − target stiffness (d, d).
        relative_residual: ‖W ∘ residual‖ / ‖W ∘ target‖ (W the weights).
        block_residuals: the same per block: ``translation``, ``coupling``, ``rotation`` for
            a full target, ``directions`` for a partial one.
        reached: True when relative_residual ≤ tol and Kq is positive definite (whether
            the designed grasp is stable is ``stiffness.is_stable``, also in ``summary``).
        unreachable: what was not reached and why (empty when ``reached``).
        stiffness: the grasp stiffness with the designed Kq (from
            :func:`graspin.mechanics.stiffness.grasp_stiffness`), None when Kq is not
            positive definite.
        structure: ``diagonal``, ``block`` or ``full``.
        method: ``least_squares`` or ``cct`` (Chen & Kao's conservative congruence).
        map_rank: rank of the map from the structure's parameters to the target components
            at the design (how many independent components Kq can move).
        components: number of independent target components (d(d+1)/2 for a symmetric one).
        rigid: motions (6, r) the rigid contacts block: K there is infinite whatever Kq.
        free: motions (6, k) that move no contact: K there is the geometric term only.
        cartesian_stiffness: the CCT path's per-finger Cartesian stiffness Kp (nc, nc), or
            None.
        iterations: solver iterations (0 for the CCT path).
        tol: the relative tolerance ``reached`` used.
        forces: the contact forces of the design (nc,) (given or chosen), or None.
    """

    joint_stiffness: np.ndarray
    joint_names: tuple[str, ...]
    target: StiffnessTarget
    achieved: np.ndarray
    residual: np.ndarray
    relative_residual: float
    block_residuals: dict[str, float]
    reached: bool
    unreachable: tuple[Unreached, ...]
    stiffness: GraspStiffness | None
    structure: str
    method: str
    map_rank: int
    components: int
    rigid: np.ndarray
    free: np.ndarray
    cartesian_stiffness: np.ndarray | None
    iterations: int
    tol: float
    forces: np.ndarray | None = None

    @property
    def gains(self) -> dict[str, float]:
        """The diagonal of Kq by joint name [N·m/rad, N/m]."""
        return dict(zip(self.joint_names, np.diag(self.joint_stiffness).tolist()))

    def summary(self) -> str:
        """One line: reached or not, the residual, and the first reason when not."""
        unstable = ""
        if self.stiffness is not None and not self.stiffness.is_stable:
            unstable = "; the designed grasp is NOT stable at these forces"
        if self.reached:
            return (
                f"target reached by {self.method} ({self.structure} Kq): relative residual "
                f"{self.relative_residual:.2e}{unstable}"
            )
        first = self.unreachable[0]
        return (
            f"target NOT reached ({self.structure} Kq, {self.method}): relative residual "
            f"{self.relative_residual:.2e}; {len(self.unreachable)} components missed, e.g. "
            f"{first.component}: {first.reason}{unstable}"
        )
