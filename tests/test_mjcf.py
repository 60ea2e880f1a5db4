"""Hands from MJCF files and from Pinocchio models: loading, geometry, every command.

The shipped MJCF hands (three_finger_mjcf, two_finger_slide_mjcf) go through the Python API and
``graspin stiffness``, ``--json``, ``graspin hand`` and ``graspin batch``, with contacts listed
and found on an object; the parallel gripper rebuilt in code (Hand.from_model) gives the same
Jacobians and stiffness as its MJCF file.
"""

from __future__ import annotations

import json
import os
import pickle
import re
import shutil

import coal
import numpy as np
import pinocchio as pin
import pytest

from graspin import (
    Contact,
    GraspinWarning,
    Hand,
    PointContact,
    SoftFinger,
    UnknownNameError,
    URDFError,
    example_hand_path,
    example_hands,
)
from graspin.__main__ import main
from graspin.contacts.finder import find_contacts
from graspin.contacts.shapes import Box, Sphere
from graspin.exceptions import InvalidInputError
from graspin.grasp import Grasp
from graspin.io.grasp_file import load_grasp_file

TIP = 0.01  # three_finger's fingertip spheres [m]
SLIDE_TIP = 0.008  # two_finger_slide's [m]


def run(capsys, *argv):
    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


def mjcf(body: str, compiler: str = '<compiler angle="radian"/>') -> str:
    """A one-file MJCF hand: ``body`` inside a palm body under <worldbody>."""
    return (
        f'<mujoco model="t">{compiler}<worldbody><body name="palm">'
        f'<geom type="box" size="0.01 0.01 0.01"/>{body}</body></worldbody></mujoco>'
    )


FINGER = (
    '<body name="link" pos="0 0 0.02"><joint name="j" type="{type}" axis="{axis}" '
    'range="{range}"/><geom type="capsule" fromto="0 0 0 0 0 0.03" size="0.005"/>'
    '<body name="tip" pos="0 0 0.04"><geom type="sphere" size="0.01"/></body></body>'
)


def finger(type="hinge", axis="0 1 0", range="-1 1"):  # noqa: A002
    return FINGER.format(type=type, axis=axis, range=range)


def tip_centres(hand, q):
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    return np.array([data.oMf[hand.link_frame_id(f.tip)].translation for f in hand.fingers])


def three_finger_sphere():
    """three_finger curled around a sphere on its axis that every tip sphere touches."""
    hand = Hand.from_example("three_finger_mjcf")
    q = hand.configuration({f"f{i}_flex2": -0.5 for i in range(3)})
    tips = tip_centres(hand, q)
    centre = np.array([0.0, 0.0, tips[0, 2]])
    radius = float(np.linalg.norm(tips[0] - centre)) - TIP
    return hand, q, centre, radius


def slide_box(opening=0.01):
    """two_finger_slide closed by ``opening`` [m] on each side around a box between its tips."""
    hand = Hand.from_example("two_finger_slide_mjcf")
    q = hand.configuration({"left_slide": opening, "right_slide": opening})
    tips = tip_centres(hand, q)
    half = float(tips[1, 0] - tips[0, 0]) / 2 - SLIDE_TIP
    return hand, q, Box((2 * half, 0.03, 0.03), pose=[0.0, 0.0, tips[0, 2]]), half


# -- loading ------------------------------------------------------------------------------------


