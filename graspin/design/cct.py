"""The exact path: finger Cartesian stiffnesses mapped to joints by the conservative congruence.

Where every contact is rigid and each finger's contact rows of J form a square, invertible
block J_f, the contacts fix the finger motion: δq = T δx with T = J⁻¹ Gᵗ, and the Schur
complement of :mod:`graspin.mechanics.equations` reduces to

    K = L_xx + L_xq T + Tᵗ L_qx + Tᵗ (Kq + L_qq⁰) T.

Chen & Kao's conservative congruence transformation (CCT) chooses, per finger,

    Kq_f = J_fᵗ Kp_f J_f + K_g,f,   K_g = −L_qq⁰ = −∂(Jᵗλ)/∂q,

so that the finger behaves at its contacts as the Cartesian spring Kp_f under its grasp force;
then Tᵗ (Kq + L_qq⁰) T = G Kp Gᵗ with Kp block-diagonal over the fingers and

    K = K_f + G Kp Gᵗ,   K_f = L_xx + L_xq T + Tᵗ L_qx   (Cutkosky & Wright, Section 3.4, drop
    the finger-side term; here it is exact).

Dᵗ K D = K_d is affine in the entries of the Kp_f, and so in those of Kq's finger blocks:
distributing the target over the fingers is a linear least-squares problem, solved in the
entries of Kq (where the distribution is not unique, the Kq nearest the grasp's own), and Kp
follows from Kq in closed form.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from graspin.design.stiffness_map import force_terms
from graspin.exceptions import InvalidInputError
from graspin.mechanics.equations import finger_rows

if TYPE_CHECKING:
    from graspin.grasp import Grasp

#: J_f counts as invertible when σ_min/σ_max exceeds this.
CCT_CONDITION = 1e-8


@dataclass(frozen=True)
class CCTDesign:
    """The exact design: per-finger Cartesian stiffnesses and the joint stiffness they need.

    Attributes:
        Kq: joint stiffness (nv, nv).
        Kp: block-diagonal contact-space stiffness (nc, nc), the fingers' Cartesian springs.
        geometric: K_g = −L_qq⁰ (nv, nv), the joint stiffness the grasp forces take back.
        K_fixed: K_f (6, 6), the part of K no Kq changes.
        rank: rank of the linear map from the finger blocks of Kq to Dᵗ K D.
    """

    Kq: np.ndarray
    Kp: np.ndarray
    geometric: np.ndarray
    K_fixed: np.ndarray
    rank: int


def cct_applicability(grasp: Grasp) -> str | None:
    """Why the CCT path does not apply to ``grasp``, or None when it does."""
    if not grasp.rigid_components.all():
        return "it needs rigid contacts (a compliant contact leaves the finger motion free)"
    rows_of = finger_rows(grasp)
    on_fingers = sum(len(rows) for _, rows in rows_of.values())
    if on_fingers != grasp.nc:
        return "it needs every contact on a finger (a contact on the palm has no joints)"
    for name, (finger, rows) in rows_of.items():
        v = list(finger.velocity_indices)
        if len(rows) != len(v):
            return (
                f"finger {name!r} has {len(rows)} transmitted contact components and {len(v)} "
                "joints: the contacts fix its motion only when the two are equal"
            )
        s = np.linalg.svd(grasp.J[np.ix_(rows, v)], compute_uv=False)
        if not s[-1] > CCT_CONDITION * s[0]:
            return f"finger {name!r} is singular (sigma_min/sigma_max = {s[-1] / s[0]:.2g})"
    covered = [i for finger, _ in rows_of.values() for i in finger.velocity_indices]
    if len(set(covered)) != len(covered):
        return "fingers share joints (a palm joint moves several fingers)"
    outside = np.setdiff1d(np.arange(grasp.hand.nv), covered)
    if outside.size and np.any(grasp.J[:, outside] != 0):
        return "a joint outside the touching fingers moves a contact"
    return None


def cct_design(
    grasp: Grasp,
    forces: np.ndarray | None,
    directions: np.ndarray,
    target: np.ndarray,
    weights: np.ndarray,
) -> CCTDesign:
    """Distribute the target over the fingers (least squares in Kp) and map it to joints.

    Joints of fingers without contacts keep ``grasp``'s gains.

    Raises:
        InvalidInputError: the CCT path does not apply (the message says why).
    """
    reason = cct_applicability(grasp)
    if reason is not None:
        raise InvalidInputError(f"the conservative congruence path does not apply: {reason}")
    nv, nc = grasp.hand.nv, grasp.nc
    Lqq0, Lxq, Lqx, Lxx = force_terms(grasp, forces)
    rows_of = finger_rows(grasp)
    T = np.zeros((nv, 6))  # δq = T δx
    for finger, rows in rows_of.values():
        v = list(finger.velocity_indices)
        T[v] = np.linalg.solve(grasp.J[np.ix_(rows, v)], grasp.G.T[rows])
    K_fixed = Lxx + Lxq @ T + T.T @ Lqx
    D = np.asarray(directions)
    TD = T @ D  # (nv, d): Dᵗ Tᵗ E_ij T D = outer(TD[i], TD[j]) (+ transpose)
    # The unknowns are the entries of each finger's block of Kq, in which Dᵗ K D is affine
    # (the same as the entries of Kp_f = J_f⁻ᵗ (Kq_f + L_qq⁰_f) J_f⁻¹, but better scaled: a
    # finger's torsion row makes J_f⁻¹ large). Where many blocks meet the target, the one
    # nearest the grasp's own Kq in the scale of its gains is taken (a minimum-norm
    # correction), so that the gains change no more than the target needs.
    pairs = [
        (i, j)
        for finger, _ in rows_of.values()
        for i in finger.velocity_indices
        for j in finger.velocity_indices
        if i <= j
    ]
    cols = []
    for i, j in pairs:
        E = np.outer(TD[i], TD[j])
        cols.append((weights * (E + E.T if i != j else E)).ravel())
    A = np.array(cols).T
    Kq0 = np.asarray(grasp.joint_stiffness)
    k0 = np.diag(Kq0)
    scale = np.array([np.sqrt(k0[i] * k0[j]) for i, j in pairs])
    x0 = np.array([Kq0[i, j] for i, j in pairs])
    fixed = K_fixed + T.T @ Lqq0 @ T
    rhs = (weights * (target - D.T @ fixed @ D)).ravel() - A @ x0
    dx, _, rank, _ = np.linalg.lstsq(A * scale, rhs, rcond=None)
    x = x0 + dx * scale
    Kq = np.array(Kq0, dtype=float)
    for (i, j), value in zip(pairs, x):
        Kq[i, j] = Kq[j, i] = value
    Kp = np.zeros((nc, nc))
    for finger, rows in rows_of.values():
        v = list(finger.velocity_indices)
        Jinv = np.linalg.inv(grasp.J[np.ix_(rows, v)])
        Kp[np.ix_(rows, rows)] = Jinv.T @ (Kq + Lqq0)[np.ix_(v, v)] @ Jinv
    return CCTDesign(Kq, Kp, -Lqq0, K_fixed, int(rank))
