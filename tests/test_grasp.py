"""The grasp matrix G, the hand Jacobian J and their derivatives, against independent references.

References: G from its explicit per-column formula; J and the frame Jacobians from central
differences of link placements on the configuration manifold (``pin.integrate``); the kinematic
Hessians from central differences of frame Jacobians; torques from virtual work.
"""

import numpy as np
import pinocchio as pin
import pytest

from graspin import (
    Contact,
    ForceLimits,
    Grasp,
    GraspinWarning,
    Hand,
    InvalidInputError,
    PlanarContact,
    PointContact,
    RollingContact,
    SingularGraspError,
    SoftFinger,
    UnbalancedForcesError,
    UnknownNameError,
    passive_slip,
    select_internal_forces,
)

TIP_RADIUS = 0.012  # radius of the Allegro fingertips' collision spheres [m]
W = 0.05  # the two-finger hand's object width [m]
# The documented component order [f_l, f_m, f_n, m_l, m_m, m_n] and each model's components.
INDICES = {PointContact: [0, 1, 2], SoftFinger: [0, 1, 2, 5], PlanarContact: [0, 1, 2, 3, 4, 5]}
MIXED = [PointContact(0.5), SoftFinger(0.5, 0.01), PlanarContact(0.8), PointContact(0.3)]


def allegro_q(hand, seed):
    """A random bent-finger configuration, in the middle half of the joint ranges."""
    lo, hi = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    return lo + (hi - lo) * np.random.default_rng(seed).uniform(0.25, 0.75, hand.nq)


def link_placement(hand, q, link):
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    return data.oMf[hand.model.getFrameId(link, pin.BODY)].copy()


def allegro_contacts(hand, q, models):
    """Fingertip contacts on a sphere-like object: each at the side of the tip facing the others."""
    tips = np.array([link_placement(hand, q, f.tip).translation for f in hand.fingers])
    centre = tips.mean(axis=0)
    contacts = []
    for finger, p, model in zip(hand.fingers, tips, models, strict=True):
        n = (p - centre) / np.linalg.norm(p - centre)
        contacts.append(Contact(finger.tip, p - TIP_RADIUS * n, n, model))
    return contacts


def allegro_grasp(hand, seed, models=MIXED, **kwargs):
    q = allegro_q(hand, seed)
    kwargs.setdefault("joint_stiffness", 2.0)
    return Grasp(hand, q, allegro_contacts(hand, q, models), **kwargs)


def two_grasp(hand, model=None, **kwargs):
    model = PointContact(0.5) if model is None else model
    contacts = [
        Contact("left_tip", [-W / 2, 0, 0], [-1, 0, 0], model),
        Contact("right_tip", [W / 2, 0, 0], [1, 0, 0], model),
    ]
    kwargs.setdefault("joint_stiffness", 1.0)
    return Grasp(hand, hand.neutral(), contacts, **kwargs)


def contact_placement(grasp, contact, q):
    """The contact frame carried by its link from the grasp configuration to ``q``."""
    oMl0 = link_placement(grasp.hand, grasp.q, contact.link)
    lMc = oMl0.actInv(pin.SE3(np.array(contact.rotation), np.array(contact.point)))
    return link_placement(grasp.hand, q, contact.link) * lMc


# -- G --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1])
def test_grasp_matrix_matches_its_explicit_formula(seed, allegro):
    origin = np.array([0.01, 0.05, 0.09])
    grasp = allegro_grasp(allegro, seed, object_origin=origin)
    columns = []
    for contact, model in zip(grasp.contacts, MIXED, strict=True):
        r = contact.point - origin
        for k in INDICES[type(model)]:
            axis = contact.rotation[:, k % 3]
            if k < 3:  # a force along the axis: force a, moment r × a about O
                columns.append(np.r_[axis, np.cross(r, axis)])
            else:  # a pure moment about the axis
                columns.append(np.r_[np.zeros(3), axis])
    np.testing.assert_allclose(grasp.G, np.column_stack(columns), rtol=0, atol=1e-15)
    assert grasp.G.shape == (6, 16) and grasp.nc == 16
    assert [(s.start, s.stop) for s in grasp.slices] == [(0, 3), (3, 7), (7, 13), (13, 16)]
    assert grasp.component_labels()[3:7] == ["c1.f_l", "c1.f_m", "c1.f_n", "c1.m_n"]


