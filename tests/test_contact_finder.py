"""Contacts found from geometry against contacts constructed analytically.

Each case places an object so that the fingertips' collision spheres touch it by construction
(the fingertip centres from Pinocchio's forward kinematics, the object fitted to them), then
compares the found points, normals, gaps and curvatures with the analytic ones.
"""

import numpy as np
import pinocchio as pin
import pytest

from graspin.contacts.contact import Contact
from graspin.contacts.finder import ContactGapError, FoundContact, find_contacts
from graspin.contacts.models import PointContact, SoftFinger
from graspin.contacts.shapes import Box, Capsule, Cylinder, Sphere, shape_from_mapping
from graspin.exceptions import GraspinError, GraspinWarning, InvalidInputError, UnknownNameError
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.hands.synthetic import cartesian_fingers_urdf

TIP_RADIUS = 0.012  # Allegro fingertip collision spheres [m]
SMALL_TIP = 0.001  # the two-finger hand's and Cartesian fingers' tip spheres [m]
W = 0.05  # the two-finger hand's tip spacing at q = 0 [m]
MODEL = PointContact(0.5)


def tip_centres(hand, q):
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    return np.array([data.oMf[hand.link_frame_id(f.tip)].translation for f in hand.fingers])


def circumsphere(points):
    """Centre and radius of the sphere through four points."""
    A = 2 * (points[1:] - points[0])
    b = (points[1:] ** 2).sum(axis=1) - (points[0] ** 2).sum()
    centre = np.linalg.solve(A, b)
    return centre, float(np.linalg.norm(points[0] - centre))


def allegro_sphere_grasp(hand, seed=1):
    """A configuration and a sphere that all four Allegro tip spheres touch."""
    lo, hi = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    q = lo + (hi - lo) * np.random.default_rng(seed).uniform(0.25, 0.75, hand.nq)
    centre, reach = circumsphere(tip_centres(hand, q))
    return q, centre, reach - TIP_RADIUS


def random_rotation(seed):
    return pin.exp3(np.random.default_rng(seed).normal(size=3))


def rotated_pose(seed, position):
    return pin.SE3(random_rotation(seed), np.asarray(position, dtype=float))


# -- spheres on the Allegro hand ---------------------------------------------------------------
def test_allegro_tips_around_a_sphere_touch_it_at_the_radial_points(allegro):
    q, centre, R = allegro_sphere_grasp(allegro)
    found = find_contacts(allegro, q, Sphere(R, pose=centre), model=MODEL)
    assert [fc.link for fc in found] == [f.tip for f in allegro.fingers]
    for fc, c in zip(found, tip_centres(allegro, q), strict=True):
        radial = (c - centre) / np.linalg.norm(c - centre)
        assert isinstance(fc, FoundContact) and fc.contact.model is MODEL
        assert np.linalg.norm(fc.contact.point - (centre + R * radial)) < 1e-6
        assert np.linalg.norm(fc.contact.normal - radial) < 1e-9
        assert np.linalg.norm(fc.finger_point - (c - TIP_RADIUS * radial)) < 1e-6
        assert abs(fc.gap) < 1e-9
        assert fc.object_curvature == pytest.approx(np.eye(2) / R, abs=1e-9)
        assert fc.finger_curvature == pytest.approx(np.eye(2) / TIP_RADIUS, abs=1e-9)


def test_found_contacts_make_the_grasp_of_the_same_contacts_given_by_hand(allegro):
    q, centre, R = allegro_sphere_grasp(allegro)
    found = find_contacts(allegro, q, Sphere(R, pose=centre), model=MODEL)
    given = []
    for finger, c in zip(allegro.fingers, tip_centres(allegro, q), strict=True):
        radial = (c - centre) / np.linalg.norm(c - centre)
        given.append(Contact(finger.tip, centre + R * radial, radial, MODEL))
    K_found = Grasp(allegro, q, [fc.contact for fc in found], joint_stiffness=2.0).stiffness().K
    K_given = Grasp(allegro, q, given, joint_stiffness=2.0).stiffness().K
    assert K_found == pytest.approx(K_given, rel=1e-9, abs=1e-9)


