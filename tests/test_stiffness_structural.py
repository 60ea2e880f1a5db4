"""The structural grasp stiffness (no contact force) against references derived in the test.

References: the formula G (Kc⁻¹ + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ by linear solves; closed forms for Cutkosky &
Wright's two planar fingers and for Cartesian fingers; minimum-energy finger motions computed by
null-space minimisation for redundant fingers; least-squares residuals for the object motions that
rigid, over-determined contacts block; the wrench/twist transforms for a change of object origin.
"""

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import block_diag, null_space

from graspin import Contact, Grasp, GraspinWarning, Hand, PlanarContact, PointContact, SoftFinger
from graspin.hands.synthetic import cartesian_fingers_urdf

TIP_RADIUS = 0.012  # radius of the Allegro fingertips' collision spheres [m]
W, RF = 0.05, 0.03  # the two-finger hand's object width and tip offset r_f [m]
KA, KB, KC = 300.0, 200.0, 0.5  # its joint servos a, b [N/m] and c [N·m/rad]
REL = 1e-10


def allegro_q(hand, seed):
    lo, hi = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    return lo + (hi - lo) * np.random.default_rng(seed).uniform(0.25, 0.75, hand.nq)


def allegro_grasp(hand, seed, models, joint_stiffness=None, **kwargs):
    """Fingertip contacts on the sides of the tips that face each other, at a random q."""
    q = allegro_q(hand, seed)
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    tips = [
        data.oMf[hand.model.getFrameId(f.tip, pin.BODY)].translation for f in hand.fingers
    ]
    centre = np.mean(tips, axis=0)
    contacts = []
    for finger, p, model in zip(hand.fingers, tips, models, strict=True):
        n = (p - centre) / np.linalg.norm(p - centre)
        contacts.append(Contact(finger.tip, p - TIP_RADIUS * n, n, model))
    if joint_stiffness is None:
        joint_stiffness = np.random.default_rng(seed + 100).uniform(1.0, 3.0, hand.nv)
    return Grasp(hand, q, contacts, joint_stiffness=joint_stiffness, **kwargs)


def two_grasp(hand, model, **kwargs):
    contacts = [
        Contact("left_tip", [-W / 2, 0, 0], [-1, 0, 0], model),
        Contact("right_tip", [W / 2, 0, 0], [1, 0, 0], model),
    ]
    kwargs.setdefault("joint_stiffness", [KA, KB, KC, KA, KB, KC])
    return Grasp(hand, hand.neutral(), contacts, **kwargs)


def random_spd(n, seed, scale=1.0):
    A = np.random.default_rng(seed).normal(size=(n, n))
    return scale * (A @ A.T / n + np.eye(n))


def formula(grasp, compliance):
    """G (Kc⁻¹ + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ with linear solves only."""
    G, J, Kq = grasp.G, grasp.J, grasp.joint_stiffness
    return G @ np.linalg.solve(compliance + J @ np.linalg.solve(Kq, J.T), G.T)


def projector(basis):
    return basis @ basis.T


def assert_close(actual, expected, rel=REL):
    scale = np.abs(expected).max()
    assert scale > 0
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rel * scale)


def origin_shift(d):
    """X with W' = X W for the wrench about O' = O + d: the moment loses d × F."""
    X = np.eye(6)
    X[3:, :3] = -np.column_stack([np.cross(d, e) for e in np.eye(3)])
    return X


# -- the formula on the Allegro hand --------------------------------------------------------------
COMPLIANT = {
    "point": ([PointContact(0.5, stiffness=800.0)] * 4, [np.eye(3) / 800.0] * 4),
    "mixed": (
        [
            PointContact(0.5, stiffness=[400.0, 500.0, 900.0]),
            SoftFinger(0.5, 0.01, stiffness=[600.0, 600.0, 1200.0, 0.3]),
            PlanarContact(0.8, stiffness=np.diag([500.0, 500, 1000, 0.5, 0.5, 0.2])),
            PointContact(0.5, stiffness=random_spd(3, 0, 700.0)),
        ],
        [
            np.diag(1 / np.array([400.0, 500.0, 900.0])),
            np.diag(1 / np.array([600.0, 600.0, 1200.0, 0.3])),
            np.diag(1 / np.array([500.0, 500, 1000, 0.5, 0.5, 0.2])),
            np.linalg.inv(random_spd(3, 0, 700.0)),
        ],
    ),
}


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("case", ["point", "mixed"])
def test_compliant_fingertips_match_the_formula(case, seed, allegro):
    models, compliances = COMPLIANT[case]
    grasp = allegro_grasp(allegro, seed, models)
    s = grasp.stiffness()
    assert_close(s.K, formula(grasp, block_diag(*compliances)))
    assert s.rigid.shape == (6, 0) and s.free.shape == (6, 0)


