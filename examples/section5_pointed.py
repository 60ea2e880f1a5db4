"""Cutkosky & Wright's Section 5.1 (two pointed fingers squeezing a rectangle) beside graspin.

Their Tables 5-1 to 5-3 and Appendix C, through graspin's planar URDF
(``graspin.hands.synthetic.planar_two_finger_urdf``: per finger prismatic a toward the object,
prismatic b along its face, revolute c about z, the tip r_f in front of c). For each parameter
set the script prints the paper's first-order value, graspin's exact value (``Grasp.stiffness``)
and the
central-difference value of the nonlinear quasi-static solver, as K = −[Kb] (δg_b = [Kb] d_b).

What they should be close to: graspin and the finite differences agree to about 1e-8 relative;
the paper equals them at zero preload; otherwise its K_1 = β − αf = k_b (k_c − f r_f)/
(k_b r_f² + k_c) lacks the −f r_f of the exact denominator, k_b (k_c − f r_f)/(k_b r_f² + k_c −
f r_f): the preload acting through the finger's pivot as it turns, which the paper does not model
(see docs/section5.md). Both vanish at k_c = f r_f, so the lateral stability boundary is
the same.

Run: python examples/section5_pointed.py
"""

from __future__ import annotations

import numpy as np

from graspin.contacts.contact import Contact
from graspin.contacts.models import PointContact
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.hands.synthetic import planar_two_finger_urdf
from graspin.mechanics.quasistatic import QuasiStaticSolver

IN_PLANE = [0, 1, 5]  # x, y, θz
LABELS = ("K_xx [N/m]", "K_yy [N/m]", "K_θθ [N·m/rad]")

#: (name, w [m], r_f [m], k_a [N/m], k_b [N/m], k_c [N·m/rad], f [N])
CASES = [
    ("no preload", 0.05, 0.03, 1000.0, 800.0, 0.5, 0.0),
    ("light squeeze", 0.05, 0.03, 1000.0, 800.0, 0.5, 5.0),
    ("past k_c = f r_f", 0.05, 0.03, 1000.0, 800.0, 0.5, 20.0),
    ("stiff pivots", 0.05, 0.03, 1000.0, 800.0, 50.0, 8.0),
    ("free-ish pivots", 0.05, 0.03, 1000.0, 800.0, 0.01, 0.2),
]


def two_fingers(w, rf, ka, kb, kc, *, fingers=("left", "right")):
    """The planar grasp: rigid pointed tips on the faces x = ∓w/2, springs (k_a, k_b, k_c)."""
    hand = Hand.from_xml(planar_two_finger_urdf(w, rf))
    sides = {"left": -1.0, "right": 1.0}
    contacts = [
        Contact(f"{side}_tip", [sides[side] * w / 2, 0, 0], [sides[side], 0, 0], PointContact(0.5))
        for side in fingers
    ]
    return Grasp(
        hand, hand.neutral(), contacts, joint_stiffness=[ka, kb, kc] * 2, object_origin=[0, 0, 0]
    )


def alpha_beta(rf, kb, kc):
    """The paper's α = k_b r_f/(k_b r_f² + k_c) [1/m] and β = k_b k_c/(k_b r_f² + k_c) [N/m]."""
    return kb * rf / (kb * rf**2 + kc), kb * kc / (kb * rf**2 + kc)


def paper_table_5_3(w, rf, ka, kb, kc, f):
    """Diagonal of K = −[Kb] from Table 5-3 (x, y, θz); the off-diagonal terms cancel."""
    a, b = alpha_beta(rf, kb, kc)
    return np.array([2 * ka, 2 * (b - a * f), w**2 / 2 * (b - a * f) - w * f])


def paper_table_5_2(w, rf, ka, kb, kc, f):
    """K = −[Kb] of the left finger alone from Table 5-2, body axes, (x, y, θz) × (x, y, θz)."""
    a, b = alpha_beta(rf, kb, kc)
    g = a * f - b
    return -np.array(
        [[-ka, 0, 0], [0, g, -(f + w / 2 * g)], [0, -w / 2 * g, w / 2 * (f + w / 2 * g)]]
    )


def exact_k1(rf, kb, kc, f):
    """The exact lateral tip stiffness K_1 = k_b (k_c − f r_f)/(k_b r_f² + k_c − f r_f) [N/m]."""
    return kb * (kc - f * rf) / (kb * rf**2 + kc - f * rf)


def graspin_and_fd(grasp, forces, external_wrench=None):
    """The in-plane K of graspin and the solver's central differences of it, both (3, 3)."""
    K = grasp.stiffness(forces if np.any(forces) else None, external_wrench=external_wrench).K
    solver = QuasiStaticSolver(grasp, forces, external_wrench=external_wrench)
    step = 1e-6 * grasp.link_size  # truncation error ~ step², well below 1e-6 here
    fd = solver.wrench_jacobian(np.eye(6)[:, IN_PLANE], step=step)[IN_PLANE]
    return K[np.ix_(IN_PLANE, IN_PLANE)], fd


def table_5_3_rows(case):
    """(label, Cutkosky & Wright, graspin, finite difference) for the entries of Table 5-3."""
    _, w, rf, ka, kb, kc, f = case
    K, fd = graspin_and_fd(two_fingers(w, rf, ka, kb, kc), np.array([0, 0, -f, 0, 0, -f]))
    paper = paper_table_5_3(w, rf, ka, kb, kc, f)
    return [(LABELS[i], paper[i], K[i, i], fd[i, i]) for i in range(3)]