def test_the_gap_of_a_fingertip_that_misses_is_its_distance_to_the_sphere(allegro):
    q, centre, R = allegro_sphere_grasp(allegro)
    c = tip_centres(allegro, q)
    smaller = R - 0.002
    with pytest.raises(ContactGapError, match="no fingertip touches") as info:
        find_contacts(allegro, q, Sphere(smaller, pose=centre), model=MODEL)
    expected = np.linalg.norm(c - centre, axis=1) - smaller - TIP_RADIUS
    assert list(info.value.gaps.values()) == pytest.approx(expected, abs=1e-9)
    # named tips must touch: the error names the fingertip and its gap in metres
    tip = allegro.fingers[2].tip
    with pytest.raises(ContactGapError, match=rf"'{tip}' misses it by 0.002 m"):
        find_contacts(allegro, q, Sphere(smaller, pose=centre), model=MODEL, tips=[tip])


def test_a_penetrating_fingertip_is_an_error_naming_the_depth(allegro):
    q, centre, R = allegro_sphere_grasp(allegro)
    with pytest.raises(ContactGapError, match=r"penetrates it by 0.0015 m") as info:
        find_contacts(allegro, q, Sphere(R + 0.0015, pose=centre), model=MODEL)
    assert list(info.value.gaps.values()) == pytest.approx([-0.0015] * 4, abs=1e-9)
    assert info.value.tolerance == 1e-3
    # within the tolerance it touches, with the signed gap reported
    found = find_contacts(allegro, q, Sphere(R + 0.0005, pose=centre), model=MODEL)
    assert [fc.gap for fc in found] == pytest.approx([-0.0005] * 4, abs=1e-9)


def test_fingertips_that_do_not_reach_the_object_are_left_out_unless_named(allegro):
    q, centre, R = allegro_sphere_grasp(allegro)
    sphere, first = Sphere(R, pose=centre), allegro.fingers[0].tip
    index = allegro.model.joints[allegro.joint_id("joint_0.0")].idx_q
    for turn, kind in ((0.3, "misses"), (-0.3, "penetrates")):
        # turn the first finger's base joint: only its gap changes
        q_moved = q.copy()
        q_moved[index] += turn
        gap = np.linalg.norm(tip_centres(allegro, q_moved)[0] - centre) - R - TIP_RADIUS
        assert (gap > 0.02) if kind == "misses" else (gap < -0.02)  # 25 mm either way
        if kind == "misses":
            found = find_contacts(allegro, q_moved, sphere, model=MODEL)
            assert [fc.link for fc in found] == [f.tip for f in allegro.fingers[1:]]
        tip_sets = [[f.tip for f in allegro.fingers]] + ([None] if kind == "penetrates" else [])
        for tips in tip_sets:
            with pytest.raises(ContactGapError, match=f"'{first}' {kind} it by") as info:
                find_contacts(allegro, q_moved, sphere, model=MODEL, tips=tips)
            assert info.value.gaps == {first: pytest.approx(gap, abs=1e-9)}


def test_per_fingertip_models(allegro):
    q, centre, R = allegro_sphere_grasp(allegro)
    models = {f.tip: PointContact(0.5) for f in allegro.fingers}
    models[allegro.fingers[3].tip] = SoftFinger(0.5, 0.005)
    found = find_contacts(allegro, q, Sphere(R, pose=centre), model=models)
    assert [fc.contact.model for fc in found] == [models[f.tip] for f in allegro.fingers]


# -- boxes -------------------------------------------------------------------------------------
def test_two_fingers_squeezing_a_box_touch_its_faces(two_finger):
    # The tips sit at x = ∓w/2 with 1 mm spheres: a box w − 2 mm wide touches both.
    box = Box((W - 2 * SMALL_TIP, 0.03, 0.02))
    found = find_contacts(two_finger, two_finger.neutral(), box, model=MODEL)
    for fc, side in zip(found, (-1, 1), strict=True):
        assert fc.contact.point == pytest.approx([side * (W / 2 - SMALL_TIP), 0, 0], abs=1e-12)
        assert fc.contact.normal == pytest.approx([side, 0, 0], abs=1e-12)
        assert fc.object_curvature == pytest.approx(np.zeros((2, 2)), abs=1e-12)
        assert fc.finger_curvature == pytest.approx(np.eye(2) / SMALL_TIP, rel=1e-9)


def cartesian_hand(points, normals, offset=SMALL_TIP):
    """Cartesian fingers whose tip spheres touch the surface points from outside."""
    points, normals = np.asarray(points), np.asarray(normals)
    return Hand.from_xml(cartesian_fingers_urdf(points + offset * normals, normals))


