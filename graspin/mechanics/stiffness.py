"""Grasp stiffness: the Schur complement of the linearised grasp equations, and its analysis.

The linearised equations in the finger motion δq, the contact-force change δλ and the object
twist δx = [δp; δθ] (world axes, about O) are

    [L_qq  Aqᵗ] [δq]     [L_qx]                                [δq]
    [Aq   −C  ] [δλ] = − [Ax  ] δx,      δW = −L_xx δx − [L_xq  Axᵗ] [δλ],

with Aq = J, Ax = −Gᵗ, C = [Kc]⁻¹ (zero for rigid contacts), L_qq = Kq + geometric terms and
L_xq, L_xx the geometric terms of :mod:`graspin.mechanics.geometric`. So

    K = −∂W/∂δx = L_xx − [L_xq  Axᵗ] [[L_qq, Aqᵗ], [Aq, −C]]⁻¹ [L_qx; Ax],

which at zero force is the structural stiffness G (Kc⁻¹ + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ. Rigid contacts whose
rows of J are dependent (over-determined fingers) block some object motions rigidly: those rows
are compressed to an independent set first, and K is the stiffness on the motions they allow.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from graspin.exceptions import GraspinWarning, SingularGraspError
from graspin.tolerances import ILL_CONDITIONED, RANK_TOL, STRUCTURAL_ZERO
from graspin.validation import readonly


@dataclass(frozen=True)
class _Analysis:
    modes_basis: np.ndarray  # (6, m): the complement of rigid and free motions
    tol: float  # eigenvalues within ±tol of zero are neither stable nor unstable
    fingers_stable: Callable[[], bool]
    critical_load: Callable[[], float]


@dataclass(frozen=True)
class GraspStiffness:
    """The stiffness of a grasp about the object origin O, and what follows from it.

    K = −∂W/∂δx (6×6) for the object twist δx = [δp; δθ] [m; rad] and the wrench W the hand
    applies to the object [N; N·m about O]; blocks in N/m, N (per rad, and per m for the moment
    rows) and N·m/rad. Cutkosky & Wright's [Kb] is −K.

    K is the stiffness on the motions the hand allows: motions in :attr:`rigid` are blocked
    rigidly (infinite stiffness) and K is zero along them. "Along them" uses the plain Euclidean
    complement in [m; rad], so when a grasp has rigid directions only K restricted to the allowed
    motions (``modes`` and ``free``) transforms covariantly under a change of origin; the rigid
    basis transforms like wrenches and the free basis like twists. Motions in :attr:`free` move no
    contact; K along them holds only geometric terms, zero when no external load acts.

    Attributes:
        K: the full stiffness (6, 6), K = K_structural + K_geometric.
        K_structural: the stiffness at zero contact force, G (Kc⁻¹ + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ (6, 6).
        K_geometric: what the contact forces add (6, 6): force directions, moment arms and
            finger Jacobians changing with the motion, including their coupling through the
            finger equilibrium. Zero when no forces are given.
        rigid: orthonormal basis (6, r) of the rigidly blocked object motions.
        free: orthonormal basis (6, k) of the object motions that move no contact.
        modes: orthonormal basis (6, m) of the other motions: the eigenvectors of the
            symmetric part of K there, by ascending eigenvalue (the principal directions).
        eigenvalues: the eigenvalues (m,) belonging to ``modes`` (mixed units, see above).
        is_stable: True when K's symmetric part is positive definite on ``modes`` and the
            fingers are stable with the object held still (no finger buckles under its load).
        unstable_modes: the modes (6, u) of negative stiffness.
        critical_load: factor by which the forces can be scaled before the grasp loses
            stability (the smallest α > 0 making K at α·forces singular on ``modes``, or, for
            a non-symmetric K, making its symmetric part lose definiteness there if that
            comes first); inf when no force, however large, destabilises it.
        origin: the object origin O [m] (3,).
        forces: the contact forces used (nc,), or None.
    """

    K: np.ndarray
    K_structural: np.ndarray
    K_geometric: np.ndarray
    rigid: np.ndarray
    free: np.ndarray
    origin: np.ndarray
    forces: np.ndarray | None
    # what the analyses below need; they run on first access, so that asking only for K
    # (the hot path) does not pay for eigen-decompositions and the critical-load pencil
    _analysis: _Analysis = field(repr=False, compare=False)

    @cached_property
    def _spectrum(self):
        a = self._analysis
        eigenvalues, vectors = np.linalg.eigh(
            a.modes_basis.T @ (0.5 * (self.K + self.K.T)) @ a.modes_basis
        )
        modes = a.modes_basis @ vectors
        unstable = modes[:, eigenvalues < -a.tol]
        stable = a.fingers_stable() and bool(eigenvalues.size == 0 or eigenvalues[0] > a.tol)
        return readonly(modes), readonly(eigenvalues), readonly(unstable), stable

    @property
    def modes(self) -> np.ndarray:
        """Orthonormal basis (6, m) of the resisted motions, the principal directions."""
        return self._spectrum[0]

    @property
    def eigenvalues(self) -> np.ndarray:
        """The eigenvalues (m,) of K's symmetric part on ``modes``, ascending."""
        return self._spectrum[1]

    @property
    def unstable_modes(self) -> np.ndarray:
        """The modes (6, u) of negative stiffness."""
        return self._spectrum[2]

    @property
    def is_stable(self) -> bool:
        """K positive definite on ``modes``, and the fingers stable with the object held."""
        return self._spectrum[3]

    @cached_property
    def critical_load(self) -> float:
        """The factor by which the forces can be scaled before the grasp loses stability."""
        return float(self._analysis.critical_load())

    @property
    def compliance(self) -> np.ndarray:
        """K's inverse on ``modes``, zero on ``rigid`` and ``free`` (6, 6) [m/N, rad/(N·m)].

        Raises:
            SingularGraspError: K is singular on ``modes`` to working precision (the grasp is
                at a stability limit): its smallest singular value there is at most
                :data:`RANK_TOL` times the largest eigenvalue of ``K_structural``, the band
                within which the stability analysis counts an eigenvalue as zero. The message
                gives that motion.
        """
        Kmm = self.modes.T @ self.K @ self.modes
        if Kmm.size == 0:
            return np.zeros((6, 6))
        _, s, Vt = np.linalg.svd(Kmm)
        tol = self._analysis.tol  # RANK_TOL × K_structural's largest |eigenvalue|
        if not s[-1] > max(tol, RANK_TOL * s[0]):
            motion = self.modes @ Vt[-1]
            raise SingularGraspError(
                "K is singular on the resisted motions, so it has no compliance: its "
                f"stiffness along the motion {np.array2string(motion, precision=3)} [m; rad] "
                f"is {s[-1]:.3g}, within the {tol:.3g} that counts as zero ({RANK_TOL:g} of "
                "the structural stiffness); the grasp is at a stability limit (see "
                "critical_load)"
            )
        return self.modes @ np.linalg.solve(Kmm, self.modes.T)


@dataclass(frozen=True)
class _Constraints:
    """The independent linearised contact constraints and the motions they allow."""

    Aq: np.ndarray  # (nr, nv)
    Ax: np.ndarray  # (nr, 6)
    C: np.ndarray  # (nr, nr)
    rigid: np.ndarray  # (6, r)
    feasible: np.ndarray  # (6, 6 - r)


def grasp_stiffness(grasp, forces: np.ndarray | None) -> GraspStiffness:
    """Assemble and analyse the stiffness of ``grasp`` at contact ``forces`` (nc,) or None."""
    from graspin.mechanics.geometric import geometric_terms

    _warn_ill_conditioned(grasp)
    cons = _constraints(grasp.J, -grasp.G.T, grasp.compliance, grasp.rigid_components)
    Kq = grasp.joint_stiffness
    nv = Kq.shape[0]
    zero_xq, zero_xx = np.zeros((6, nv)), np.zeros((6, 6))
    K_s = _schur(zero_xx, zero_xq, zero_xq.T, Kq, cons, cons.feasible)
    free = _null_space(grasp.G.T)
    modes_basis = _complement(np.hstack([cons.rigid, free]))

    scale = max(float(np.abs(np.linalg.eigvalsh(K_s)).max()), 1e-300)
    loaded = forces is not None and np.any(forces != 0)
    if loaded:
        Gqq, Gxq, Gqx, Gxx = geometric_terms(grasp, forces)
        try:
            K = _schur(Gxx, Gxq, Gqx, Kq + Gqq, cons, cons.feasible)
        except SingularGraspError as exc:
            raise SingularGraspError(f"{exc}; {_singular_fingers(grasp, Kq + Gqq)}") from None
        analysis = _Analysis(
            modes_basis,
            RANK_TOL * scale,
            fingers_stable=lambda: _fingers_stable(Kq + Gqq, cons),
            critical_load=lambda: _critical_load(
                (Gxx, Gxq, Gqx, Gqq), Kq, cons, modes_basis, RANK_TOL * scale
            ),
        )
    else:
        K = K_s
        analysis = _Analysis(
            modes_basis, RANK_TOL * scale, fingers_stable=lambda: True, critical_load=lambda: np.inf
        )
    return GraspStiffness(
        K=readonly(K),
        K_structural=readonly(K_s),
        K_geometric=readonly(K - K_s),
        rigid=readonly(cons.rigid),
        free=readonly(free),
        origin=readonly(np.array(grasp.object_origin)),
        forces=None if forces is None else readonly(np.array(forces)),
        _analysis=analysis,
    )


def ill_conditioning(singular_values) -> float | None:
    """The ratio σ/σ_max that makes a finger's rigid-contact Jacobian ill-conditioned, or None.

    ``singular_values`` are those of the rows of a finger's rigid contacts (transmitted
    components, see ``Grasp.J``) and the columns of its joints. The smallest ratio in
    (:data:`STRUCTURAL_ZERO`, :data:`ILL_CONDITIONED`] is returned; None when there is none.
    The single test of the exact path (:class:`graspin.Grasp`) and the batch evaluator.
    """
    s = np.asarray(singular_values, dtype=float)
    if s.size == 0 or not s.max() > 0:
        return None
    ratios = s / s.max()
    near = ratios[(ratios > STRUCTURAL_ZERO) & (ratios <= ILL_CONDITIONED)]
    return float(near.min()) if near.size else None


def finger_conditioning(grasp) -> dict[str, float]:
    """The ill-conditioned fingers of ``grasp``: finger name -> σ/σ_max (see ill_conditioning).

    Only rigid contacts count: a compliant contact's spring bounds the stiffness however
    singular the finger is.
    """
    rows_of: dict[str, tuple] = {}
    rigid = grasp.rigid_components
    for c, s in zip(grasp.contacts, grasp.slices):
        finger = grasp.hand.finger_of(c.link)
        if finger is not None and c.model.is_rigid:
            rows_of.setdefault(finger.name, (finger, []))[1].extend(range(s.start, s.stop))
    found = {}
    for name, (finger, rows) in rows_of.items():
        rows = [r for r in rows if rigid[r]]
        block = grasp.J[np.ix_(rows, list(finger.velocity_indices))]
        ratio = ill_conditioning(np.linalg.svd(block, compute_uv=False))
        if ratio is not None:
            found[name] = ratio
    return found


def _warn_ill_conditioned(grasp) -> None:
    found = finger_conditioning(grasp)
    if found:
        fingers = ", ".join(
            f"finger {name!r} (sigma_min/sigma_max = {r:.2g})" for name, r in found.items()
        )
        warnings.warn(
            f"the linearised grasp equations are ill-conditioned: {fingers} near a singular "
            "configuration (e.g. a straight finger); K along the motion it nearly blocks is "
            "huge and changes by orders of magnitude with q, and a slightly different q "
            "reports it as rigid",
            GraspinWarning,
            stacklevel=4,
        )


def _constraints(Aq, Ax, C, rigid_mask) -> _Constraints:
    """Compress dependent rigid rows; find the object motions rigid contacts block."""
    if not rigid_mask.any():
        return _Constraints(Aq, Ax, C, np.zeros((6, 0)), np.eye(6))
    compliant = ~rigid_mask
    Ar, Xr = Aq[rigid_mask], Ax[rigid_mask]
    U, s, _ = np.linalg.svd(Ar)
    rank = int(np.sum(s > RANK_TOL * max(s.max(initial=0.0), 1.0)))
    # Combinations of rigid rows that no finger motion can produce must not move the object.
    blocked = U[:, rank:].T @ Xr
    if blocked.size:
        _, sb, Vt = np.linalg.svd(blocked)
        nb = int(np.sum(sb > RANK_TOL * max(sb.max(initial=0.0), 1.0)))
        rigid, feasible = Vt[:nb].T, Vt[nb:].T
    else:
        rigid, feasible = np.zeros((6, 0)), np.eye(6)
    Ur = U[:, :rank]
    Aq_red = np.vstack([Ur.T @ Ar, Aq[compliant]])
    Ax_red = np.vstack([Ur.T @ Xr, Ax[compliant]])
    nk = int(compliant.sum())
    C_red = np.zeros((rank + nk, rank + nk))
    C_red[rank:, rank:] = C[np.ix_(compliant, compliant)]
    return _Constraints(Aq_red, Ax_red, C_red, rigid, feasible)


def _kkt(Lqq, cons: _Constraints) -> np.ndarray:
    nv, nr = Lqq.shape[0], cons.Aq.shape[0]
    M = np.empty((nv + nr, nv + nr))
    M[:nv, :nv] = Lqq
    M[:nv, nv:] = cons.Aq.T
    M[nv:, :nv] = cons.Aq
    M[nv:, nv:] = -cons.C
    return M


def _schur(Lxx, Lxq, Lqx, Lqq, cons: _Constraints, P) -> np.ndarray:
    """K = P (PᵗL_xxP − [PᵗL_xq, PᵗAxᵗ] KKT⁻¹ [L_qx P; Ax P]) Pᵗ."""
    right = np.vstack([Lqx @ P, cons.Ax @ P])
    left = np.hstack([P.T @ Lxq, P.T @ cons.Ax.T])
    try:
        solved = np.linalg.solve(_kkt(Lqq, cons), right)
    except np.linalg.LinAlgError as exc:
        raise SingularGraspError(
            "the linearised grasp equations are singular: a finger is at a singular "
            "configuration or its contact forces make it buckle"
        ) from exc
    return P @ (P.T @ Lxx @ P - left @ solved) @ P.T


def _critical_load(geometric, Kq, cons: _Constraints, Q, tol: float = 0.0) -> float:
    """The smallest α > 0 at which the grasp at α·forces stops being stable on Q.

    K(α) is the Schur complement of B0 + αB1 (all blocks are linear in the forces), so K(α)
    loses rank exactly where B0 + αB1 does: a generalised eigenproblem gives α_K. A symmetric
    K loses definiteness there too. A non-symmetric K (rolling contacts under load) can lose
    the definiteness of its symmetric part, which is what ``is_stable`` tests, at a smaller
    α: then the first α in (0, α_K] where its smallest eigenvalue on Q falls to ``tol`` is
    found by a scan and bisection of K(α).
    """
    alpha_K = _singular_load(geometric, Kq, cons, Q)
    Gxx, Gxq, Gqx, Gqq = geometric
    if Q.shape[1] == 0 or np.isnan(alpha_K):
        return alpha_K

    def smallest(alpha: float) -> tuple[float, float]:
        """(λ_min of K(α)'s symmetric part on Q, asymmetry of K(α) on Q)."""
        try:
            K = Q.T @ _schur(alpha * Gxx, alpha * Gxq, alpha * Gqx, Kq + alpha * Gqq, cons, Q) @ Q
        except SingularGraspError:
            return -np.inf, 0.0
        return float(np.linalg.eigvalsh(0.5 * (K + K.T))[0]), float(np.abs(K - K.T).max())

    at_one, asymmetry = smallest(1.0)
    K_scale = max(abs(at_one), tol / RANK_TOL if tol > 0 else 0.0, 1e-300)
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


def _singular_load(geometric, Kq, cons: _Constraints, Q) -> float:
    """Smallest α > 0 with the bordered matrix B0 + α B1 singular (x restricted to Q)."""
    Gxx, Gxq, Gqx, Gqq = geometric
    m, nv, nr = Q.shape[1], Kq.shape[0], cons.Aq.shape[0]
    if m == 0:
        return np.inf
    n = m + nv + nr
    B0 = np.zeros((n, n))
    B0[m:, m:] = _kkt(Kq, cons)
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


def _fingers_stable(Lqq, cons: _Constraints) -> bool:
    """Whether the fingers are stable with the object held still.

    That is L_qq plus the springs of compliant contacts, positive definite on the finger
    motions that rigid contacts allow (a finger buckling about its pinned tip fails this).
    """
    rigid = np.all(cons.C == 0, axis=1)
    H = 0.5 * (Lqq + Lqq.T)
    if (~rigid).any():
        Ac = cons.Aq[~rigid]
        H = H + Ac.T @ np.linalg.solve(cons.C[np.ix_(~rigid, ~rigid)], Ac)
    Z = _null_space(cons.Aq[rigid]) if rigid.any() else np.eye(H.shape[0])
    if Z.shape[1] == 0:
        return True
    ev = np.linalg.eigvalsh(Z.T @ H @ Z)
    return bool(ev[0] > RANK_TOL * max(np.abs(ev).max(), 1e-300))


def _singular_fingers(grasp, Lqq) -> str:
    """Name the fingers whose own linearised equations are singular (for error messages)."""
    names = []
    rows_of = {}
    for c, s in zip(grasp.contacts, grasp.slices):
        finger = grasp.hand.finger_of(c.link)
        if finger is not None:
            rows_of.setdefault(finger.name, (finger, []))[1].extend(range(s.start, s.stop))
    for name, (finger, rows) in rows_of.items():
        v = list(finger.velocity_indices)
        A, C = grasp.J[np.ix_(rows, v)], grasp.compliance[np.ix_(rows, rows)]
        M = np.block([[Lqq[np.ix_(v, v)], A.T], [A, -C]])
        s = np.linalg.svd(M, compute_uv=False)
        if s[-1] <= 1e-9 * s[0]:
            names.append(name)
    if not names:
        return "no single finger is singular: the fingers' contacts are dependent together"
    return "singular: finger " + ", finger ".join(repr(n) for n in names)


def _null_space(A: np.ndarray) -> np.ndarray:
    """Orthonormal basis (n, k) of the null space of A (m, n)."""
    _, s, Vt = np.linalg.svd(A)
    rank = int(np.sum(s > RANK_TOL * max(s.max(initial=0.0), 1.0)))
    return Vt[rank:].T


def _complement(B: np.ndarray) -> np.ndarray:
    """Orthonormal basis of the orthogonal complement of the columns of B (6, k)."""
    if B.shape[1] == 0:
        return np.eye(6)
    return _null_space(B.T)
