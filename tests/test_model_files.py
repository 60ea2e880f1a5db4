"""Hands built as Pinocchio models, saved as Pinocchio's XML archives and loaded back.

A hand built in code (three_finger_mjcf's model with other effort limits) is saved with
``Hand.save`` and goes through ``graspin stiffness``, ``--json``, ``graspin hand``, ``graspin
batch`` and the Python API, with contacts listed and found on a sphere; K equals the in-memory
model's. Corrupt archives are one URDFError naming the file; the loads that crashed Pinocchio
(SIGSEGV, heap corruption) run in a subprocess here so that a crash fails the test, not pytest.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap

import coal
import numpy as np
import pinocchio as pin
import pytest
from test_mjcf import TIP, run, three_finger_sphere, tip_centres

from graspin import Hand, SoftFinger, URDFError
from graspin.contacts.contact import Contact
from graspin.contacts.finder import find_contacts
from graspin.contacts.models import PointContact
from graspin.contacts.shapes import Sphere
from graspin.grasp import Grasp
from graspin.io.grasp_file import load_grasp_file

EFFORT = [0.75, 1.25, 0.5] * 3  # the hand built in code: three_finger with other motors


def built_hand():
    """three_finger_mjcf's model and geometry modified in code, as an in-memory Hand."""
    source, q, centre, radius = three_finger_sphere()
    model = pin.Model(source.model)
    model.effortLimit = np.array(EFFORT)
    return Hand.from_model(model, source.geometry_model), q, centre, radius


def saved_files(tmp_path, *, found: bool, geometry: bool = True):
    """The built hand saved beside a grasp file (contacts listed or found); (file, K in memory)."""
    hand, q, centre, radius = built_hand()
    hand.save(tmp_path / "hand.xml", geometry_path=tmp_path / "hand_geometry.xml")
    head = 'hand = "hand.xml"\n' + ('geometry = "hand_geometry.xml"\n' if geometry else "")
    head += f"joint_stiffness = 2.0\nq = {q.tolist()}\n"
    if found:
        body = (
            f'[object]\nshape = "sphere"\nradius = {radius!r}\nposition = {centre.tolist()}\n'
            'model = { type = "soft_finger", mu = 0.6, torsion_mu = 0.005 }\n'
        )
        found_contacts = find_contacts(
            hand, q, Sphere(radius, pose=centre), model=SoftFinger(0.6, 0.005)
        )
        contacts = [fc.contact for fc in found_contacts]
    else:
        contacts, body = [], ""
        for i, p in enumerate(tip_centres(hand, q)):
            n = (p - centre) / np.linalg.norm(p - centre)
            contacts.append(Contact(f"f{i}_tip", p - TIP * n, n, PointContact(0.6)))
            body += (
                f'[[contacts]]\nlink = "f{i}_tip"\npoint = {(p - TIP * n).tolist()}\n'
                f'normal = {n.tolist()}\nmodel = {{ type = "point", mu = 0.6 }}\n'
            )
    path = tmp_path / "grasp.toml"
    path.write_text(head + body)
    origin = centre if found else None
    K = Grasp(hand, q, contacts, joint_stiffness=2.0, object_origin=origin).stiffness().K
    return path, K


def test_a_saved_hand_loads_back_exactly_with_its_geometry_and_fingers(tmp_path):
    hand, _, _, _ = built_hand()
    hand.save(tmp_path / "m.xml", geometry_path=tmp_path / "g.xml")
    text = (tmp_path / "m.xml").read_text()
    assert "<!DOCTYPE boost_serialization>" in text and "<model " in text
    loaded = Hand.from_file(tmp_path / "m.xml", geometry=tmp_path / "g.xml")
    assert loaded.format == "model" and loaded.model == hand.model
    assert (loaded.links, loaded.fingers) == (hand.links, hand.fingers)
    assert [o.name for o in loaded.geometry_model.geometryObjects] == [
        o.name for o in hand.geometry_model.geometryObjects
    ]
    assert type(loaded.link_geometry("f0_tip")[0][1]).__name__ == "Sphere"
    np.testing.assert_array_equal(loaded.effort_limits, EFFORT)
    # without geometry the hand has none, as Hand.from_model(model) without a geometry model
    bare = Hand.load(str(tmp_path / "m.xml"))
    assert bare.geometry_model.ngeoms == 0 and bare.fingers == hand.fingers