def test_the_shipped_mjcf_hands_load_by_name_with_their_fingers_limits_and_efforts():
    assert {"three_finger_mjcf", "two_finger_slide_mjcf"} <= set(example_hands())
    three = Hand.from_example("three_finger_mjcf")
    assert three.format == "mjcf" and three.urdf is None
    assert (three.nq, three.nv) == (9, 9)
    assert [f.tip for f in three.fingers] == ["f0_tip", "f1_tip", "f2_tip"]
    assert three.fingers[1].joints == ("f1_abduct", "f1_flex1", "f1_flex2")
    assert three.links[0] == "palm" and len(three.links) == 13
    np.testing.assert_array_equal(three.effort_limits, [1.5, 1.5, 1.0] * 3)
    np.testing.assert_array_equal(three.model.lowerPositionLimit, [-0.5, -1.6, -1.6] * 3)
    slide = Hand.load("two_finger_slide_mjcf")
    assert [slide.joint_type(j) for j in slide.joint_names] == ["prismatic", "revolute"] * 2
    np.testing.assert_array_equal(slide.joint_axis("right_slide"), [-1.0, 0.0, 0.0])
    np.testing.assert_array_equal(slide.model.upperPositionLimit, [0.025, 0.6, 0.025, 0.6])
    np.testing.assert_array_equal(slide.effort_limits, [20.0, 2.0, 20.0, 2.0])
    # collision primitives become the geometry model, on their bodies
    kinds = {
        link: [type(g).__name__ for _, g, _ in slide.link_geometry(link)] for link in slide.links
    }
    assert kinds["left_tip"] == ["Sphere"] and kinds["palm"] == ["Box"]
    assert kinds["left_finger"] == ["Capsule"]


def test_an_mjcf_text_loads_as_its_file(tmp_path):
    path = example_hand_path("three_finger_mjcf")
    a, b = Hand.from_mjcf(path), Hand.from_mjcf(path.read_text())
    assert (a.links, a.joint_names, a.fingers) == (b.links, b.joint_names, b.fingers)
    assert str(b.path) == "<mjcf string>"
    assert Hand.from_file(path).fingers == a.fingers  # told apart by the root element
    copy = tmp_path / "gripper.xml"
    shutil.copy(path, copy)
    assert Hand.load(str(copy)).format == "mjcf"


def test_slide_ranges_are_metres_under_mujocos_default_degrees():
    # MuJoCo's default angle="degree" converts hinge ranges only; pin 4.1 also converted the
    # slide range (±0.02 m came out as ±3.5e-4 m)
    text = mjcf(finger("slide", "0 0 1", "-0.02 0.02") + finger().replace('"link"', '"l2"')
                .replace('"j"', '"j2"').replace('"tip"', '"tip2"').replace("-1 1", "-30 30"),
                compiler="")  # fmt: skip
    hand = Hand.from_mjcf(text)
    np.testing.assert_allclose(hand.model.upperPositionLimit, [0.02, np.pi / 6], rtol=1e-12)
    np.testing.assert_allclose(hand.model.lowerPositionLimit, [-0.02, -np.pi / 6], rtol=1e-12)


def test_a_free_joint_of_the_base_is_dropped_and_the_base_stays_where_the_file_puts_it():
    text = mjcf(finger()).replace(
        '<body name="palm">', '<body name="palm" pos="0 0 0.1"><freejoint/>'
    )
    with pytest.warns(GraspinWarning, match=r"free joints \['freejoint'\] of the base dropped"):
        hand = Hand.from_mjcf(text)
    assert (hand.nq, hand.joint_names) == (1, ("j",))
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, hand.neutral())
    np.testing.assert_allclose(data.oMf[hand.link_frame_id("palm")].translation, [0, 0, 0.1])
    np.testing.assert_allclose(data.oMf[hand.link_frame_id("tip")].translation, [0, 0, 0.16])


def test_every_body_under_worldbody_is_kept_where_mujoco_puts_it():
    # Pinocchio's parser alone reads the first body only, at the origin whatever its pos
    second = finger().replace('"link"', '"other"').replace('"j"', '"k"').replace('"tip"', '"tip2"')
    text = mjcf(finger()).replace(
        "</worldbody>", f'<body name="stand" pos="0.5 0 0">{second}</body></worldbody>'
    )
    hand = Hand.from_mjcf(text)
    assert hand.links[0] == "world" and [f.tip for f in hand.fingers] == ["tip", "tip2"]
    np.testing.assert_allclose(tip_centres(hand, hand.neutral()), [[0, 0, 0.06], [0.5, 0, 0.06]])


