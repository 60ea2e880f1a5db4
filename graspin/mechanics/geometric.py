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

A zero-length-spring contact (``PointContact(..., spring="zero_length")``) is a potential of
its own, ½ sᵗ K_w s with s = x_F − x_O the stretch between a material point of the finger and
one of the object and K_w = R [Kc] Rᵗ in the axes of the contact frame at the grasp configuration.
Under a preload f₀ the two points are apart by d₀ = K_w⁻¹ f₀: x_O is the contact point, x_F is
p + d₀ on the link. The force f = K_w s keeps world axes, so its terms are those of a point
force at x_F on the finger and at p on the object (no [f]× J terms), the finger's Jacobian
being that of x_F, J_l − [d₀]× J_a (:func:`hand_jacobian`), and its Hessian

    ∂²x_F/∂q_a∂q_b = H_l + H_a × d₀ + J_a,a × (J_a,b × d₀),

so L_qq ∋ sym(f·H_l + (d₀ × f)·H_a + J_aᵗ (d₀ fᵗ − (f·d₀) I) J_a). For an isotropic spring
(d₀ ∥ f₀) the first-order force change equals the finger-axes pad's, k [δφ]× d₀ = [δφ]× f₀, and
the two models differ by terms of order |f₀|²/k.

Two constraints are not integrable and are linearised from their velocity-level form instead:
rolling (:func:`_rolling_terms`) and a soft finger's spin about the object's normal
(:func:`_spin_terms`); both make the blocks non-symmetric (L_qx ≠ L_xqᵗ) under load.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from graspin.spatial import skew, skew_stack

if TYPE_CHECKING:
    from graspin.contacts.contact import Contact
    from graspin.grasp import Grasp