@pytest.mark.parametrize("seed", [0, 3])
@pytest.mark.parametrize("models", [[PointContact(0.5)] * 4, [SoftFinger(0.5, 0.01)] * 4])
def test_rigid_fingertips_match_the_formula(models, seed, allegro):
    grasp = allegro_grasp(allegro, seed, models, joint_stiffness=random_spd(16, seed, 2.0))
    s = grasp.stiffness()
    assert_close(s.K, formula(grasp, np.zeros((grasp.nc, grasp.nc))))
    assert s.rigid.shape == (6, 0)


def test_structural_stiffness_is_symmetric_psd_with_no_geometric_part(allegro):
    grasp = allegro_grasp(allegro, 4, COMPLIANT["mixed"][0])
    s = grasp.stiffness()
    np.testing.assert_allclose(s.K, s.K.T, rtol=0, atol=1e-12 * np.abs(s.K).max())
    assert np.linalg.eigvalsh(s.K).min() > -1e-12 * np.abs(s.K).max()
    assert not np.any(s.K_geometric)
    np.testing.assert_array_equal(s.K, s.K_structural)
    assert s.forces is None and s.critical_load == np.inf and s.is_stable
    zero = grasp.stiffness(np.zeros(grasp.nc))
    np.testing.assert_array_equal(zero.K, s.K)
    assert not np.any(zero.K_geometric)
    np.testing.assert_array_equal(s.origin, grasp.object_origin)
    assert not s.K.flags.writeable


@pytest.mark.parametrize("case", ["compliant", "over-determined"])
def test_modes_eigenvalues_and_compliance_are_consistent(case, allegro):
    if case == "compliant":
        models = COMPLIANT["mixed"][0]
    else:
        models = [PlanarContact(0.5)] + [PointContact(0.5, stiffness=500.0)] * 3
    s = allegro_grasp(allegro, 5, models).stiffness()
    basis = np.hstack([s.rigid, s.free, s.modes])
    assert basis.shape == (6, 6)
    np.testing.assert_allclose(basis.T @ basis, np.eye(6), atol=1e-12)  # one orthonormal split
    assert np.all(np.diff(s.eigenvalues) >= 0) and s.eigenvalues[0] > 0
    scale = np.abs(s.K).max()
    np.testing.assert_allclose(s.K @ s.modes, s.modes * s.eigenvalues, atol=1e-10 * scale)
    np.testing.assert_allclose(s.compliance @ s.K @ s.modes, s.modes, atol=1e-10)
    np.testing.assert_allclose(
        s.compliance, s.compliance.T, atol=1e-12 * np.abs(s.compliance).max()
    )
    np.testing.assert_allclose(s.compliance @ np.hstack([s.rigid, s.free]), 0, atol=1e-14)


# -- frame covariance -----------------------------------------------------------------------------
def test_moving_the_object_origin_is_a_congruence(allegro):
    # δx' = Y δx with Y = X⁻ᵗ (O' = O + d moves by δp + δθ × d) and W' = X W, so
    # W' = −X K δx = −X K Xᵗ δx':  K' = X K Xᵗ.
    d = np.array([0.02, -0.03, 0.05])
    models = COMPLIANT["mixed"][0]
    a = allegro_grasp(allegro, 6, models)
    b = allegro_grasp(allegro, 6, models, object_origin=a.object_origin + d)
    X = origin_shift(d)
    Y = np.eye(6)
    Y[:3, 3:] = np.column_stack([np.cross(e, d) for e in np.eye(3)])  # δθ × d
    np.testing.assert_allclose(Y, np.linalg.inv(X).T, atol=1e-15)
    assert_close(b.G, X @ a.G, rel=1e-14)
    assert_close(b.stiffness().K, X @ a.stiffness().K @ X.T)