def test_a_rotated_box_is_touched_on_its_faces_with_their_normals():
    box = Box((0.06, 0.04, 0.08), pose=rotated_pose(3, [0.01, -0.02, 0.1]))
    R, p = box.rotation, box.position
    local = np.array([[0.03, 0.005, 0.01], [-0.03, -0.01, 0.0], [0.01, 0.02, -0.02]])
    faces = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0]])
    points, normals = local @ R.T + p, faces @ R.T
    hand = cartesian_hand(points, normals)
    found = find_contacts(hand, hand.neutral(), box, model=MODEL)
    for fc, point, normal in zip(found, points, normals, strict=True):
        assert np.linalg.norm(fc.contact.point - point) < 1e-9
        assert np.linalg.norm(fc.contact.normal - normal) < 1e-9
        assert fc.object_curvature == pytest.approx(np.zeros((2, 2)), abs=1e-9)


def test_a_fingertip_on_a_box_edge_warns_and_takes_the_normal_toward_the_tip():
    box = Box((0.04, 0.04, 0.04))
    direction = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    hand = cartesian_hand([[0.02, 0.02, 0.005]], [direction])
    with pytest.warns(GraspinWarning, match="edge or corner"):
        (fc,) = find_contacts(hand, hand.neutral(), box, model=MODEL)
    assert fc.contact.point == pytest.approx([0.02, 0.02, 0.005], abs=1e-9)
    assert fc.contact.normal == pytest.approx(direction, abs=1e-9)
    assert fc.object_curvature is None


def test_a_fingertip_without_collision_geometry_takes_its_shape_from_tip_shapes():
    # finger_edu's tip link has no collision geometry: give it a 1 cm sphere at its origin,
    # offset 2 mm along the link's x, and put a box face under it.
    hand = Hand.from_example("finger_edu")
    tip = hand.fingers[0].tip
    q = hand.neutral()
    with pytest.raises(InvalidInputError, match="tip_shapes"):
        find_contacts(hand, q, Box((0.1, 0.1, 0.1)), model=MODEL)
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    oMl = data.oMf[hand.link_frame_id(tip)]
    centre = oMl.act(np.array([0.002, 0.0, 0.0]))
    box = Box((0.1, 0.1, 0.1), pose=centre - [0, 0, 0.01 + 0.05])  # top face 1 cm below
    (fc,) = find_contacts(
        hand, q, box, model=MODEL, tip_shapes={tip: Sphere(0.01, pose=[0.002, 0, 0])}
    )
    assert fc.contact.point == pytest.approx(centre - [0, 0, 0.01], abs=1e-9)
    assert fc.contact.normal == pytest.approx([0, 0, 1], abs=1e-12)
    assert abs(fc.gap) < 1e-12


# -- cylinders and capsules --------------------------------------------------------------------
def principal(matrix, rotation):
    """Principal curvatures (ascending) and their directions in base axes."""
    values, vectors = np.linalg.eigh(matrix)
    return values, rotation[:, :2] @ vectors


def test_a_cylinder_is_touched_on_its_side_and_cap_with_its_curvatures():
    r, length = 0.03, 0.12
    cyl = Cylinder(r, length, pose=rotated_pose(5, [0.0, 0.05, 0.02]))
    R, p, axis = cyl.rotation, cyl.position, cyl.rotation[:, 2]
    angles = np.array([0.3, 2.4, 4.1])
    heights = np.array([0.04, -0.02, 0.0])
    radial = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(3)])
    local = np.vstack([r * radial + np.outer(heights, [0, 0, 1]), [0.01, -0.005, length / 2]])
    local_normals = np.vstack([radial, [0, 0, 1]])
    points, normals = local @ R.T + p, local_normals @ R.T
    hand = cartesian_hand(points, normals)
    found = find_contacts(hand, hand.neutral(), cyl, model=MODEL)
    for fc, point, normal in zip(found, points, normals, strict=True):
        assert np.linalg.norm(fc.contact.point - point) < 1e-9
        assert np.linalg.norm(fc.contact.normal - normal) < 1e-9
    for fc in found[:3]:  # the side: 0 along the axis, 1/r across it
        values, directions = principal(fc.object_curvature, fc.contact.rotation)
        assert values == pytest.approx([0, 1 / r], abs=1e-9)
        assert abs(directions[:, 0] @ axis) == pytest.approx(1, abs=1e-9)
    assert found[3].object_curvature == pytest.approx(np.zeros((2, 2)), abs=1e-9)  # the cap


