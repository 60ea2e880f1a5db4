"""The compliant point contact as a stretched zero-length spring (issue 18, second half).

``PointContact(mu, stiffness, spring="zero_length")`` is a spring between a material point of
the finger and one of the object, its force along the stretch (Cutkosky & Wright's compliant
fingertip, Section 4, read as a physics engine's soft pin). The oracle is the quasi-static
solver, which models the same physical spring from Pinocchio placements and first derivatives
only: its central differences check K, the spring's shifted finger Jacobian and Hessian included.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from random_hands import random_case
from test_geometric_stiffness import ALLEGRO_JOINTS, FD_STEP, tip_contacts
from test_soft_finger_torsion import check_against_solver

from graspin import Grasp, InvalidInputError, PointContact, StiffnessEvaluator, passive_response
from graspin.design.stiffness_map import StiffnessMap
from graspin.io.grasp_file import load_grasp_file
from graspin.mechanics.quasistatic import QuasiStaticSolver
from graspin.spatial import so3_exp

SOFT = [300.0, 300.0, 500.0]  # [N/m] a soft anisotropic tip: d₀ of millimetres at a few N
MODELS = {
    "finger": PointContact(0.8, stiffness=SOFT),
    "zero_length": PointContact(0.8, stiffness=SOFT, spring="zero_length"),
}


def squeeze(grasp: Grasp, magnitude: float) -> np.ndarray:
    f = np.zeros(grasp.nc)
    for s in grasp.slices:
        f[s.start + 2] = -magnitude
    f -= np.linalg.pinv(grasp.G) @ grasp.G @ f
    return f


@pytest.fixture(scope="module")
def allegro_grasps(allegro):
    q = allegro.configuration(ALLEGRO_JOINTS)
    return {
        name: Grasp(allegro, q, tip_contacts(allegro, q, model), joint_stiffness=1.5)
        for name, model in MODELS.items()
    }


@pytest.mark.parametrize("name", sorted(MODELS))
def test_allegro_squeeze_matches_the_solver_for_both_springs(allegro_grasps, name):
    grasp = allegro_grasps[name]
    check_against_solver(grasp, squeeze(grasp, 3.0))


def difference(allegro, stiffness, magnitude):
    """Max relative |K_zero_length − K_finger| on Allegro, squeezed with ``magnitude`` [N]."""
    q = allegro.configuration(ALLEGRO_JOINTS)
    K = []
    for spring in ("finger", "zero_length"):
        model = PointContact(0.8, stiffness=stiffness, spring=spring)
        grasp = Grasp(allegro, q, tip_contacts(allegro, q, model), joint_stiffness=1.5)
        K.append(grasp.stiffness(squeeze(grasp, magnitude)).K)
    return np.abs(K[1] - K[0]).max() / np.abs(K[0]).max()


def test_an_isotropic_spring_is_the_pad(allegro):
    # R_F λ₀ + k (p_F − p_O) = k (p_F + R_F d₀ − p_O) with k d₀ = λ₀: the same force law, so the
    # same K whatever the preload (only an anisotropic spring tells the two apart)
    assert difference(allegro, 400.0, 3.0) < 1e-12


def test_an_anisotropic_spring_differs_from_the_pad_at_first_order(allegro):
    # d₀ along n but K_w (δφ × d₀) = (k_t/k_n) δφ × f₀ for tangential δφ × f₀: the difference
    # is linear in the squeeze
    ratio = difference(allegro, SOFT, 0.5) / difference(allegro, SOFT, 1.0)
    assert ratio == pytest.approx(0.5, rel=0.05)


@pytest.mark.parametrize("name", sorted(MODELS))
def test_trifinger_with_tangential_forces_and_an_external_load_matches_the_solver(trifinger, name):
    q = np.tile([0.2, 0.6, -1.3], 3)
    grasp = Grasp(trifinger, q, tip_contacts(trifinger, q, MODELS[name]), joint_stiffness=2.0)
    rng = np.random.default_rng(18)
    f = np.zeros(grasp.nc)
    for s in grasp.slices:
        f[s] = [0.5 * rng.normal(), 0.5 * rng.normal(), -3.0]
    check_against_solver(grasp, f, -grasp.G @ f)


@pytest.mark.filterwarnings("ignore:contact forces lie outside the friction cone")
@pytest.mark.parametrize("seed", [1, 2, 3, 9, 10])
def test_random_hands_with_zero_length_springs_match_the_solver(seed):
    case = random_case(seed, "point zero-length")
    if case.error is not None:
        pytest.skip(f"hand {seed} gives no grasp: {case.error}")
    check_against_solver(case.grasp, case.forces, case.external_wrench)


def test_the_critical_load_is_where_the_solvers_stiffness_loses_definiteness(trifinger):
    # K is not linear in the force scale for this model: the critical load comes from a scan,
    # checked here against the solver's K just below and just above it
    q = np.tile([0.2, 0.6, -1.3], 3)
    model = PointContact(0.8, stiffness=[200.0, 200.0, 300.0], spring="zero_length")
    grasp = Grasp(trifinger, q, tip_contacts(trifinger, q, model), joint_stiffness=0.5)
    f = squeeze(grasp, 0.05)
    stiffness = grasp.stiffness(f)
    alpha = stiffness.critical_load
    assert 1.0 < alpha < 1e3
    Q = stiffness.modes
    smallest = []
    for factor in (0.98, 1.02):
        solver = QuasiStaticSolver(grasp, factor * alpha * f)
        K_fd = Q.T @ solver.wrench_jacobian(Q, step=FD_STEP * grasp.link_size)
        smallest.append(np.linalg.eigvalsh(0.5 * (K_fd + K_fd.T))[0])
    assert smallest[0] > 0 > smallest[1]


def test_the_fast_path_sends_zero_length_springs_to_the_exact_path(allegro_grasps):
    grasp = allegro_grasps["zero_length"]
    f = squeeze(grasp, 3.0)
    ev = StiffnessEvaluator.from_grasp(grasp)
    points = np.array([c.point for c in grasp.contacts])
    normals = np.array([c.normal for c in grasp.contacts])
    out = ev.batch(np.array([grasp.q]), np.array([points]), np.array([normals]), np.array([f]))
    ref = grasp.stiffness(f)
    np.testing.assert_allclose(out.K[0], ref.K, rtol=1e-9, atol=1e-12 * np.abs(ref.K).max())


def test_bad_springs_are_refused():
    with pytest.raises(InvalidInputError, match="spring must be one of"):
        PointContact(0.5, stiffness=100.0, spring="zero-length")
    with pytest.raises(InvalidInputError, match="needs the spring's stiffness"):
        PointContact(0.5, spring="zero_length")


def test_the_scanned_critical_load_of_an_isotropic_spring_is_the_pads(trifinger):
    # the same force law (test above): the scan must find the generalised eigenvalue of the
    # pad's linear pencil
    q = np.tile([0.2, 0.6, -1.3], 3)
    loads = []
    for spring in ("finger", "zero_length"):
        model = PointContact(0.8, stiffness=250.0, spring=spring)
        grasp = Grasp(trifinger, q, tip_contacts(trifinger, q, model), joint_stiffness=0.5)
        loads.append(grasp.stiffness(squeeze(grasp, 0.05)).critical_load)
    assert np.isfinite(loads[0])
    assert loads[1] == pytest.approx(loads[0], rel=1e-9)


@pytest.mark.parametrize("frame", ["finger", "object"])
def test_the_passive_response_matches_the_solver(allegro_grasps, frame):
    # the response's forces and finger motion against central differences of the solver along
    # the motion it predicts; "finger" forces of a zero-length spring are in its fixed axes
    grasp = allegro_grasps["zero_length"]
    forces = squeeze(grasp, 3.0)
    d = np.array([0.3, -0.2, 0.5, 0.01, -0.02, 0.015])
    resp = passive_response(grasp, forces, d, frame=frame)
    dx = resp.displacement[:, 0]
    np.testing.assert_allclose(grasp.stiffness(forces).K @ dx, d, atol=1e-9 * np.abs(d).max())
    solver = QuasiStaticSolver(grasp, forces)
    t = 1e-4 / np.linalg.norm(dx)
    plus, minus = solver.solve(t * dx), solver.solve(-t * dx)

    def seen(result, twist):
        if frame == "finger":
            return result.forces
        R_obj = so3_exp(twist[3:])  # components in the displaced object's contact frames
        return np.concatenate(
            [(R_obj @ c.rotation).T @ c.rotation @ result.forces[s]
             for c, s in grasp.contact_blocks]
        )  # fmt: skip

    fd = (seen(plus, t * dx) - seen(minus, -t * dx)) / (2 * t)
    np.testing.assert_allclose(resp.forces[:, 0], fd, rtol=0, atol=1e-6 * np.abs(fd).max())
    dq = pin.difference(grasp.model, minus.q, plus.q) / (2 * t)
    np.testing.assert_allclose(resp.joints[:, 0], dq, rtol=0, atol=1e-6 * np.abs(dq).max())


def test_the_design_map_is_the_stiffness_of_the_spring_model(trifinger):
    # graspin.design evaluates K(Kq) on its own assembly: it must see the spring's Jacobian
    q = np.tile([0.2, 0.6, -1.3], 3)
    grasp = Grasp(trifinger, q, tip_contacts(trifinger, q, MODELS["zero_length"]),
                  joint_stiffness=2.0)  # fmt: skip
    f = squeeze(grasp, 3.0)
    K_map, _ = StiffnessMap(grasp, f, np.eye(6)).evaluate(np.asarray(grasp.joint_stiffness))
    K = grasp.stiffness(f).K
    np.testing.assert_allclose(K_map, K, rtol=0, atol=1e-10 * np.abs(K).max())


def _two_finger_file(tmp_path, spring):
    model = '{ type = "point", mu = 0.5, stiffness = [300, 300, 1000]' + (
        f', spring = "{spring}" }}' if spring else " }"
    )
    text = f"""hand = "cutkosky_two_finger"
