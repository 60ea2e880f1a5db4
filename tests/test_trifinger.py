"""The trifinger_edu hand: three copies of example-robot-data's finger_edu, 120° apart.

References: the single finger_edu URDF itself (forward kinematics and Jacobians of each copy
must be those of the single finger, turned about z), and the hand's three-fold symmetry.
"""

import numpy as np
import pinocchio as pin
import pytest

from graspin.contacts.contact import Contact
from graspin.contacts.models import PointContact
from graspin.exceptions import InvalidInputError
from graspin.grasp import Grasp
from graspin.hands.catalog import example_hand_path, example_hands
from graspin.hands.hand import Hand
from graspin.hands.synthetic import trifinger_edu_urdf

ANGLES = (0, 120, 240)


def rz(degrees):
    a = np.deg2rad(degrees)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def tip(hand, q, link):
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    return data.oMf[hand.link_frame_id(link)].translation.copy()


def tip_jacobian(hand, q, link):
    data = hand.model.createData()
    pin.computeJointJacobians(hand.model, data, q)
    pin.updateFramePlacements(hand.model, data)
    return pin.getFrameJacobian(hand.model, data, hand.link_frame_id(link), pin.LOCAL_WORLD_ALIGNED)


def test_catalog_lists_trifinger_and_the_bundled_file_is_the_generator_output(
    trifinger, finger_edu
):
    assert "trifinger_edu" in example_hands()
    assert example_hand_path("trifinger_edu").read_text() == trifinger_edu_urdf()
    assert trifinger.nq == trifinger.nv == 3 * finger_edu.nv
    assert [f.tip for f in trifinger.fingers] == [f"finger_tip_link_{a}" for a in ANGLES]


def test_tips_hang_at_the_tip_radius_120_degrees_apart(trifinger, finger_edu):
    q0 = trifinger.neutral()
    z_single = tip(finger_edu, finger_edu.neutral(), "finger_tip_link")[2]
    tips = np.array([tip(trifinger, q0, f"finger_tip_link_{a}") for a in ANGLES])
    np.testing.assert_allclose(np.linalg.norm(tips[:, :2], axis=1), 0.04, atol=1e-12)
    np.testing.assert_allclose(tips[:, 2], z_single, atol=1e-12)
    for i, a in enumerate(ANGLES):
        np.testing.assert_allclose(tips[i], rz(a) @ tips[0], atol=1e-12)


@pytest.mark.parametrize("seed", [0, 1])
def test_each_copy_moves_like_the_single_finger_turned_about_z(seed, trifinger, finger_edu):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.2, 1.2, trifinger.nq)
    q0 = trifinger.neutral()
    for i, a in enumerate(ANGLES):
        qf = q[3 * i : 3 * i + 3]
        link = f"finger_tip_link_{a}"
        moved = tip(trifinger, q, link) - tip(trifinger, q0, link)
        single = tip(finger_edu, qf, "finger_tip_link") - tip(
            finger_edu, finger_edu.neutral(), "finger_tip_link"
        )
        np.testing.assert_allclose(moved, rz(a) @ single, atol=1e-12)
        J = tip_jacobian(trifinger, q, link)
        J1 = tip_jacobian(finger_edu, qf, "finger_tip_link")
        cols = list(trifinger.fingers[i].velocity_indices)
        np.testing.assert_allclose(J[:3, cols], rz(a) @ J1[:3], atol=1e-12)
        np.testing.assert_allclose(J[3:, cols], rz(a) @ J1[3:], atol=1e-12)
        others = [c for c in range(trifinger.nv) if c not in cols]
        assert not J[:, others].any()


def test_symmetric_squeeze_has_three_fold_symmetric_stiffness(trifinger):
    # bend every finger alike; contacts at the tips, normals out from the hand's axis
    q = np.tile([0.2, 0.6, -1.3], 3)
    points = np.array([tip(trifinger, q, f"finger_tip_link_{a}") for a in ANGLES])
    centre = np.array([0.0, 0.0, points[0, 2]])
    normals = points - centre
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    model = PointContact(0.8, stiffness=2e3)
    tangents = [rz(a) @ [0.0, 0.0, 1.0] for a in ANGLES]
    contacts = [
        Contact(f"finger_tip_link_{a}", p, n, model, tangent=t)
        for a, p, n, t in zip(ANGLES, points, normals, tangents)
    ]
    grasp = Grasp(trifinger, q, contacts, joint_stiffness=0.5, object_origin=centre)
    # squeeze 2 N each: pressing, so the n component (outward normal) is −2 N; balanced
    forces = np.tile([0.0, 0.0, -2.0], 3)
    result = grasp.stiffness(forces)
    R = np.kron(np.eye(2), rz(120))  # turns twists and wrenches by 120° about z
    for K in (result.K, result.K_structural):
        np.testing.assert_allclose(R @ K @ R.T, K, atol=1e-9 * np.abs(K).max())
    assert np.abs(result.K_geometric).max() > 1e-3 * np.abs(result.K).max()  # forces matter


def test_builder_options_and_errors():
    text = trifinger_edu_urdf(tip_radius=0.06, angles_deg=(0.0, 180.0))
    hand = Hand.from_xml(text)
    assert len(hand.fingers) == 2
    tips = np.array([tip(hand, hand.neutral(), f.tip) for f in hand.fingers])
    np.testing.assert_allclose(np.linalg.norm(tips[:, :2], axis=1), 0.06, atol=1e-12)
    np.testing.assert_allclose(tips[1], rz(180) @ tips[0], atol=1e-12)
    with pytest.raises(InvalidInputError, match="tip_radius must be > 0"):
        trifinger_edu_urdf(tip_radius=-1.0)
