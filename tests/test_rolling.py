"""Rolling and soft curved contacts: the quasi-static solver, their limits, Cutkosky & Wright."""

import numpy as np
import pinocchio as pin
import pytest

from graspin import Contact, Grasp, Hand, PlanarContact, PointContact, SoftFinger
from graspin.contacts.models import RollingContact, SoftCurvedContact
from graspin.exceptions import InvalidInputError
from graspin.hands.synthetic import planar_two_finger_urdf
from graspin.mechanics.quasistatic import QuasiStaticSolver

IN_PLANE = np.eye(6)[:, [0, 1, 5]]  # x, y, θz


def two_finger_grasp(model, *, width=0.05, tip_offset=0.03, k=(1000.0, 1000.0, 1.0)):
    hand = Hand.from_xml(planar_two_finger_urdf(width, tip_offset))
    contacts = [
        Contact("left_tip", [-width / 2, 0, 0], [-1, 0, 0], model),
        Contact("right_tip", [width / 2, 0, 0], [1, 0, 0], model),
    ]
    return Grasp(hand, hand.neutral(), contacts, joint_stiffness=list(k) * 2)


def squeeze(grasp, f):
    """Both fingers press with f [N] (the n component of a pressing force is negative)."""
    forces = np.zeros(grasp.nc)
    for s in grasp.slices:
        forces[s.start + 2] = -f
    return forces


def relative_error(A, B):
    return np.abs(A - B).max() / np.abs(B).max()


@pytest.fixture(scope="module")
def allegro():
    hand = Hand.from_example("allegro_right")
    # the thumb more curled (by name: q[12] is joint_8.0, whose limit is 0.47 rad)
    q = hand.configuration({"joint_12.0": 1.0, "joint_13.0": 0.5}, base=np.full(hand.nq, 0.3))
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    rng = np.random.default_rng(1)
    points = [
        data.oMf[hand.link_frame_id(f.tip)].translation + 0.003 * rng.normal(size=3)
        for f in hand.fingers
    ]
    normals = [rng.normal(size=3) for _ in hand.fingers]
    return hand, q, points, normals


@pytest.mark.parametrize(
    "model",
    [
        RollingContact(0.5, 0.03),
        RollingContact(0.5, 0.01, stiffness=[500.0, 600.0, 700.0]),
        RollingContact(0.5, 0.02, object_radius=0.1),
        SoftCurvedContact(0.5, 0.02, np.diag([500.0, 600.0, 700.0, 0.1, 0.2, 0.1])),
    ],
    ids=["flat", "compliant", "curved_object", "soft_curved"],
)
def test_planar_rolling_matches_the_solver_exactly(model):
    # Rolling in the plane is holonomic: the solver follows it exactly.
    grasp = two_finger_grasp(model)
    forces = squeeze(grasp, 5.0)
    K = grasp.stiffness(forces).K
    K_fd = QuasiStaticSolver(grasp, forces).wrench_jacobian(IN_PLANE)
    assert relative_error(IN_PLANE.T @ K_fd, IN_PLANE.T @ K @ IN_PLANE) < 1e-8


@pytest.mark.filterwarnings("ignore:contact forces lie outside the friction cone")  # random forces
@pytest.mark.filterwarnings("ignore:contact normals point toward")  # random normals
@pytest.mark.filterwarnings("ignore:contact .* pulls the object")
@pytest.mark.parametrize(
    "model",
    [
        RollingContact(0.5, 0.012, object_radius=0.04),
        RollingContact(0.5, 0.012),
        RollingContact(0.5, 0.012, stiffness=1000.0),
        RollingContact(0.5, 0.012, object_radius=-0.05),
        SoftCurvedContact(0.5, 0.012, np.diag([800.0, 900.0, 1200.0, 0.3, 0.4, 0.2]), 0.04),
    ],
    ids=["sphere", "plane", "compliant", "concave", "soft_curved"],
)
def test_rolling_in_3d_matches_the_solver(allegro, model):
    hand, q, points, normals = allegro
    models = [model] + [SoftFinger(0.5, 0.01)] * 3
    contacts = [
        Contact(f.tip, p, n, m) for f, p, n, m in zip(hand.fingers, points, normals, models)
    ]
    rng = np.random.default_rng(2)
    grasp = Grasp(hand, q, contacts, joint_stiffness=rng.uniform(0.2, 0.5, hand.nv))
    lam = 3 * rng.normal(size=grasp.nc)
    forces = lam - np.linalg.pinv(grasp.G) @ (grasp.G @ lam)  # internal forces only
    S = grasp.stiffness(forces)
    assert np.abs(S.K_geometric).max() > 0.05 * np.abs(S.K).max()
    K_fd = QuasiStaticSolver(grasp, forces).wrench_jacobian(step=1e-7)
    assert relative_error(K_fd, S.K) < 1e-6