def test_origin_change_with_rigid_directions_maps_blocked_wrenches_and_free_twists(two_finger):
    d = np.array([0.01, 0.02, -0.015])
    a = two_grasp(two_finger, PointContact(0.5))
    b = two_grasp(two_finger, PointContact(0.5), object_origin=d)
    sa, sb = a.stiffness(), b.stiffness()
    X = origin_shift(d)
    # rigid directions are combinations of contact-force directions (wrenches): they map by X;
    # free motions are twists: they map by X⁻ᵗ
    rigid = np.linalg.qr(X @ sa.rigid)[0]
    free = np.linalg.qr(np.linalg.inv(X).T @ sa.free)[0]
    np.testing.assert_allclose(projector(sb.rigid), projector(rigid), atol=1e-12)
    np.testing.assert_allclose(projector(sb.free), projector(free), atol=1e-12)
    # on the motions the contacts allow, K is covariant: F'ᵗ K' F' with F' = X⁻ᵗ F
    F = null_space(sa.rigid.T)
    Fb = np.linalg.inv(X).T @ F
    assert_close(Fb.T @ sb.K @ Fb, F.T @ sa.K @ F)


# -- Cutkosky & Wright's two planar fingers (Section 3.3's cases) -------------------------------
def two_closed_form(k_contact=None):
    """K of the two planar fingers at q = 0, in (x, y, z, θx, θy, θz).

    Per finger: joint a alone moves the tip along x; b and c (tip r_f ahead of c) both move it
    along y, and the minimum-energy split gives 1/k_y = 1/k_b + r_f²/k_c; nothing moves it along
    z. A contact spring k in series adds 1/k. Contacts at x = ∓w/2 turn θz into ∓(w/2)θz along
    y and θy into ±(w/2)θy along z; the symmetric pair decouples.
    """
    c = 0.0 if k_contact is None else 1.0 / k_contact
    kx = 1.0 / (1.0 / KA + c)
    ky = 1.0 / (1.0 / KB + RF**2 / KC + c)
    kz = 0.0 if k_contact is None else k_contact  # the finger is rigid along z
    return np.diag([2 * kx, 2 * ky, 2 * kz, 0.0, 2 * kz * (W / 2) ** 2, 2 * ky * (W / 2) ** 2])


def test_two_fingers_with_rigid_point_contacts(two_finger):
    s = two_grasp(two_finger, PointContact(0.5)).stiffness()
    e = np.eye(6)
    # out-of-plane translation and tilt about y are blocked rigidly (no joint moves along z);
    # rotation about the line through the contacts (x) moves neither contact
    np.testing.assert_allclose(projector(s.rigid), projector(e[:, [2, 4]]), atol=1e-12)
    np.testing.assert_allclose(projector(s.free), projector(e[:, [3]]), atol=1e-12)
    assert_close(s.K, two_closed_form())
    np.testing.assert_allclose(np.sort(s.eigenvalues), np.sort([2 * KA, *np.diag(s.K)[[1, 5]]]))


def test_two_fingers_with_compliant_contacts_make_z_and_tilt_finite(two_finger):
    k = 1000.0
    grasp = two_grasp(two_finger, PointContact(0.5, stiffness=k))
    s = grasp.stiffness()
    assert s.rigid.shape == (6, 0)
    np.testing.assert_allclose(projector(s.free), projector(np.eye(6)[:, [3]]), atol=1e-12)
    assert_close(s.K, two_closed_form(k))
    assert s.K[2, 2] == pytest.approx(2 * k) and s.K[4, 4] == pytest.approx(k * W**2 / 2)
    assert_close(s.K, formula(grasp, np.eye(6) / k))


def test_two_fingers_with_rigid_soft_finger_contacts_also_block_rotation_about_x(two_finger):
    # the torsion m_n about the normal (x) is transmitted, and no joint turns about x
    s = two_grasp(two_finger, SoftFinger(0.5, 0.005)).stiffness()
    np.testing.assert_allclose(projector(s.rigid), projector(np.eye(6)[:, [2, 3, 4]]), atol=1e-12)
    assert s.free.shape == (6, 0)
    assert_close(s.K, two_closed_form())


# -- exactly determined ---------------------------------------------------------------------------
def test_cartesian_fingers_exactly_determined_match_the_closed_form():
    points = np.array([[0.04, 0.0, 0.0], [-0.02, 0.035, 0.01], [-0.02, -0.035, -0.01]])
    normals = points / np.linalg.norm(points, axis=1, keepdims=True)
    hand = Hand.from_xml(cartesian_fingers_urdf(points, normals, axes="nlm"))
    k_n, k_l, k_m = 900.0, 300.0, 200.0
    contacts = [
        Contact(f"finger{i}_tip", p, n, PointContact(0.5))
        for i, (p, n) in enumerate(zip(points, normals, strict=True))
    ]
    origin = np.array([0.001, 0.002, -0.003])
    grasp = Grasp(
        hand, hand.neutral(), contacts, joint_stiffness=[k_n, k_l, k_m] * 3, object_origin=origin
    )
    s = grasp.stiffness()
    # each finger is a spring diag(k_l, k_m, k_n) in its contact frame at the contact point
    expected = np.zeros((6, 6))
    for c in contacts:
        X = np.vstack([c.rotation, np.cross(c.point - origin, c.rotation.T).T])  # [R; (r×)R]
        expected += X @ np.diag([k_l, k_m, k_n]) @ X.T
    assert_close(s.K, expected)
    assert s.rigid.shape == (6, 0) and s.free.shape == (6, 0)
    np.testing.assert_allclose(grasp.J, block_diag(*[np.eye(3)[[1, 2, 0]]] * 3), atol=1e-15)