def test_the_archives_name_tag_is_read_from_the_file(tmp_path):
    hand, _, _, _ = built_hand()
    hand.model.saveToXML(str(tmp_path / "m.xml"), "my_hand")
    hand.geometry_model.saveToXML(str(tmp_path / "g.xml"), "its_shapes")
    loaded = Hand.from_model_file(tmp_path / "m.xml", tmp_path / "g.xml")
    assert loaded.model == hand.model and loaded.geometry_model.ngeoms == hand.geometry_model.ngeoms


@pytest.mark.parametrize("found", [False, True], ids=["listed", "found"])
def test_a_hand_built_in_code_goes_through_the_api_stiffness_and_json(tmp_path, capsys, found):
    path, K = saved_files(tmp_path, found=found)
    spec = load_grasp_file(path)
    assert spec.grasp.hand.format == "model" and len(spec.grasp.contacts) == 3
    np.testing.assert_allclose(spec.stiffness().K, K, rtol=0, atol=1e-12 * np.abs(K).max())
    status, out, err = run(capsys, "stiffness", path)
    assert status == 0 and "grasp stiffness K" in out and err == ""
    status, out, err = run(capsys, "stiffness", "--json", path)
    assert status == 0 and err == ""
    report = json.loads(out)
    np.testing.assert_allclose(report["K"], K, rtol=0, atol=1e-12 * np.abs(K).max())
    assert report["hand"].endswith("hand.xml")


def test_graspin_batch_runs_a_hand_built_in_code(tmp_path, capsys):
    path, K = saved_files(tmp_path, found=False)
    spec = load_grasp_file(path)
    configs = tmp_path / "q.npz"
    np.savez(configs, q=np.stack([spec.grasp.q, spec.grasp.q + 0.01]))
    out = tmp_path / "out.npz"
    status, _, err = run(capsys, "batch", path, configs, "-o", out, "--no-progress")
    assert status == 0, err
    with np.load(out) as result:
        assert result["K"].shape == (2, 6, 6)
        np.testing.assert_allclose(result["K"][0], K, rtol=0, atol=1e-12 * np.abs(K).max())


def test_contacts_on_an_object_need_the_geometry_or_tip_shapes(tmp_path, capsys):
    path, K = saved_files(tmp_path, found=True, geometry=False)
    status, out, err = run(capsys, "stiffness", path)
    assert status == 2 and "no collision geometry" in err and "Traceback" not in err
    # the fingertip spheres given as tip_shapes: the same contacts, the same K
    shapes = "".join(
        f'tip_shapes.f{i}_tip = {{ shape = "sphere", radius = {TIP}, position = [0, 0, 0] }}\n'
        for i in range(3)
    )
    path.write_text(path.read_text() + shapes)
    spec = load_grasp_file(path)
    assert spec.grasp.hand.geometry_model.ngeoms == 0
    np.testing.assert_allclose(spec.stiffness().K, K, rtol=0, atol=1e-12 * np.abs(K).max())


def test_listed_contacts_on_a_hand_without_geometry_give_the_same_K_without_a_warning(tmp_path):
    # as Hand.from_model(model) without a geometry model: the contact-to-geometry check has
    # nothing to check against and stays silent (a GraspinWarning would fail this test)
    path, K = saved_files(tmp_path, found=False, geometry=False)
    spec = load_grasp_file(path)
    assert spec.grasp.hand.geometry_model.ngeoms == 0
    np.testing.assert_allclose(spec.stiffness().K, K, rtol=0, atol=1e-12 * np.abs(K).max())


def test_graspin_hand_lists_a_hand_built_in_code_with_its_effort_limits(tmp_path, capsys):
    hand, _, _, _ = built_hand()
    hand.save(tmp_path / "m.xml", geometry_path=tmp_path / "g.xml")
    status, out, err = run(capsys, "hand", tmp_path / "m.xml", "--geometry", tmp_path / "g.xml")
    assert status == 0 and err == ""
    lines = out.splitlines()
    assert "  f1_tip: tip f1_tip, joints f1_abduct, f1_flex1, f1_flex2" in lines
    effort = lines.index('effort limits (torque_limits = "urdf") [N·m or N]:')
    assert lines[effort + 1 : effort + 4] == [
        "  f0_abduct        0.75",
        "  f0_flex1         1.25",
        "  f0_flex2         0.5",
    ]
    status, out, err = run(capsys, "hand", "three_finger_mjcf", "--geometry", tmp_path / "g.xml")
    assert status == 2 and "own geometry" in err


