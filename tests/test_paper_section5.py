"""Cutkosky & Wright, Section 5.1 (pointed fingers; Tables 5-1 to 5-3, Appendix C), planar URDF.

Symbols: the paper's finger joints a (toward the object), b (along its face), θc (about z) are
the URDF's ``left_a`` (+x), ``left_b`` (+y), ``left_c`` (+z); the right finger is the mirror
image (``right_a`` along −x, ``right_b`` along −y, ``right_c`` about +z), the paper's "follows
from symmetry". k_a, k_b, k_c are the joint springs, r_f the tip offset in front of c, w the
rectangle's width, f the squeeze per finger (our contact components n = −f). The paper's left
contact frame is (l, m, n) = (z, y, −x); graspin's is (y, −z, −x): names differ, K does not.
The paper writes δg_b = [Kb] d_b with g_b the force on the body, so Kb = −K.

Cutkosky & Wright, Table 5-3:  K_xx = 2k_a,  K_yy = 2(β − αf),  K_θθ = (w²/2)(β − αf) − w f, with
α = k_b r_f/(k_b r_f² + k_c), β = k_b k_c/(k_b r_f² + k_c).

Exact for this URDF (derivation in tests/test_paper_section2.py, same energy with dy added,
q_b = dy − w/2 θ − r_f sin c):  K_xx = 2k_a,  K_yy = 2K_1,  K_θθ = (w²/2) K_1 − w f, with

    K_1 = k_b (k_c − f r_f)/(k_b r_f² + k_c − f r_f),
    theirs: β − αf = k_b (k_c − f r_f)/(k_b r_f² + k_c).

Their denominator misses −f r_f: the preload f working through the pivot c as the finger
turns (−f q_a with q_a = r_f(1 − cos c)), the finger-side geometric term ∂(Jᵗλ)/∂q that the
paper leaves out ("relative motion between the (a,b,c) coordinate system and the joint space").
Consequences tested below: agreement at f = 0; the same sign change of K_yy at k_c = f r_f;
first-order terms in f that agree for K_xx and for the object-side −w f of K_θθ but differ for
the finger part by the factor α r_f = k_b r_f²/(k_b r_f² + k_c) (exact in the free-pivot limit
k_c → 0, irrelevant for stiff pivots).
"""

from __future__ import annotations

import numpy as np
import pytest

from graspin.contacts.contact import Contact
from graspin.contacts.models import PointContact
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.hands.synthetic import planar_two_finger_urdf
from graspin.mechanics.quasistatic import QuasiStaticSolver

IN_PLANE = [0, 1, 5]  # x, y, θz
PARAMETERS = [
    # w [m], r_f [m], k_a [N/m], k_b [N/m], k_c [N·m/rad]
    (0.05, 0.03, 1000.0, 800.0, 0.5),
    (0.08, 0.02, 400.0, 1500.0, 2.0),
    (0.03, 0.05, 2000.0, 300.0, 0.05),
]


def two_fingers(w, rf, ka, kb, kc):
    hand = Hand.from_xml(planar_two_finger_urdf(w, rf))
    contacts = [
        Contact("left_tip", [-w / 2, 0, 0], [-1, 0, 0], PointContact(0.5)),
        Contact("right_tip", [w / 2, 0, 0], [1, 0, 0], PointContact(0.5)),
    ]
    return Grasp(hand, hand.neutral(), contacts, joint_stiffness=[ka, kb, kc] * 2)


def squeeze(f):
    return np.array([0.0, 0.0, -f, 0.0, 0.0, -f])


def in_plane_K(grasp, f):
    K = grasp.stiffness(squeeze(f) if f else None).K
    return K[np.ix_(IN_PLANE, IN_PLANE)]


def alpha_beta(rf, kb, kc):
    return kb * rf / (kb * rf**2 + kc), kb * kc / (kb * rf**2 + kc)


def paper_table_5_3(w, rf, ka, kb, kc, f):
    """K = −[Kb] from Table 5-3, in-plane (x, y, θz)."""
    a, b = alpha_beta(rf, kb, kc)
    return np.diag([2 * ka, 2 * (b - a * f), w**2 / 2 * (b - a * f) - w * f])


