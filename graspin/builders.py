"""URDFs of the seed's idealised fingers, generated for any dimensions.

The seed's examples use fingers whose joints are pure translations and rotations along the
contact frame (Sections 2.4 and 5); these builders write them as URDF text so that they go
through the same Pinocchio path as real hands (load with :meth:`graspin.Hand.from_xml`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from graspin.exceptions import InvalidInputError
from graspin.spatial import frame_from_normal
from graspin.validation import finite_array, positive, unit_vector


def planar_two_finger_urdf(width: float, tip_offset: float) -> str:
    """The two planar fingers of the seed's Section 5 (Figure C-1) squeezing a rectangle.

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
        f"<!-- seed Section 5 fingers: width {w} m, tip offset r_f {rf} m -->\n"
        f'<robot name="seed_two_finger">\n  <link name="palm"/>{fingers}\n</robot>\n'
    )


def cartesian_fingers_urdf(
    points: Sequence[Sequence[float]],
    normals: Sequence[Sequence[float]],
    *,
    axes: str = "nlm",
    names: Sequence[str] | None = None,
) -> str:
    """Fingers made of prismatic joints along a contact frame (the seed's Section 2.4 fingers).

    Finger i has one prismatic joint per letter of ``axes`` (n: along the object's outward
    normal, l and m: along the contact frame's tangents from
    :func:`graspin.spatial.frame_from_normal`), in that order, and its tip link ``<name>_tip``
    at ``points[i]`` [m] when q = 0. With joint stiffnesses k_n and k_l these are the seed's
    fingers of normal and lateral stiffness.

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
  <link name="{name}_tip"><collision><geometry><sphere radius="0.001"/></geometry></collision></link>"""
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
    <collision><origin xyz="{rf / 2!r} 0 0"/><geometry><box size="{rf!r} 0.004 0.004"/></geometry></collision>
  </link>
  <joint name="{side}_tip_joint" type="fixed">
    <parent link="{side}_c_link"/><child link="{side}_tip"/>
    <origin xyz="{rf!r} 0 0"/>
  </joint>
  <link name="{side}_tip">
    <collision><geometry><sphere radius="0.001"/></geometry></collision>
  </link>"""