def test_default_object_origin_is_the_centroid_of_the_contact_points(allegro):
    grasp = allegro_grasp(allegro, 2)
    centroid = np.mean([c.point for c in grasp.contacts], axis=0)
    np.testing.assert_allclose(grasp.object_origin, centroid, rtol=1e-15)
    explicit = allegro_grasp(allegro, 2, object_origin=centroid)
    np.testing.assert_allclose(grasp.G, explicit.G, rtol=0, atol=1e-16)


def test_transposed_grasp_matrix_gives_the_object_points_transmitted_motion(allegro):
    grasp = allegro_grasp(allegro, 3)
    dx = np.random.default_rng(3).normal(size=6)
    dp, dtheta = dx[:3], dx[3:]
    expected = []
    for contact, model in zip(grasp.contacts, MIXED, strict=True):
        # the object's material point at the contact moves by δp + δθ × (p − O) and turns by δθ
        v = dp + np.cross(dtheta, contact.point - grasp.object_origin)
        local = np.r_[contact.rotation.T @ v, contact.rotation.T @ dtheta]
        expected.extend(local[INDICES[type(model)]])
    np.testing.assert_allclose(grasp.G.T @ dx, expected, rtol=0, atol=1e-14)


# -- J and frame Jacobians ------------------------------------------------------------------------
def finite_difference_contact_jacobian(grasp, contact, h=1e-6):
    """(6, nv) motion of the contact frame in its own axes at q: [R₀ᵗ dp; log3(R₀ᵗ R)]/dq."""
    oMc0 = contact_placement(grasp, contact, grasp.q)
    R0 = oMc0.rotation
    columns = []
    for k in range(grasp.hand.nv):
        v = np.zeros(grasp.hand.nv)
        v[k] = h
        plus = contact_placement(grasp, contact, pin.integrate(grasp.hand.model, grasp.q, v))
        minus = contact_placement(grasp, contact, pin.integrate(grasp.hand.model, grasp.q, -v))
        dp = R0.T @ (plus.translation - minus.translation) / (2 * h)
        dw = (pin.log3(R0.T @ plus.rotation) - pin.log3(R0.T @ minus.rotation)) / (2 * h)
        columns.append(np.r_[dp, dw])
    return np.column_stack(columns)


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_hand_jacobian_matches_finite_differences_on_the_manifold(seed, allegro):
    grasp = allegro_grasp(allegro, seed)
    for contact, model, s in zip(grasp.contacts, MIXED, grasp.slices, strict=True):
        reference = finite_difference_contact_jacobian(grasp, contact)
        np.testing.assert_allclose(grasp.J[s], reference[INDICES[type(model)]], rtol=0, atol=1e-8)
    assert grasp.J.shape == (16, 16)


SPIN_XML = """<robot name="spinner"><link name="palm"/>
  <joint name="spin" type="continuous"><parent link="palm"/><child link="arm"/>
    <axis xyz="0 0 1"/></joint>
  <link name="arm"/>
  <joint name="bend" type="revolute"><parent link="arm"/><child link="tip"/>
    <origin xyz="0.05 0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <link name="tip"><collision><origin xyz="0.04 0 0"/><geometry><sphere radius="0.01"/></geometry>
  </collision></link></robot>"""


def test_hand_jacobian_on_a_continuous_joint_uses_the_manifold():
    # a continuous joint has q = (cos φ, sin φ), nq = 3 > nv = 2: only pin.integrate moves along it
    hand = Hand.from_xml(SPIN_XML)
    q = np.array([np.cos(0.7), np.sin(0.7), 0.3])
    p = link_placement(hand, q, "tip").act(np.array([0.05, 0.0, 0.0]))
    grasp = Grasp(
        hand, q, [Contact("tip", p, p / np.linalg.norm(p), PlanarContact(0.5))], joint_stiffness=1.0
    )
    reference = finite_difference_contact_jacobian(grasp, grasp.contacts[0])
    np.testing.assert_allclose(grasp.J, reference, rtol=0, atol=1e-9)
    # closed form for the spin column: the point turns about z at its distance from the axis
    R = grasp.contacts[0].rotation
    np.testing.assert_allclose(grasp.J[:3, 0], R.T @ np.cross([0, 0, 1], p), atol=1e-15)
    np.testing.assert_allclose(grasp.J[3:, 0], R.T @ [0, 0, 1], atol=1e-15)