@pytest.mark.parametrize(
    ("body", "match"),
    [
        (finger().replace('type="hinge"', 'type="ball"'), "'j' has 3 degrees of freedom"),
        (finger(axis="0 0 0"), "'j' has an axis of length 0"),
        (
            finger().replace("<geom", '<joint name="j2" type="hinge" axis="1 0 0"/><geom', 1),
            "'Composite_j' has 2 degrees of freedom .a body with several joints",
        ),
        (finger(range="1 -1"), "'j' has its lower limit 1 above its upper limit -1"),
        ('<body name="b"><geom type="sphere" size="0.01"/></body>', "no finger found"),
    ],
)
def test_mjcf_joints_graspin_cannot_use_are_errors(body, match):
    with pytest.raises(URDFError, match=match):
        Hand.from_mjcf(mjcf(body))


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ('pos="0 0 0.02"', 'pos="a b c"', r"<body name='link'> pos='a b c': expected 3 finite"),
        ('range="-1 1"', 'range="1"', r"<joint name='j'> range='1': expected 2 finite numbers"),
        ('range="-1 1"', 'range="nan 1"', "range='nan 1': expected 2 finite numbers"),
        ('pos="0 0 0.02"', 'quat="0 0 0 0"', "quat='0 0 0 0': expected a non-zero quaternion"),
        ('type="hinge"', 'type="weird"', r"does not parse: Unknown joint type$"),
    ],
)
def test_malformed_mjcf_numbers_are_errors_on_one_line(old, new, match):
    # Pinocchio took pos="a b c" as zeros and range="1" with an uninitialised upper limit
    with pytest.raises(URDFError, match=match) as info:
        Hand.from_mjcf(mjcf(finger()).replace(old, new))
    assert "\n" not in str(info.value)


def test_urdf_and_mjcf_given_to_the_other_loader_say_what_they_are(tmp_path):
    with pytest.raises(URDFError, match=r"is MJCF \(root element <mujoco>\), not URDF.*from_mjcf"):
        Hand.from_urdf(example_hand_path("three_finger_mjcf"))
    with pytest.raises(URDFError, match=r"is URDF \(root element <robot>\), not MJCF"):
        Hand.from_mjcf(example_hand_path("cutkosky_two_finger"))
    with pytest.raises(URDFError, match="does not parse: the root element is <html>, expected"):
        Hand.from_mjcf("<html/>")
    other = tmp_path / "scene.xml"
    other.write_text("<scene/>")
    with pytest.raises(URDFError, match=r"root element is <scene>, expected <robot> \(URDF\)"):
        Hand.from_file(other)


def test_a_missing_mesh_leaves_the_geometry_out_with_a_warning():
    text = (
        mjcf(finger())
        .replace(
            "<worldbody>", '<asset><mesh name="m" file="no_such_mesh.stl"/></asset><worldbody>'
        )
        .replace('<geom type="sphere" size="0.01"/>', '<geom type="mesh" mesh="m"/>')
    )
    with pytest.warns(GraspinWarning, match="collision geometry not loaded"):
        hand = Hand.from_mjcf(text)
    assert hand.link_geometry("tip") == []


def test_a_hand_pickles_with_its_geometry():
    hand = Hand.from_example("three_finger_mjcf")
    copy = pickle.loads(pickle.dumps(hand))
    assert copy.fingers == hand.fingers
    assert [n for n, _, _ in copy.link_geometry("f0_tip")] == ["f0_tip_sphere"]


# -- Pinocchio models built in code --------------------------------------------------------------


