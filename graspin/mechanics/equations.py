"""The linearised grasp equations: the one place they are assembled, solved and ranked.

The linearised equations in the finger motion δq, the contact-force change δλ and the object
twist δx = [δp; δθ] (world axes, about O) are

    [L_qq  Aqᵗ] [δq]     [L_qx]                                [δq]
    [Aq   −C  ] [δλ] = − [Ax  ] δx,      δW = −L_xx δx − [L_xq  Axᵗ] [δλ],

with Aq = J, Ax = −Gᵗ, C = [Kc]⁻¹ (zero for rigid contacts), L_qq = Kq + geometric terms and
L_xq, L_xx the geometric terms of :mod:`graspin.mechanics.geometric`. So

    K = −∂W/∂δx = L_xx − [L_xq  Axᵗ] [[L_qq, Aqᵗ], [Aq, −C]]⁻¹ [L_qx; Ax],

which at zero force is the structural stiffness G (Kc⁻¹ + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ. Rigid contacts whose
rows of J are dependent (over-determined fingers, Cutkosky & Wright, Section 3.3) block some
object motions rigidly: those rows are compressed to an independent set first
(:func:`reduce_constraints`), and K is the stiffness on the motions they allow
(:func:`schur_complement`). With an external wrench change on the right, the same equations in
(δq, δλ, δx) give the passive response (:func:`solve_bordered`).

Ranks are decided here only, with the tolerances of :mod:`graspin.tolerances`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from graspin.exceptions import SingularGraspError
from graspin.tolerances import EQUILIBRATED_RANK_TOL, RANK_TOL, TINY, WRENCH_PART_TOL

if TYPE_CHECKING:
    from graspin.grasp import Grasp

#: The four force-dependent blocks (L_qq − Kq, L_xq, L_qx, L_xx) of
#: :func:`graspin.mechanics.geometric.geometric_terms`.
GeometricTerms = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class Constraints:
    """The independent linearised contact constraints and the motions they allow.

    Attributes:
        Aq: finger rows (nr, nv): the independent combinations of rigid rows of J, then the
            rows of compliant components.
        Ax: object rows (nr, 6), the same combinations of −Gᵗ.
        C: compliance (nr, nr) of those rows (zero for the rigid ones).
        rigid: orthonormal basis (6, r) of the object motions rigid contacts block.
        feasible: orthonormal basis (6, 6 − r) of the motions they allow.
    """

    Aq: np.ndarray
    Ax: np.ndarray
    C: np.ndarray
    rigid: np.ndarray
    feasible: np.ndarray


# -- ranks -----------------------------------------------------------------------------------
def numerical_rank(s: np.ndarray, tol: float = RANK_TOL, floor: float = 1.0) -> int:
    """The number of singular values ``s`` above tol · max(σ_max, floor).

    The floor 1 keeps a matrix of tiny entries from counting as full rank; 0 makes the test
    purely relative.
    """
    return int(np.sum(s > tol * max(s.max(initial=0.0), floor)))


def null_space(A: np.ndarray) -> np.ndarray:
    """Orthonormal basis (n, k) of the null space of A (m, n), at :data:`RANK_TOL`."""
    _, s, Vt = np.linalg.svd(A)
    return Vt[numerical_rank(s) :].T


def complement(B: np.ndarray) -> np.ndarray:
    """Orthonormal basis of the orthogonal complement of the columns of B (6, k)."""
    if B.shape[1] == 0:
        return np.eye(6)
    return null_space(B.T)


# -- the stiffness system --------------------------------------------------------------------
def reduce_constraints(
    Aq: np.ndarray, Ax: np.ndarray, C: np.ndarray, rigid_mask: np.ndarray
) -> Constraints:
    """Compress dependent rigid rows; find the object motions rigid contacts block.

    Args:
        Aq: the hand Jacobian J (nc, nv).
        Ax: −Gᵗ (nc, 6).
        C: the contact compliance (nc, nc).
        rigid_mask: the components of rigid contacts (nc,).
    """
    if not rigid_mask.any():
        return Constraints(Aq, Ax, C, np.zeros((6, 0)), np.eye(6))
    compliant = ~rigid_mask
    Ar, Xr = Aq[rigid_mask], Ax[rigid_mask]
    U, s, _ = np.linalg.svd(Ar)
    rank = numerical_rank(s)
    # Combinations of rigid rows that no finger motion can produce must not move the object.
    blocked = U[:, rank:].T @ Xr
    if blocked.size:
        _, sb, Vt = np.linalg.svd(blocked)
        nb = numerical_rank(sb)
        rigid, feasible = Vt[:nb].T, Vt[nb:].T
    else:
        rigid, feasible = np.zeros((6, 0)), np.eye(6)
    Ur = U[:, :rank]
    Aq_red = np.vstack([Ur.T @ Ar, Aq[compliant]])
    Ax_red = np.vstack([Ur.T @ Xr, Ax[compliant]])
    nk = int(compliant.sum())
    C_red = np.zeros((rank + nk, rank + nk))
    C_red[rank:, rank:] = C[np.ix_(compliant, compliant)]
    return Constraints(Aq_red, Ax_red, C_red, rigid, feasible)


def kkt_matrix(Lqq: np.ndarray, Aq: np.ndarray, C: np.ndarray) -> np.ndarray:
    """The finger block [[L_qq, Aqᵗ], [Aq, −C]] of shape (nv + nr, nv + nr)."""
    nv, nr = Lqq.shape[0], Aq.shape[0]
    M = np.empty((nv + nr, nv + nr))
    M[:nv, :nv] = Lqq
    M[:nv, nv:] = Aq.T
    M[nv:, :nv] = Aq
    M[nv:, nv:] = -C
    return M


def schur_complement(
    Lxx: np.ndarray,
    Lxq: np.ndarray,
    Lqx: np.ndarray,
    Lqq: np.ndarray,
    cons: Constraints,
    P: np.ndarray,
) -> np.ndarray:
    """K = P (PᵗL_xxP − [PᵗL_xq, PᵗAxᵗ] KKT⁻¹ [L_qx P; Ax P]) Pᵗ, of shape (6, 6).

    Raises:
        SingularGraspError: the finger block is singular.
    """
    right = np.vstack([Lqx @ P, cons.Ax @ P])
    left = np.hstack([P.T @ Lxq, P.T @ cons.Ax.T])
    try:
        solved = np.linalg.solve(kkt_matrix(Lqq, cons.Aq, cons.C), right)
    except np.linalg.LinAlgError as exc:
        raise SingularGraspError(
            "the linearised grasp equations are singular: a finger is at a singular "
            "configuration or its contact forces make it buckle"
        ) from exc
    return P @ (P.T @ Lxx @ P - left @ solved) @ P.T


def critical_load(
    geometric: GeometricTerms, Kq: np.ndarray, cons: Constraints, Q: np.ndarray, tol: float = 0.0
) -> float:
    """The smallest α > 0 at which the grasp at α·forces stops being stable on Q.

    K(α) is the Schur complement of B0 + αB1 (all blocks are linear in the forces), so K(α)
    loses rank exactly where B0 + αB1 does: a generalised eigenproblem gives α_K. A symmetric
    K loses definiteness there too. A non-symmetric K (rolling contacts under load) can lose
    the definiteness of its symmetric part, which is what ``is_stable`` tests, at a smaller
    α: then the first α in (0, α_K] where its smallest eigenvalue on Q falls to ``tol`` is
    found by a scan and bisection of K(α).
    """
    alpha_K = singular_load(geometric, Kq, cons, Q)
    Gxx, Gxq, Gqx, Gqq = geometric
    if Q.shape[1] == 0 or np.isnan(alpha_K):
        return alpha_K

    def smallest(alpha: float) -> tuple[float, float]:
        """(λ_min of K(α)'s symmetric part on Q, asymmetry of K(α) on Q)."""
        try:
            S = schur_complement(alpha * Gxx, alpha * Gxq, alpha * Gqx, Kq + alpha * Gqq, cons, Q)
            K = Q.T @ S @ Q
        except SingularGraspError:
            return -np.inf, 0.0
        return float(np.linalg.eigvalsh(0.5 * (K + K.T))[0]), float(np.abs(K - K.T).max())

    at_one, asymmetry = smallest(1.0)
    K_scale = max(abs(at_one), tol / RANK_TOL if tol > 0 else 0.0, TINY)
    if asymmetry <= RANK_TOL * K_scale:
        return alpha_K  # symmetric: definiteness and rank are lost together
    top = alpha_K if np.isfinite(alpha_K) else 1e6  # beyond a million times the forces: inf
    grid = top * np.arange(1, 65) / 64
    previous = 0.0
    for alpha in grid:
        if smallest(alpha)[0] <= tol:
            lo, hi = previous, float(alpha)
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if smallest(mid)[0] <= tol else (mid, hi)
            return hi
        previous = float(alpha)
    return alpha_K


def singular_load(
    geometric: GeometricTerms, Kq: np.ndarray, cons: Constraints, Q: np.ndarray
) -> float:
    """Smallest α > 0 with the bordered matrix B0 + α B1 singular (x restricted to Q)."""
    Gxx, Gxq, Gqx, Gqq = geometric
    m, nv, nr = Q.shape[1], Kq.shape[0], cons.Aq.shape[0]
    if m == 0:
        return np.inf
    n = m + nv + nr
    B0 = np.zeros((n, n))
    B0[m:, m:] = kkt_matrix(Kq, cons.Aq, cons.C)
    B0[:m, m + nv :] = Q.T @ cons.Ax.T
    B0[m + nv :, :m] = cons.Ax @ Q
    B1 = np.zeros((n, n))
    B1[:m, :m] = Q.T @ Gxx @ Q
    B1[:m, m : m + nv] = Q.T @ Gxq
    B1[m : m + nv, :m] = Gqx @ Q
    B1[m : m + nv, m : m + nv] = Gqq
    try:
        nu = np.linalg.eigvals(np.linalg.solve(B0, B1))
    except np.linalg.LinAlgError:
        return np.nan
    # (B0 + αB1)v = 0  ⇔  B0⁻¹B1 v = −v/α
    real = nu[np.abs(nu.imag) <= 1e-9 * np.abs(nu).max(initial=1.0)].real
    alphas = -1.0 / real[real < -1e-14 * np.abs(nu).max(initial=1.0)]
    return float(alphas.min()) if alphas.size else np.inf


def fingers_stable(Lqq: np.ndarray, cons: Constraints) -> bool:
    """Whether the fingers are stable with the object held still.

    That is L_qq plus the springs of compliant contacts, positive definite on the finger
    motions that rigid contacts allow (a finger buckling about its pinned tip fails this).
    """
    rigid = np.all(cons.C == 0, axis=1)
    H = 0.5 * (Lqq + Lqq.T)
    if (~rigid).any():
        Ac = cons.Aq[~rigid]
        H = H + Ac.T @ np.linalg.solve(cons.C[np.ix_(~rigid, ~rigid)], Ac)
    Z = null_space(cons.Aq[rigid]) if rigid.any() else np.eye(H.shape[0])
    if Z.shape[1] == 0:
        return True
    ev = np.linalg.eigvalsh(Z.T @ H @ Z)
    return bool(ev[0] > RANK_TOL * max(np.abs(ev).max(), TINY))


def finger_rows(grasp: Grasp) -> dict[str, tuple]:
    """Finger name -> (finger, rows of J of the contacts on it), fingers in contact order."""
    rows_of: dict[str, tuple] = {}
    for c, s in grasp.contact_blocks:
        finger = grasp.hand.finger_of(c.link)
        if finger is not None:
            rows_of.setdefault(finger.name, (finger, []))[1].extend(range(s.start, s.stop))
    return rows_of


def singular_fingers(grasp: Grasp, Lqq: np.ndarray) -> str:
    """Name the fingers whose own linearised equations are singular (for error messages)."""
    names = []
    for name, (finger, rows) in finger_rows(grasp).items():
        v = list(finger.velocity_indices)
        A, C = grasp.J[np.ix_(rows, v)], grasp.compliance[np.ix_(rows, rows)]
        s = np.linalg.svd(kkt_matrix(Lqq[np.ix_(v, v)], A, C), compute_uv=False)
        if s[-1] <= RANK_TOL * s[0]:
            names.append(name)
    if not names:
        return "no single finger is singular: the fingers' contacts are dependent together"
    return "singular: finger " + ", finger ".join(repr(n) for n in names)


# -- the bordered system (passive response) --------------------------------------------------
def bordered_matrix(
    Lqq: np.ndarray,
    Lqx: np.ndarray,
    Lxq: np.ndarray,
    Lxx: np.ndarray,
    J: np.ndarray,
    C: np.ndarray,
    G: np.ndarray,
) -> np.ndarray:
    """The linearised equations in (δq, δλ, δx), the wrench balance as their last rows.

    M = [[L_qq, Jᵗ, L_qx], [J, −C, −Gᵗ], [L_xq, −G, L_xx]], of shape (nv + nc + 6, nv + nc + 6);
    M [δq; δλ; δx] = [0; 0; δW_ext] for an external wrench change δW_ext.
    """
    nv, nc = Lqq.shape[0], J.shape[0]
    n = nv + nc + 6
    M = np.zeros((n, n))
    q_, l_, x_ = slice(0, nv), slice(nv, nv + nc), slice(nv + nc, n)
    M[q_, q_], M[q_, l_], M[q_, x_] = Lqq, J.T, Lqx
    M[l_, q_], M[l_, l_], M[l_, x_] = J, -C, -G.T
    M[x_, q_], M[x_, l_], M[x_, x_] = Lxq, -G, Lxx
    return M


def equilibration(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row and column scales (r, c) that equilibrate M (Ruiz, 8 sweeps): r∘M∘c has unit maxima.

    An all-zero row or column keeps scale 1.
    """
    n, m = M.shape
    r = np.ones(n)
    c = np.ones(m)
    A = np.abs(M)
    zero_rows, zero_cols = ~A.any(axis=1), ~A.any(axis=0)  # these keep scale 1
    some_rows, some_cols = zero_rows.any(), zero_cols.any()
    # |r_i M_ij c_j| = r_i |M_ij| c_j with r, c > 0: a row's largest entry is r_i max_j(|M_ij| c_j)
    for _ in range(8):
        big = r * (A * c).max(axis=1)
        if some_rows:
            big[zero_rows] = 1.0
        r /= np.sqrt(big)
        big = c * (A * r[:, None]).max(axis=0)
        if some_cols:
            big[zero_cols] = 1.0
        c /= np.sqrt(big)
    return r, c


def solve_bordered(M: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares solution of M z = [0; 0; W] and the wrenches M cannot balance.

    M is a :func:`bordered_matrix`; W (6, k) the external wrench changes. Rows and columns are
    equilibrated (Ruiz) first so that the rank means something across mixed units; z is the
    minimum-norm solution in the equilibrated variables, of shape (n, k).

    Returns:
        (z, unresisted): unresisted is an orthonormal basis (6, u) of the wrenches outside
        M's range (left null vectors whose wrench part is not round-off: indeterminate
        internal forces have none).
    """
    n = M.shape[0]
    x_ = slice(n - 6, n)
    r, c = equilibration(M)
    Ms = r[:, None] * M * c[None, :]
    U, s, Vt = np.linalg.svd(Ms)
    rank = numerical_rank(s, EQUILIBRATED_RANK_TOL, floor=0.0)
    rhs = np.zeros((n, W.shape[1]))
    rhs[x_] = W
    z = c[:, None] * (Vt[:rank].T @ ((U[:, :rank].T @ (r[:, None] * rhs)) / s[:rank, None]))
    # wrenches outside the range: y with yᵗ Ms = 0 and y's wrench part not zero
    # (a left null vector y of Ms makes (r∘y)ᵗ rhs = 0 a condition; only its wrench part
    # counts, and only where it is not round-off: indeterminate internal forces have none)
    left = r[:, None] * U[:, rank:]
    keep = np.linalg.norm(left[x_], axis=0) > WRENCH_PART_TOL * np.linalg.norm(left, axis=0)
    unresisted = np.zeros((6, 0))
    if keep.any():
        Uw, sw, _ = np.linalg.svd(left[x_][:, keep], full_matrices=False)
        unresisted = Uw[:, sw > WRENCH_PART_TOL * sw.max()]
    return z, unresisted


def indeterminate_forces(J: np.ndarray, G: np.ndarray, rigid_mask: np.ndarray) -> np.ndarray:
    """Orthonormal basis (nc, k) of force changes on rigid components that nothing determines.

    Those with Jᵗδλ = 0 and G δλ = 0 (an over-constrained finger's internal forces).
    """
    if not rigid_mask.any():
        return np.zeros((J.shape[0], 0))
    E = np.eye(J.shape[0])[:, rigid_mask]  # force changes on rigid components only
    B = np.vstack([J.T @ E, G @ E])
    _, s, Vt = np.linalg.svd(B)
    return E @ Vt[numerical_rank(s, EQUILIBRATED_RANK_TOL) :].T