def test_one_finger_exactly_determined_follows_the_object_point():
    hand = Hand.from_example("finger_edu")
    q = np.array([0.2, 0.6, -1.1])
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    tip = data.oMf[hand.model.getFrameId("finger_tip_link", pin.BODY)].translation
    Kq = random_spd(3, 7, 1.5)
    grasp = Grasp(
        hand,
        q,
        [Contact("finger_tip_link", tip, [0.3, 0.2, -1], PointContact(1.0))],
        joint_stiffness=Kq,
    )
    s = grasp.stiffness()
    # J is square and invertible: the joints must move by δq = J⁻¹ Gᵗ δx
    dq = np.linalg.solve(grasp.J, grasp.G.T)
    assert_close(s.K, dq.T @ Kq @ dq)
    # the origin is the contact point: rotations about it move no contact component
    np.testing.assert_allclose(projector(s.free), projector(np.eye(6)[:, 3:]), atol=1e-12)
    assert s.rigid.shape == (6, 0)


# -- under-determined: redundant fingers, minimum energy ------------------------------------------
def minimum_energy_finger_motion(J, Kq, b):
    """The δq minimising ½ δqᵗKq δq with J δq = b (J of full row rank), by null spaces."""
    particular = np.linalg.lstsq(J, b, rcond=None)[0]
    N = null_space(J)
    z = -np.linalg.solve(N.T @ Kq @ N, N.T @ Kq @ particular)
    return particular + N @ z


@pytest.mark.parametrize("seed", [0, 8])
def test_redundant_fingers_with_rigid_contacts_take_the_minimum_energy_motion(seed, allegro):
    Kq = random_spd(16, seed, 2.0)
    grasp = allegro_grasp(allegro, seed, [PointContact(0.5)] * 4, joint_stiffness=Kq)
    assert grasp.J.shape == (12, 16) and np.linalg.matrix_rank(grasp.J) == 12
    s = grasp.stiffness()
    dq = minimum_energy_finger_motion(grasp.J, Kq, grasp.G.T)  # one column per unit δx
    np.testing.assert_allclose(grasp.J @ dq, grasp.G.T, atol=1e-12)
    assert_close(s.K, dq.T @ Kq @ dq)  # ½ δxᵗ K δx is the stored energy
    # any other finger motion matching the object stores more energy
    extra = null_space(grasp.J) @ np.random.default_rng(seed).normal(size=4)
    dx = np.random.default_rng(seed).normal(size=6)
    other = dq @ dx + 1e-3 * extra
    assert other @ Kq @ other > dx @ s.K @ dx