def geometric_terms(
    grasp: Grasp, forces: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The force-dependent blocks (L_qq, L_xq, L_qx, L_xx) at contact forces ``forces`` (nc,).

    Returns:
        L_qq of shape (nv, nv), L_xq of shape (6, nv), L_qx of shape (nv, 6), L_xx of shape
        (6, 6); all linear in the forces. L_qq excludes the joint stiffness Kq. L_qx = L_xqᵗ
        unless a contact rolls or a soft finger carries a torsion.
    """
    k = len(grasp.contacts)
    full = np.zeros((k, 6))
    for i, (c, s) in enumerate(grasp.contact_blocks):
        full[i, list(c.model.indices)] = forces[s]
    R = np.stack([c.rotation for c in grasp.contacts])  # (k, 3, 3)
    fm = np.concatenate([R @ full[:, :3, None], R @ full[:, 3:, None]], axis=1)[..., 0]  # (k, 6)
    f, m = fm[:, :3], fm[:, 3:]
    rolls = np.array([c.model.rolls for c in grasp.contacts])
    fixed = ~rolls
    springs = np.array([c.model.zero_length for c in grasp.contacts])
    pad = fixed & ~springs  # force axes turning with the finger link
    r = grasp.arms
    Jl = grasp.frame_jacobians[:, :3]
    Ja = grasp.frame_jacobians[:, 3:]
    H = grasp.kinematic_hessians
    F = skew_stack(f)

    # Contacts whose point is fixed on the finger: the Lagrangian terms of the module doc.
    # Moments (soft, planar and soft curved contacts) act through the relative rotation of the
    # two frames whether or not the contact point rolls. (Products by contact, summed: the
    # same sums as the module doc's, without a masked copy where every contact is a pad.)
    T = np.tensordot(fm, H, axes=([0, 1], [0, 1]))  # Σ f·H_l + m·H_a
    if springs.any():
        # the zero-length springs' finger points sit at p + d₀ on the link (module doc)
        d = spring_offsets(grasp, forces)
        ds, fs, Js = d[springs], f[springs], Ja[springs]
        T += np.tensordot(np.cross(ds, fs), H[springs, 3:], axes=([0, 1], [0, 1]))
        dot = np.einsum("ka,ka->k", fs, ds)
        S = ds[:, :, None] * fs[:, None, :] - dot[:, None, None] * np.eye(3)
        T += np.tensordot(Js, S @ Js, axes=([0, 1], [0, 1]))
    if pad.all():
        Fp, Jap, Jlp, rp = F, Ja, Jl, r
    else:
        Fp, Jap, Jlp, rp = F[pad], Ja[pad], Jl[pad], r[pad]
    FJa = Fp @ Jap  # (k, 3, nv): [f]× J_a per contact
    X = np.tensordot(Jap, Fp @ Jlp, axes=([0, 1], [0, 1]))  # Σ J_aᵗ [f]× J_l
    L_qq = 0.5 * (T + T.T) + X + X.T

    L_xq = np.zeros((6, grasp.hand.nv))
    L_xq[:3] = FJa.sum(axis=0)
    L_xq[3:] = (skew_stack(rp) @ FJa).sum(axis=0) + 0.5 * (skew_stack(m) @ Ja).sum(axis=0)
    L_qx = L_xq.T.copy()

    ff, rf = (f, r) if fixed.all() else (f[fixed], r[fixed])
    fr = np.einsum("ka,ka->k", ff, rf)
    outer = ff.T @ rf
    moment = np.cross(rf, ff).sum(axis=0) + m.sum(axis=0)
    L_xx = np.zeros((6, 6))
    L_xx[3:, 3:] = fr.sum() * np.eye(3) - 0.5 * (outer + outer.T) + 0.5 * skew_stack(moment)

    for i in np.flatnonzero(rolls):
        rq, rqx, rxq, rxx = _rolling_terms(grasp.contacts[i], f[i], r[i], Jl[i], Ja[i])
        L_qq += rq
        L_qx += rqx
        L_xq += rxq
        L_xx += rxx
    for i in np.flatnonzero([c.model.spins for c in grasp.contacts]):
        sq, sqx, sxq, sxx = _spin_terms(m[i], Ja[i])
        L_qq += sq
        L_qx += sqx
        L_xq += sxq
        L_xx += sxx
    return L_qq, L_xq, L_qx, L_xx


def spring_offsets(grasp: Grasp, forces: np.ndarray | None) -> np.ndarray:
    """The stretch d₀ = K_w⁻¹ f₀ of each contact [m], shape (k, 3), world axes.

    Zero but for zero-length-spring contacts, whose finger material point lies at the contact
    point plus d₀ under the contact forces ``forces`` (nc,) (module doc).
    """
    d = np.zeros((len(grasp.contacts), 3))
    if forces is None:
        return d
    for i, (c, s) in enumerate(grasp.contact_blocks):
        if c.model.zero_length:
            d[i] = c.rotation @ (c.model.compliance() @ forces[s])
    return d


def hand_jacobian(grasp: Grasp, forces: np.ndarray | None) -> np.ndarray:
    """The hand Jacobian under the contact forces ``forces`` (nc,), shape (nc, nv).

    :attr:`graspin.grasp.Grasp.J`, but a zero-length-spring contact's rows are those of its
    finger material point p + d₀, Rᵗ(J_l − [d₀]× J_a): they depend on the forces.
    """
    d = spring_offsets(grasp, forces)
    if not d.any():
        return grasp.J
    J = np.array(grasp.J)
    for i, (c, s) in enumerate(grasp.contact_blocks):
        if c.model.zero_length:
            Jf = grasp.frame_jacobians[i]
            J[s] = c.rotation.T @ (Jf[:3] - skew(d[i]) @ Jf[3:])
    return J


def _spin_terms(
    m: np.ndarray, Ja: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What a velocity-level spin constraint adds to the terms of log(R_Oᵗ R_F) above.

    A soft finger's torsion m = τ n acts about the object's normal n, which turns with the
    object, and holds n · ω_rel = 0 with ω_rel = J_a δq − δθ (not integrable). Its moment
    enters the equations as J_a(q)ᵗ m(x) on the finger and m(x) on the object, so

        L_qq ∋ m·H_a (not symmetrised),  L_qx ∋ −J_aᵗ[m]× (θ columns),  L_xq ∋ 0,  L_xx ∋ [m]×,

    where the integrable log model has sym(m·H_a), −½J_aᵗ[m]×, ½[m]×J_a and ½[m]×. The
    difference is ½ Ωᵗ[m]×Ω with Ω = [J_a, −I] (the Lie bracket of the spin constraint):
    antisymmetric, so it changes K's antisymmetric part only to first order in the torsion.
    """
    M = skew(m)
    nv = Ja.shape[1]
    L_qx = np.zeros((nv, 6))
    L_qx[:, 3:] = -0.5 * Ja.T @ M
    L_xq = np.zeros((6, nv))
    L_xq[3:] = -0.5 * M @ Ja
    L_xx = np.zeros((6, 6))
    L_xx[3:, 3:] = 0.5 * M
    return 0.5 * Ja.T @ M @ Ja, L_qx, L_xq, L_xx


def _rolling_terms(
    contact: Contact, f: np.ndarray, r: np.ndarray, Jl: np.ndarray, Ja: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Terms of a rolling contact, beyond f·H_l (already in L_qq), in world-fixed force axes.

    The contact point p, taken on the fingertip's surface, slides along the link relative to
    the finger's material point by (Montana's contact equations, to first order)

        δr = (K_f + K_o)⁻¹ [δφ_rel × n − K_o (δp_F − δp_O)],   δφ_rel = J_a δq − δθ,

    with K_f, K_o the surfaces' curvature matrices in the tangent plane and δp_F − δp_O the
    tangential deflection of a compliant contact. The force f acts at p: on the finger through
    the Jacobian of its material point there, J_l − [δr]× J_a, and on the object with the arm
    p − O. For a rigid contact these terms do not depend on the force axes.
    """
    R = contact.rotation
    T, n = R[:, :2], R[:, 2]
    model = contact.model
    Ko = T @ model.object_curvature @ T.T
    Kinv = T @ np.linalg.inv(model.finger_curvature + model.object_curvature) @ T.T
    Xi = np.hstack([np.eye(3), -skew(r)])  # object material point: δp_O = Ξ δx
    E_p = np.hstack([np.eye(3), np.zeros((3, 3))])
    E_theta = np.hstack([np.zeros((3, 3)), np.eye(3)])
    N, F = skew(n), skew(f)
    D_q = -Kinv @ (N @ Ja + Ko @ Jl)  # δr = D_q δq + D_x δx
    D_x = Kinv @ (N @ E_theta + Ko @ Xi)
    L_xq = np.zeros((6, Jl.shape[1]))
    L_xq[3:] = F @ (Jl + D_q)
    L_xx = np.zeros((6, 6))
    L_xx[3:] = F @ (D_x - E_p)
    return -Ja.T @ F @ D_q, -Ja.T @ F @ D_x, L_xq, L_xx