def paper_table_5_2(w, rf, ka, kb, kc, f):
    """K = −[Kb] of the left finger alone from Table 5-2 (body axes), in-plane (x, y, θz)."""
    a, b = alpha_beta(rf, kb, kc)
    g = a * f - b
    # rows: −δg_x, −δg_y, −δg_θz; columns: dx, dy, dθz
    return -np.array(
        [[-ka, 0, 0], [0, g, -(f + w / 2 * g)], [0, -w / 2 * g, w / 2 * (f + w / 2 * g)]]
    )


def exact(w, rf, ka, kb, kc, f):
    k1 = kb * (kc - f * rf) / (kb * rf**2 + kc - f * rf)
    return np.diag([2 * ka, 2 * k1, w**2 / 2 * k1 - w * f])


def exact_first_order(w, rf, ka, kb, kc):
    """dK/df at f = 0: dK_1/df = −k_b² r_f³/(k_b r_f² + k_c)² = −r_f α²."""
    a, _ = alpha_beta(rf, kb, kc)
    return np.diag([0.0, -2 * rf * a**2, -(w**2) / 2 * rf * a**2 - w])


def paper_first_order(w, rf, ka, kb, kc):
    a, _ = alpha_beta(rf, kb, kc)
    return np.diag([0.0, -2 * a, -(w**2) / 2 * a - w])


def test_urdf_joints_are_the_papers_a_b_c():
    """The left finger at q = 0 has the paper's Figure C-1 matrices.

    [P] (dm = dq_b + r_f dq_c, dn = −dq_a, dθl = dq_c), the tip compliance [Cfp] restricted to
    (m, n, θl) and its inverse [Kfc].
    """
    w, rf, ka, kb, kc = PARAMETERS[0]
    grasp = two_fingers(w, rf, ka, kb, kc)
    assert grasp.hand.joint_names[:3] == ("left_a", "left_b", "left_c")
    Jf = grasp.frame_jacobians[0][:, :3]  # world-aligned twist of the left tip, left joints
    paper_rows = np.array([Jf[1], -Jf[0], Jf[5]])  # (m, n, θl) = (y, −x, θz)
    np.testing.assert_allclose(paper_rows, [[0, 1, rf], [-1, 0, 0], [0, 0, 1]], atol=1e-15)
    Cfp = paper_rows @ np.linalg.solve(grasp.joint_stiffness[:3, :3], paper_rows.T)
    paper_Cfp = [
        [(kb * rf**2 + kc) / (kb * kc), 0, rf / kc],
        [0, 1 / ka, 0],
        [rf / kc, 0, 1 / kc],
    ]
    np.testing.assert_allclose(Cfp, paper_Cfp, rtol=1e-12)
    paper_Kfc = [[kb, 0, -kb * rf], [0, ka, 0], [-kb * rf, 0, kb * rf**2 + kc]]
    np.testing.assert_allclose(np.linalg.inv(Cfp), paper_Kfc, rtol=1e-9)


def test_table_5_1_contact_motions():
    """d_c1: dm = dy − w/2 dθz, dn = −dx (graspin's l is the paper's m); d_c2 mirrored."""
    w, rf, ka, kb, kc = PARAMETERS[0]
    grasp = two_fingers(w, rf, ka, kb, kc)
    dx, dy, dtheta = 1e-3, 2e-3, 0.03
    motion = grasp.G.T @ np.array([dx, dy, 0, 0, 0, dtheta])  # contact-frame components
    np.testing.assert_allclose(motion[[0, 2]], [dy - w / 2 * dtheta, -dx], atol=1e-15)
    np.testing.assert_allclose(motion[[3, 5]], [dy + w / 2 * dtheta, dx], atol=1e-15)


