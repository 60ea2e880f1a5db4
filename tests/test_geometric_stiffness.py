"""The stiffness with grasp forces (issue 3) against central differences of the quasi-static solver.

The oracle is :meth:`QuasiStaticSolver.wrench_jacobian`: it re-solves the nonlinear equilibrium
with first derivatives only, so it checks every geometric (second-derivative) term of K
independently. Agreement is measured as max |K_fd − K| / max |K| and required below 1e-6.

The finite-difference step is 1e-6 times the grasp size: with the default 1e-5 the exactly
determined rigid soft-finger Allegro grasp shows a truncation error of 5.5e-6 that falls as h²
(5.5e-8 at 1e-6), not an error of K.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from graspin.contacts.contact import Contact
from graspin.contacts.models import PlanarContact, PointContact, SoftFinger
from graspin.exceptions import (
    GraspinWarning,
    InvalidInputError,
    SingularGraspError,
    UnbalancedForcesError,
)
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.hands.synthetic import planar_two_finger_urdf, random_hand_urdf
from graspin.mechanics.quasistatic import QuasiStaticSolver

FD_STEP = 1e-6  # times the grasp size [m]
TOL = 1e-6

#: Allegro right hand, fingers curled so the four tips close around an object.
ALLEGRO_JOINTS = {
    "joint_1.0": 0.6, "joint_2.0": 0.6, "joint_3.0": 0.5,
    "joint_5.0": 0.6, "joint_6.0": 0.6, "joint_7.0": 0.5,
    "joint_9.0": 0.6, "joint_10.0": 0.6, "joint_11.0": 0.5,
    "joint_12.0": 1.0, "joint_13.0": 0.4, "joint_14.0": 0.5, "joint_15.0": 0.5,
}  # fmt: skip


def tip_contacts(hand: Hand, q, model, tips=None):
    """Contacts at the fingertip frames (forward kinematics), normals out of their centroid."""
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    tips = [f.tip for f in hand.fingers] if tips is None else tips
    points = np.array([data.oMf[hand.link_frame_id(t)].translation for t in tips])
    centre = points.mean(axis=0)
    return [Contact(t, p, p - centre, model) for t, p in zip(tips, points, strict=True)]


def pressing_forces(grasp: Grasp, magnitude: float, rng, *, internal: bool):
    """Forces pressing with ``magnitude`` [N] plus 10 % random components.

    internal: remove the net wrench (f − G⁺G f), else return it for an external wrench.
    """
    f = np.zeros(grasp.nc)
    for s in grasp.slices:
        f[s.start + 2] = -magnitude  # pressing: n component negative
    f += 0.1 * magnitude * rng.normal(size=grasp.nc)
    if internal:
        f -= np.linalg.pinv(grasp.G) @ grasp.G @ f
    for s in grasp.slices:
        assert -f[s.start + 2] > 0.5 * magnitude  # still pressing: the fixture is what we meant
    return f


def fd_error(grasp, forces, *, directions=None, external_wrench=None):
    """Max |K_fd − K d| / max |K| over the twists ``directions`` (6, k)."""
    K = grasp.stiffness(forces, external_wrench=external_wrench).K
    D = np.eye(6) if directions is None else directions
    solver = QuasiStaticSolver(grasp, forces, external_wrench=external_wrench)
    fd = solver.wrench_jacobian(D, step=FD_STEP * grasp.link_size)
    return float(np.abs(fd - K @ D).max() / np.abs(K).max())


def geometric_share(stiffness) -> float:
    return float(np.linalg.norm(stiffness.K_geometric) / np.linalg.norm(stiffness.K_structural))


# -- (a) Allegro ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def allegro():
    hand = Hand.from_example("allegro_right")
    return hand, hand.configuration(ALLEGRO_JOINTS)


ALLEGRO_MODELS = {
    "point rigid": PointContact(0.5),
    "soft-finger rigid": SoftFinger(0.5, 0.01),
    "point compliant": PointContact(0.5, stiffness=[300.0, 300.0, 500.0]),
    "soft-finger compliant": SoftFinger(0.5, 0.01, stiffness=[300.0, 300.0, 500.0, 0.05]),
    # rigid planar contacts over-determine the 4-joint fingers (6 > 4): compliant only here,
    # rigid planar contacts are tested on 7-joint random fingers below
    "planar compliant": PlanarContact(0.5, stiffness=[300.0, 300.0, 500.0, 0.05, 0.05, 0.02]),
}


@pytest.mark.filterwarnings("ignore:contact forces lie outside the friction cone")  # random forces
@pytest.mark.parametrize("name", ALLEGRO_MODELS)
def test_allegro_stiffness_with_internal_forces_matches_the_solver(allegro, name):
    hand, q = allegro
    grasp = Grasp(hand, q, tip_contacts(hand, q, ALLEGRO_MODELS[name]), joint_stiffness=1.5)
    forces = pressing_forces(grasp, 15.0, np.random.default_rng(1), internal=True)
    stiffness = grasp.stiffness(forces)
    assert stiffness.rigid.shape[1] == 0
    assert geometric_share(stiffness) > 0.1  # the forces matter: K_geometric is > 10 % of K
    np.testing.assert_allclose(stiffness.K, stiffness.K_structural + stiffness.K_geometric)
    assert fd_error(grasp, forces) < TOL


@pytest.mark.filterwarnings("ignore:contact forces lie outside the friction cone")  # random forces
@pytest.mark.parametrize("name", ["point rigid", "soft-finger compliant"])
def test_allegro_stiffness_with_external_wrench_matches_the_solver(allegro, name):
    hand, q = allegro
    grasp = Grasp(hand, q, tip_contacts(hand, q, ALLEGRO_MODELS[name]), joint_stiffness=1.5)
    forces = pressing_forces(grasp, 15.0, np.random.default_rng(2), internal=False)
    external = -grasp.G @ forces
    assert np.linalg.norm(external[:3]) > 1.0  # a real load, not a rounding residue
    stiffness = grasp.stiffness(forces, external_wrench=external)
    assert geometric_share(stiffness) > 0.1
    assert fd_error(grasp, forces, external_wrench=external) < TOL


def test_structural_part_is_the_classical_formula(allegro):
    """K_structural = G (Kc⁻¹ + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ (Cutkosky & Kao) for compliant contacts."""
    hand, q = allegro
    grasp = Grasp(
        hand, q, tip_contacts(hand, q, ALLEGRO_MODELS["point compliant"]), joint_stiffness=1.5
    )
    forces = pressing_forces(grasp, 15.0, np.random.default_rng(1), internal=True)
    stiffness = grasp.stiffness(forces)
    Kq = grasp.joint_stiffness
    inner = grasp.compliance + grasp.J @ np.linalg.solve(Kq, grasp.J.T)
    expected = grasp.G @ np.linalg.solve(inner, grasp.G.T)
    np.testing.assert_allclose(stiffness.K_structural, expected, atol=1e-9 * np.abs(expected).max())
    np.testing.assert_allclose(grasp.stiffness().K, expected, atol=1e-9 * np.abs(expected).max())


# -- (b) Cutkosky & Wright's planar two-finger hand -------------------------------------------
def planar_grasp(width=0.05, tip_offset=0.03, k=(1000.0, 800.0, 0.5), *, inside=False):
    """Rigid point contacts at x = ∓w/2; ``inside``: on a frame's inner faces, pulling outward."""
    hand = Hand.from_xml(planar_two_finger_urdf(width, tip_offset))
    sign = -1.0 if inside else 1.0
    contacts = [
        Contact("left_tip", [-width / 2, 0, 0], [-sign, 0, 0], PointContact(0.5)),
        Contact("right_tip", [width / 2, 0, 0], [sign, 0, 0], PointContact(0.5)),
    ]
    return Grasp(hand, hand.neutral(), contacts, joint_stiffness=list(k) * 2)


def squeeze(f):
    """Both fingers press with f [N] (n components −f); the pair balances."""
    return np.array([0.0, 0.0, -f, 0.0, 0.0, -f])


IN_PLANE = np.eye(6)[:, [0, 1, 5]]  # x, y, θz: z and θy are blocked rigidly


@pytest.mark.parametrize(
    "k, f",
    [((1000.0, 800.0, 0.5), 12.0), ((1000.0, 800.0, 0.5), 20.0), ((100.0, 300.0, 2.0), 40.0)],
)
def test_planar_hand_in_plane_stiffness_matches_the_solver(k, f):
    grasp = planar_grasp(k=k)
    stiffness = grasp.stiffness(squeeze(f))
    assert geometric_share(stiffness) > 0.1
    assert fd_error(grasp, squeeze(f), directions=IN_PLANE) < TOL


def test_planar_hand_blocks_z_and_theta_y_and_frees_theta_x():
    stiffness = planar_grasp().stiffness(squeeze(5.0))
    # projector onto the span of the rigid basis: exactly z and θy
    np.testing.assert_allclose(
        stiffness.rigid @ stiffness.rigid.T, np.diag([0, 0, 1, 0, 1, 0]), atol=1e-12
    )
    np.testing.assert_allclose(stiffness.free @ stiffness.free.T, np.diag([0, 0, 0, 1, 0, 0]),
                               atol=1e-12)  # fmt: skip
    # turning about the line through both contacts moves nothing: the solver sees no change
    grasp = planar_grasp()
    theta_x = np.eye(6)[:, [3]]
    fd = QuasiStaticSolver(grasp, squeeze(5.0)).wrench_jacobian(theta_x)
    np.testing.assert_allclose(fd, 0.0, atol=1e-6)
    np.testing.assert_allclose(stiffness.K @ theta_x, 0.0, atol=1e-9)


# -- (c) random serial hands -------------------------------------------------------------------
RANDOM_CASES = [
    # (joints per finger, contact model): rigid contacts only with enough joints per finger
    (4, PointContact(0.5)),
    (2, PointContact(0.5, stiffness=[200.0, 200.0, 400.0])),
    (5, SoftFinger(0.5, 0.01)),
    (3, PlanarContact(0.5, stiffness=[300.0, 300.0, 500.0, 0.05, 0.05, 0.02])),
    (7, PlanarContact(0.5)),
]


def random_grasp(seed, joints_per_finger, model, n_fingers=3):
    rng = np.random.default_rng(seed)
    hand = Hand.from_xml(random_hand_urdf(rng, n_fingers, joints_per_finger))
    q = rng.uniform(-0.5, 0.5, hand.nq)
    grasp = Grasp(
        hand, q, tip_contacts(hand, q, model), joint_stiffness=rng.uniform(1.0, 3.0, hand.nv)
    )
    return grasp, rng


@pytest.mark.filterwarnings("ignore:contact forces lie outside the friction cone")  # random forces
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("joints, model", RANDOM_CASES)
def test_random_hands_match_the_solver(seed, joints, model):
    grasp, rng = random_grasp(seed, joints, model)
    forces = pressing_forces(grasp, 10.0, rng, internal=False)
    external = -grasp.G @ forces
    stiffness = grasp.stiffness(forces, external_wrench=external)
    assert stiffness.rigid.shape[1] == 0
    assert geometric_share(stiffness) > 0.01
    assert fd_error(grasp, forces, external_wrench=external) < TOL


def test_random_hand_urdf_has_the_requested_chains():
    rng = np.random.default_rng(7)
    hand = Hand.from_xml(random_hand_urdf(rng, 4, 5))
    assert sorted(f.tip for f in hand.fingers) == [f"finger{i}_tip" for i in range(4)]
    assert all(len(f.joints) == 5 for f in hand.fingers)
    kinds = {hand.model.joints[j].shortname() for j in range(1, hand.model.njoints)}
    assert any("Prismatic" in k for k in kinds) and any("Revolute" in k for k in kinds)
    with pytest.raises(InvalidInputError, match="joints_per_finger must be an integer >= 1"):
        random_hand_urdf(rng, 2, 0)
    with pytest.raises(InvalidInputError, match="numpy.random.Generator"):
        random_hand_urdf(7, 2, 2)


# -- stability and critical load -----------------------------------------------------------------
def smallest_mode_eigenvalue(grasp, forces) -> float:
    return float(grasp.stiffness(forces).eigenvalues[0])


def test_squeezed_rectangle_turns_unstable_about_z_and_reports_it():
    """Stiff pivots (k_c ≫ f r_f): only θz loses stiffness, at f = k_b·w/2 (Section 2.4.2)."""
    grasp = planar_grasp(k=(1000.0, 800.0, 1e4))
    stable = grasp.stiffness(squeeze(5.0))  # k_b w/2 = 20 N
    assert stable.is_stable and stable.unstable_modes.shape == (6, 0)
    assert np.all(stable.eigenvalues > 0)
    unstable = grasp.stiffness(squeeze(30.0))
    assert not unstable.is_stable
    assert unstable.unstable_modes.shape == (6, 1)
    np.testing.assert_allclose(np.abs(unstable.unstable_modes[:, 0]), np.eye(6)[5], atol=1e-9)
    # the eigenvalues are those of K's symmetric part on the modes, ascending
    K_modes = unstable.modes.T @ unstable.K @ unstable.modes
    np.testing.assert_allclose(
        np.linalg.eigvalsh(0.5 * (K_modes + K_modes.T)), unstable.eigenvalues, rtol=1e-10
    )
    assert unstable.eigenvalues[0] == pytest.approx(unstable.K[5, 5], rel=1e-10)
    assert unstable.K[5, 5] < 0


@pytest.mark.parametrize(
    "make, f",
    [
        (lambda: planar_grasp(k=(1000.0, 800.0, 0.5)), 5.0),
        (lambda: planar_grasp(k=(1000.0, 800.0, 1e4)), 5.0),
        (lambda: planar_grasp(k=(1000.0, 800.0, 0.1)), 30.0),  # already unstable: α < 1
    ],
)
def test_critical_load_is_where_the_smallest_eigenvalue_crosses_zero(make, f):
    grasp = make()
    alpha = grasp.stiffness(squeeze(f)).critical_load
    assert 0 < alpha < np.inf
    scale = np.abs(grasp.stiffness().eigenvalues).max()
    assert abs(smallest_mode_eigenvalue(grasp, squeeze(alpha * f))) < 1e-9 * scale
    assert smallest_mode_eigenvalue(grasp, squeeze(alpha * f * (1 - 1e-3))) > 0
    assert smallest_mode_eigenvalue(grasp, squeeze(alpha * f * (1 + 1e-3))) < 0


def test_critical_load_on_allegro_is_a_sign_change():
    hand = Hand.from_example("allegro_right")
    q = hand.configuration(ALLEGRO_JOINTS)
    grasp = Grasp(hand, q, tip_contacts(hand, q, ALLEGRO_MODELS["point compliant"]),
                  joint_stiffness=1.5)  # fmt: skip
    forces = pressing_forces(grasp, 15.0, np.random.default_rng(1), internal=True)
    alpha = grasp.stiffness(forces).critical_load
    assert 0 < alpha < np.inf
    assert smallest_mode_eigenvalue(grasp, forces * alpha * (1 - 1e-3)) > 0
    assert smallest_mode_eigenvalue(grasp, forces * alpha * (1 + 1e-3)) < 0


@pytest.mark.filterwarnings("ignore:contact normals point toward")  # inner faces: concave
def test_fingers_pulling_on_a_frames_inner_faces_never_destabilise():
    """Tips hooked on the inner faces of a frame (normals facing the centre) pull outward.

    The preload puts the fingers in tension, like hanging pendulums.

    Closed form (same derivation as tests/test_paper_section2.py with f → −f):
    K_yy = 2 k_b (k_c + f r_f)/(k_b r_f² + k_c + f r_f) and
    K_θθ = (w²/2) K_yy/2 + w f, both growing with f: every geometric term stabilises, so
    squeezing harder never makes the grasp unstable and the critical load is infinite.
    """
    w, rf, (ka, kb, kc) = 0.05, 0.03, (1000.0, 800.0, 0.5)
    grasp = planar_grasp(w, rf, (ka, kb, kc), inside=True)
    for f in (1.0, 100.0, 1e4):
        stiffness = grasp.stiffness(squeeze(f))
        assert stiffness.critical_load == np.inf
        assert stiffness.is_stable
        k_yy = 2 * kb * (kc + f * rf) / (kb * rf**2 + kc + f * rf)
        np.testing.assert_allclose(
            stiffness.K[np.ix_([0, 1, 5], [0, 1, 5])],
            np.diag([2 * ka, k_yy, w**2 / 4 * k_yy + w * f]),
            rtol=1e-10,
            atol=1e-10 * k_yy,
        )
    assert fd_error(grasp, squeeze(100.0), directions=IN_PLANE) < TOL


def test_a_finger_buckling_about_its_pinned_tip_is_unstable():
    """A finger pinned at its tip with k_b r_f² + k_c < f r_f buckles: the grasp is unstable.

    With the object held still the finger's energy along q_c is
    U''(q_c) = k_b r_f² + k_c − f r_f (q_a = r_f(1 − cos q_c), q_b = −r_f sin q_c,
    U = ½k_a(q_a − f/k_a)² + ½k_b q_b² + ½k_c q_c²): negative at f = 30 N here.
    """
    kb, kc, rf, f = 800.0, 0.01, 0.03, 30.0
    assert kb * rf**2 + kc - f * rf < 0
    stiffness = planar_grasp(k=(1000.0, kb, kc)).stiffness(squeeze(f))
    assert stiffness.critical_load < 1  # graspin itself says the load is past critical
    assert not stiffness.is_stable


# -- bad input ---------------------------------------------------------------------------------
def test_unbalanced_forces_raise_with_the_residual():
    grasp = planar_grasp()
    forces = np.array([0.0, 0.0, -5.0, 0.0, 0.0, -3.0])
    with pytest.raises(UnbalancedForcesError, match=r"net wrench G f \+ W_ext = \[ *2\.") as info:
        grasp.stiffness(forces)
    np.testing.assert_allclose(info.value.residual, grasp.G @ forces)
    with pytest.raises(UnbalancedForcesError):
        QuasiStaticSolver(grasp, forces)


def test_a_pulling_contact_warns():
    grasp = planar_grasp()
    with pytest.warns(GraspinWarning, match=r"pulls the object \(f_n = -5 N < 0\)") as record:
        grasp.stiffness(np.array([0.0, 0.0, 5.0, 0.0, 0.0, 5.0]))
    messages = [str(w.message) for w in record]
    assert any("contact 0 on 'left_tip'" in m for m in messages)
    assert any("contact 1 on 'right_tip'" in m for m in messages)


def test_wrong_force_length_is_an_error():
    with pytest.raises(InvalidInputError, match="contact forces must have 6 components"):
        planar_grasp().stiffness(np.zeros(5))


def test_a_buckling_finger_makes_the_linearisation_singular():
    """k_b r_f² + k_c = f r_f exactly (binary fractions): the finger's energy along q_c is flat."""
    w, rf, kb, kc, f = 0.5, 0.25, 16.0, 1.0, 8.0
    assert kb * rf**2 + kc == f * rf
    grasp = planar_grasp(w, rf, (100.0, kb, kc))
    # both fingers buckle together, and the message says which
    with pytest.raises(SingularGraspError, match="finger 'left_tip', finger 'right_tip'"):
        grasp.stiffness(squeeze(f))
