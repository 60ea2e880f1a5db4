"""Grasp stiffness: the Schur complement of the linearised grasp equations, and its analysis.

K = −∂W/∂δx = L_xx − [L_xq  Axᵗ] [[L_qq, Aqᵗ], [Aq, −C]]⁻¹ [L_qx; Ax], assembled and solved by
:mod:`graspin.mechanics.equations`, which at zero force is the structural stiffness
G (Kc⁻¹ + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ. This module holds the result type (:class:`GraspStiffness`: K, its
rigid, free and resisted motions, stability and critical load) and the conditioning
diagnostics of the fingers.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from graspin.exceptions import GraspinWarning, InvalidInputError, SingularGraspError
from graspin.mechanics.equations import (
    complement,
    critical_load,
    fingers_stable,
    null_space,
    reduce_constraints,
    schur_complement,
    singular_fingers,
)
from graspin.mechanics.geometric import geometric_terms, hand_jacobian
from graspin.tolerances import (
    DEFAULT_BALANCE_TOL,
    ILL_CONDITIONED,
    RANK_TOL,
    STRUCTURAL_ZERO,
    TINY,
)
from graspin.validation import readonly

if TYPE_CHECKING:
    from graspin.grasp import Grasp


@dataclass(frozen=True)
class _Analysis:
    modes_basis: np.ndarray  # (6, m): the complement of rigid and free motions
    tol: float  # eigenvalues within ±tol of zero are neither stable nor unstable
    fingers_stable: Callable[[], bool]
    critical_load: Callable[[], float]

    @classmethod
    def unloaded(cls, modes_basis: np.ndarray, tol: float) -> _Analysis:
        """Without contact forces: no geometric terms to destabilise a finger, no critical load."""
        return cls(modes_basis, tol, fingers_stable=lambda: True, critical_load=lambda: np.inf)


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
        K_structural: the stiffness at zero contact force, G (Kc⁻¹ + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ (6, 6);
            with synergies and couplings G (Kc⁻¹ + J T (Tᵗ Kq_eff T)⁻¹ Tᵗ Jᵗ)⁻¹ Gᵗ
            (:mod:`graspin.mechanics.actuation`).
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


def grasp_stiffness(
    grasp: Grasp,
    forces: np.ndarray | None = None,
    *,
    external_wrench: np.ndarray | None = None,
    balance_tol: float = DEFAULT_BALANCE_TOL,
    project: bool = False,
) -> GraspStiffness:
    """The grasp stiffness K = −∂W/∂δx at the given contact forces (also ``Grasp.stiffness``).

    Args:
        grasp: the grasp.
        forces: contact forces of shape (nc,) (see ``Grasp.G``), or None for none.
        external_wrench: the wrench the world applies to the object [N; N·m about O];
            the forces must balance it.
        balance_tol: relative tolerance of the balance check (see
            :meth:`graspin.Grasp.contact_forces`).
        project: replace the forces by the nearest balanced ones, with a warning giving
            the change (see :meth:`graspin.Grasp.contact_forces`).

    Returns:
        A :class:`graspin.GraspStiffness`.

    Raises:
        InvalidInputError: bad forces, or an external wrench without forces.
        UnbalancedForcesError: the forces do not balance the external wrench.
        SingularGraspError: the linearised grasp equations are singular (it names the fingers).
    """
    fast = _one_off().stiffness(grasp, forces, external_wrench, balance_tol, project)
    if fast is not None:  # the same result, and the reference would not have warned
        return fast
    f = None
    if forces is not None:
        f = grasp.contact_forces(
            forces, external_wrench=external_wrench, balance_tol=balance_tol, project=project
        )
    elif external_wrench is not None:
        raise InvalidInputError("an external_wrench needs contact forces that balance it")
    _warn_ill_conditioned(grasp)
    return _assemble(grasp, f)


_compiled_path = None  # graspin.fast.one_off, imported at the first stiffness


def _one_off():
    """:mod:`graspin.fast.one_off`, imported at first use (it imports graspin.grasp)."""
    global _compiled_path
    if _compiled_path is None:
        from graspin.fast import one_off

        _compiled_path = one_off
    return _compiled_path


def _assemble(grasp: Grasp, forces: np.ndarray | None) -> GraspStiffness:
    """Assemble and analyse the stiffness at checked contact ``forces`` (nc,) or None.

    The joint space is that of the grasp's actuation (:mod:`graspin.mechanics.actuation`): the
    independent coordinates ζ of the hand's couplings (J → J T, geometric terms reduced by T)
    with the servos' and synergies' stiffness Tᵗ Kq_eff T; without couplings and compliant
    synergies it is the plain joint space, with Kq.
    """
    act = grasp.actuation
    cons = reduce_constraints(
        act.jacobian(grasp.J), -grasp.G.T, grasp.compliance, grasp.rigid_components
    )
    Kq = act.stiffness
    nv = Kq.shape[0]
    zero_xq, zero_xx = np.zeros((6, nv)), np.zeros((6, 6))
    K_s = schur_complement(zero_xx, zero_xq, zero_xq.T, Kq, cons, cons.feasible)
    free = null_space(grasp.G.T)
    modes_basis = complement(np.hstack([cons.rigid, free]))

    scale = max(float(np.abs(np.linalg.eigvalsh(K_s)).max()), TINY)
    loaded = forces is not None and np.any(forces != 0)
    springs = loaded and any(c.model.zero_length for c in grasp.contacts)
    if loaded:
        if springs:
            # a zero-length spring's finger point moves with the forces (geometric.py)
            cons = reduce_constraints(
                act.jacobian(hand_jacobian(grasp, forces)),
                -grasp.G.T,
                grasp.compliance,
                grasp.rigid_components,
            )
        Gqq, Gxq, Gqx, Gxx = act.terms(geometric_terms(grasp, forces))
        try:
            K = schur_complement(Gxx, Gxq, Gqx, Kq + Gqq, cons, cons.feasible)
        except SingularGraspError as exc:
            which = (
                "the coupled joints are singular together"
                if act.coupled
                else singular_fingers(grasp, Kq + Gqq)
            )
            raise SingularGraspError(f"{exc}; {which}") from None
        analysis = _Analysis(
            modes_basis,
            RANK_TOL * scale,
            fingers_stable=lambda: fingers_stable(Kq + Gqq, cons),
            critical_load=(
                (lambda: _scanned_critical_load(grasp, forces, modes_basis))
                if springs
                else lambda: critical_load(
                    (Gxx, Gxq, Gqx, Gqq), Kq, cons, modes_basis, RANK_TOL * scale
                )
            ),
        )
    else:
        K = K_s
        analysis = _Analysis.unloaded(modes_basis, RANK_TOL * scale)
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


def _scanned_critical_load(grasp: Grasp, forces: np.ndarray, Q: np.ndarray) -> float:
    """The critical load of a grasp whose equations are not linear in the forces.

    A zero-length spring's constraint rows and geometric terms depend on its stretch d₀ ∝ f₀, so
    K(α) is not the Schur complement of a linear pencil (:func:`critical_load` would be wrong):
    the smallest eigenvalue of K(α)'s symmetric part on Q is scanned on a geometric grid of α
    (eight points per factor of two, up to a million times the forces) and its first crossing of
    zero is bisected: where definiteness is lost, as the pencil's eigenvalue gives for a
    symmetric K.
    """
    if Q.shape[1] == 0:
        return np.inf
    act = grasp.actuation
    Kq = act.stiffness

    def smallest(alpha: float) -> float:
        f = alpha * forces
        cons = reduce_constraints(
            act.jacobian(hand_jacobian(grasp, f)),
            -grasp.G.T,
            grasp.compliance,
            grasp.rigid_components,
        )
        Gqq, Gxq, Gqx, Gxx = act.terms(geometric_terms(grasp, f))
        try:
            K = Q.T @ schur_complement(Gxx, Gxq, Gqx, Kq + Gqq, cons, Q) @ Q
        except SingularGraspError:
            return -np.inf
        return float(np.linalg.eigvalsh(0.5 * (K + K.T))[0])

    previous = 0.0
    for alpha in 2.0 ** (np.arange(-48, 161) / 8):  # 2⁻⁶ … 2²⁰
        if smallest(alpha) <= 0.0:
            lo, hi = previous, float(alpha)
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (lo, mid) if smallest(mid) <= 0.0 else (mid, hi)
            return hi
        previous = float(alpha)
    return np.inf


def ill_conditioning(singular_values: np.ndarray) -> float | None:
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


def finger_conditioning(grasp: Grasp) -> dict[str, float]:
    """The ill-conditioned fingers of ``grasp``: finger name -> σ/σ_max (see ill_conditioning).

    Only rigid contacts count: a compliant contact's spring bounds the stiffness however
    singular the finger is.
    """
    rows_of: dict[str, tuple] = {}
    rigid = grasp.rigid_components
    for c, s in grasp.contact_blocks:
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


def _warn_ill_conditioned(grasp: Grasp) -> None:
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
            stacklevel=3,  # the caller of grasp_stiffness (or of Grasp.stiffness, the same)
        )