def slide_gripper_in_code():
    """two_finger_slide rebuilt with Pinocchio's API: model and collision geometry."""
    model, geometry = pin.Model(), pin.GeometryModel()
    palm = model.addFrame(pin.Frame("palm", 0, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    geometry.addGeometryObject(
        pin.GeometryObject("palm_bar", 0, palm, pin.SE3.Identity(), coal.Box(0.12, 0.03, 0.02))
    )
    for side, x, sign in (("left", -0.03, 1.0), ("right", 0.03, -1.0)):
        slide = model.addJoint(
            0,
            pin.JointModelPrismaticUnaligned(np.array([sign, 0.0, 0.0])),
            pin.SE3(np.eye(3), np.array([x, 0.0, 0.01])),
            f"{side}_slide",
            max_effort=np.array([20.0]),
            max_velocity=np.array([1.0]),
            min_config=np.array([-0.025]),
            max_config=np.array([0.025]),
        )
        frame = model.addJointFrame(slide, palm)
        carriage = model.addBodyFrame(f"{side}_carriage", slide, pin.SE3.Identity(), frame)
        tilt = model.addJoint(
            slide,
            pin.JointModelRevoluteUnaligned(np.array([0.0, sign, 0.0])),
            pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.01])),
            f"{side}_tilt",
            max_effort=np.array([2.0]),
            max_velocity=np.array([1.0]),
            min_config=np.array([-0.6]),
            max_config=np.array([0.6]),
        )
        frame = model.addJointFrame(tilt, carriage)
        link = model.addBodyFrame(f"{side}_finger", tilt, pin.SE3.Identity(), frame)
        tip_at = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.07]))
        tip = model.addBodyFrame(f"{side}_tip", tilt, tip_at, link)
        geometry.addGeometryObject(
            pin.GeometryObject(f"{side}_tip_sphere", tilt, tip, tip_at, coal.Sphere(SLIDE_TIP))
        )
    return model, geometry


def test_a_model_built_in_code_matches_its_mjcf_file():
    model, geometry = slide_gripper_in_code()
    coded = Hand.from_model(model, geometry)
    filed = Hand.from_example("two_finger_slide_mjcf")
    assert coded.format == "model" and str(coded.path) == "<pinocchio model>"
    assert [f.tip for f in coded.fingers] == ["left_tip", "right_tip"]
    assert coded.joint_names == filed.joint_names
    np.testing.assert_array_equal(coded.effort_limits, filed.effort_limits)
    _, q, box, half = slide_box()
    contacts = [
        Contact("left_tip", [-half, 0, box.position[2]], [-1, 0, 0], SoftFinger(0.5, 0.01)),
        Contact("right_tip", [half, 0, box.position[2]], [1, 0, 0], SoftFinger(0.5, 0.01)),
    ]
    Kq = [300.0, 2.0, 300.0, 2.0]
    a = Grasp(coded, q, contacts, joint_stiffness=Kq)
    b = Grasp(filed, q, contacts, joint_stiffness=Kq)
    np.testing.assert_allclose(a.J, b.J, atol=1e-14)
    f = np.array([0.0, 0.0, -5.0, 0.0, 0.0, 0.0, -5.0, 0.0])  # a 5 N squeeze
    np.testing.assert_allclose(a.stiffness(f).K, b.stiffness(f).K, rtol=1e-12, atol=1e-9)
    # contacts found on the box through the coded geometry model
    found = find_contacts(coded, q, box, model=PointContact(0.5))
    np.testing.assert_allclose([fc.contact.point for fc in found], [c.point for c in contacts],
                               atol=1e-9)  # fmt: skip


def test_from_model_copies_and_checks_its_model():
    model, geometry = slide_gripper_in_code()
    hand = Hand.from_model(model, geometry, tips={"thumb": "left_tip"}, name="coded")
    assert [f.name for f in hand.fingers] == ["thumb"] and str(hand.path) == "coded"
    assert hand.model is not model
    with pytest.raises(InvalidInputError, match="pinocchio.Model"):
        Hand.from_model("model.urdf")
    with pytest.raises(InvalidInputError, match="GeometryModel"):
        Hand.from_model(model, geometry_model=[])
    floating = pin.Model()
    joint = floating.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "base")
    floating.addBodyFrame("palm", joint, pin.SE3.Identity(), floating.addJointFrame(joint, 0))
    with pytest.raises(URDFError, match="'base' has 6 degrees of freedom .a floating base"):
        Hand.from_model(floating)
    with pytest.raises(UnknownNameError, match="unknown link 'nail'"):
        Hand.from_model(model, tips=["nail"])


# -- the Python API and every command ------------------------------------------------------------