def test_a_capsule_is_touched_on_its_side_and_its_hemispherical_ends():
    r, length = 0.02, 0.1
    cap = Capsule(r, length, pose=rotated_pose(7, [0.02, 0.0, -0.03]))
    R, p = cap.rotation, cap.position
    side = np.array([np.cos(1.0), np.sin(1.0), 0.0])
    end = np.array([0.3, -0.2, 0.9]) / np.linalg.norm([0.3, -0.2, 0.9])
    local = np.array([r * side + [0, 0, 0.03], [0, 0, length / 2] + r * end])
    points, normals = local @ R.T + p, np.array([side, end]) @ R.T
    hand = cartesian_hand(points, normals)
    found = find_contacts(hand, hand.neutral(), cap, model=MODEL)
    for fc, point, normal in zip(found, points, normals, strict=True):
        assert np.linalg.norm(fc.contact.point - point) < 1e-9
        assert np.linalg.norm(fc.contact.normal - normal) < 1e-9
    values, directions = principal(found[0].object_curvature, found[0].contact.rotation)
    assert values == pytest.approx([0, 1 / r], abs=1e-9)
    assert abs(directions[:, 0] @ R[:, 2]) == pytest.approx(1, abs=1e-9)
    assert found[1].object_curvature == pytest.approx(np.eye(2) / r, abs=1e-9)


# -- object tables (grasp files) and bad input -------------------------------------------------
def test_shapes_from_tables_place_them_in_the_base_frame():
    sphere = shape_from_mapping({"shape": "sphere", "radius": 0.04, "position": [0, 0, 0.1]})
    assert sphere == Sphere(0.04, pose=[0, 0, 0.1]) != Sphere(0.04)
    box = shape_from_mapping({"shape": "box", "size": [0.1, 0.2, 0.3], "rpy": [0, 0, np.pi / 2]})
    assert box.size == (0.1, 0.2, 0.3)
    assert box.rotation @ [1, 0, 0] == pytest.approx([0, 1, 0], abs=1e-12)
    half_turn = [np.sin(np.pi / 4), 0, 0, np.cos(np.pi / 4)]  # 90° about x, [x, y, z, w]
    cyl = shape_from_mapping(
        {"shape": "cylinder", "radius": 0.02, "length": 0.1, "quaternion": half_turn}
    )
    assert cyl.rotation[:, 2] == pytest.approx([0, -1, 0], abs=1e-12)
    capsule = shape_from_mapping({"shape": "capsule", "radius": 0.01, "length": 0.05})
    assert (capsule.radius, capsule.length) == (0.01, 0.05)


@pytest.mark.parametrize(
    "table, match",
    [
        ({"shape": "cone", "radius": 0.1}, "one of"),
        ({"shape": "sphere"}, r"needs \['radius'\]"),
        ({"shape": "sphere", "radius": 0.1, "colour": "red"}, "unknown keys"),
        (
            {"shape": "sphere", "radius": 0.1, "rpy": [0, 0, 0], "quaternion": [0, 0, 0, 1]},
            "not both",
        ),
        ({"shape": "sphere", "radius": -0.1}, "radius"),
        ({"shape": "box", "size": [0.1, 0.0, 0.1]}, "Box size"),
        ({"shape": "cylinder", "radius": 0.1, "length": 0}, "length"),
        ({"shape": "sphere", "radius": 0.1, "position": [0, 0]}, "position"),
    ],
)
def test_bad_object_tables_are_errors(table, match):
    with pytest.raises(InvalidInputError, match=match):
        shape_from_mapping(table)


def test_bad_poses_are_errors():
    with pytest.raises(InvalidInputError, match="rotation matrix"):
        Sphere(0.1, pose=np.diag([1.0, 1.0, 2.0, 1.0]))
    with pytest.raises(InvalidInputError, match="shape"):
        Sphere(0.1, pose=np.eye(3))


