"""The geometric terms that the contact forces add to the linearised grasp equations.

Each contact constrains the finger's contact frame F (attached to the link) against the object's
contact frame (attached to the object), both equal to the contact frame at the grasp
configuration. The transmitted components of

    ζ = [R_Fᵗ (p_F − p_O); log(R_Oᵗ R_F)]

are zero for a rigid contact and equal [Kc]⁻¹ (λ − λ₀) for a compliant one; the contact forces λ
are their multipliers. With s = λᵗζ, the blocks returned here are the second derivatives of s
at the grasp configuration, the object displaced by a world twist δx = [δp; δθ] about O:

    L_qq = ∂(Aqᵗλ)/∂q,   L_xq = ∂(−W)/∂q,   L_xx = ∂(−W)/∂δx,

with W = −Axᵗλ the wrench on the object. With f = R λ_t and m = R λ_r the contact force and
moment in base axes, r = p − O, and J_l, J_a, H_l, H_a the linear and angular rows of the
contact frame's Jacobian and kinematic Hessian (base-aligned axes):

    L_qq = Σ sym(f·H_l + m·H_a) + J_aᵗ[f]× J_l − J_lᵗ[f]× J_a      (finger side, symmetric)
    L_pq = [f]× J_a,   L_θq = [r]×[f]× J_a + ½ [m]× J_a                  (coupling)
    L_θθ = (f·r) I − ½ (f rᵗ + r fᵗ) + ½ [r × f + m]×                    (object side)

The [f]× J terms come from the finger frame turning with the link (so the force of a compliant
fingertip turns with it); the last term of L_θθ turns the Hessian of s into the derivative of
the wrench, which differs from it by ½[W]× when the object carries an external moment.
"""

from __future__ import annotations

import numpy as np

from graspin.spatial import skew_stack


def geometric_terms(grasp, forces: np.ndarray):
    """The force-dependent blocks (L_qq, L_xq, L_xx) at contact forces ``forces`` (nc,).

    Returns:
        L_qq of shape (nv, nv), L_xq of shape (6, nv), L_xx of shape (6, 6); all linear in the
        forces. L_qq excludes the joint stiffness Kq.
    """
    k = len(grasp.contacts)
    full = np.zeros((k, 6))
    for i, (c, s) in enumerate(zip(grasp.contacts, grasp.slices)):
        full[i, list(c.model.indices)] = forces[s]
    R = np.stack([c.rotation for c in grasp.contacts])  # (k, 3, 3)
    f = np.einsum("kab,kb->ka", R, full[:, :3])
    m = np.einsum("kab,kb->ka", R, full[:, 3:])
    r = grasp.arms
    Jl = grasp.frame_jacobians[:, :3]
    Ja = grasp.frame_jacobians[:, 3:]
    H = grasp.kinematic_hessians
    F = skew_stack(f)

    T = np.einsum("ka,kaij->ij", f, H[:, :3]) + np.einsum("ka,kaij->ij", m, H[:, 3:])
    X = np.einsum("kai,kab,kbj->ij", Ja, F, Jl)  # Σ J_aᵗ [f]× J_l
    L_qq = 0.5 * (T + T.T) + X + X.T

    L_xq = np.zeros((6, grasp.hand.nv))
    L_xq[:3] = np.einsum("kab,kbj->aj", F, Ja)
    L_xq[3:] = np.einsum("kab,kbc,kcj->aj", skew_stack(r), F, Ja) + 0.5 * np.einsum(
        "kab,kbj->aj", skew_stack(m), Ja
    )

    fr = np.einsum("ka,ka->k", f, r)
    outer = np.einsum("ka,kb->ab", f, r)
    moment = np.cross(r, f).sum(axis=0) + m.sum(axis=0)
    L_xx = np.zeros((6, 6))
    L_xx[3:, 3:] = fr.sum() * np.eye(3) - 0.5 * (outer + outer.T) + 0.5 * skew_stack(moment)
    return L_qq, L_xq, L_xx