def test_a_one_joint_hand_has_a_six_by_one_frame_jacobian():
    hand = Hand.from_xml(SPIN_XML.replace('type="revolute"', 'type="fixed"'))
    assert hand.nv == 1
    q = np.array([1.0, 0.0])
    p = np.array([0.1, 0.0, 0.0])  # the tip's sphere centre is 0.09 m out, radius 10 mm
    grasp = Grasp(hand, q, [Contact("tip", p, [1, 0, 0], PointContact(0.5))], joint_stiffness=1.0)
    assert grasp.frame_jacobians.shape == (1, 6, 1)
    # the point at 0.1 m on x turns about z: velocity 0.1 m/rad along y, i.e. along the frame's l
    np.testing.assert_allclose(
        grasp.J[:, 0], grasp.contacts[0].rotation.T @ [0, 0.1, 0], atol=1e-15
    )


def shifted_link_jacobian(grasp, contact, q):
    """Frame Jacobian at the contact point, base-aligned axes, from the link's Jacobian."""
    model, data = grasp.hand.model, grasp.hand.model.createData()
    link = model.getFrameId(contact.link, pin.BODY)
    Jl = pin.computeFrameJacobian(model, data, q, link, pin.LOCAL_WORLD_ALIGNED)
    r = contact_placement(grasp, contact, q).translation - data.oMf[link].translation
    return np.vstack([Jl[:3] - np.cross(r, Jl[3:].T).T, Jl[3:]])  # v_c = v_l + ω × r


def test_frame_jacobians_equal_the_shifted_link_jacobians(allegro):
    grasp = allegro_grasp(allegro, 7)
    for contact, Jf in zip(grasp.contacts, grasp.frame_jacobians, strict=True):
        np.testing.assert_allclose(Jf, shifted_link_jacobian(grasp, contact, grasp.q), atol=1e-14)


def test_kinematic_hessians_match_finite_differences_of_frame_jacobians(allegro):
    grasp = allegro_grasp(allegro, 8)
    H = grasp.kinematic_hessians
    nv, h = grasp.hand.nv, 1e-6
    assert H.shape == (4, 6, nv, nv)
    for i, contact in enumerate(grasp.contacts):
        reference = np.empty((6, nv, nv))
        for b in range(nv):
            v = np.zeros(nv)
            v[b] = h
            plus = shifted_link_jacobian(
                grasp, contact, pin.integrate(grasp.hand.model, grasp.q, v)
            )
            minus = shifted_link_jacobian(
                grasp, contact, pin.integrate(grasp.hand.model, grasp.q, -v)
            )
            reference[:, :, b] = (plus - minus) / (2 * h)  # H[:, a, b] = ∂J[:, a]/∂q_b
        np.testing.assert_allclose(H[i], reference, rtol=0, atol=1e-8)
        assert np.abs(reference).max() > 0.01  # the check is not vacuous


# -- torques and forces ---------------------------------------------------------------------------
def test_joint_torques_equal_the_virtual_work_of_the_contact_forces(allegro):
    grasp = allegro_grasp(allegro, 9)
    f = np.random.default_rng(9).normal(size=grasp.nc)
    tau = np.zeros(grasp.hand.nv)
    for contact, model, s, Jf in zip(
        grasp.contacts, MIXED, grasp.slices, grasp.frame_jacobians, strict=True
    ):
        local = np.zeros(6)
        local[INDICES[type(model)]] = f[s]
        R = contact.rotation
        wrench = np.r_[R @ local[:3], R @ local[3:]]  # at the contact point, base axes
        tau += Jf.T @ wrench
    np.testing.assert_allclose(grasp.joint_torques(f), tau, rtol=0, atol=1e-13)
    np.testing.assert_allclose(grasp.joint_torques(f), grasp.J.T @ f, rtol=0, atol=1e-13)
    np.testing.assert_allclose(grasp.wrench(f), grasp.G @ f, rtol=0, atol=1e-15)