@pytest.mark.filterwarnings("ignore:contact forces lie outside the friction cone")  # random forces
@pytest.mark.filterwarnings("ignore:contact normals point toward")  # random normals
@pytest.mark.filterwarnings("ignore:contact .* pulls the object")
def test_a_vanishing_finger_radius_recovers_the_pointed_contact(allegro):
    hand, q, points, normals = allegro
    rng = np.random.default_rng(3)
    Kq = rng.uniform(0.2, 0.5, hand.nv)

    def K(model):
        contacts = [Contact(f.tip, p, n, model) for f, p, n in zip(hand.fingers, points, normals)]
        grasp = Grasp(hand, q, contacts, joint_stiffness=Kq)
        lam = 3 * np.random.default_rng(4).normal(size=grasp.nc)
        return grasp.stiffness(lam - np.linalg.pinv(grasp.G) @ (grasp.G @ lam)).K

    pointed = K(PointContact(0.5))
    errors = [relative_error(K(RollingContact(0.5, r)), pointed) for r in (1e-3, 1e-4, 1e-5)]
    assert errors[0] > 1e-4  # the radius matters at all
    assert errors[1] < errors[0] / 5 and errors[2] < errors[1] / 5  # and its effect vanishes
    assert errors[2] < 1e-4


def rolling_rotation_stiffness(f, *, width, r, k_b, k_c):
    """K_θz of the squeezed rectangle on rolling fingers, derived by hand (docs/contact_models.md).

    Per finger, with D = w/2 + r and u the finger's rotation relative to the object, the energy
    to second order is ½Aθ² + Bθu + ½Cu² with A = k_b D² + k_c − f D, B = k_b D r + k_c − f r,
    C = k_b r² + k_c; minimising over u gives A − B²/C, and the two fingers add.
    """
    D = width / 2 + r
    A, B, C = k_b * D**2 + k_c - f * D, k_b * D * r + k_c - f * r, k_b * r**2 + k_c
    return 2 * (A - B**2 / C)


@pytest.mark.parametrize("r", [0.01, 0.025, 0.04])
@pytest.mark.parametrize("k_b, k_c", [(1000.0, 1.0), (10.0, 1e-4), (1e5, 100.0)])
@pytest.mark.parametrize("f", [0.0, 1.0, 20.0])
def test_rolling_rotation_stiffness_equals_the_closed_form(r, k_b, k_c, f):
    grasp = two_finger_grasp(RollingContact(0.5, r), width=0.05, tip_offset=r, k=(1e3, k_b, k_c))
    K = grasp.stiffness(squeeze(grasp, f) if f else None).K
    expected = rolling_rotation_stiffness(f, width=0.05, r=r, k_b=k_b, k_c=k_c)
    assert K[5, 5] == pytest.approx(expected, rel=1e-9, abs=1e-12 * k_b * 0.05**2)


@pytest.mark.parametrize("k_c", [1e-6, 1e-3, 1.0, 1e3])
@pytest.mark.parametrize("k_b", [1.0, 1000.0])
@pytest.mark.parametrize("r", [0.025, 0.03, 0.05])
def test_section_5_2_large_radii_are_stabilised_by_the_squeeze_whatever_the_finger_stiffness(
    k_c, k_b, r
):
    # Section 5.2: for r_f ≥ w/2 the rolling cancels the destabilising effect of the squeeze:
    # to first order in the squeeze force, which is the order Cutkosky & Wright keep.
    grasp = two_finger_grasp(RollingContact(0.5, r), width=0.05, tip_offset=r, k=(1e3, k_b, k_c))
    eps = 1e-6 * k_b * r
    slope = (grasp.stiffness(squeeze(grasp, eps)).K[5, 5] - grasp.stiffness().K[5, 5]) / eps
    assert slope > 0
    assert abs(grasp.stiffness(squeeze(grasp, eps)).K[1, 5]) < 1e-9  # rotation decoupled