# -- bad archives -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def archives(tmp_path_factory):
    folder = tmp_path_factory.mktemp("archives")
    hand, _, _, _ = built_hand()
    hand.save(folder / "m.xml", geometry_path=folder / "g.xml")
    return folder, (folder / "m.xml").read_text(), (folder / "g.xml").read_text()


def refused(folder, model_text, geometry_text=None) -> str:
    """The URDFError message of loading these texts, in a subprocess (a crash fails here)."""
    (folder / "bad_m.xml").write_text(model_text)
    geometry = None
    if geometry_text is not None:
        (folder / "bad_g.xml").write_text(geometry_text)
        geometry = str(folder / "bad_g.xml")
    code = textwrap.dedent(
        f"""
        from graspin import Hand, URDFError
        try:
            Hand.from_file({str(folder / "bad_m.xml")!r}, geometry={geometry!r})
        except URDFError as exc:
            print("URDFError:", exc)
        """
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, (result.returncode, result.stderr[-500:])
    assert result.stdout.startswith("URDFError:"), result.stdout + result.stderr[-500:]
    return result.stdout


def test_truncated_archives_are_refused_naming_the_file(archives):
    folder, model, geometry = archives
    for fraction in (0.05, 0.3, 0.6, 0.999):
        message = refused(folder, model[: int(len(model) * fraction)])
        assert "bad_m.xml" in message and "does not parse" in message
        message = refused(folder, model, geometry[: int(len(geometry) * fraction)])
        assert "bad_g.xml" in message and "does not parse" in message


def test_numbers_turned_to_text_and_random_bytes_are_refused(archives):
    folder, model, geometry = archives
    items = [m.end() for m in re.finditer(r"<item>", model)]
    for i in (3, 60, 400, len(items) - 5):
        message = refused(folder, model[: items[i]] + "abc" + model[items[i] + 1 :])
        assert "bad_m.xml" in message and re.search("does not load|is corrupt", message)
    items = [m.end() for m in re.finditer(r"<item>", geometry)]
    message = refused(folder, model, geometry[: items[40]] + "x1" + geometry[items[40] + 1 :])
    assert "bad_g.xml" in message and "does not load" in message
    noise = bytes(np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8))
    (folder / "noise.xml").write_bytes(noise)
    with pytest.raises(URDFError, match="noise.xml"):
        Hand.from_file(folder / "noise.xml")


def test_an_archive_of_the_wrong_kind_or_root_is_refused(archives):
    folder, model, geometry = archives
    assert "holds a geometry model, not a model" in refused(folder, geometry)
    assert "holds a model, not a geometry" in refused(folder, model, model)
    renamed = model.replace("<nq>", "<nx>").replace("</nq>", "</nx>")
    assert "neither a model" in refused(folder, renamed)
    empty = '<?xml version="1.0"?>\n<!DOCTYPE boost_serialization>\n<boost_serialization/>\n'
    assert "bad_m.xml" in refused(folder, empty)


def test_only_the_bare_boost_doctype_is_let_through(archives):
    folder, model, _ = archives
    entity = model.replace(
        "<!DOCTYPE boost_serialization>",
        '<!DOCTYPE boost_serialization [<!ENTITY x "palm">]>',
    )
    assert "DTD" in refused(folder, entity)
    urdf = '<!DOCTYPE boost_serialization>\n<robot name="r"><link name="a"/></robot>'
    assert "DTD" in refused(folder, urdf)


def test_geometry_on_joints_or_frames_the_model_lacks_is_refused_naming_the_object(archives):
    folder, model, geometry = archives
    moved = geometry.replace("<parentJoint>3</parentJoint>", "<parentJoint>12</parentJoint>")
    message = refused(folder, model, moved)
    assert "geometry object" in message and "does not have" in message
    other = Hand.from_example("two_finger_slide_mjcf")  # 4 joints: three_finger's 9 are missing
    other.save(folder / "small.xml")
    with pytest.raises(URDFError, match=r"g\.xml'?: geometry object '\w+'"):
        Hand.from_model_file(folder / "small.xml", folder / "g.xml")