def test_pressing_forces_that_balance_are_accepted(two_finger):
    grasp = two_grasp(two_finger)
    f = np.array([0, 0, -2.0, 0, 0, -2.0])  # both fingers press 2 N toward each other
    np.testing.assert_allclose(grasp.G @ f, 0, atol=1e-15)
    out = grasp.contact_forces(f)
    np.testing.assert_array_equal(out, f)
    assert not out.flags.writeable


def test_unbalanced_forces_raise_with_the_residual(two_finger):
    grasp = two_grasp(two_finger)
    f = np.array([0, 0, -2.0, 0, 0, -1.0])
    with pytest.raises(UnbalancedForcesError, match="do not balance") as info:
        grasp.stiffness(f)
    # the left finger pushes 2 N along +x, the right 1 N along −x, both on the x axis
    np.testing.assert_allclose(info.value.residual, [1.0, 0, 0, 0, 0, 0], atol=1e-15)


def test_external_wrench_enters_the_balance(two_finger):
    grasp = two_grasp(two_finger)
    f = np.array([0, 0, -2.0, 0, 0, -1.0])
    grasp.contact_forces(f, external_wrench=[-1.0, 0, 0, 0, 0, 0])
    with pytest.raises(InvalidInputError, match="external_wrench needs contact forces"):
        grasp.stiffness(None, external_wrench=np.zeros(6))


def test_pulling_contact_warns(two_finger):
    grasp = two_grasp(two_finger)
    with pytest.warns(GraspinWarning) as record:
        grasp.contact_forces(np.array([0, 0, 1.0, 0, 0, 1.0]))  # balanced, but both pull
    messages = sorted(str(w.message) for w in record)
    assert len(messages) == 2
    assert messages[0].startswith("contact 0 on 'left_tip' pulls the object (f_n = -1 N < 0)")
    assert messages[1].startswith("contact 1 on 'right_tip' pulls the object (f_n = -1 N < 0)")


@pytest.mark.parametrize("length", [5, 7])
def test_forces_of_the_wrong_length_are_rejected(length, two_finger):
    grasp = two_grasp(two_finger)
    with pytest.raises(InvalidInputError, match=rf"6 components .*c0\.f_l.*shape \({length},\)"):
        grasp.stiffness(np.zeros(length))
    with pytest.raises(InvalidInputError, match="shape"):
        grasp.joint_torques(np.zeros(length))


# -- construction and bad input -------------------------------------------------------------------
def test_joint_stiffness_as_scalar_vector_or_matrix(two_finger):
    scalar = two_grasp(two_finger, joint_stiffness=3.0).joint_stiffness
    np.testing.assert_array_equal(scalar, 3 * np.eye(6))
    k = np.array([100.0, 200, 1, 100, 200, 1])
    vector = two_grasp(two_finger, joint_stiffness=k).joint_stiffness
    np.testing.assert_array_equal(vector, np.diag(k))
    A = np.random.default_rng(0).normal(size=(6, 6))
    Kq = A @ A.T + np.eye(6)
    matrix = two_grasp(two_finger, joint_stiffness=Kq).joint_stiffness
    np.testing.assert_allclose(matrix, Kq, rtol=1e-15)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (np.ones(5), r"a vector of 6 or a 6x6 matrix .*got shape \(5,\)"),
        (np.eye(7), r"got shape \(7, 7\)"),
        (np.ones((6, 5)), r"got shape \(6, 5\)"),
        ([1, 1, 0, 1, 1, 1], "positive definite.*smallest eigenvalue is 0"),
        (-2.0, "positive definite.*smallest eigenvalue is -2"),
        (np.triu(np.ones((6, 6))), "symmetric"),
        ([1, 1, np.nan, 1, 1, 1], "finite"),
    ],
)
def test_bad_joint_stiffness_is_rejected(value, message, two_finger):
    with pytest.raises(InvalidInputError, match="joint_stiffness.*" + message):
        two_grasp(two_finger, joint_stiffness=value)


@pytest.mark.parametrize(
    ("q", "message"),
    [([0, 0, np.nan, 0, 0, 0], "finite.*nan"), ([0, 0, 0], r"shape \(6,\), got shape \(3,\)")],
)
def test_bad_configuration_is_rejected(q, message, two_finger):
    contacts = two_grasp(two_finger).contacts
    with pytest.raises(InvalidInputError, match="joint configuration q.*" + message):
        Grasp(two_finger, q, contacts, joint_stiffness=1.0)


