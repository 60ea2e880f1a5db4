"""Cutkosky & Wright, Section 2.4.2: a rectangle squeezed by two pointed fingers, turned about z.

The paper (Figure 2-6) finds δm_e = (f_n − k_l r) 2r δθ, so K_θθ = 2r (k_l r − f_n): unstable when
f_n > k_l r, more stable for a longer rectangle (larger r), less stable for a harder squeeze.

Exact closed form for graspin's planar URDF (``planar_two_finger_urdf(w, r_f)``: per finger a
prismatic joint a toward the object, a prismatic joint b along the face, a revolute joint c about
z, the tip r_f in front of c), derived by hand. Turn the object by θ about its centre; the left
tip stays on the material point R(θ)(−w/2, 0), so with q_c = c

    q_a = w/2 (1 − cos θ) + r_f (1 − cos c),        q_b = −w/2 sin θ − r_f sin c.

The springs are preloaded to press with f: U = ½k_a(q_a − f/k_a)² + ½k_b q_b² + ½k_c c². To
second order (−f q_a brings the only quadratic preload terms, −f w θ²/4 − f r_f c²/2):

    U ≈ ½k_b (w θ/2 + r_f c)² + ½(k_c − f r_f) c² − f w θ²/4.

Minimising over c (energy minimum, as in the paper) gives per finger ½ θ² [(w/2)² K_1 − f w/2]
with K_1 = k_b (k_c − f r_f)/(k_b r_f² + k_c − f r_f), the finger's lateral stiffness at the tip.
The right finger is the mirror image, so

    K_θθ = 2 [(w/2)² K_1 − f w/2].

With stiff pivots (k_c → ∞) K_1 → k_b = k_l and, with r = w/2, K_θθ → 2r (k_l r − f): the
paper's result exactly.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from graspin.contacts.contact import Contact
from graspin.contacts.models import PointContact
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.hands.synthetic import planar_two_finger_urdf
from graspin.mechanics.quasistatic import QuasiStaticSolver

RF, KA, KB = 0.03, 1000.0, 800.0  # tip offset [m], joint springs a, b [N/m]
THETA_Z = np.eye(6)[:, [5]]


def squeezed_rectangle(width, kc):
    hand = Hand.from_xml(planar_two_finger_urdf(width, RF))
    contacts = [
        Contact("left_tip", [-width / 2, 0, 0], [-1, 0, 0], PointContact(0.5)),
        Contact("right_tip", [width / 2, 0, 0], [1, 0, 0], PointContact(0.5)),
    ]
    return Grasp(hand, hand.neutral(), contacts, joint_stiffness=[KA, KB, kc] * 2)


def squeeze(f):
    return np.array([0.0, 0.0, -f, 0.0, 0.0, -f])


def lateral_tip_stiffness(f, kc):
    """K_1 = k_b (k_c − f r_f)/(k_b r_f² + k_c − f r_f) [N/m]."""
    return KB * (kc - f * RF) / (KB * RF**2 + kc - f * RF)


def k_theta_closed_form(width, f, kc):
    """K_θθ = 2 [(w/2)² K_1 − f w/2] [N·m/rad]."""
    return 2 * ((width / 2) ** 2 * lateral_tip_stiffness(f, kc) - f * width / 2)


def critical_squeeze(width, kc):
    """The squeeze f* [N] at which K_θθ = 0: r K_1(f) = f with r = w/2, f < k_c/r_f."""
    r = width / 2
    return brentq(lambda f: r * lateral_tip_stiffness(f, kc) - f, 0.0, kc / RF, xtol=1e-14)


@pytest.mark.parametrize("width", [0.03, 0.05, 0.08])
@pytest.mark.parametrize("kc", [0.2, 2.0, 50.0])
@pytest.mark.parametrize("f", [0.0, 3.0, 15.0])
def test_rotational_stiffness_matches_the_closed_form(width, kc, f):
    K = squeezed_rectangle(width, kc).stiffness(squeeze(f) if f else None).K
    expected = k_theta_closed_form(width, f, kc)
    assert K[5, 5] == pytest.approx(expected, rel=1e-10, abs=1e-12 * KB * width**2)
    # turning about z couples to nothing in plane: left and right finger terms cancel
    np.testing.assert_allclose(K[[0, 1], 5], 0.0, atol=1e-10 * KB * width)


@pytest.mark.parametrize("width, kc, f", [(0.05, 0.5, 5.0), (0.03, 2.0, 15.0), (0.08, 50.0, 30.0)])
def test_rotational_stiffness_matches_the_solver(width, kc, f):
    grasp = squeezed_rectangle(width, kc)
    K = grasp.stiffness(squeeze(f)).K
    fd = QuasiStaticSolver(grasp, squeeze(f)).wrench_jacobian(THETA_Z, step=1e-6 * width / 2)
    assert abs(fd[5, 0] - K[5, 5]) < 1e-6 * np.abs(K).max()
    assert fd[5, 0] == pytest.approx(k_theta_closed_form(width, f, kc), rel=1e-6)


def test_stiff_pivots_give_the_paper_result():
    """k_c → ∞: K_θθ → 2r(k_l r − f), the difference falling like 1/k_c."""
    width, f = 0.05, 8.0
    r = width / 2
    paper = 2 * r * (KB * r - f)
    errors = []
    for kc in (1e2, 1e3, 1e4):
        K = squeezed_rectangle(width, kc).stiffness(squeeze(f)).K
        errors.append(abs(K[5, 5] - paper) / abs(paper))
    assert errors[2] < 1e-3
    assert errors[0] / errors[1] == pytest.approx(10, rel=0.05)
    assert errors[1] / errors[2] == pytest.approx(10, rel=0.05)


def test_unstable_when_the_squeeze_exceeds_k_l_r_with_stiff_pivots():
    width, kc = 0.05, 1e5
    threshold = KB * width / 2  # k_l r = 20 N
    grasp = squeezed_rectangle(width, kc)
    below = grasp.stiffness(squeeze(0.95 * threshold))
    above = grasp.stiffness(squeeze(1.05 * threshold))
    assert below.is_stable and below.K[5, 5] > 0
    assert not above.is_stable and above.K[5, 5] < 0
    assert above.unstable_modes.shape == (6, 1)
    np.testing.assert_allclose(np.abs(above.unstable_modes[:, 0]), THETA_Z[:, 0], atol=1e-9)
    # graspin's critical squeeze is the exact root, within 1e-6 of k_l r for these pivots
    f = 0.5 * threshold
    exact = critical_squeeze(width, kc)
    assert grasp.stiffness(squeeze(f)).critical_load * f == pytest.approx(exact, rel=1e-9)
    assert exact == pytest.approx(threshold, rel=1e-5)


def test_a_longer_rectangle_is_more_stable():
    kc, f = 5.0, 12.0
    widths = [0.03, 0.04, 0.06, 0.09]
    k_theta, critical = [], []
    for width in widths:
        grasp = squeezed_rectangle(width, kc)
        k_theta.append(grasp.stiffness(squeeze(f)).K[5, 5])
        critical.append(grasp.stiffness(squeeze(f)).critical_load * f)
        assert critical[-1] == pytest.approx(critical_squeeze(width, kc), rel=1e-9)
    assert k_theta[0] < 0 < k_theta[-1]  # the short one is unstable, the long one stable
    assert np.all(np.diff(k_theta) > 0)
    assert np.all(np.diff(critical) > 0)


def test_a_harder_squeeze_is_less_stable():
    width, kc = 0.05, 5.0
    grasp = squeezed_rectangle(width, kc)
    squeezes = [0.0, 2.0, 5.0, 10.0, 25.0]
    k_theta = [grasp.stiffness(squeeze(f) if f else None).K[5, 5] for f in squeezes]
    assert np.all(np.diff(k_theta) < 0)
    assert k_theta[0] > 0 > k_theta[-1]
    np.testing.assert_allclose(
        k_theta, [k_theta_closed_form(width, f, kc) for f in squeezes], rtol=1e-10
    )
