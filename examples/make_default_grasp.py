"""Write graspin's bundled default grasp: the Allegro right hand holding a ball with four tips.

The joint configuration below was chosen (once, with a small least-squares search, then rounded
to 0.01 rad) so that the four fingertip spheres (radius 0.012 m, links ``link_*_tip``) touch one
ball: thumb (joints 12-15) under it, the three fingers over it, every contact on the front half
of its tip, no link box of the URDF inside the ball, joints within their limits. From it this
script computes the ball, reproducibly: the sphere through the four tip centres (centre c,
radius R_s), less the tips' radius, R_obj = R_s - 0.012 m. The file then names the ball as an
``[object]`` and graspin finds the contacts from the geometry (point contacts, mu = 0.5), and
selects the forces by QP (``[forces] method = "qp"``):

- the external wrench is the ball's weight, a 50 g ball (about a tennis ball's 58 g), O at its
  centre: [0, 0, -0.05·9.81, 0, 0, 0];
- min_normal = 1 N: every fingertip presses at least 1 N;
- friction_scale = 0.8: the cones use 0.8·mu, so every contact keeps at least 20 % of its
  friction in reserve (the gentlest forces otherwise sit on the friction limit of some contact,
  whose passive slip margin is then zero);
- torque limits from the URDF's effort limits.

With these the grasp is stable with critical load factor 3.86 (the previous explicit 5 N
squeeze gave 1.35); :func:`main` prints it.

Run ``python examples/make_default_grasp.py [OUT.toml]`` (default: graspin/data/default_grasp.toml);
it prints the ball, the forces and the stability. ``tests/test_grasp_file.py`` checks that the
file matches what this script writes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from graspin.hands.hand import Hand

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
BALL_MASS = 0.05  # [kg]
GRAVITY = 9.81  # [m/s²]
MIN_NORMAL = 1.0  # [N]
FRICTION_SCALE = 0.8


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


def ball() -> tuple[np.ndarray, float]:
    """The ball the four tips touch: centre (3,) [m] and radius [m]."""
    hand = Hand.from_example(HAND)
    centre, radius_tips = circumsphere(tip_centres(hand, hand.configuration(JOINTS)))
    return centre, radius_tips - TIP_RADIUS


def external_wrench() -> np.ndarray:
    """The ball's weight at its centre [N; N·m] (6,)."""
    return np.array([0.0, 0.0, -BALL_MASS * GRAVITY, 0.0, 0.0, 0.0])


def _numbers(values) -> str:
    return "[" + ", ".join(f"{float(x):.12g}" for x in values) + "]"


def default_grasp_toml() -> str:
    """The text of graspin/data/default_grasp.toml."""
    centre, radius = ball()
    tips = ", ".join(f'"{t}"' for t in TIPS)
    lines = [
        "# graspin's default grasp: the Allegro right hand holding a ball with four fingertips.",
        "# Written by examples/make_default_grasp.py (edit that, not this file), which says why",
        f"# these numbers. The ball touches the tips' collision spheres (radius {TIP_RADIUS} m);",
        "# graspin finds the contacts from the geometry and selects the forces by QP.",
        f'hand = "{HAND}"',
        f"joint_stiffness = {JOINT_STIFFNESS}  # [N·m/rad], every joint",
        "",
        "[q]  # [rad]",
    ]
    lines += [f'"{name}" = {value}' for name, value in JOINTS.items()]
    lines += [
        "",
        "[object]  # the ball; the object origin O is its centre",
        'shape = "sphere"',
        f"radius = {radius:.12g}  # [m]",
        f"position = {_numbers(centre)}  # [m]",
        f'model = {{ type = "point", mu = {MU} }}',
        f"tips = [{tips}]",
        "",
        "[forces]",
        'method = "qp"  # the gentlest forces within the limits below',
        f"min_normal = {MIN_NORMAL}  # [N]",
        f"friction_scale = {FRICTION_SCALE}  # keep {1 - FRICTION_SCALE:.0%} of the friction "
        "in reserve",
        'torque_limits = "urdf"',
        f"external_wrench = {_numbers(external_wrench())}  # the ball's weight "
        f"({BALL_MASS * 1e3:g} g) [N; N·m]",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    """Write the file and print what it should be close to."""
    from graspin.io.grasp_file import load_grasp_file

    out = Path(argv[0]) if argv else Path(__file__).parents[1] / "graspin/data/default_grasp.toml"
    out.write_text(default_grasp_toml())
    centre, radius = ball()
    spec = load_grasp_file(out)
    result = spec.stiffness()
    sel = spec.internal_forces
    print(f"wrote {out}")
    print(f"ball centre {np.round(centre, 5)} m, radius {radius:.5f} m (about 0.035)")
    print(f"normal forces {np.round(sel.normal_forces, 3)} N (>= {MIN_NORMAL})")
    print(f"used friction {np.round(sel.alpha, 3)} (<= {FRICTION_SCALE})")
    print(f"stable {result.is_stable}, critical load factor {result.critical_load:.3f} (3.86)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