def test_section_5_2_holds_only_to_first_order_in_the_squeeze():
    # Exactly, K_θz = 2(f D − f²/k_b) for free pivots: a squeeze beyond k_b·D destabilises
    # even rounded fingers (docs/contact_models.md).
    k_b, r, width = 10.0, 0.03, 0.05
    D = width / 2 + r
    grasp = two_finger_grasp(RollingContact(0.5, r), width=width, tip_offset=r, k=(1e3, k_b, 1e-9))
    assert grasp.stiffness(squeeze(grasp, 0.5 * k_b * D)).K[5, 5] > 0
    S = grasp.stiffness(squeeze(grasp, 2.0 * k_b * D))
    assert S.K[5, 5] == pytest.approx(2 * (2 * k_b * D**2 - 4 * k_b * D**2), rel=1e-6)
    assert not S.is_stable


def test_section_5_2_small_radii_squeezed_hard_on_soft_pivots_are_unstable_in_rotation():
    grasp = two_finger_grasp(RollingContact(0.5, 0.01), width=0.05, k=(1000.0, 1000.0, 1e-3))
    assert grasp.stiffness(squeeze(grasp, 0.01)).K[5, 5] > 0
    S = grasp.stiffness(squeeze(grasp, 10.0))
    assert S.K[5, 5] < 0 and not S.is_stable


def test_rolling_is_more_stable_than_pointed_fingers_on_the_squeezed_rectangle():
    pointed = two_finger_grasp(PointContact(0.5), tip_offset=0.02)
    rolling = two_finger_grasp(RollingContact(0.5, 0.02), tip_offset=0.02)
    Kp = pointed.stiffness(squeeze(pointed, 5.0)).K
    Kr = rolling.stiffness(squeeze(rolling, 5.0)).K
    assert Kr[5, 5] > Kp[5, 5]
    # the structural stiffness does not see the fingertip shape
    np.testing.assert_allclose(rolling.stiffness().K, pointed.stiffness().K, rtol=1e-12, atol=1e-12)


def test_soft_curved_with_a_small_tip_and_pad_tends_to_the_pointed_contact():
    # Figure 6-1: r_f and A small. At zero force only the pad's stiffness counts.
    translational = np.diag([500.0, 600.0, 700.0])
    pointed = two_finger_grasp(PointContact(0.5, stiffness=translational)).stiffness().K
    errors = []
    for k_rot in (1e-2, 1e-4, 1e-6):
        pad = np.diag([500.0, 600.0, 700.0, k_rot, k_rot, k_rot])
        K = two_finger_grasp(SoftCurvedContact(0.5, 1e-4, pad)).stiffness().K
        errors.append(relative_error(IN_PLANE.T @ K @ IN_PLANE, IN_PLANE.T @ pointed @ IN_PLANE))
    assert errors[0] > 1e-3 and errors[2] < 1e-6


def test_soft_curved_with_a_large_tip_and_pad_tends_to_the_planar_contact():
    # Figure 6-1: r_f and A large: the pad and the rolling block rotation like a glued contact.
    rigid = two_finger_grasp(PlanarContact(0.5))
    S_rigid = rigid.stiffness(squeeze(rigid, 5.0))
    F = np.column_stack([S_rigid.modes, S_rigid.free])  # the motions the glued fingers allow
    errors = []
    for scale in (1e3, 1e5, 1e7):
        pad = scale * np.diag([1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3])
        soft = two_finger_grasp(SoftCurvedContact(0.5, 0.01 * scale**0.5, pad))
        K = soft.stiffness(squeeze(soft, 5.0)).K
        errors.append(relative_error(F.T @ K @ F, F.T @ S_rigid.K @ F))
    assert errors[0] > errors[1] > errors[2] and errors[2] < 1e-3


