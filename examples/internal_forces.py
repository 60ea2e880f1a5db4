"""Internal forces by QP and resistance to slipping, checked against closed forms.

Run: python examples/internal_forces.py

1. Cutkosky & Wright's Section 2.4 square held by four Cartesian fingers (k_n = 2 k_l): the largest
   moment and force before a finger slips, against m_e,max = k_θ μ f_n / (k_l r) and
   f_e,max = k_q μ f_n / k_l.
2. The same square against gravity: the QP presses each finger with f_n = w / (4 μ cos(π/8)).
3. The bundled Allegro grasp: forces by QP (gravity, URDF torque limits), their stiffness, the
   slip margins of the passive and of the re-optimising hand, and the most stable forces.
"""

import time

import numpy as np

from graspin.contacts.contact import Contact
from graspin.contacts.models import PointContact
from graspin.forces.limits import ForceLimits
from graspin.forces.selection import select_internal_forces
from graspin.forces.slip import active_slip, force_along, moment_about, passive_slip
from graspin.forces.stability import select_stable_internal_forces
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.hands.synthetic import cartesian_fingers_urdf

KN, KL, R, MU, FN = 2000.0, 1000.0, 0.05, 0.4, 3.0


def vector(v, digits: int = 6) -> str:
    return "[" + " ".join(f"{x:.{digits}f}" for x in v) + "]"


def square_grip() -> Grasp:
    points = np.array([[R, 0, 0], [-R, 0, 0], [0, R, 0], [0, -R, 0]])
    hand = Hand.from_xml(cartesian_fingers_urdf(points, points / R, axes="nlm"))
    contacts = [Contact(f"finger{i}_tip", p, p / R, PointContact(MU)) for i, p in enumerate(points)]
    return Grasp(
        hand,
        hand.neutral(),
        contacts,
        joint_stiffness=np.tile([KN, KL, KL], 4),
        object_origin=np.zeros(3),
    )


def section_2_4_square() -> None:
    grasp = square_grip()
    squeeze = np.tile([0.0, 0.0, -FN], 4)  # f_n = 3 N at every finger, no tangential force
    moment = passive_slip(grasp, squeeze, moment_about([0, 0, 1]), geometric=False)
    k_theta = 4 * R**2 * KL
    print("1. Cutkosky & Wright, Section 2.4, square of Cartesian fingers (structural model)")
    print(
        f"   m_e,max = {moment.load:.6f} N·m   (k_θ μ f_n / (k_l r) = "
        f"{k_theta * MU * FN / (KL * R):.6f})"
    )
    force = passive_slip(grasp, squeeze, force_along([1, 0, 0]), geometric=False)
    k_q = 2 * KN + 2 * KL
    print(
        f"   f_e,max = {force.load:.6f} N     (k_q μ f_n / k_l = {k_q * MU * FN / KL:.6f}), "
        f"contacts {' and '.join(map(str, force.tied_contacts))} slip together"
    )  # the fingers on y = ±R, by symmetry
    loaded = passive_slip(grasp, squeeze, moment_about([0, 0, 1]))
    print(
        f"   with the preload's geometric terms: m_e,max = {loaded.load:.6f} N·m (the same: "
        "the squeeze lowers k_θ (Section 2.4.2) but tilts the forces on the turned faces "
        "by as much; m_e = 4 r f_l holds whatever the stiffness)"
    )


def square_against_gravity() -> None:
    grasp = square_grip()
    weight = 2.0
    result = select_internal_forces(
        grasp, [0, 0, -weight, 0, 0, 0], limits=ForceLimits(min_normal=0.1)
    )
    print("2. the square against gravity (2 N), forces by QP")
    print(
        f"   normal forces {vector(result.normal_forces)} N   (w / (4 μ cos(π/8)) = "
        f"{weight / (4 * MU * np.cos(np.pi / 8)):.6f})"
    )
    print(f"   α = {vector(result.alpha)}   (cos(π/8) = {np.cos(np.pi / 8):.6f})")


def allegro() -> None:
    from graspin.__main__ import default_grasp_path
    from graspin.io.grasp_file import load_grasp_file

    grasp = load_grasp_file(default_grasp_path()).grasp
    gravity = np.array([0, 0, -0.05 * 9.81, 0, 0, 0])  # a 50 g ball, O at its centre
    # friction_scale 0.8: every contact keeps at least 20 % of its friction in reserve
    limits = ForceLimits(min_normal=1.0, torque_limits="urdf", friction_scale=0.8)
    start = time.perf_counter()
    cold = select_internal_forces(grasp, gravity, limits=limits)
    cold_wall = time.perf_counter() - start
    start = time.perf_counter()
    warm = select_internal_forces(grasp, gravity, limits=limits, warm_start=cold)
    warm_wall = time.perf_counter() - start
    print("3. bundled Allegro grasp, 50 g ball, min_normal 1 N, URDF torque limits, 0.8 μ")
    print(f"   normal forces {vector(cold.normal_forces, 4)} N, α = {vector(cold.alpha, 4)}")
    print(
        f"   equilibrium residual {cold.equilibrium_residual:.1e} (<= 1e-9); warm start "
        f"changes the forces by {np.abs(warm.forces - cold.forces).max():.1e} N"
    )
    print(
        f"   cold: {cold.iterations} iterations, {cold_wall * 1e3:.2f} ms; warm: "
        f"{warm.iterations} iterations, {warm_wall * 1e3:.2f} ms (call, checks included)"
    )
    stiffness = grasp.stiffness(cold.forces, external_wrench=gravity)
    print(
        f"   stiffness at these forces: stable {stiffness.is_stable}, critical load factor "
        f"{stiffness.critical_load:.4g}"
    )
    for name, d in (
        ("force -z", force_along([0, 0, -1])),
        ("force +x", force_along([1, 0, 0])),
        ("moment z", moment_about([0, 0, 1])),
    ):
        passive = passive_slip(grasp, cold.forces, d, external_wrench=gravity)
        active = active_slip(grasp, d, external_wrench=gravity, limits=limits)
        print(
            f"   {name}: passive hand holds {passive.load:.4g} more (contact {passive.contact} "
            f"{passive.event}s first), re-optimising hand {active.load:.4g}"
        )
    stable = select_stable_internal_forces(grasp, gravity, limits=limits, max_normal=10.0)
    print(
        f"   stability margin: {stable.start_margin:.4g} N/m at the gentlest forces, "
        f"{stable.margin:.4g} N/m at the most stable ones (f_n <= 10 N)"
    )


if __name__ == "__main__":
    section_2_4_square()
    square_against_gravity()
    allegro()