# -- over-determined: rigid planar contact on a 4-joint finger ------------------------------------
def test_over_determined_planar_contact_blocks_exactly_the_unmatchable_motions(allegro):
    k = 500.0
    models = [PlanarContact(0.5)] + [PointContact(0.5, stiffness=k)] * 3
    grasp = allegro_grasp(allegro, 9, models)
    s = grasp.stiffness()
    rigid_rows, compliant_rows = grasp.slices[0], slice(grasp.slices[1].start, grasp.nc)
    Jr, Gr = grasp.J[rigid_rows], grasp.G[:, rigid_rows]
    assert Jr.shape == (6, 16) and np.linalg.matrix_rank(Jr) == 4  # 6 rows, 4 joints
    # the object motions one finger can match: Grᵗ δx in the range of Jr
    feasible = null_space((np.eye(6) - Jr @ np.linalg.pinv(Jr, rcond=1e-10)) @ Gr.T, rcond=1e-10)
    assert feasible.shape == (6, 4)
    np.testing.assert_allclose(s.rigid.T @ s.rigid, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(projector(s.rigid), np.eye(6) - projector(feasible), atol=1e-10)
    # a rigid direction leaves a least-squares residual; the complement is matched exactly
    for direction in s.rigid.T:
        target = Gr.T @ direction
        residual = target - Jr @ np.linalg.lstsq(Jr, target, rcond=None)[0]
        assert np.linalg.norm(residual) > 1e-3 * np.linalg.norm(target)
    for direction in feasible.T:
        target = Gr.T @ direction
        residual = target - Jr @ np.linalg.lstsq(Jr, target, rcond=None)[0]
        assert np.linalg.norm(residual) < 1e-12 * np.linalg.norm(target)
    # K is zero on the rigid directions
    np.testing.assert_allclose(s.K @ s.rigid, 0, atol=1e-10 * np.abs(s.K).max())
    np.testing.assert_allclose(s.rigid.T @ s.K, 0, atol=1e-10 * np.abs(s.K).max())
    # on the feasible motions: the minimum of joint plus fingertip-spring energy with the rigid
    # finger following the object, by null-space elimination of the rigid constraint
    Kq, Jc, Gc = grasp.joint_stiffness, grasp.J[compliant_rows], grasp.G[:, compliant_rows]
    Kc = k * np.eye(9)
    particular = np.linalg.pinv(Jr, rcond=1e-10) @ Gr.T @ feasible
    N = null_space(Jr, rcond=1e-10)
    H = Kq + Jc.T @ Kc @ Jc
    b = Gc.T @ feasible
    z = np.linalg.solve(N.T @ H @ N, N.T @ (Jc.T @ Kc @ b - H @ particular))
    dq = particular + N @ z
    stretch = b - Jc @ dq
    K_feasible = dq.T @ Kq @ dq + stretch.T @ Kc @ stretch
    assert_close(feasible.T @ s.K @ feasible, K_feasible)
    assert_close(s.K, feasible @ K_feasible @ feasible.T)


def test_four_rigid_planar_contacts_block_every_motion(allegro):
    # each 4-joint finger leaves 2 of its 6 contact components unmatched: 8 blocking
    # combinations for 6 object motions
    s = allegro_grasp(allegro, 0, [PlanarContact(0.5)] * 4).stiffness()
    np.testing.assert_allclose(s.rigid.T @ s.rigid, np.eye(6), atol=1e-12)
    assert s.free.shape == (6, 0) and s.modes.shape == (6, 0) and s.eigenvalues.shape == (0,)
    np.testing.assert_array_equal(s.K, np.zeros((6, 6)))
    np.testing.assert_array_equal(s.compliance, np.zeros((6, 6)))


def test_straight_fingers_are_singular_and_over_determine_their_contacts(allegro):
    # at q = 0 the three Allegro fingers are straight: a rigid point contact at the tip centre
    # can only be moved along the flexion direction (J of rank 1), the thumb's along two
    q = allegro.neutral()
    data = allegro.model.createData()
    pin.framesForwardKinematics(allegro.model, data, q)
    tips = [
        data.oMf[allegro.model.getFrameId(f.tip, pin.BODY)].translation for f in allegro.fingers
    ]
    centre = np.mean(tips, axis=0)
    contacts = [
        Contact(f.tip, p, (p - centre) / np.linalg.norm(p - centre), PointContact(0.5))
        for f, p in zip(allegro.fingers, tips, strict=True)
    ]
    Kq = random_spd(16, 11, 2.0)
    # the thumb's base joint cannot reach 0 on the real hand (lower limit 0.263 rad)
    with pytest.warns(GraspinWarning, match=r"'joint_12\.0' = 0 \(limits \[0\.263"):
        grasp = Grasp(allegro, q, contacts, joint_stiffness=Kq)
    J, G = grasp.J, grasp.G
    ranks = [np.linalg.matrix_rank(J[s], tol=1e-10) for s in grasp.slices]
    assert sorted(ranks) == [1, 1, 1, 2]
    s = grasp.stiffness()
    # the object motions the fingers can follow: Gᵗ δx in the range of J
    feasible = null_space((np.eye(12) - J @ np.linalg.pinv(J, rcond=1e-10)) @ G.T, rcond=1e-10)
    assert feasible.shape == (6, 2) and s.rigid.shape == (6, 4)
    np.testing.assert_allclose(projector(s.rigid), np.eye(6) - projector(feasible), atol=1e-10)
    # on them, the minimum-energy finger motion
    particular = np.linalg.pinv(J, rcond=1e-10) @ G.T @ feasible
    N = null_space(J, rcond=1e-10)
    dq = particular - N @ np.linalg.solve(N.T @ Kq @ N, N.T @ Kq @ particular)
    np.testing.assert_allclose(J @ dq, G.T @ feasible, atol=1e-12)
    assert_close(s.K, feasible @ (dq.T @ Kq @ dq) @ feasible.T)