def three_finger_file(tmp_path, *, found: bool, forces: str = "") -> str:
    """A grasp file for three_finger.xml (copied beside it): contacts listed or found."""
    hand, q, centre, radius = three_finger_sphere()
    shutil.copy(example_hand_path("three_finger_mjcf"), tmp_path / "three_finger.xml")
    q_table = "\n".join(f'"f{i}_flex2" = -0.5' for i in range(3))
    head = f'hand = "three_finger.xml"\njoint_stiffness = 2.0\n[q]\n{q_table}\n'
    if found:
        body = (
            f'[object]\nshape = "sphere"\nradius = {radius!r}\nposition = {centre.tolist()}\n'
            'model = { type = "soft_finger", mu = 0.6, torsion_mu = 0.005 }\n'
        )
    else:
        tips = tip_centres(hand, q)
        body = "".join(
            f'[[contacts]]\nlink = "f{i}_tip"\npoint = {(p - TIP * n).tolist()}\n'
            f'normal = {n.tolist()}\nmodel = {{ type = "point", mu = 0.6 }}\n'
            for i, (p, n) in enumerate((p, (p - centre) / np.linalg.norm(p - centre)) for p in tips)
        )
    path = tmp_path / ("found.toml" if found else "listed.toml")
    path.write_text(head + body + forces)
    return path


@pytest.mark.parametrize("found", [False, True], ids=["listed", "found"])
def test_an_mjcf_grasp_file_gives_the_same_K_through_the_api_the_cli_and_json(
    tmp_path, capsys, found
):
    path = three_finger_file(tmp_path, found=found)
    spec = load_grasp_file(path)
    assert spec.grasp.hand.format == "mjcf" and len(spec.grasp.contacts) == 3
    K = spec.stiffness().K
    assert np.all(np.isfinite(K)) and np.linalg.norm(K) > 0
    status, out, err = run(capsys, "stiffness", path)
    assert status == 0 and "grasp stiffness K" in out and err == ""
    status, out, err = run(capsys, "stiffness", "--json", path)
    assert status == 0 and err == ""
    report = json.loads(out)
    np.testing.assert_allclose(report["K"], K, rtol=1e-9, atol=1e-9)
    assert report["hand"].endswith("three_finger.xml")


def test_an_mjcf_grasp_file_selects_forces_within_the_files_effort_limits(tmp_path, capsys):
    forces = '[forces]\nmethod = "qp"\nmin_normal = 0.5\ntorque_limits = "urdf"\n'
    path = three_finger_file(tmp_path, found=True, forces=forces)
    spec = load_grasp_file(path)
    tau = spec.grasp.joint_torques(spec.forces)
    assert np.all(np.abs(tau) <= spec.grasp.hand.effort_limits * (1 + 1e-9))
    status, out, err = run(capsys, "stiffness", path)
    assert status == 0 and "grasp stiffness K" in out


def test_graspin_hand_lists_an_mjcf_hand_with_its_effort_limits(capsys):
    status, out, err = run(capsys, "hand", "two_finger_slide_mjcf")
    assert status == 0 and err == ""
    lines = out.splitlines()
    assert "  left_tip: tip left_tip, joints left_slide, left_tilt" in lines
    assert "  right_slide      prismatic  [-1 0 0]  q[2]  [-0.025, 0.025]" in lines
    effort = lines.index('effort limits (torque_limits = "urdf") [N·m or N]:')
    assert lines[effort + 1 :] == [
        "  left_slide       20",
        "  left_tilt        2",
        "  right_slide      20",
        "  right_tilt       2",
    ]


def test_graspin_batch_runs_an_mjcf_grasp_file(tmp_path, capsys):
    path = three_finger_file(tmp_path, found=False)
    spec = load_grasp_file(path)
    qs = np.stack([spec.grasp.q, spec.grasp.q + 0.01])
    configs = tmp_path / "q.npz"
    np.savez(configs, q=qs)
    out = tmp_path / "out.npz"
    status, _, err = run(capsys, "batch", path, configs, "-o", out, "--no-progress")
    assert status == 0, err
    with np.load(out) as result:
        np.testing.assert_allclose(result["K"][0], spec.stiffness().K, rtol=1e-8, atol=1e-8)
        assert result["K"].shape == (2, 6, 6)


