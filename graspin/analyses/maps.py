"""The quasi-static maps of a grasp: what a change of the actuation or of the load moves.

SynGrasp's ``SGquasistaticMaps`` (Prattichizzo, Malvezzi, Gabiccini and Bicchi, 2013) with the
geometric terms of the contact forces that SynGrasp leaves out. The linearised grasp equations
of :mod:`graspin.mechanics.equations`, in the actuation's coordinates
(:mod:`graspin.mechanics.actuation`: joint motions δq = T δζ, synergy inputs δz), are

    [Tᵗ L_qq T   −Tᵗ Kq S      Tᵗ Jᵗ   Tᵗ L_qx] [δζ]   [0       ]
    [−Sᵗ Kq T    Sᵗ Kq S + Kz  0       0      ] [δz]   [Kz δz_r ]
    [J T         0             −C      −Gᵗ    ] [δλ] = [0       ]
    [L_xq T      0             −G      L_xx   ] [δu]   [δW_ext  ]

with L_qq = Kq + ∂(Jᵗλ)/∂q and the other geometric blocks of
:mod:`graspin.mechanics.geometric` (zero without forces). With rigid synergy actuators (Kz =
None) the z rows go and δz = δz_r, the right-hand side of the joint rows becoming Tᵗ Kq S δz_r.
Without synergies the inputs are the joint references themselves (S = I). At zero force and
without couplings the solution is SynGrasp's: with K_ceq = (Kc⁻¹ + J Kq⁻¹ Jᵗ + J S Kz⁻¹ Sᵗ Jᵗ)⁻¹
and K = G K_ceq Gᵗ, δu = K⁻¹ G K_ceq J S δz_r and δλ = (I − K_ceq Gᵗ K⁻¹ G) K_ceq J S δz_r.

Where rigid contacts leave internal forces indeterminate, or no contact resists an object
motion, the equations are singular: the maps are their minimum-norm solutions (Euclidean in
each block), with a GraspinWarning when an object motion is undetermined or a load unresisted.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from graspin.exceptions import GraspinWarning, InvalidInputError
from graspin.mechanics.equations import equilibration, numerical_rank
from graspin.mechanics.geometric import geometric_terms, hand_jacobian
from graspin.tolerances import DEFAULT_BALANCE_TOL, EQUILIBRATED_RANK_TOL, RANK_TOL, TINY
from graspin.validation import caller_stacklevel, readonly

if TYPE_CHECKING:
    from graspin.grasp import Grasp

__all__ = ["QuasiStaticMaps", "quasistatic_maps"]


@dataclass(frozen=True)
class QuasiStaticMaps:
    """The linear maps from the inputs δz_r (nz) and the load δW_ext (6) to the grasp's response.

    nz is the number of synergies (the joints, nz = nv, when the grasp has none); the inputs
    are the synergy references z_r (the joint references q_r), in the units S gives them.
    Forces are the contact-force multipliers (nc, the columns of ``grasp.G``, in the fingers'
    contact frames, as :class:`graspin.mechanics.quasistatic.QuasiStaticSolver` reports them).

    Attributes:
        reference_to_motion: δu/δz_r (6, nz): the object twist [m; rad per unit input].
        reference_to_forces: δλ/δz_r (nc, nz) [N, N·m per unit input].
        reference_to_joints: δq/δz_r (nv, nz) [rad or m per unit input].
        reference_to_torques: δτ/δz_r (nv, nz): the servo torques τ = Kq (q_r − q).
        reference_to_synergies: δz/δz_r (nz, nz): the synergy inputs (the identity with rigid
            synergy actuators).
        wrench_to_motion: δu/δW_ext (6, 6) [m/N, rad/(N·m), ...]: on the resisted motions, K⁻¹.
        wrench_to_forces: δλ/δW_ext (nc, 6).
        wrench_to_joints: δq/δW_ext (nv, 6).
        wrench_to_torques: δτ/δW_ext (nv, 6).
        wrench_to_synergies: δz/δW_ext (nz, 6) (zero with rigid synergy actuators).
        rigid_body_motions: orthonormal basis (6, k) of the object motions the inputs produce
            without changing any contact force (SynGrasp's rigid-body motions, here with the
            geometric terms: the images under ``reference_to_motion`` of the inputs in the null
            space of ``reference_to_forces``).
        rigid_body_inputs: orthonormal basis (nz, k') of those inputs (δλ = 0).
        undetermined_motions: orthonormal basis (6, d) of object motions the equations leave
            undetermined (e.g. a rotation about the line through two point contacts without
            load); the motion maps are minimal along them.
        unresisted: orthonormal basis (6, u) of the loads no deformation resists; the wrench
            maps are meaningless for a load's component along them.
        forces: the contact forces λ₀ (nc,) the maps are linearised at, or None (structural).
    """

    reference_to_motion: np.ndarray
    reference_to_forces: np.ndarray
    reference_to_joints: np.ndarray
    reference_to_torques: np.ndarray
    reference_to_synergies: np.ndarray
    wrench_to_motion: np.ndarray
    wrench_to_forces: np.ndarray
    wrench_to_joints: np.ndarray
    wrench_to_torques: np.ndarray
    wrench_to_synergies: np.ndarray
    rigid_body_motions: np.ndarray
    rigid_body_inputs: np.ndarray
    undetermined_motions: np.ndarray
    unresisted: np.ndarray
    forces: np.ndarray | None


def quasistatic_maps(
    grasp: Grasp,
    forces: np.ndarray | None = None,
    *,
    external_wrench: np.ndarray | None = None,
    balance_tol: float = DEFAULT_BALANCE_TOL,
) -> QuasiStaticMaps:
    """The quasi-static maps of ``grasp`` at the contact forces ``forces`` (see the module).

    Args:
        grasp: the grasp, with its synergies and couplings.
        forces: contact forces λ₀ (nc,) balancing ``external_wrench``; None for the structural
            maps (no geometric terms), SynGrasp's.
        external_wrench: the wrench W₀ the world applies to the object [N; N·m about O].
        balance_tol: relative tolerance of the balance check (:meth:`graspin.Grasp.contact_forces`).

    Returns:
        A :class:`QuasiStaticMaps`.

    Raises:
        InvalidInputError: bad forces, or an external wrench without forces.
        UnbalancedForcesError: the forces do not balance the external wrench.

    Warns:
        GraspinWarning: an object motion is undetermined or a load unresisted (the bases in
            the result say which).
    """
    lam0 = None
    if forces is not None:
        lam0 = np.array(
            grasp.contact_forces(forces, external_wrench=external_wrench, balance_tol=balance_tol)
        )
    elif external_wrench is not None:
        raise InvalidInputError("an external_wrench needs contact forces that balance it")
    act = grasp.actuation
    T, S, Kq, Kz = act.coupling_basis, act.synergies, grasp.joint_stiffness, act.synergy_stiffness
    nr, nz, nc = T.shape[1], S.shape[1], grasp.nc
    loaded = lam0 is not None and np.any(lam0 != 0)
    if loaded:
        Gqq, Gxq, Gqx, Gxx = act.terms(geometric_terms(grasp, lam0))
        J = act.jacobian(hand_jacobian(grasp, lam0))
    else:
        Gqq, Gxq, Gqx, Gxx = act.no_terms()
        J = act.jacobian(np.asarray(grasp.J))
    G, C = np.asarray(grasp.G), np.asarray(grasp.compliance)
    KqS = Kq @ S
    nzu = 0 if Kz is None else nz
    n = nr + nzu + nc + 6
    q_, z_, l_, x_ = (
        slice(0, nr),
        slice(nr, nr + nzu),
        slice(nr + nzu, nr + nzu + nc),
        slice(nr + nzu + nc, n),
    )
    M = np.zeros((n, n))
    M[q_, q_] = T.T @ Kq @ T + Gqq
    M[q_, l_], M[q_, x_] = J.T, Gqx
    M[l_, q_], M[l_, l_], M[l_, x_] = J, -C, -G.T
    M[x_, q_], M[x_, l_], M[x_, x_] = Gxq, -G, Gxx
    rhs = np.zeros((n, nz + 6))
    if nzu:
        M[q_, z_], M[z_, q_] = -T.T @ KqS, -KqS.T @ T
        M[z_, z_] = S.T @ KqS + Kz
        rhs[z_, :nz] = Kz
    else:
        rhs[q_, :nz] = T.T @ KqS
    rhs[x_, nz:] = np.eye(6)

    solution, null, unresisted = _minimum_norm(M, rhs, x_)
    dzeta, dlam, du = solution[q_], solution[l_], solution[x_]
    # rigid synergy actuators: z follows its reference, and no load moves it
    dz = solution[z_] if nzu else np.hstack([np.eye(nz), np.zeros((nz, 6))])
    dq = T @ dzeta
    dtau = KqS @ dz - Kq @ dq

    # null vectors that move the object (those of indeterminate forces do not)
    moving = np.linalg.norm(null[x_], axis=0) > 1e-8
    undetermined = _orthonormal(null[x_][:, moving]) if moving.any() else np.zeros((6, 0))
    problems = []
    if undetermined.shape[1]:
        problems.append(
            f"leaves {undetermined.shape[1]} object motion(s) undetermined (basis "
            f"{np.array2string(undetermined.T, precision=3)} [m; rad]: the motion maps are "
            "minimal along them)"
        )
    if unresisted.shape[1]:
        problems.append(
            f"does not resist {unresisted.shape[1]} load direction(s) (basis "
            f"{np.array2string(unresisted.T, precision=3)} [N; N·m]: the wrench maps are "
            "meaningless for a load's component along them)"
        )
    if problems:
        warnings.warn(
            f"the grasp {' and '.join(problems)}; e.g. a rotation about the line through two "
            "point contacts, which no contact resists",
            GraspinWarning,
            stacklevel=caller_stacklevel(),
        )
    P_r = dlam[:, :nz]
    inputs = _null(P_r)
    motions = _orthonormal(du[:, :nz] @ inputs) if inputs.shape[1] else np.zeros((6, 0))
    return QuasiStaticMaps(
        reference_to_motion=readonly(du[:, :nz]),
        reference_to_forces=readonly(P_r),
        reference_to_joints=readonly(dq[:, :nz]),
        reference_to_torques=readonly(dtau[:, :nz]),
        reference_to_synergies=readonly(dz[:, :nz]),
        wrench_to_motion=readonly(du[:, nz:]),
        wrench_to_forces=readonly(dlam[:, nz:]),
        wrench_to_joints=readonly(dq[:, nz:]),
        wrench_to_torques=readonly(dtau[:, nz:]),
        wrench_to_synergies=readonly(dz[:, nz:]),
        rigid_body_motions=readonly(motions),
        rigid_body_inputs=readonly(inputs),
        undetermined_motions=readonly(undetermined),
        unresisted=readonly(unresisted),
        forces=None if lam0 is None else readonly(lam0),
    )


def _minimum_norm(
    M: np.ndarray, rhs: np.ndarray, x_: slice
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solve M X = rhs in the least-squares sense, minimal off M's null space.

    Rows and columns are equilibrated first, so that the rank means something across mixed
    units (:func:`graspin.mechanics.equations.equilibration`).

    Returns:
        (X, null, unresisted): null is an orthonormal basis (n, d) of M's null space in the
        original variables, X has no component along it, and unresisted an orthonormal basis
        (6, u) of the loads (rows ``x_``) outside M's range.
    """
    r, c = equilibration(M)
    Ms = r[:, None] * M * c[None, :]
    U, s, Vt = np.linalg.svd(Ms)
    rank = numerical_rank(s, EQUILIBRATED_RANK_TOL, floor=0.0)
    X = c[:, None] * (Vt[:rank].T @ ((U[:, :rank].T @ (r[:, None] * rhs)) / s[:rank, None]))
    null = np.zeros((M.shape[0], 0))
    unresisted = np.zeros((6, 0))
    if rank < M.shape[0]:
        null = _orthonormal(c[:, None] * Vt[rank:].T)
        X = X - null @ (null.T @ X)
        left = r[:, None] * U[:, rank:]
        wrench = left[x_]
        keep = np.linalg.norm(wrench, axis=0) > 1e-8 * np.linalg.norm(left, axis=0)
        if keep.any():
            unresisted = _orthonormal(wrench[:, keep])
    return X, null, unresisted


def _orthonormal(A: np.ndarray) -> np.ndarray:
    """Orthonormal basis of the columns of A, at :data:`RANK_TOL` relative."""
    if A.size == 0:
        return np.zeros((A.shape[0], 0))
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    return U[:, : int(np.sum(s > RANK_TOL * max(float(s.max()), TINY)))]


def _null(A: np.ndarray) -> np.ndarray:
    """Orthonormal basis of the null space of A, at :data:`RANK_TOL` relative to σ_max."""
    _, s, Vt = np.linalg.svd(A)
    rank = int(np.sum(s > RANK_TOL * max(float(s.max(initial=0.0)), TINY)))
    return Vt[rank:].T