def test_bad_grasp_arguments_are_rejected(two_finger):
    contacts = two_grasp(two_finger).contacts
    with pytest.raises(InvalidInputError, match="at least one contact"):
        Grasp(two_finger, two_finger.neutral(), [], joint_stiffness=1.0)
    with pytest.raises(InvalidInputError, match="graspin.Contact"):
        Grasp(two_finger, two_finger.neutral(), [contacts[0], "right_tip"], joint_stiffness=1.0)
    with pytest.raises(InvalidInputError, match="graspin.Hand"):
        Grasp("cutkosky_two_finger", two_finger.neutral(), contacts, joint_stiffness=1.0)
    with pytest.raises(InvalidInputError, match=r"object_origin .*shape \(3,\)"):
        Grasp(two_finger, two_finger.neutral(), contacts, joint_stiffness=1.0, object_origin=[0, 0])


def test_contact_on_an_unknown_link_lists_the_links(two_finger):
    bad = [Contact("left_finger", [-W / 2, 0, 0], [-1, 0, 0], PointContact(0.5))]
    with pytest.raises(UnknownNameError, match="unknown link 'left_finger'.*left_tip.*right_tip"):
        Grasp(two_finger, two_finger.neutral(), bad, joint_stiffness=1.0)


def test_contact_far_from_its_links_geometry_warns(allegro):
    q = allegro_q(allegro, 10)
    contacts = allegro_contacts(allegro, q, MIXED)
    moved = Contact("link_3.0_tip", contacts[0].point + [0, 0, 0.05], contacts[0].normal, MIXED[0])
    with pytest.warns(
        GraspinWarning, match=r"contact 0 .* m from the geometry of link 'link_3.0_tip'"
    ):
        Grasp(allegro, q, [moved] + contacts[1:], joint_stiffness=1.0)
    # the same point named on a link of another finger is far from that link too
    wrong = Contact("link_7.0_tip", contacts[0].point, contacts[0].normal, MIXED[0])
    with pytest.warns(GraspinWarning, match="link 'link_7.0_tip'"):
        Grasp(allegro, q, [wrong] + contacts[1:], joint_stiffness=1.0)


def test_results_are_read_only(allegro):
    grasp = allegro_grasp(allegro, 11)
    for array in (
        grasp.G,
        grasp.J,
        grasp.q,
        grasp.joint_stiffness,
        grasp.frame_jacobians,
        grasp.object_origin,
    ):
        assert not array.flags.writeable


# -- silent wrong answers turned into warnings and errors (issue 12) ------------------------------


def trifinger_grasp(hand, q_value):
    """Point contacts at the TriFinger's tips with every joint at ``q_value`` (0: straight)."""
    q = np.full(hand.nq, q_value)
    tips = np.array([link_placement(hand, q, f.tip).translation for f in hand.fingers])
    centre = tips.mean(axis=0)
    contacts = [
        Contact(f.tip, p, (p - centre) / np.linalg.norm(p - centre), PointContact(0.5))
        for f, p in zip(hand.fingers, tips)
    ]
    return Grasp(hand, q, contacts, joint_stiffness=2.0)


def test_flipped_normals_warn_naming_the_contacts(two_finger):
    model = PointContact(0.5)
    flipped = [
        Contact("left_tip", [-W / 2, 0, 0], [1, 0, 0], model),  # into the object
        Contact("right_tip", [W / 2, 0, 0], [1, 0, 0], model),
    ]
    with pytest.warns(GraspinWarning, match=r"toward the centroid .* contact 0 on 'left_tip'"):
        Grasp(two_finger, two_finger.neutral(), flipped, joint_stiffness=1.0)
    both = [Contact(c.link, c.point, -c.normal, model) for c in two_grasp(two_finger).contacts]
    with pytest.warns(GraspinWarning, match=r"contact 0 on 'left_tip' .*contact 1 on 'right_tip'"):
        Grasp(two_finger, two_finger.neutral(), both, joint_stiffness=1.0)


def test_outward_normals_do_not_warn(allegro, two_finger):
    two_grasp(two_finger)  # an unexpected GraspinWarning is an error in this suite
    allegro_grasp(allegro, 3)


