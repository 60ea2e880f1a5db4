"""The most stable internal forces: the largest stability margin within the force limits.

Cutkosky & Wright's rule of thumb (Sections 2.4.2 and 7: squeezing harder can destabilise a
grasp) made quantitative: :func:`stability_margin` is the smallest stiffness of the grasp over
its resisted motions, and :func:`select_stable_internal_forces` moves the internal forces (the
null space of G) to maximise it while the load stays balanced within the limits of
:func:`graspin.forces.selection.select_internal_forces`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from graspin.exceptions import ConvergenceError
from graspin.forces.qp import solve_qp
from graspin.forces.selection import InternalForces, select_internal_forces
from graspin.tolerances import EQUILIBRATED_RANK_TOL
from graspin.validation import readonly

if TYPE_CHECKING:
    from graspin.forces.limits import ForceLimits
    from graspin.grasp import Grasp


@dataclass(frozen=True)
class StableInternalForces:
    """Internal forces that maximise the grasp's stability margin within the friction limits.

    Attributes:
        forces: the contact forces (nc,) [N, N·m].
        margin: the stability margin at ``forces`` [N/m] (see :func:`stability_margin`).
        start_margin: the margin at the gentlest forces (the ``min_squeeze`` QP's), where the
            search starts [N/m].
        start: the :class:`graspin.forces.selection.InternalForces` of the gentlest forces.
        iterations: outer iterations used.
    """

    forces: np.ndarray
    margin: float
    start_margin: float
    start: InternalForces
    iterations: int


def stability_margin(
    grasp: Grasp, forces: ArrayLike, *, external_wrench: ArrayLike | None = None
) -> float:
    """The smallest stiffness of the grasp at ``forces`` over its resisted motions [N/m].

    The smallest λ of K_sym v = λ T v on the modes of ``grasp.stiffness(forces)`` (the motions
    neither rigidly blocked nor free), K_sym the symmetric part of K and T = diag(1, 1, 1, L²,
    L², L²), L the grasp size: rotations count by how far they move a point at distance L, so
    the margin is in N/m whatever the motion. Positive: infinitesimally stable.

    Args:
        grasp: the grasp.
        forces: the contact forces (nc,) [N, N·m], balancing ``external_wrench``.
        external_wrench: the wrench the world applies (6,) [N; N·m about O], or None.
    """
    st = grasp.stiffness(forces, external_wrench=external_wrench)
    return _margin(st.K, st.modes, grasp.link_size)


def _margin(K: np.ndarray, modes: np.ndarray, L: float) -> float:
    if modes.shape[1] == 0:
        return np.inf
    T = np.diag([1.0, 1.0, 1.0, L * L, L * L, L * L])
    S = 0.5 * (K + K.T)
    A, B = modes.T @ S @ modes, modes.T @ T @ modes
    Lc = np.linalg.cholesky(B)
    Linv = np.linalg.inv(Lc)
    return float(np.linalg.eigvalsh(Linv @ A @ Linv.T)[0])


def _margin_band(
    K: np.ndarray, modes: np.ndarray, L: float, band: float
) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues within ``band`` of the smallest and their vectors (in motion space)."""
    T = np.diag([1.0, 1.0, 1.0, L * L, L * L, L * L])
    S = 0.5 * (K + K.T)
    A, B = modes.T @ S @ modes, modes.T @ T @ modes
    Linv = np.linalg.inv(np.linalg.cholesky(B))
    w, V = np.linalg.eigh(Linv @ A @ Linv.T)
    keep = w <= w[0] + band
    return w[keep], modes @ (Linv.T @ V[:, keep])  # B-orthonormal eigenvectors


def select_stable_internal_forces(
    grasp: Grasp,
    external_wrench: ArrayLike | None = None,
    *,
    limits: ForceLimits,
    max_normal: float | None = None,
    max_iter: int = 60,
) -> StableInternalForces:
    """Contact forces within the limits that maximise :func:`stability_margin`.

    Cutkosky & Wright's rule of thumb (Sections 2.4.2 and 7: squeezing harder can destabilise a
    grasp) made quantitative: among the forces that balance the load inside the friction pyramids,
    with min_normal ≤ f_n ≤ max_normal and ``|Jᵗf| ≤ τ_max``, find those whose smallest stiffness
    over the resisted motions is largest. A proximal cutting-plane (bundle) method: at each
    iterate the eigenvalues near the smallest are linearised in the internal forces (central
    differences of K along a basis of G's null space) and the QP

        max t − (ρ/2)‖Δf‖²   s.t.   t ≤ λ_i + ∇λ_iᵗ Δf,   f + Δf within the limits

    gives the step; ρ grows when a step does not improve the margin. When K is affine in the
    forces (fingers whose Jacobian does not change, such as Cutkosky & Wright's Cartesian
    fingers) the margin is concave and this converges to the global optimum; otherwise to a local
    one.

    Args:
        grasp: the grasp.
        external_wrench: the wrench the world applies (6,) [N; N·m about O].
        limits: the limits of the forces (the search starts from the gentlest forces within
            them, :func:`graspin.forces.selection.select_internal_forces`).
        max_normal: largest pressing force [N]; needed (or ``limits.torque_limits``) when
            squeezing harder would stiffen the grasp without bound.
        max_iter: iteration limit.

    Raises:
        InfeasibleError: the limits cannot be met at all.
        ConvergenceError: no convergence within ``max_iter``.
    """
    start = select_internal_forces(grasp, external_wrench, limits=limits)
    problem = start.problem
    C, lo, hi = np.array(problem.C), np.array(problem.l), np.array(problem.u)
    if max_normal is not None:
        rows = [k for k, fam in enumerate(problem.row_family) if fam == "normal"]
        hi[rows] = float(max_normal)
    w = problem.external_wrench
    L = grasp.link_size
    _, sv, Vt = np.linalg.svd(np.asarray(grasp.G))
    rank = int(np.sum(sv > EQUILIBRATED_RANK_TOL * sv.max()))
    N = Vt[rank:].T  # internal forces (nc, p)
    f = np.array(start.forces)
    if N.shape[1] == 0:
        margin = stability_margin(grasp, f, external_wrench=w)
        return StableInternalForces(readonly(f), margin, margin, start, 0)
    scale = max(float(np.abs(f).max()), 1e-3)
    st = grasp.stiffness(f, external_wrench=w)
    modes = np.array(st.modes)
    value = _margin(st.K, modes, L)
    start_margin = value
    rho = 1.0 / scale**2 * max(abs(value), 1.0)
    p = N.shape[1]
    for iteration in range(1, max_iter + 1):
        K = np.asarray(grasp.stiffness(f, external_wrench=w).K)
        band = 1e-3 * max(abs(value), 1e-6) + 1e-9
        lams, vecs = _margin_band(K, modes, L, band)
        h = 1e-6 * scale
        grads = np.zeros((lams.size, p))
        for j in range(p):
            dK = (
                np.asarray(grasp.stiffness(f + h * N[:, j], external_wrench=w).K)
                - np.asarray(grasp.stiffness(f - h * N[:, j], external_wrench=w).K)
            ) / (2 * h)
            dS = 0.5 * (dK + dK.T)
            grads[:, j] = np.einsum("ai,ab,bi->i", vecs, dS, vecs)
        improved = False
        for _ in range(30):
            # variables (Δz (p), t): max t − (ρ/2)‖Δz‖²
            H = np.zeros((p + 1, p + 1))
            H[:p, :p] = rho * np.eye(p)
            g = np.zeros(p + 1)
            g[-1] = -1.0
            cut = np.hstack([-grads, np.ones((lams.size, 1))])  # t − ∇λᵗΔz ≤ λ
            CN = np.hstack([C @ N, np.zeros((C.shape[0], 1))])
            Cf = C @ f
            sol = solve_qp(
                H=H,
                g=g,
                C=np.vstack([cut, CN]),
                l=np.concatenate([np.full(lams.size, -np.inf), lo - Cf]),
                u=np.concatenate([lams, hi - Cf]),
            )
            if not sol.solved:
                raise ConvergenceError(
                    f"stability search: step QP ended with status {sol.status!r}"
                )
            dz, t = np.array(sol.x[:p]), float(sol.x[-1])
            predicted = t - value
            if predicted <= 1e-9 * max(abs(value), 1.0):
                return StableInternalForces(readonly(f), value, start_margin, start, iteration)
            trial = f + N @ dz
            new = _margin(np.asarray(grasp.stiffness(trial, external_wrench=w).K), modes, L)
            if new >= value + 0.1 * predicted:
                f, value, improved = trial, new, True
                rho = max(rho / 2, 1e-12)
                break
            rho *= 10
        if not improved:
            return StableInternalForces(readonly(f), value, start_margin, start, iteration)
    raise ConvergenceError(
        f"stability search did not converge in {max_iter} iterations (margin {value:.6g} N/m)"
    )