@pytest.mark.filterwarnings("ignore:contact forces lie outside the friction cone")  # random forces
@pytest.mark.filterwarnings("ignore:contact normals point toward")  # random normals
@pytest.mark.filterwarnings("ignore:contact .* pulls the object")
def test_anisotropic_curvatures_turn_with_the_contact_frame(allegro):
    hand, q, points, normals = allegro
    Kq = np.full(hand.nv, 0.4)
    lam = 3 * np.random.default_rng(5).normal(size=12)

    def K(model, tangent, world_forces=None):
        contacts = [Contact(hand.fingers[0].tip, points[0], normals[0], model, tangent=tangent)]
        contacts += [
            Contact(f.tip, p, n, PointContact(0.5))
            for f, p, n in zip(hand.fingers[1:], points[1:], normals[1:])
        ]
        grasp = Grasp(hand, q, contacts, joint_stiffness=Kq)
        R = np.stack([c.rotation for c in grasp.contacts])
        if world_forces is None:
            forces = lam - np.linalg.pinv(grasp.G) @ (grasp.G @ lam)
            world_forces = np.einsum("kab,kb->ka", R, forces.reshape(-1, 3))
        forces = np.einsum("kba,kb->ka", R, world_forces).reshape(-1)
        return grasp.stiffness(forces).K, R[0], world_forces

    a, b = np.diag([50.0, 200.0]), np.diag([200.0, 50.0])
    K1, R1, world = K(RollingContact.from_curvatures(0.5, a, 10.0), None)
    # the same surfaces described in a frame turned by 90° about n: l' = m, m' = −l
    K2, R2, _ = K(RollingContact.from_curvatures(0.5, b, 10.0), R1[:, 1], world)
    np.testing.assert_allclose(R2[:, 0], R1[:, 1], atol=1e-12)
    assert relative_error(K2, K1) < 1e-10
    K3, _, _ = K(RollingContact.from_curvatures(0.5, a, 10.0), R1[:, 1], world)
    assert relative_error(K3, K1) > 1e-4


def test_isotropic_curvatures_equal_the_radii_form():
    by_radius = two_finger_grasp(RollingContact(0.5, 0.02, object_radius=0.1))
    by_curvature = two_finger_grasp(RollingContact.from_curvatures(0.5, 50.0, 10.0))
    forces = squeeze(by_radius, 3.0)
    np.testing.assert_allclose(
        by_curvature.stiffness(forces).K, by_radius.stiffness(forces).K, rtol=1e-12, atol=1e-12
    )


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: RollingContact(0.5, 0.0), "finger_radius must be > 0"),
        (lambda: RollingContact(0.5, -0.01), "finger_radius must be > 0"),
        (lambda: RollingContact(0.5, 0.01, object_radius=0.0), "object_radius must be non-zero"),
        (lambda: RollingContact(0.5, 0.01, object_radius=-0.005), "positive definite"),
        (lambda: RollingContact.from_curvatures(0.5, 0.0, 0.0), "flat on flat"),
        (lambda: RollingContact.from_curvatures(0.5, [[1.0, 2.0], [0.0, 1.0]], 0.0), "symmetric"),
        (lambda: RollingContact(-0.1, 0.01), "mu must be >= 0"),
        (lambda: SoftCurvedContact(0.5, 0.01, None), "needs the pad's stiffness"),
    ],
)
def test_bad_curvature_data_is_refused(make, match):
    with pytest.raises(InvalidInputError, match=match):
        make()


def test_the_solver_refuses_rolling_contacts_given_by_curvature_matrices():
    grasp = two_finger_grasp(RollingContact.from_curvatures(0.5, 50.0, 0.0))
    with pytest.raises(InvalidInputError, match="given by radii"):
        QuasiStaticSolver(grasp)


def test_asking_only_for_K_skips_the_stability_analysis(monkeypatch):
    import graspin.mechanics.stiffness as stiffness

    grasp = two_finger_grasp(RollingContact(0.5, 0.03))
    forces = squeeze(grasp, 5.0)
    expected = grasp.stiffness(forces)
    expected_critical = expected.critical_load
    calls = []
    original = stiffness.critical_load
    monkeypatch.setattr(stiffness, "critical_load", lambda *a: calls.append(1) or original(*a))
    result = grasp.stiffness(forces)
    np.testing.assert_array_equal(result.K, expected.K)
    assert calls == []
    assert result.critical_load == expected_critical and calls == [1]
    assert result.critical_load == expected_critical and calls == [1]  # cached