@pytest.mark.parametrize("params", PARAMETERS)
def test_zero_preload_entries_are_exact(params):
    grasp = two_fingers(*params)
    expected = paper_table_5_3(*params, 0.0)
    np.testing.assert_allclose(in_plane_K(grasp, 0.0), expected, rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("params", PARAMETERS)
@pytest.mark.parametrize("load", [0.3, 0.9, 2.0])  # f = load · k_c/r_f
def test_preloaded_entries_are_the_exact_closed_form(params, load):
    w, rf, ka, kb, kc = params
    f = load * kc / rf
    grasp = two_fingers(*params)
    K = in_plane_K(grasp, f)
    scale = np.abs(K).max()
    np.testing.assert_allclose(K, exact(*params, f), rtol=1e-10, atol=1e-12 * scale)
    solver = QuasiStaticSolver(grasp, squeeze(f))
    fd = solver.wrench_jacobian(np.eye(6)[:, IN_PLANE], step=1e-6 * w / 2)[IN_PLANE]
    assert np.abs(fd - K).max() < 1e-6 * scale


@pytest.mark.parametrize("params", PARAMETERS)
def test_first_order_in_the_preload(params):
    """The first-order terms in f: graspin's are exact, the paper's off by 1/(α r_f).

    dK/df at 0 from graspin (one-sided differences of K(f), second order in h) is the exact
    closed form; the paper's first-order terms match it for K_xx and the −w of K_θθ and exceed
    it in the finger terms by exactly 1/(α r_f).
    """
    w, rf, ka, kb, kc = params
    grasp = two_fingers(*params)
    h = 1e-4 * kc / rf
    K0, K1, K2 = (in_plane_K(grasp, f) for f in (0.0, h, 2 * h))
    derivative = (-3 * K0 + 4 * K1 - K2) / (2 * h)
    first = exact_first_order(*params)
    np.testing.assert_allclose(derivative, first, rtol=1e-6, atol=1e-9 * np.abs(first).max())
    paper = paper_first_order(*params)
    a, _ = alpha_beta(rf, kb, kc)
    rounding = 1e-12 * np.abs(K0).max() / h  # K's rounding, amplified by the differences
    assert derivative[0, 0] == pytest.approx(paper[0, 0], abs=rounding)
    assert (paper[1, 1] / first[1, 1]) == pytest.approx(1 / (a * rf), rel=1e-12)
    assert (paper[2, 2] + w) / (first[2, 2] + w) == pytest.approx(1 / (a * rf), rel=1e-12)


def test_paper_first_order_is_right_for_free_pivots():
    """k_c → 0: α r_f → 1 and the paper's first-order terms become the exact ones."""
    w, rf, ka, kb = 0.05, 0.03, 1000.0, 800.0
    for kc, tol in ((1e-3 * kb * rf**2, 2e-3), (1e-5 * kb * rf**2, 2e-5)):
        params = (w, rf, ka, kb, kc)
        grasp = two_fingers(*params)
        h = 1e-4 * kc / rf
        K0, K1, K2 = (in_plane_K(grasp, f) for f in (0.0, h, 2 * h))
        derivative = (-3 * K0 + 4 * K1 - K2) / (2 * h)
        paper = paper_first_order(*params)
        np.testing.assert_allclose(np.diag(derivative)[1:], np.diag(paper)[1:], rtol=tol)
        assert abs(derivative[0, 0]) < 1e-12 * np.abs(K0).max() / h  # K_xx: no f at all


@pytest.mark.parametrize("params", PARAMETERS)
def test_lateral_stability_boundary_is_k_c_equal_f_r_f(params):
    """K_yy ∝ (k_c − f r_f) exactly, as in the paper: zero there, of the other sign past it."""
    w, rf, ka, kb, kc = params
    grasp = two_fingers(*params)
    boundary = kc / rf
    k_below = in_plane_K(grasp, boundary * (1 - 1e-6))[1, 1]
    k_at = in_plane_K(grasp, boundary)[1, 1]
    k_above = in_plane_K(grasp, boundary * (1 + 1e-6))[1, 1]
    assert k_below > 0 > k_above
    assert abs(k_at) < 1e-9 * kb
    assert paper_table_5_3(*params, boundary)[1, 1] == pytest.approx(0.0, abs=1e-9 * kb)
    # y mode eigenvalue of graspin past the boundary is negative: the rectangle slides away
    stiffness = grasp.stiffness(squeeze(boundary * 1.01))
    assert not stiffness.is_stable
    y_mode = np.eye(6)[1]
    assert any(abs(abs(u @ y_mode) - 1) < 1e-9 for u in stiffness.unstable_modes.T)


@pytest.mark.parametrize("params", PARAMETERS)
def test_rotational_boundary_is_later_than_the_paper_predicts(params):
    """Cutkosky & Wright: unstable in θz once (w/2)β < f + (w/2)αf; exact: once (w/2)K_1(f) < f.

    For k_c > f r_f the exact K_1 exceeds β − αf (smaller denominator), so the paper is
    conservative: graspin's critical squeeze is larger than the paper's.
    """
    w, rf, ka, kb, kc = params
    a, b = alpha_beta(rf, kb, kc)
    f_paper = (w / 2) * b / (1 + (w / 2) * a)
    grasp = two_fingers(*params)
    f_exact = grasp.stiffness(squeeze(f_paper)).critical_load * f_paper
    assert f_exact > f_paper
    assert in_plane_K(grasp, f_paper)[2, 2] > 0  # still stable where the paper says unstable
    assert abs(in_plane_K(grasp, f_exact)[2, 2]) < 1e-9 * kb * w**2
    r = w / 2
    k1 = kb * (kc - f_exact * rf) / (kb * rf**2 + kc - f_exact * rf)
    assert r * k1 == pytest.approx(f_exact, rel=1e-9)


def test_stiff_pivot_limit_of_section_5_1_2():
    """Stiff pivots: K_θθ → (w²/2) k_b − w f, the result of Section 2.

    α → 0, β → k_b: the change of torque is w (f − (w/2) k_b) dθz (the paper prints
    "(wf − w/2 k_b)", a garble).
    """
    w, rf, ka, kb, f = 0.05, 0.03, 1000.0, 800.0, 6.0
    limit = w**2 / 2 * kb - w * f
    previous = np.inf
    for kc in (1e2, 1e4, 1e6):
        error = in_plane_K(two_fingers(w, rf, ka, kb, kc), f)[2, 2] - limit
        # exact: (w²/2)(K_1 − k_b) = −(w²/2) k_b² r_f²/(k_b r_f² + k_c − f r_f), O(1/k_c)
        gap = -(w**2) / 2 * kb**2 * rf**2 / (kb * rf**2 + kc - f * rf)
        assert error == pytest.approx(gap, rel=1e-6)
        assert abs(error) < previous
        previous = abs(error)
    assert previous / abs(limit) < 2e-6


def test_table_5_2_single_finger_in_body_axes():
    """The left finger alone, its force balanced by an external wrench.

    graspin (world axes, about the moved O): K_yy = K_1, K_yθ = K_θy = −(w/2) K_1,
    K_θθ = (w/2)² K_1 − f w/2, K_xx = k_a. The paper's Table 5-2 gives δg_y in the body's axes,
    δF_body = δF − δθ × F, which adds f to −∂g_y/∂θz: the paper's −(f + w/2(αf − β)) is
    −(K_yθ + f) with K_1 → β − αf.
    """
    w, rf, ka, kb, kc = PARAMETERS[0]
    f = 5.0
    hand = Hand.from_xml(planar_two_finger_urdf(w, rf))
    left = Contact("left_tip", [-w / 2, 0, 0], [-1, 0, 0], PointContact(0.5))
    grasp = Grasp(hand, hand.neutral(), [left], joint_stiffness=[ka, kb, kc] * 2,
                  object_origin=[0, 0, 0])  # fmt: skip
    forces = np.array([0.0, 0.0, -f])
    external = -grasp.G @ forces
    K = grasp.stiffness(forces, external_wrench=external).K[np.ix_(IN_PLANE, IN_PLANE)]
    k1 = kb * (kc - f * rf) / (kb * rf**2 + kc - f * rf)
    expected = [
        [ka, 0, 0],
        [0, k1, -w / 2 * k1],
        [0, -w / 2 * k1, (w / 2) ** 2 * k1 - f * w / 2],
    ]
    np.testing.assert_allclose(K, expected, rtol=1e-10, atol=1e-10 * ka)
    solver = QuasiStaticSolver(grasp, forces, external_wrench=external)
    fd = solver.wrench_jacobian(np.eye(6)[:, IN_PLANE], step=1e-6 * w / 2)[IN_PLANE]
    assert np.abs(fd - K).max() < 1e-6 * np.abs(K).max()
    # body axes: the paper's form with K_1 in place of β − αf
    K_body = K.copy()
    K_body[1, 2] += f
    paper = paper_table_5_2(w, rf, ka, kb, kc, f)
    paper_with_exact_k1 = paper.copy()
    a, b = alpha_beta(rf, kb, kc)
    paper_with_exact_k1[1:, 1:] += (k1 - (b - a * f)) * np.array([[1, -w / 2], [-w / 2, w**2 / 4]])
    np.testing.assert_allclose(K_body, paper_with_exact_k1, rtol=1e-10, atol=1e-10 * ka)