joint_stiffness = [100, 100, 1, 100, 100, 1]
[[contacts]]
link = "left_tip"
point = [-0.025, 0, 0]
normal = [-1, 0, 0]
model = {model}
[[contacts]]
link = "right_tip"
point = [0.025, 0, 0]
normal = [1, 0, 0]
model = {model}
[forces]
values = [0, 0, -1, 0, 0, -1]
"""
    path = tmp_path / "grasp.toml"
    path.write_text(text)
    return path



def test_a_grasp_file_chooses_the_spring_per_contact(tmp_path):
    spring = load_grasp_file(_two_finger_file(tmp_path, "zero_length"))
    for c in spring.grasp.contacts:
        assert type(c.model) is PointContact and c.model.spring == "zero_length"
        np.testing.assert_allclose(c.model.compliance(), np.diag(1 / np.array([300, 300, 1e3])))
    pad = load_grasp_file(_two_finger_file(tmp_path, None))
    assert [c.model.spring for c in pad.grasp.contacts] == ["finger", "finger"]
    # the same grasp, the two springs: their K differ (anisotropic tips under a squeeze)
    K_spring, K_pad = spring.stiffness().K, pad.stiffness().K
    assert np.abs(K_spring - K_pad).max() > 1e-6 * np.abs(K_pad).max()
    with pytest.raises(InvalidInputError, match=r"spring must be one of .*'zero'"):
        load_grasp_file(_two_finger_file(tmp_path, "zero"))
