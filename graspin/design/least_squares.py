"""The least-squares design: Kq of a given structure that brings Dᵗ K(Kq) D nearest the target.

Minimise ½‖r(θ)‖² with r = vec(W ∘ (Dᵗ K(θ) D − K_d)), W the weights, over the parameters θ of
the structure (:class:`graspin.design.stiffness_map.Structure`) with the gain bounds
k_min ≤ Kq[i, i] ≤ k_max on the diagonal entries. K is nonlinear in Kq (a Schur complement),
so this is a bounded nonlinear least-squares problem; its Jacobian is exact
(:class:`graspin.design.stiffness_map.StiffnessMap`). The solver is a projected
Levenberg–Marquardt method: each step solves min ‖J δ + r‖² + μ‖δ‖² (through the SVD of J; as
the bounded problem k_min ≤ θ + δ ≤ k_max by scipy's BVLS when that step leaves the bounds),
and is accepted when it lowers ‖r‖,
in parameters scaled by the starting gains so that revolute and prismatic joints compare.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspin.design.stiffness_map import StiffnessMap, Structure
from graspin.exceptions import SingularGraspError


@dataclass(frozen=True)
class LeastSquaresProblem:
    """The design problem in the parameters θ of a structure.

    Attributes:
        map: K(Kq) on the target directions.
        structure: the parameters.
        target: K_d (d, d).
        weights: W (d, d).
        lower, upper: bounds on θ (p,) (±inf off the diagonal).
        scale: the parameter scale (p,), > 0.
        nv: the number of joints.
    """

    map: StiffnessMap
    structure: Structure
    target: np.ndarray
    weights: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    scale: np.ndarray
    nv: int

    def residual(self, theta: np.ndarray) -> np.ndarray:
        """r(θ) = vec(W ∘ (Dᵗ K D − K_d)), shape (d²,)."""
        K, _ = self.map.evaluate(self.structure.matrix(theta, self.nv))
        return (self.weights * (K - self.target)).ravel()

    def residual_and_jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """r(θ) and ∂r/∂θ of shape (d², p)."""
        K, dK = self.map.evaluate(self.structure.matrix(theta, self.nv), self.structure)
        r = (self.weights * (K - self.target)).ravel()
        Jr = (self.weights[None] * dK).reshape(dK.shape[0], -1).T
        return r, Jr

    def objective(self, theta: np.ndarray) -> float:
        """½‖r(θ)‖²."""
        r = self.residual(theta)
        return 0.5 * float(r @ r)

    def gradient(self, theta: np.ndarray) -> np.ndarray:
        """∇½‖r‖² = Jᵗ r, shape (p,)."""
        r, Jr = self.residual_and_jacobian(theta)
        return Jr.T @ r


@dataclass(frozen=True)
class Solution:
    """What the solver found: θ, ½‖r‖², iterations and whether it stopped on a criterion."""

    theta: np.ndarray
    cost: float
    iterations: int
    converged: bool


def solve(problem: LeastSquaresProblem, theta0: np.ndarray, *, max_iter: int = 200) -> Solution:
    """Projected Levenberg–Marquardt from θ0 (clipped into the bounds).

    Stops when ‖r‖ falls below 1e-13 of ‖W ∘ K_d‖ (the target reached to round-off), or when
    neither a step nor the first-order optimality measure (the projected gradient) is above
    round-off.
    """
    s = problem.scale
    lo, hi = problem.lower / s, problem.upper / s
    u = np.clip(theta0 / s, lo, hi)
    size = max(float(np.linalg.norm(problem.weights * problem.target)), 1e-300)
    r, Jr = problem.residual_and_jacobian(u * s)
    Ju = Jr * s
    # The damping stays above 1e-20 of ‖J‖² and singular values below 1e-12 of the largest
    # count as zero: the step has no component in J's null space (the structure may have
    # more parameters than the target has components), while weakly determined directions
    # (singular values down to 1e-10 of the largest are seen) still converge quadratically.
    mu_floor = 1e-20 * max(float(np.linalg.norm(Ju, 2)) ** 2, 1e-300)
    mu = 1e9 * mu_floor
    for it in range(1, max_iter + 1):
        cost = 0.5 * float(r @ r)
        if np.sqrt(2 * cost) <= 1e-13 * size:
            return Solution(u * s, cost, it, True)
        g = Ju.T @ r
        # projected gradient: components that push into an active bound do not count
        pg = np.where((u <= lo) & (g > 0) | (u >= hi) & (g < 0), 0.0, g)
        if np.linalg.norm(pg) <= 1e-14 * size * max(float(np.linalg.norm(Ju)), 1e-300):
            return Solution(u * s, cost, it, True)
        improved = False
        U, sv, Vt = np.linalg.svd(Ju, full_matrices=False)
        Utr = U.T @ r
        for _ in range(40):
            # the damped Gauss–Newton step, exact through the SVD; BVLS only when it leaves
            # the bounds
            gain = np.where(sv > 1e-12 * sv[0], sv / (sv**2 + mu), 0.0)
            step = -Vt.T @ (gain * Utr)
            if np.any(u + step < lo) or np.any(u + step > hi):
                # scipy.optimize is imported here, on the first bounded step, not on
                # ``import graspin`` (as graspin.forces.lp does)
                import scipy.optimize

                A = np.vstack([Ju, np.sqrt(mu) * np.eye(u.size)])
                b = np.concatenate([-r, np.zeros(u.size)])
                step = scipy.optimize.lsq_linear(
                    A, b, bounds=(lo - u, hi - u), method="bvls", tol=1e-14
                ).x
            try:
                r_new, Jr_new = problem.residual_and_jacobian((u + step) * s)
            except SingularGraspError:
                mu *= 10.0
                continue
            if r_new @ r_new < r @ r:
                u, r, Ju = u + step, r_new, Jr_new * s
                mu = max(mu / 10.0, mu_floor)
                improved = True
                break
            mu *= 10.0
        # no step lowers ‖r‖ even when tiny (μ large): a stationary point within the bounds
        if not improved or np.linalg.norm(step) <= 1e-15 * max(float(np.linalg.norm(u)), 1.0):
            return Solution(u * s, 0.5 * float(r @ r), it, True)
    return Solution(u * s, 0.5 * float(r @ r), max_iter, False)
