"""URDFs of Cutkosky & Wright's idealised fingers, generated for any dimensions.

Their examples use fingers whose joints are pure translations and rotations along the
contact frame (Sections 2.4 and 5); these builders write them as URDF text so that they go
through the same Pinocchio path as real hands (load with :meth:`graspin.Hand.from_xml`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence

import numpy as np

from graspin.exceptions import InvalidInputError
from graspin.hands.catalog import example_hand_path
from graspin.spatial import frame_from_normal
from graspin.validation import finite_array, positive, unit_vector


def planar_two_finger_urdf(width: float, tip_offset: float) -> str:
    """The two planar fingers of Cutkosky & Wright's Section 5 (Figure C-1) squeezing a rectangle.

    Each finger has a prismatic joint ``a`` toward the object, a prismatic joint ``b`` along
    its face and a revolute joint ``c`` about z, with the tip ``tip_offset`` = r_f [m] in front of
    c. At q = 0 the tips ``left_tip`` and ``right_tip`` touch the faces x = ∓width/2 [m].
    """
    w, rf = positive("width", width), positive("tip_offset", tip_offset)
    fingers = "".join(
        _planar_finger(side, x, yaw, rf)
        for side, x, yaw in (("left", -(w / 2 + rf), 0.0), ("right", w / 2 + rf, np.pi))
    )
    return (
        '<?xml version="1.0"?>\n'
        f"<!-- Cutkosky & Wright Section 5 fingers: width {w} m, tip offset r_f {rf} m -->\n"
        f'<robot name="cutkosky_two_finger">\n  <link name="palm"/>{fingers}\n</robot>\n'
    )


def cartesian_fingers_urdf(
    points: Sequence[Sequence[float]],
    normals: Sequence[Sequence[float]],
    *,
    axes: str = "nlm",
    names: Sequence[str] | None = None,
) -> str:
    """Fingers made of prismatic joints along a contact frame (Cutkosky & Wright's Section 2.4).

    Finger i has one prismatic joint per letter of ``axes`` (n: along the object's outward
    normal, l and m: along the contact frame's tangents from
    :func:`graspin.spatial.frame_from_normal`), in that order, and its tip link ``<name>_tip``
    at ``points[i]`` [m] when q = 0. With joint stiffnesses k_n and k_l these are Cutkosky &
    Wright's fingers of normal and lateral stiffness.

    Args:
        points: contact points (k, 3) [m].
        normals: outward normals of the object (k, 3).
        axes: the joints of each finger, a string over "nlm".
        names: finger names (default finger0, finger1, ...).
    """
    points = finite_array("points", points)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InvalidInputError(f"points must have shape (k, 3), got {points.shape}")
    if not axes or set(axes) - set("nlm"):
        raise InvalidInputError(f"axes must be letters from 'nlm', got {axes!r}")
    names = [f"finger{i}" for i in range(len(points))] if names is None else list(names)
    body = []
    for name, p, n in zip(names, points, normals):
        R = frame_from_normal(unit_vector(f"normal of {name}", n))
        direction = {"l": R[:, 0], "m": R[:, 1], "n": R[:, 2]}
        parent = "palm"
        for letter in axes:
            child = f"{name}_{letter}_link"
            d = direction[letter]
            body.append(
                f"""
  <joint name="{name}_{letter}" type="prismatic">
    <parent link="{parent}"/><child link="{child}"/>
    <origin xyz="{_xyz(p if parent == "palm" else np.zeros(3))}"/>
    <axis xyz="{_xyz(d)}"/><limit lower="-0.1" upper="0.1" effort="100" velocity="1"/>
  </joint>
  <link name="{child}"/>"""
            )
            parent = child
        body.append(
            f"""
  <joint name="{name}_tip_joint" type="fixed">
    <parent link="{parent}"/><child link="{name}_tip"/>
  </joint>
  <link name="{name}_tip">
    <collision><geometry><sphere radius="0.001"/></geometry></collision>
  </link>"""
        )
    return (
        '<?xml version="1.0"?>\n<robot name="cartesian_fingers">\n  <link name="palm"/>'
        + "".join(body)
        + "\n</robot>\n"
    )


def _xyz(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def _planar_finger(side: str, x: float, yaw: float, rf: float) -> str:
    return f"""
  <joint name="{side}_mount" type="fixed">
    <parent link="palm"/><child link="{side}_base"/>
    <origin xyz="{x!r} 0 0" rpy="0 0 {yaw!r}"/>
  </joint>
  <link name="{side}_base"/>
  <joint name="{side}_a" type="prismatic">
    <parent link="{side}_base"/><child link="{side}_a_link"/>
    <axis xyz="1 0 0"/><limit lower="-0.05" upper="0.05" effort="50" velocity="1"/>
  </joint>
  <link name="{side}_a_link"/>
  <joint name="{side}_b" type="prismatic">
    <parent link="{side}_a_link"/><child link="{side}_b_link"/>
    <axis xyz="0 1 0"/><limit lower="-0.05" upper="0.05" effort="50" velocity="1"/>
  </joint>
  <link name="{side}_b_link"/>
  <joint name="{side}_c" type="revolute">
    <parent link="{side}_b_link"/><child link="{side}_c_link"/>
    <axis xyz="0 0 1"/><limit lower="-1.57" upper="1.57" effort="5" velocity="1"/>
  </joint>
  <link name="{side}_c_link">
    <collision>
      <origin xyz="{rf / 2!r} 0 0"/><geometry><box size="{rf!r} 0.004 0.004"/></geometry>
    </collision>
  </link>
  <joint name="{side}_tip_joint" type="fixed">
    <parent link="{side}_c_link"/><child link="{side}_tip"/>
    <origin xyz="{rf!r} 0 0"/>
  </joint>
  <link name="{side}_tip">
    <collision><geometry><sphere radius="0.001"/></geometry></collision>
  </link>"""


def random_hand_urdf(rng: np.random.Generator, n_fingers: int, joints_per_finger: int) -> str:
    """A random serial hand for tests: ``n_fingers`` chains of ``joints_per_finger`` joints.

    Each finger is mounted on the palm at a random place and orientation around a circle of
    radius 0.05 m; each joint has a random origin offset (0.02–0.05 m, random direction and
    rotation) and a random unit axis, and is prismatic with probability 1/4 (revolute
    otherwise). The tip link ``finger<i>_tip`` sits 0.02–0.04 m beyond the last joint, at the
    chain's end. Joint limits are wide (±π rad, ±1 m) so that any test configuration fits.

    Args:
        rng: the random generator (``numpy.random.default_rng(seed)``).
        n_fingers: number of fingers, ≥ 1.
        joints_per_finger: moving joints per finger, ≥ 1.

    Returns:
        The URDF text (load with :meth:`graspin.Hand.from_xml`).
    """
    if not isinstance(rng, np.random.Generator):
        raise InvalidInputError(
            f"rng must be a numpy.random.Generator (numpy.random.default_rng(seed)), got {rng!r}"
        )
    for name, value in (("n_fingers", n_fingers), ("joints_per_finger", joints_per_finger)):
        if not isinstance(value, (int, np.integer)) or value < 1:
            raise InvalidInputError(f"{name} must be an integer >= 1, got {value!r}")
    body = []
    for i in range(int(n_fingers)):
        angle = 2 * np.pi * i / n_fingers + rng.uniform(-0.3, 0.3)
        mount = 0.05 * np.array([np.cos(angle), np.sin(angle), 0.0]) + rng.uniform(-0.01, 0.01, 3)
        parent, origin, rpy = "palm", mount, rng.uniform(-np.pi, np.pi, 3)
        for j in range(int(joints_per_finger)):
            child = f"finger{i}_link{j}"
            prismatic = rng.uniform() < 0.25
            axis = _random_unit(rng)
            limit = 'lower="-1" upper="1"' if prismatic else 'lower="-3.14" upper="3.14"'
            body.append(
                f"""
  <joint name="finger{i}_joint{j}" type="{"prismatic" if prismatic else "revolute"}">
    <parent link="{parent}"/><child link="{child}"/>
    <origin xyz="{_xyz(origin)}" rpy="{_xyz(rpy)}"/>
    <axis xyz="{_xyz(axis)}"/><limit {limit} effort="100" velocity="1"/>
  </joint>
  <link name="{child}"/>"""
            )
            parent = child
            origin = rng.uniform(0.02, 0.05) * _random_unit(rng)
            rpy = rng.uniform(-0.5, 0.5, 3)
        tip_offset = rng.uniform(0.02, 0.04) * _random_unit(rng)
        body.append(
            f"""
  <joint name="finger{i}_tip_joint" type="fixed">
    <parent link="{parent}"/><child link="finger{i}_tip"/>
    <origin xyz="{_xyz(tip_offset)}"/>
  </joint>
  <link name="finger{i}_tip">
    <collision><geometry><sphere radius="0.002"/></geometry></collision>
  </link>"""
        )
    return (
        '<?xml version="1.0"?>\n<robot name="random_hand">\n  <link name="palm"/>'
        + "".join(body)
        + "\n</robot>\n"
    )


def _random_unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def trifinger_edu_urdf(
    finger_urdf: str | None = None,
    *,
    tip_radius: float = 0.04,
    angles_deg: Sequence[float] = (0.0, 120.0, 240.0),
) -> str:
    """A three-finger hand: example-robot-data's ``finger_edu`` finger mounted three times.

    Finger i is the ``finger_edu`` chain turned by ``angles_deg[i]`` about the vertical (z)
    axis through the hand's centre (the origin of ``base_link``) and moved radially so that at
    q = 0, where the finger hangs straight down, its tip is ``tip_radius`` [m] from the
    vertical axis, its base farther out on the same ray. Links and joints keep their names
    with the suffix ``_0``, ``_120``, ``_240`` (TriFinger's convention), e.g.
    ``finger_tip_link_120``. Mesh references stay but are not needed: graspin loads hands
    without meshes.

    Args:
        finger_urdf: URDF text of the single finger; default example-robot-data's
            ``finger_edu.urdf``.
        tip_radius: distance of the tips from the centre axis at q = 0 [m].
        angles_deg: the mounting angles of the fingers about z [deg].

    Returns:
        The URDF text.
    """
    radius = positive("tip_radius", tip_radius)
    if finger_urdf is None:
        finger_urdf = example_hand_path("finger_edu").read_text()
    finger = ET.fromstring(finger_urdf)
    joints = {j.get("name"): j for j in finger.findall("joint")}
    mount = next(j for j in joints.values() if j.find("parent").get("link") == "base_link")
    # The tip's horizontal offset from base_link at q = 0: the finger's frames all align with
    # the base at zero, so it is the sum of the joint origins from base_link to the tip.
    children = {j.find("parent").get("link"): j for j in joints.values()}
    offset, link = np.zeros(3), "base_link"
    while link in children:
        joint = children[link]
        origin = joint.find("origin")
        if origin is not None:
            offset += np.array([float(x) for x in origin.get("xyz", "0 0 0").split()])
        link = joint.find("child").get("link")
    horizontal = offset[:2]
    direction = horizontal / max(np.linalg.norm(horizontal), 1e-300)
    # Put the base outside and the tip inward, as on a TriFinger: the base moves against the
    # direction from base to tip, so base and tip lie on one ray from the centre.
    shift = -direction * (radius + np.linalg.norm(horizontal))

    robot = ET.Element("robot", {"name": "trifinger_edu"})
    robot.append(ET.Comment(
        f" three finger_edu fingers at {list(angles_deg)} deg about z, tips {radius} m from "
        "the centre at q = 0; generated by graspin.hands.synthetic.trifinger_edu_urdf "
    ))
    for material in finger.findall("material"):
        robot.append(material)
    ET.SubElement(robot, "link", {"name": "base_link"})
    for angle in angles_deg:
        suffix = f"_{angle:g}"
        yaw = np.deg2rad(float(angle))
        Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        for element in finger:
            if element.tag not in ("link", "joint") or element.get("name") == "base_link":
                continue
            copy = ET.fromstring(ET.tostring(element))
            copy.set("name", copy.get("name") + suffix)
            for tag in ("parent", "child"):
                node = copy.find(tag)
                if node is not None and not (tag == "parent" and element is mount):
                    node.set("link", node.get("link") + suffix)
            if element is mount:
                origin = copy.find("origin")
                if origin is None:
                    origin = ET.SubElement(copy, "origin")
                xyz = np.array([float(x) for x in origin.get("xyz", "0 0 0").split()])
                rpy = np.array([float(x) for x in origin.get("rpy", "0 0 0").split()])
                # URDF rpy is Rz(y) Ry(p) Rx(r), so turning about z adds to the yaw
                origin.set("xyz", _xyz(Rz @ (xyz + np.append(shift, 0.0))))
                origin.set("rpy", _xyz(rpy + np.array([0.0, 0.0, yaw])))
            robot.append(copy)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