def test_contacts_are_found_on_mjcf_fingertips():
    hand, q, centre, radius = three_finger_sphere()
    found = find_contacts(hand, q, Sphere(radius, pose=centre), model=PointContact(0.5))
    tips = tip_centres(hand, q)
    for fc, p in zip(found, tips, strict=True):
        n = (p - centre) / np.linalg.norm(p - centre)
        np.testing.assert_allclose(fc.contact.point, centre + radius * n, atol=1e-9)
        np.testing.assert_allclose(fc.contact.normal, n, atol=1e-9)
        np.testing.assert_allclose(fc.finger_curvature, np.eye(2) / TIP, rtol=1e-9, atol=1e-9)
    hand, q, box, half = slide_box()
    found = find_contacts(hand, q, box, model=PointContact(0.5))
    np.testing.assert_allclose([fc.contact.normal for fc in found], [[-1, 0, 0], [1, 0, 0]],
                               atol=1e-12)  # fmt: skip


def test_the_readmes_bring_your_own_hand_example_prints_what_it_shows(capsys):
    from test_readme import block, numbers

    exec(compile(block("python", "## Bring your own hand"), "README.md", "exec"), {})
    printed = capsys.readouterr().out
    shown = block("text", "## Bring your own hand")
    assert [line.split(":")[0] for line in printed.splitlines()] == [
        line.split(":")[0] for line in shown.splitlines()
    ]
    np.testing.assert_allclose(numbers(printed), numbers(shown), rtol=1e-3, atol=1e-3)


def test_a_grasp_files_hand_that_is_a_folder_or_a_pipe_is_one_error_naming_both(tmp_path):
    (tmp_path / "hands").mkdir()
    os.mkfifo(tmp_path / "pipe.xml")
    for hand, match in [("hands", "is a directory"), ("pipe.xml", "is not a regular file")]:
        path = tmp_path / "grasp.toml"
        path.write_text(f'hand = "{hand}"\njoint_stiffness = 1.0\n')
        with pytest.raises(URDFError, match=f"^{re.escape(str(path))}: hand: .*{match}"):
            load_grasp_file(path)


def test_graspin_hand_lists_a_continuous_joint_without_limits(tmp_path, capsys):
    from test_hand import two_link_urdf

    path = tmp_path / "spin.urdf"
    path.write_text(two_link_urdf("continuous"))
    status, out, _ = run(capsys, "hand", path)
    assert status == 0
    assert "  j0               continuous [0 0 1]  q[0]  (cos, sin), unlimited" in out.splitlines()


def test_mjcf_includes_are_expanded_relative_to_the_main_file(tmp_path):
    # Pinocchio's parser does not expand them: an included hand had "no body found"
    hand = mjcf(finger())
    (tmp_path / "hand.xml").write_text(hand)
    (tmp_path / "scene.xml").write_text('<mujoco><include file="hand.xml"/></mujoco>')
    (tmp_path / "finger.xml").write_text(f"<mujoco>{finger()}</mujoco>")
    (tmp_path / "palm.xml").write_text(mjcf('<include file="finger.xml"/>'))
    expected = Hand.from_mjcf(hand)
    for name in ("scene.xml", "palm.xml"):
        loaded = Hand.from_mjcf(tmp_path / name)
        assert (loaded.links, loaded.fingers) == (expected.links, expected.fingers)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "finger.xml",
        "hand.xml",
        "palm.xml",
        "scene.xml",
    ]  # no temporary file left


def test_bad_mjcf_includes_are_errors_naming_the_file(tmp_path):
    (tmp_path / "self.xml").write_text('<mujoco><include file="self.xml"/></mujoco>')
    with pytest.raises(URDFError, match="more than 64 <include> elements"):
        Hand.from_mjcf(tmp_path / "self.xml")
    (tmp_path / "missing.xml").write_text('<mujoco><include file="nowhere.xml"/></mujoco>')
    with pytest.raises(URDFError, match=r"MJCF include file '.*nowhere\.xml' does not exist"):
        Hand.from_mjcf(tmp_path / "missing.xml")
    os.mkfifo(tmp_path / "pipe.xml")
    (tmp_path / "piped.xml").write_text('<mujoco><include file="pipe.xml"/></mujoco>')
    with pytest.raises(URDFError, match=r"pipe\.xml' is not a regular file"):
        Hand.from_mjcf(tmp_path / "piped.xml")