def test_bad_find_contacts_input(allegro):
    q, centre, R = allegro_sphere_grasp(allegro)
    sphere = Sphere(R, pose=centre)
    with pytest.raises(UnknownNameError, match="no_such_link"):
        find_contacts(allegro, q, sphere, model=MODEL, tips=["no_such_link"])
    with pytest.raises(InvalidInputError, match="no collision geometry"):
        hand = cartesian_hand([[0.0, 0.0, 0.0]], [[0, 0, 1]])
        find_contacts(hand, hand.neutral(), sphere, model=MODEL, tips=["finger0_n_link"])
    with pytest.raises(InvalidInputError, match="contact model"):
        find_contacts(allegro, q, sphere, model=0.5)
    with pytest.raises(InvalidInputError, match="no contact model"):
        find_contacts(allegro, q, sphere, model={allegro.fingers[0].tip: MODEL})
    with pytest.raises(InvalidInputError, match="object shape"):
        find_contacts(allegro, q, "sphere", model=MODEL)
    with pytest.raises(InvalidInputError, match="shape"):
        find_contacts(allegro, q[:3], sphere, model=MODEL)
    with pytest.raises(InvalidInputError, match="tolerance"):
        find_contacts(allegro, q, sphere, model=MODEL, tolerance=0.0)


# -- tip_shapes reach the contact-to-geometry check ---------------------------------------------


def finger_edu_on_a_box(radius=0.03):
    """finger_edu's tip (no collision primitive) given a sphere of ``radius``, a box under it."""
    hand = Hand.from_example("finger_edu")
    tip, q = hand.fingers[0].tip, hand.neutral()
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    centre = data.oMf[hand.link_frame_id(tip)].translation
    box = Box((0.1, 0.1, 0.1), pose=centre - [0, 0, radius + 0.05])  # top face touches it
    return hand, tip, q, box


def test_a_grasp_given_the_tip_shapes_does_not_warn_about_their_contacts():
    hand, tip, q, box = finger_edu_on_a_box()
    shapes = {tip: Sphere(0.03)}
    (fc,) = find_contacts(hand, q, box, model=MODEL, tip_shapes=shapes)
    # 3 cm from the link's origin: beyond the check's 2 cm without the shape (it warned)
    with pytest.warns(GraspinWarning, match="0.03 m from the geometry of link 'finger_tip_link'"):
        Grasp(hand, q, [fc.contact], joint_stiffness=1.0)
    Grasp(hand, q, [fc.contact], joint_stiffness=1.0, tip_shapes=shapes)  # no warning
    with pytest.raises(UnknownNameError, match="unknown link 'nail'"):
        Grasp(hand, q, [fc.contact], joint_stiffness=1.0, tip_shapes={"nail": Sphere(0.01)})
    with pytest.raises(InvalidInputError, match=r"tip_shapes\['finger_tip_link'\] must be"):
        Grasp(hand, q, [fc.contact], joint_stiffness=1.0, tip_shapes={tip: 0.03})


def test_tip_shapes_in_a_grasp_files_object_find_the_contacts_without_a_warning(tmp_path):
    from graspin.io.grasp_file import load_grasp_file

    hand, tip, q, box = finger_edu_on_a_box()
    path = tmp_path / "edu.toml"
    path.write_text(
        'hand = "finger_edu"\njoint_stiffness = 1.0\n[object]\nshape = "box"\n'
        f"size = [0.1, 0.1, 0.1]\nposition = {box.position.tolist()}\n"
        'model = { type = "point", mu = 0.5 }\n'
        f'tip_shapes."{tip}" = {{ shape = "sphere", radius = 0.03, position = [0.0, 0.0, 0.0] }}\n'
    )
    spec = load_grasp_file(path)  # warnings are errors here: none
    (fc,) = spec.found_contacts
    np.testing.assert_allclose(fc.contact.point, box.position + [0, 0, 0.05], atol=1e-9)
    assert spec.grasp.tip_shapes[tip] == Sphere(0.03)
    for bad, match in [
        ("tip_shapes = 0.03", r"object\.tip_shapes: expected fingertip shapes"),
        ('tip_shapes.nail = { shape = "sphere", radius = 0.01 }', r"unknown link 'nail'"),
        (
            f'tip_shapes."{tip}" = {{ shape = "cone" }}',
            r"object\.tip_shapes\.finger_tip_link: object shape must be one of",
        ),
    ]:
        text = path.read_text().rsplit("tip_shapes", 1)[0] + bad + "\n"
        path.write_text(text)
        with pytest.raises(GraspinError, match=match):
            load_grasp_file(path)