@pytest.mark.parametrize("tol", [np.nan, np.inf, 0.0, -1e-6, "1e-3", True, None])
def test_a_bad_balance_tolerance_is_refused(tol, two_finger):
    grasp = two_grasp(two_finger)
    with pytest.raises(InvalidInputError, match="balance_tol"):
        grasp.contact_forces([0, 0, -4.0, 0, 0, 0], balance_tol=tol)  # 4 N unbalanced
    with pytest.raises(InvalidInputError, match="balance_tol"):
        grasp.stiffness([0, 0, -5.0, 0, 0, -5.0], balance_tol=tol)


def test_a_raised_balance_tolerance_accepts_rounded_forces(two_finger):
    grasp = two_grasp(two_finger)
    rounded = [0, 0, -5.0, 0, 0, -5.001]
    with pytest.raises(UnbalancedForcesError, match="raise balance_tol or project"):
        grasp.stiffness(rounded)
    grasp.stiffness(rounded, balance_tol=1e-3)


def test_projection_balances_the_forces_with_the_least_norm_change_and_reports_it(two_finger):
    grasp = two_grasp(two_finger)
    rounded = np.array([0, 0, -5.0, 0, 0, -5.001])
    with pytest.warns(GraspinWarning, match=r"projected onto the balanced set: changed by 0.0007"):
        f = grasp.contact_forces(rounded, project=True)
    np.testing.assert_allclose(f, [0, 0, -5.0005, 0, 0, -5.0005], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(grasp.G @ f, 0, atol=1e-12)
    with pytest.warns(GraspinWarning, match="projected"):
        projected = grasp.stiffness(rounded, project=True)
    np.testing.assert_allclose(projected.forces, f)
    grasp.contact_forces(f, project=True)  # already balanced: no change, no warning


def test_projection_cannot_balance_a_wrench_the_grasp_cannot_resist(two_finger):
    grasp = two_grasp(two_finger)  # contacts on the x axis: no contact force has a moment about x
    with pytest.raises(UnbalancedForcesError, match="no change of the contact forces removes it"):
        grasp.contact_forces(np.zeros(6), external_wrench=[0, 0, 0, 1.0, 0, 0], project=True)
    with pytest.raises(InvalidInputError, match="project must be True or False"):
        grasp.contact_forces(np.zeros(6), project="yes")


def test_duplicate_contacts_are_refused_naming_both(two_finger):
    contacts = list(two_grasp(two_finger).contacts)
    with pytest.raises(InvalidInputError, match=r"contacts 0 and 2 are both on link 'left_tip'"):
        Grasp(two_finger, two_finger.neutral(), contacts + [contacts[0]], joint_stiffness=1.0)


def test_forces_outside_the_friction_cone_warn_with_alpha(two_finger):
    grasp = two_grasp(two_finger)  # mu = 0.5; 10 N tangential on 1 N pressing: alpha = 20
    f = [0, -10.0, -1.0, 0, 10.0, -1.0]
    wrench = [0, 0, -20.0, 0, 0, 0]
    with pytest.warns(GraspinWarning, match=r"outside the friction cone .*'left_tip' \(alpha = 20"):
        grasp.stiffness(f, external_wrench=wrench)
    grasp.stiffness([0, -0.2, -1.0, 0, 0.2, -1.0], external_wrench=[0, 0, -0.4, 0, 0, 0])


def test_torque_limits_of_zero_or_less_are_refused_not_read_as_no_limit(two_finger):
    from graspin.forces.limits import torque_limit_vector

    grasp = two_grasp(two_finger)
    for bad in ([0.0] * 6, [-1.0] + [5.0] * 5, [np.nan] * 6, -np.inf, ["5"] * 6, [True] * 6):
        with pytest.raises(InvalidInputError, match="torque_limits"):
            torque_limit_vector(grasp, bad)
    with pytest.raises(InvalidInputError, match="torque_limits must be > 0"):
        select_internal_forces(
            grasp, limits=ForceLimits(min_normal=1.0, torque_limits=[5.0] * 5 + [0.0])
        )
    np.testing.assert_array_equal(
        torque_limit_vector(grasp, [np.inf] + [5.0] * 5), [np.inf] + [5.0] * 5
    )


def test_compliance_at_the_critical_load_raises_instead_of_a_huge_number(two_finger):
    grasp = two_grasp(two_finger)
    f = np.array([0, 0, -5.0, 0, 0, -5.0])
    alpha = grasp.stiffness(f).critical_load
    assert 0 < alpha < np.inf
    at_limit = grasp.stiffness(alpha * f)
    with pytest.raises(SingularGraspError, match=r"singular on the resisted motions.*motion"):
        at_limit.compliance  # noqa: B018 - the property raises
    # below it the compliance inverts K on the resisted motions
    below = grasp.stiffness(0.5 * alpha * f)
    np.testing.assert_allclose(below.compliance @ below.K, below.modes @ below.modes.T, atol=1e-9)


@pytest.mark.parametrize("q_value", [1e-6, 1e-7, 1e-8])
def test_nearly_straight_fingers_warn_that_the_equations_are_ill_conditioned(q_value, trifinger):
    grasp = trifinger_grasp(trifinger, q_value)
    with pytest.warns(GraspinWarning, match=r"ill-conditioned: finger 'finger_tip_link_0'"):
        grasp.stiffness()


@pytest.mark.parametrize("q_value", [0.3, 0.0])
def test_bent_or_exactly_straight_fingers_do_not_warn(q_value, two_finger, trifinger):
    # exactly straight: the blocked motions are reported as rigid, a structural answer
    trifinger_grasp(trifinger, q_value).stiffness()
    two_grasp(two_finger).stiffness()  # the planar fingers' out-of-plane zero is structural


def test_the_conditioning_test_is_a_function_of_singular_values():
    from graspin.mechanics.stiffness import ill_conditioning

    assert ill_conditioning([1.0, 0.5, 1e-7]) == pytest.approx(1e-7)
    assert ill_conditioning([1.0, 0.5, 1e-3]) is None
    assert ill_conditioning([1.0, 0.5, 1e-17]) is None  # rounding level: structural
    assert ill_conditioning([]) is None


def test_the_critical_load_is_where_a_non_symmetric_k_stops_being_stable(allegro):
    """The verdict flips at the critical load although K is not symmetric there.

    Rolling contacts under load make K non-symmetric: its symmetric part, which is_stable
    tests, loses definiteness slightly before K itself turns singular (here 0.065 % before).
    """
    grasp = allegro_grasp(allegro, 2, models=[RollingContact(0.8, 0.012, 0.04)] * 4)
    f = select_internal_forces(grasp, limits=ForceLimits(min_normal=2.0)).forces
    stiffness = grasp.stiffness(f)
    K, Q = stiffness.K, stiffness.modes
    assert np.abs(Q.T @ (K - K.T) @ Q).max() > 1e-5 * np.abs(K).max()  # non-symmetric
    alpha = stiffness.critical_load
    assert grasp.stiffness((1 - 1e-4) * alpha * f).is_stable
    assert not grasp.stiffness((1 + 1e-4) * alpha * f).is_stable


@pytest.mark.parametrize("call", ["contact_forces", "stiffness", "passive_slip", "project"])
def test_force_warnings_name_the_users_line_however_deep_graspin_calls(two_finger, call):
    """A warning of Grasp.contact_forces points at the caller's line, however it is reached.

    Directly, or through an analysis at a call depth graspin chooses.
    """
    model = PointContact(0.5, stiffness=1e3)
    contacts = [
        Contact("left_tip", [-W / 2, 0, 0], [-1.0, 0, 0], model),
        Contact("right_tip", [W / 2, 0, 0], [1.0, 0, 0], model),
    ]
    grasp = Grasp(two_finger, two_finger.neutral(), contacts, joint_stiffness=[100, 100, 1] * 2)
    pulling = np.array([0.0, 0.0, 1.0] * 2)  # both contacts pull: balanced, but f_n < 0
    with pytest.warns(GraspinWarning) as record:
        if call == "contact_forces":
            grasp.contact_forces(pulling)
        elif call == "stiffness":
            grasp.stiffness(pulling)
        elif call == "passive_slip":
            passive_slip(grasp, pulling, [1.0, 0, 0, 0, 0, 0])
        else:  # unbalanced forces projected onto the balanced set
            grasp.stiffness(np.array([0.0, 0.0, -1.0, 0.0, 0.0, -1.2]), project=True)
    assert record and all(w.filename == __file__ for w in record), [
        (w.filename, str(w.message)[:40]) for w in record
    ]
