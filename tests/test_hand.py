"""Hands from URDF: loading by name and by path, automatic fingers, configurations, errors."""

import numpy as np
import pinocchio as pin
import pytest

import graspin
from graspin import GraspinWarning, Hand, UnknownNameError, URDFError

ALLEGRO_TIPS = {"link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip"}


def two_link_urdf(joint_type="revolute", extra=""):
    """A palm and one finger link moved by one joint of ``joint_type``."""
    limit = '<limit lower="-1" upper="1" effort="1" velocity="1"/>'
    return f"""<?xml version="1.0"?>
<robot name="tiny">
  <link name="palm"/>
  <joint name="j0" type="{joint_type}">
    <parent link="palm"/><child link="tip"/><axis xyz="0 0 1"/>{limit}{extra}
  </joint>
  <link name="tip"/>
  <joint name="j_fixed" type="fixed"><parent link="palm"/><child link="palm_leaf"/></joint>
  <link name="palm_leaf"/>
</robot>
"""


def chain_from_urdf(hand, tip):
    """Moving joints from the root to ``tip``, walking the URDF's joints (not Pinocchio's)."""
    by_child = {j.child: j for j in hand.urdf.joint_map.values()}
    joints, link = [], tip
    while link in by_child:
        joint = by_child[link]
        if joint.type != "fixed":
            joints.append(joint.name)
        link = joint.parent
    return tuple(reversed(joints))


@pytest.mark.parametrize(
    ("name", "nq", "fingers"),
    [
        ("allegro_right", 16, 4),
        ("allegro_left", 16, 4),
        ("finger_edu", 3, 1),
        ("seed_two_finger", 6, 2),
    ],
)
def test_example_hands_load_by_name_offline(name, nq, fingers):
    assert name in graspin.example_hands()
    hand = Hand.from_example(name)
    assert (hand.nq, hand.nv, len(hand.fingers)) == (nq, nq, fingers)
    assert isinstance(hand.model, pin.Model)
    assert hand.path == graspin.example_hand_path(name) and hand.path.is_file()
    assert Hand.load(name).nq == nq
    assert Hand.load(hand.path).nq == nq  # a path goes through from_urdf


@pytest.mark.parametrize("name", ["allegro_right", "allegro_left"])
def test_allegro_fingers_are_the_four_tip_links_with_four_joints_each(name):
    hand = Hand.from_example(name)
    assert {f.tip for f in hand.fingers} == ALLEGRO_TIPS
    for finger in hand.fingers:
        assert finger.name == finger.tip
        # Allegro names: link_{4k+3}.0_tip ends the chain joint_{4k}.0 ... joint_{4k+3}.0
        last = int(finger.tip.split("_")[1].split(".")[0])
        assert finger.joints == tuple(f"joint_{j}.0" for j in range(last - 3, last + 1))
        assert finger.joints == chain_from_urdf(hand, finger.tip)
        expected = tuple(hand.model.joints[hand.model.getJointId(j)].idx_v for j in finger.joints)
        assert finger.velocity_indices == expected
        assert all(
            hand.joint_names[i] == j
            for i, j in zip(finger.velocity_indices, finger.joints, strict=True)
        )
    every = sorted(i for f in hand.fingers for i in f.velocity_indices)
    assert every == list(range(hand.nv))  # each joint belongs to exactly one finger


def test_seed_and_finger_edu_chains_match_the_urdf():
    seed = Hand.from_example("seed_two_finger")
    assert [(f.tip, f.joints) for f in seed.fingers] == [
        ("left_tip", ("left_a", "left_b", "left_c")),
        ("right_tip", ("right_a", "right_b", "right_c")),
    ]
    edu = Hand.from_example("finger_edu")
    (finger,) = edu.fingers
    assert finger.tip == "finger_tip_link"
    assert finger.joints == chain_from_urdf(edu, "finger_tip_link")
    assert finger.velocity_indices == (0, 1, 2)


def test_tips_as_a_list_name_fingers_after_their_tips():
    hand = Hand.from_example("allegro_right", tips=["link_15.0_tip", "link_6.0"])
    assert [f.name for f in hand.fingers] == ["link_15.0_tip", "link_6.0"]
    assert hand.fingers[1].joints == ("joint_4.0", "joint_5.0", "joint_6.0")
    assert hand.fingers[1].velocity_indices == (8, 9, 10)


def test_tips_as_a_mapping_name_the_fingers():
    hand = Hand.from_example(
        "allegro_right", tips={"thumb": "link_15.0_tip", "index": "link_3.0_tip"}
    )
    assert [(f.name, f.tip) for f in hand.fingers] == [
        ("thumb", "link_15.0_tip"),
        ("index", "link_3.0_tip"),
    ]
    assert hand.fingers[0].joints == tuple(f"joint_{j}.0" for j in (12, 13, 14, 15))


def test_neutral_and_configuration_by_joint_name():
    hand = Hand.from_example("allegro_right")
    np.testing.assert_array_equal(hand.neutral(), np.zeros(16))
    q = hand.configuration({"joint_13.0": 0.4, "joint_2.0": -0.1})
    expected = np.zeros(16)
    expected[hand.model.joints[hand.model.getJointId("joint_13.0")].idx_q] = 0.4
    expected[2] = -0.1
    np.testing.assert_array_equal(q, expected)
    assert q[hand.joint_names.index("joint_13.0")] == 0.4
    base = np.linspace(0, 1, 16)
    q2 = hand.configuration({"joint_0.0": 0.25}, base=base)
    np.testing.assert_array_equal(q2, np.r_[0.25, base[1:]])
    assert base[0] == 0.0  # the base is copied, not modified