def table_5_2_rows(case):
    """Left finger alone (its force balanced by an external wrench), in the paper's body axes."""
    _, w, rf, ka, kb, kc, f = case
    grasp = two_fingers(w, rf, ka, kb, kc, fingers=("left",))
    forces = np.array([0.0, 0.0, -f])
    K, fd = graspin_and_fd(grasp, forces, external_wrench=-grasp.G @ forces)
    # δF_body = δF − δθ × F with F = (f, 0, 0): −∂g_y/∂θz gains f in body axes
    for M in (K, fd):
        M[1, 2] += f
    paper = paper_table_5_2(w, rf, ka, kb, kc, f)
    names = {(1, 1): "y, dy", (1, 2): "y, dθz", (2, 1): "θz, dy", (2, 2): "θz, dθz"}
    return [(f"−δg_{n}", paper[ij], K[ij], fd[ij]) for ij, n in names.items()]


def boundaries(case):
    """The paper's and graspin's stability limits for one parameter set, as squeezes [N]."""
    _, w, rf, ka, kb, kc, f = case
    a, b = alpha_beta(rf, kb, kc)
    grasp = two_fingers(w, rf, ka, kb, kc)
    probe = 0.5 * kc / rf  # any positive squeeze: the critical load scales it
    critical = grasp.stiffness(np.array([0, 0, -probe, 0, 0, -probe])).critical_load * probe
    return {
        "lateral (K_yy = 0), C&W and exact: f = k_c/r_f": kc / rf,
        "rotation (K_θθ = 0), C&W: f = (w/2)β/(1 + (w/2)α)": (w / 2) * b / (1 + (w / 2) * a),
        "rotation (K_θθ = 0), graspin critical squeeze": critical,
    }


def table_5_1(w=0.05, rf=0.03, twist=(1e-3, 2e-3, 0.03)):
    """The paper's contact motions (dm_1, dn_1, dl_2, dn_2) and graspin's Gᵗ δx for a twist."""
    dx, dy, dtheta = twist
    grasp = two_fingers(w, rf, 1.0, 1.0, 1.0)
    motion = grasp.G.T @ np.array([dx, dy, 0, 0, 0, dtheta])
    # graspin's frames: left (l, m, n) = (y, −z, −x), right (y, z, x); the paper's left is
    # (z, y, −x) and its right (y, z, x): its dm_1 is graspin's l_1, its dl_2 is graspin's l_2
    paper = [dy - w / 2 * dtheta, -dx, dy + w / 2 * dtheta, dx]
    return list(zip(("dm_1", "dn_1", "dl_2", "dn_2"), paper, motion[[0, 2, 3, 5]], strict=True))


def _print_rows(rows):
    print(f"    {'entry':18s}{'C&W':>14s}{'graspin':>14s}{'finite diff.':>14s}{'C&W/exact':>12s}")
    for label, paper, exact, fd in rows:
        ratio = f"{paper / exact:12.4f}" if abs(exact) > 1e-12 * max(abs(paper), 1) else " " * 12
        print(f"    {label:18s}{paper:14.6g}{exact:14.6g}{fd:14.6g}{ratio}")


def main() -> None:
    """Print Tables 5-1 to 5-3 as Cutkosky & Wright give them, graspin's values and the solver's."""
    print("Table 5-1: contact motions for dx = 1 mm, dy = 2 mm, dθz = 0.03 rad [m]")
    print(f"    {'motion':18s}{'C&W':>14s}{'graspin':>14s}")
    for name, paper, ours in table_5_1():
        print(f"    {name:18s}{paper:14.6g}{ours:14.6g}")
    print("  should be equal (only the contact frames' tangent names differ)")
    print()
    print("Table 5-3: K = −[Kb] of the two-finger grasp")
    for case in CASES:
        name, w, rf, ka, kb, kc, f = case
        a, _ = alpha_beta(rf, kb, kc)
        print(
            f"  {name}: w = {w} m, r_f = {rf} m, k_a = {ka:g}, k_b = {kb:g} N/m, "
            f"k_c = {kc:g} N·m/rad, f = {f:g} N (f r_f = {f * rf:.3g} N·m)"
        )
        _print_rows(table_5_3_rows(case))
        k1s, k1 = alpha_beta(rf, kb, kc)[1] - a * f, exact_k1(rf, kb, kc, f)
        print(
            f"    K_1: C&W β − αf = {k1s:.6g}, exact {k1:.6g} N/m; equal at f = 0; their slopes "
            f"in f at 0: exact = α r_f × C&W, α r_f = {a * rf:.4f}"
        )
    print()
    print("Table 5-2: the left finger alone, body axes (its force balanced by an external wrench)")
    for case in (CASES[1], CASES[2]):
        print(f"  {case[0]}: f = {case[-1]:g} N")
        _print_rows(table_5_2_rows(case))
    print("  K_xx per finger is k_a in all three; C&W differ only through K_1")
    print()
    print("Stability limits (squeeze per finger [N]); w = 0.05 m, r_f = 0.03 m, k_b = 800 N/m")
    for kc in (0.5, 50.0):
        print(f"  k_c = {kc:g} N·m/rad")
        for label, value in boundaries(("", 0.05, 0.03, 1000.0, 800.0, kc, 0.0)).items():
            print(f"    {label:52s}{value:10.4f}")
    print("  C&W's rotational limit is conservative: exact K_1 > β − αf while k_c > f r_f")
    print("  with stiff pivots both tend to the Section 2 limit f = k_b w/2 = 20 N")


if __name__ == "__main__":
    main()
