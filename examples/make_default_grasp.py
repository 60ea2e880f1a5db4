"""Write graspin's bundled default grasp: the Allegro right hand holding a sphere with four tips.

The joint configuration below was chosen (once, with a small least-squares search, then rounded
to 0.01 rad) so that the four fingertip spheres (radius 0.012 m, links ``link_*_tip``) touch one
ball: thumb (joints 12-15) under it, the three fingers over it, every contact on the front half
of its tip, no link box of the URDF inside the ball, joints within their limits. From it this
script computes, reproducibly:

- the ball: the sphere through the four tip centres (centre c, radius R_s); the object radius is
  R_obj = R_s - 0.012 m;
- the contacts: points c + R_obj·u_i and outward normals u_i = (p_i - c)/|p_i - c|, point
  contacts with friction 0.5, the contact frames' tangents written out so that the forces do not
  depend on graspin's default choice of tangent;
- balanced squeeze forces: each contact presses with 5 N along -u_i (f0), made to balance by the
  minimum-norm correction f = f0 - G⁺ (G f0); the friction ratios |f_t|/f_n are checked < mu.

Run ``python examples/make_default_grasp.py [OUT.toml]`` (default: graspin/data/default_grasp.toml);
it prints the ball and the friction ratios. ``tests/test_grasp_file.py`` checks that the file
matches what this script computes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from graspin.contact import Contact
from graspin.contact_models import PointContact
from graspin.grasp import Grasp
from graspin.hand import Hand
from graspin.spatial import frame_from_normal

HAND = "allegro_right"
TIPS = ("link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip")
TIP_RADIUS = 0.012  # [m], the tips' collision spheres in the URDF
JOINTS = {  # [rad]; index 0-3, middle 4-7, ring 8-11, thumb 12-15
    "joint_0.0": -0.37, "joint_1.0": 0.14, "joint_2.0": 1.35, "joint_3.0": 0.05,
    "joint_4.0": -0.04, "joint_5.0": 0.74, "joint_6.0": 0.05, "joint_7.0": 0.81,
    "joint_8.0": 0.37, "joint_9.0": 0.17, "joint_10.0": 1.32, "joint_11.0": 0.05,
    "joint_12.0": 1.30, "joint_13.0": 0.50, "joint_14.0": 0.92, "joint_15.0": 0.05,
}  # fmt: skip
MU = 0.5
JOINT_STIFFNESS = 3.0  # [N·m/rad]
SQUEEZE = 5.0  # [N] pressing force of each contact before balancing


def tip_centres(hand: Hand, q: np.ndarray) -> np.ndarray:
    """Centres [m] of the tip spheres (the tip links' origins) at q, shape (4, 3)."""
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    return np.array([data.oMf[hand.link_frame_id(t)].translation for t in TIPS])


def circumsphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (3,) and radius of the sphere through four points (4, 3) [m]."""
    # |p_i - c|² = |p_0 - c|²  ⇔  2 (p_i - p_0)·c = |p_i|² - |p_0|², i = 1..3
    A = 2.0 * (points[1:] - points[0])
    b = np.sum(points[1:] ** 2, axis=1) - points[0] @ points[0]
    centre = np.linalg.solve(A, b)
    return centre, float(np.linalg.norm(points[0] - centre))


def default_grasp() -> dict:
    """Everything the default grasp file holds, computed from :data:`JOINTS`."""
    hand = Hand.from_example(HAND)
    q = hand.configuration(JOINTS)
    centres = tip_centres(hand, q)
    centre, radius_tips = circumsphere(centres)
    radius = radius_tips - TIP_RADIUS
    normals = (centres - centre) / np.linalg.norm(centres - centre, axis=1)[:, None]
    points = centre + radius * normals
    tangents = np.array([frame_from_normal(n)[:, 0] for n in normals])
    model = PointContact(MU)
    contacts = [
        Contact(tip, p, n, model, tangent=t)
        for tip, p, n, t in zip(TIPS, points, normals, tangents, strict=True)
    ]
    grasp = Grasp(hand, q, contacts, joint_stiffness=JOINT_STIFFNESS, object_origin=centre)
    # 5 N along -n: in contact-frame components (l, m, n) that is f_n component -5.
    f0 = np.tile([0.0, 0.0, -SQUEEZE], len(TIPS))
    forces = f0 - np.linalg.pinv(grasp.G) @ (grasp.G @ f0)
    return {
        "q": q,
        "centre": centre,
        "radius": radius,
        "points": points,
        "normals": normals,
        "tangents": tangents,
        "forces": forces,
        "friction_ratios": friction_ratios(forces),
    }


def friction_ratios(forces: np.ndarray) -> np.ndarray:
    """|f_t| / f_n of each point contact, f_n = -f·n (pressing is positive), shape (k,)."""
    f = forces.reshape(-1, 3)
    return np.linalg.norm(f[:, :2], axis=1) / -f[:, 2]


def _numbers(values) -> str:
    return "[" + ", ".join(f"{float(x):.12g}" for x in values) + "]"


def default_grasp_toml() -> str:
    """The text of graspin/data/default_grasp.toml."""
    g = default_grasp()
    if not np.all(g["friction_ratios"] < MU):
        raise RuntimeError(f"squeeze forces leave the friction cone: {g['friction_ratios']}")
    lines = [
        "# graspin's default grasp: the Allegro right hand holding a ball with four fingertips.",
        "# Written by examples/make_default_grasp.py (edit that, not this file).",
        f"# Ball of radius {g['radius']:.6g} m centred at object_origin; the tips' collision",
        f"# spheres (radius {TIP_RADIUS} m) touch it. Point contacts, mu = {MU}; squeeze forces",
        f"# of {SQUEEZE:g} N each, balanced by the minimum-norm correction (f0 - pinv(G) G f0).",
        f'hand = "{HAND}"',
        f"joint_stiffness = {JOINT_STIFFNESS}  # [N·m/rad], every joint",
        f"object_origin = {_numbers(g['centre'])}  # [m], the ball's centre",
        "",
        "[q]  # [rad]",
    ]
    lines += [f'"{name}" = {value}' for name, value in JOINTS.items()]
    for tip, p, n, t in zip(TIPS, g["points"], g["normals"], g["tangents"], strict=True):
        lines += [
            "",
            "[[contacts]]",
            f'link = "{tip}"',
            f"point = {_numbers(p)}",
            f"normal = {_numbers(n)}",
            f"tangent = {_numbers(t)}",
            f'model = {{ type = "point", mu = {MU} }}',
        ]
    lines += [
        "",
        "[forces]",
        "# [N], contact-frame components (l, m, n) per contact; pressing: negative n component",
        f"values = {_numbers(g['forces'])}",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    """Write the file and print what it should be close to."""
    out = Path(argv[0]) if argv else Path(__file__).parents[1] / "graspin/data/default_grasp.toml"
    text = default_grasp_toml()
    out.write_text(text)
    g = default_grasp()
    print(f"wrote {out}")
    print(f"ball centre {np.round(g['centre'], 5)} m, radius {g['radius']:.5f} m (about 0.035)")
    print(f"friction ratios |f_t|/f_n {np.round(g['friction_ratios'], 3)} (below mu = {MU})")
    print(f"normal forces {np.round(-g['forces'].reshape(-1, 3)[:, 2], 3)} N")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