def test_corrupt_counts_and_indices_are_refused_before_pinocchio_reads_them(archives):
    # each of these crashed the process inside pin.Model.loadFromXML (SIGSEGV or a heap
    # corruption abort) or made it allocate 10**12 entries
    folder, model, _ = archives
    cases = [
        re.sub(r"<njoints>\d+</njoints>", "<njoints>50</njoints>", model, count=1),
        model.replace("<count>10</count>", "<count>1000000000000</count>", 1),
    ]
    joint = model.index("<i_v>3</i_v>")
    cases.append(model[:joint] + "<i_v>1000000000</i_v>" + model[joint + len("<i_v>3</i_v>") :])
    idx_vs = model.index("<idx_vs>")
    item = model.index("<item>7</item>", idx_vs)
    cases.append(model[:item] + "<item>-1</item>" + model[item + len("<item>7</item>") :])
    for text in cases:
        message = refused(folder, text)
        assert "bad_m.xml" in message and "is corrupt" in message


def test_a_negative_size_or_a_nan_pose_in_the_geometry_is_refused_naming_the_object(archives):
    folder, model, geometry = archives
    radius = re.search(r"<radius>([^<]+)</radius>", geometry)
    negative = geometry[: radius.start(1)] + "-0.01" + geometry[radius.end(1) :]
    message = refused(folder, model, negative)
    assert "geometry object 'palm_disk' (Cylinder) has radius = -0.01;" in message
    # each object's name and placement are written twice; Pinocchio reads the second
    placement = geometry.index("<translation>", geometry.rindex("<name>f0_tip_sphere</name>"))
    item = geometry.index("<item>", placement) + len("<item>")
    nan = geometry[:item] + "nan" + geometry[geometry.index("<", item) :]
    message = refused(folder, model, nan)
    assert "'f0_tip_sphere'" in message and "finite placement" in message
    placements = model.index("<jointPlacements")
    item = model.index("<item>", model.index("<translation>", placements)) + len("<item>")
    nan = model[:item] + "nan" + model[model.index("<", item) :]
    assert "joint 0 ('universe') has a non-finite placement" in refused(folder, nan)


def test_the_readmes_save_example_takes_the_locked_gripper_to_the_command_line(
    tmp_path, monkeypatch, capsys
):
    from test_readme import block

    monkeypatch.chdir(tmp_path)
    section = "## Bring your own hand"
    names: dict = {}
    exec(compile(block("python", section), "README.md", "exec"), names)
    capsys.readouterr()
    save = block("python", "A hand built in code goes to the command line")
    exec(compile(save, "README.md", "exec"), names)
    (tmp_path / "locked.toml").write_text(block("toml", "A hand built in code goes to"))
    locked, q, box = names["locked"], names["q"], names["box"]
    found = find_contacts(locked, q, box, model=SoftFinger(0.5, 0.005))
    grasp = Grasp(locked, q, [f.contact for f in found], joint_stiffness=300.0)
    K = grasp.stiffness().K
    status, out, err = run(capsys, "stiffness", "--json", "locked.toml")
    assert status == 0, err
    K_cli = np.array(json.loads(out)["K"])
    np.testing.assert_allclose(K_cli, K, rtol=0, atol=1e-12 * np.abs(K).max())
    status, out, err = run(capsys, "hand", "locked.xml", "--geometry", "locked_geometry.xml")
    assert status == 0 and "left_slide" in out and "left_tilt" not in out


def test_a_hand_built_from_scratch_with_frameless_geometry_round_trips(tmp_path):
    # GeometryObject(name, joint, placement, shape) has no parent frame (size_t(-1)):
    # Hand.from_model takes it, so its archive must load too
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j0")
    model.appendBodyToJoint(joint, pin.Inertia.FromSphere(0.1, 0.01), pin.SE3.Identity())
    frame = model.addBodyFrame("l0", joint, pin.SE3.Identity(), 0)
    placement = pin.SE3(np.eye(3), np.array([0.1, 0.0, 0.0]))
    axis = np.array([0.0, 0.6, 0.8])
    tip = model.addJoint(joint, pin.JointModelRevoluteUnaligned(axis), placement, "j1")
    model.addBodyFrame("tip", tip, pin.SE3.Identity(), frame)
    geometry = pin.GeometryModel()
    ball = pin.GeometryObject("tip_ball", tip, pin.SE3.Identity(), coal.Sphere(0.01))
    geometry.addGeometryObject(ball)
    hand = Hand.from_model(model, geometry)
    hand.save(tmp_path / "m.xml", geometry_path=tmp_path / "g.xml")
    loaded = Hand.from_model_file(tmp_path / "m.xml", tmp_path / "g.xml")
    assert loaded.model == hand.model and loaded.fingers == hand.fingers
    assert [name for name, _, _ in loaded.link_geometry("tip")] == ["tip_ball"]