def test_a_continuous_joint_has_two_coordinates_and_one_velocity():
    hand = Hand.from_xml(two_link_urdf("continuous"))
    assert (hand.nq, hand.nv) == (2, 1)
    np.testing.assert_array_equal(hand.neutral(), [1.0, 0.0])  # (cos, sin) of zero
    with pytest.raises(URDFError, match="'j0' has 2 coordinates"):
        hand.configuration({"j0": 0.1})


def test_from_xml_matches_from_urdf():
    path = graspin.example_hand_path("allegro_left")
    a, b = Hand.from_urdf(path), Hand.from_xml(path.read_text())
    assert (a.nq, a.nv, a.links, a.joint_names) == (b.nq, b.nv, b.links, b.joint_names)
    assert a.fingers == b.fingers
    assert str(b.path) == "<urdf string>"


def test_tiny_hand_finds_the_moved_leaf_only():
    hand = Hand.from_xml(two_link_urdf())
    assert [f.tip for f in hand.fingers] == ["tip"]  # palm_leaf is a leaf on the palm
    assert hand.finger_of("tip").tip == "tip" and hand.finger_of("palm") is None


def test_finger_of_a_link_is_the_finger_carrying_it():
    hand = Hand.from_example("allegro_right")
    assert hand.finger_of("link_13.0").tip == "link_15.0_tip"
    assert hand.finger_of("link_3.0_tip").tip == "link_3.0_tip"
    assert hand.finger_of("palm_link") is None


def test_geometry_distance_to_the_allegro_fingertip_sphere():
    hand = Hand.from_example("allegro_right")
    # the tip link's collision is a sphere of radius 12 mm at its origin
    assert hand.geometry_distance("link_3.0_tip", np.array([0.05, 0.0, 0.0])) == pytest.approx(
        0.038
    )
    assert hand.geometry_distance("link_3.0_tip", np.array([0.0, 0.01, 0.0])) == 0.0


def test_unknown_link_lists_the_links():
    hand = Hand.from_example("allegro_right")
    with pytest.raises(UnknownNameError, match="unknown link 'link_99'") as info:
        hand.link_frame_id("link_99")
    assert "palm_link" in str(info.value) and "link_15.0_tip" in str(info.value)
    assert info.value.known == hand.links and len(hand.links) == 21
    assert hand.model.frames[hand.link_frame_id("link_3.0_tip")].name == "link_3.0_tip"


def test_joint_named_wrongly_lists_the_joints():
    hand = Hand.from_example("allegro_right")
    with pytest.raises(UnknownNameError, match=r"unknown joint 'joint_16\.0'.*joint_15\.0"):
        hand.configuration({"joint_16.0": 0.1})
    with pytest.raises(UnknownNameError, match="joint 'joint_3.0_tip'"):  # fixed, not moving
        hand.joint_id("joint_3.0_tip")


def test_missing_urdf_raises(tmp_path):
    with pytest.raises(URDFError, match=r"'.*nowhere\.urdf' does not exist"):
        Hand.from_urdf(tmp_path / "nowhere.urdf")


@pytest.mark.parametrize(
    "text", ["", "not xml at all", "<robot name='x'><link name='a'>", "<html/>"]
)
def test_urdf_that_does_not_parse_raises(tmp_path, text):
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(URDFError, match=r"bad\.urdf' does not parse"):
        Hand.from_urdf(path)


def test_tip_that_is_not_a_link_lists_the_links():
    with pytest.raises(UnknownNameError, match=r"unknown link 'thumb'; expected one of: palm, tip"):
        Hand.from_xml(two_link_urdf(), tips=["thumb"])
    with pytest.raises(UnknownNameError, match="'link_3_tip'.*link_3.0_tip"):
        Hand.from_example("allegro_right", tips={"index": "link_3_tip"})


def test_tip_on_the_palm_is_no_fingertip():
    with pytest.raises(URDFError, match="'palm_leaf' is not moved by any joint"):
        Hand.from_xml(two_link_urdf(), tips=["palm_leaf"])


def test_hand_without_moving_joints_has_no_finger():
    with pytest.raises(URDFError, match="no finger found"):
        Hand.from_xml(two_link_urdf("fixed"))


def test_multi_dof_joints_are_rejected():
    with pytest.raises(URDFError, match="'j0' has 6 degrees of freedom"):
        Hand.from_xml(two_link_urdf("floating"))


def test_mimic_joints_warn():
    urdf = two_link_urdf().replace(
        "</robot>",
        """  <joint name="j1" type="revolute"><parent link="tip"/><child link="tip2"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
    <mimic joint="j0" multiplier="1"/></joint>
  <link name="tip2"/>
</robot>""",
    )
    with pytest.warns(GraspinWarning, match=r"mimic joints \['j1'\]"):
        hand = Hand.from_xml(urdf)
    assert hand.nv == 2
