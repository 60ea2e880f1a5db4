"""Cutkosky & Wright's very soft pad (Section 4.3) against Table 4-1, quadrature, the grasp solver.

Table 4-1 (E = 250 N/cm², ν = 1/2, a 4.0 N load) is printed in N/cm and N·cm and rounded, and
its large-pad column is the small-pad one scaled (672 = 16·42, 432 = 16·27): it is compared
within 3% except where noted. Everything else is compared with references computed
independently: second moments and pressure resultants by quadrature over the pad, the grasp
stiffness by central differences of the nonlinear quasi-static solver, and the point and planar
limits by the closed form G (C + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ with the limiting compliance C.
"""

import math
import runpy
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from graspin.contacts.contact import Contact
from graspin.contacts.models import PlanarContact, PointContact
from graspin.contacts.soft_pad import SoftPad, series_compliance
from graspin.exceptions import GraspinWarning, InvalidInputError
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.mechanics.quasistatic import QuasiStaticSolver

N_PER_CM = 100.0  # 1 N/cm = 100 N/m
NCM = 0.01  # 1 N·cm = 0.01 N·m
CM = 0.01  # [m]
E_RUBBER = 250.0 * 1e4  # 250 N/cm² [Pa]
LOAD = 4.0  # the table's load [N]

# Table 4-1's pads: w = h = 1 cm and 2 cm, t = 0.5 cm. Section 4.3.1 pairs them with interface
# shear strengths 4.0 N/cm² (μ = 1.0) and 1.5 N/cm² (μ = 1.5) under the same 4.0 N normal load.
SMALL = SoftPad(young_modulus=E_RUBBER, poisson_ratio=0.5, width=1 * CM, thickness=0.5 * CM, mu=1.0)
LARGE = SoftPad(young_modulus=E_RUBBER, poisson_ratio=0.5, width=2 * CM, thickness=0.5 * CM, mu=1.5)

TIP_RADIUS = 0.012  # Allegro fingertip collision spheres [m]


def close(value, printed, rel=0.03):
    return value == pytest.approx(printed, rel=rel)


# -- Table 4-1 ---------------------------------------------------------------------------------
def test_shear_and_compression_stiffness_match_table_4_1():
    for pad, shear, compression in ((SMALL, 167, 500), (LARGE, 667, 2000)):
        K = pad.stiffness_matrix()
        assert close(K[0, 0] / N_PER_CM, shear) and close(K[1, 1] / N_PER_CM, shear)
        assert close(K[2, 2] / N_PER_CM, compression)


def test_translational_deflections_for_a_4_newton_load_match_table_4_1():
    for pad, shear, compression in ((SMALL, 0.024, 0.008), (LARGE, 0.006, 0.002)):
        d = LOAD * pad.compliance().diagonal()
        assert close(d[0] / CM, shear) and close(d[2] / CM, compression)


def test_bending_stiffness_and_rotation_under_4_newton_at_1_cm_match_table_4_1():
    # 42 N·cm is E I / t = 41.7 N·cm; the large pad's 672 is 16 × 42 (exactly 666.7).
    for pad, bending, rotation in ((SMALL, 42, 0.096), (LARGE, 672, 0.006)):
        K = pad.stiffness_vector()
        assert close(K[3] / NCM, bending) and close(K[4] / NCM, bending)
        assert close(LOAD * 1 * CM / K[3], rotation)


def test_torsion_stiffness_matches_table_4_1():
    # ⅔ B k_p = 27.8 N·cm for the small pad, printed 27 (2.9 % lower); 432 = 16 × 27.
    assert close(SMALL.stiffness_vector()[5] / NCM, 27)
    assert close(LARGE.stiffness_vector()[5] / NCM, 432)
    assert close(LOAD * NCM / LARGE.stiffness_vector()[5], 0.009)


def test_small_pad_torsional_deflection_is_the_tables_0_15_rad_from_its_rounded_stiffness():
    # 4 N·cm / 27.8 N·cm = 0.144 rad, 4 % below the printed 0.15 rad, which is 4 / 27 = 0.148
    # from the table's own stiffness entry, rounded down from 27.8.
    k_twist = SMALL.stiffness_vector()[5] / NCM
    assert math.floor(k_twist) == 27
    assert round(LOAD / math.floor(k_twist), 2) == 0.15
    assert LOAD / k_twist == pytest.approx(0.15, rel=0.041)


def test_rolling_moments_for_the_4_newton_load_match_section_4_3_1():
    # Largest bending moment without tension, w f_n / 6: 0.67 N·cm (1 cm²) and 1.33 N·cm (4 cm²).
    assert close(SMALL.rolling_moments(LOAD) / NCM, [0.67, 0.67])
    assert close(LARGE.rolling_moments(LOAD) / NCM, [1.33, 1.33])
    # and the table's rotation loads (4 N at 1 cm) exceed them: both pads roll, as the text says
    assert np.all(LOAD * CM > LARGE.rolling_moments(LOAD))


def test_full_slip_torques_match_section_4_3_1():
    # τ_slip = μ f_n / A: 4.0 N/cm² and 1.5 N/cm², as the text pairs them with μ = 1.0 and 1.5.
    assert SMALL.slip_stress(LOAD) / 1e4 == pytest.approx(4.0, rel=1e-12)
    assert LARGE.slip_stress(LOAD) / 1e4 == pytest.approx(1.5, rel=1e-12)
    # Complete slip, 4/3 τ_slip I_p / (w/2): 5.33 N·cm for the large pad, printed 5.3; 1.78 N·cm
    # for the small one, printed 1.7 (truncated: 4.6 % lower).
    assert close(LARGE.torsion_slip_limit(LOAD) / NCM, 5.3)
    assert math.floor(SMALL.torsion_slip_limit(LOAD) / NCM * 10) / 10 == 1.7
    # the small pad slips under the table's 4 N·cm torque, the large one holds it
    assert SMALL.torsion_slip_limit(LOAD) < LOAD * NCM < LARGE.torsion_slip_limit(LOAD)


# -- the formulas against independent references ----------------------------------------------
def quadrature(w, h, n=400):
    """Midpoint grid over the pad [-w/2, w/2] × [-h/2, h/2]: points (x, y) and the cell area."""
    x = (np.arange(n) + 0.5) / n * w - w / 2
    y = (np.arange(n) + 0.5) / n * h - h / 2
    X, Y = np.meshgrid(x, y, indexing="ij")
    return X, Y, (w / n) * (h / n)


def test_rectangular_pad_stiffness_terms_from_quadrature_of_the_pad_area():
    E, nu, w, h, t = 1.2e6, 0.45, 0.02, 0.012, 0.004
    pad = SoftPad(young_modulus=E, poisson_ratio=nu, width=w, height=h, thickness=t)
    X, Y, dA = quadrature(w, h)
    A, I_l, I_m = X.size * dA, (Y**2).sum() * dA, (X**2).sum() * dA  # I_l: about the l (x) axis
    G = E / (2 * (1 + nu))
    expected = [G * A / t, G * A / t, E * A / t, E * I_l / t, E * I_m / t, E * A**2 / (18 * t)]
    assert pad.stiffness_vector() == pytest.approx(expected, rel=1e-5)
    K = pad.stiffness_matrix()
    assert np.array_equal(K, np.diag(np.diag(K)))
    assert pad.compliance() @ K == pytest.approx(np.eye(6), abs=1e-12)


def test_torsion_models_bracket_as_equation_4_15_and_meet_for_a_square_rubber_pad():
    kwargs = dict(young_modulus=E_RUBBER, width=0.02, height=0.01, thickness=0.004)
    X, Y, dA = quadrature(0.02, 0.01)
    A, I_p, G = X.size * dA, ((X**2 + Y**2) * dA).sum(), E_RUBBER / 3
    polar = SoftPad(**kwargs, torsion="polar").torsion_stiffness
    elliptic = SoftPad(**kwargs, torsion="elliptic").torsion_stiffness
    assert polar == pytest.approx(G * I_p / 0.004, rel=1e-5)
    assert elliptic == pytest.approx(G * A**4 / (4 * np.pi**2 * I_p) / 0.004, rel=1e-5)
    assert elliptic < SoftPad(**kwargs).torsion_stiffness < polar
    # Section 5.3: for a square pad with G = E/3, ⅔ B k_p is G I_p / t
    square = dict(young_modulus=E_RUBBER, width=0.01, thickness=0.005)
    assert SoftPad(**square).torsion_stiffness == pytest.approx(
        SoftPad(**square, torsion="polar").torsion_stiffness, rel=1e-12
    )


def test_rolling_moment_is_that_of_a_triangular_pressure_vanishing_at_one_edge():
    w, h, f_n = 0.02, 0.012, 3.0
    pad = SoftPad(young_modulus=E_RUBBER, width=w, height=h, thickness=0.004)
    X, Y, dA = quadrature(w, h)
    for pressure, axis in (((Y + h / 2) / h, 0), ((X + w / 2) / w, 1)):
        pressure = pressure * f_n / (pressure.sum() * dA)  # zero at one edge, resultant f_n
        moment = [(pressure * Y).sum() * dA, (pressure * X).sum() * dA][axis]  # about l, m
        assert pad.rolling_moments(f_n)[axis] == pytest.approx(moment, rel=1e-5)


def test_torsion_slip_limits_follow_equations_4_8_to_4_10():
    pad = SoftPad(young_modulus=E_RUBBER, width=0.02, height=0.012, thickness=0.004, mu=0.8)
    f_n = 2.0
    tau = 0.8 * f_n / pad.area
    X, Y, dA = quadrature(0.02, 0.012)
    I_p, r_o = ((X**2 + Y**2) * dA).sum(), 0.006
    assert pad.torsion_slip_onset(f_n) == pytest.approx(tau * I_p / r_o, rel=1e-5)  # eq. 4.9
    # eq. 4.10 for a round bar, integrated numerically: the torque grows from the onset torque
    # (r_slip = r_o) toward ⅔π τ r_o³ as r_slip → 0, 4/3 of the onset.
    r = np.linspace(0, r_o, 200001)

    def eq_4_10(r_slip):
        stress = np.where(r < r_slip, tau * r / r_slip, tau)
        return np.trapezoid(2 * np.pi * stress * r**2, r)

    assert eq_4_10(1e-9) / eq_4_10(r_o) == pytest.approx(4 / 3, rel=1e-6)
    assert pad.torsion_slip_limit(f_n) / pad.torsion_slip_onset(f_n) == pytest.approx(4 / 3)
    assert pad.shear_slip_force(f_n) == pytest.approx(0.8 * f_n, rel=1e-12)


def test_interface_shear_strength_sets_the_slip_limits_and_the_contact_friction():
    pad = SoftPad(young_modulus=E_RUBBER, width=0.01, thickness=0.005, shear_strength=4e4)
    assert pad.shear_slip_force(1.0) == pytest.approx(4e4 * 1e-4)
    assert pad.shear_slip_force(9.0) == pytest.approx(4e4 * 1e-4)  # independent of f_n
    assert pad.contact_model(normal_force=4.0).mu == pytest.approx(1.0)
    with pytest.raises(InvalidInputError, match="needs normal_force"):
        pad.contact_model()


# -- the pad in a grasp ------------------------------------------------------------------------
def allegro_q(hand, seed):
    lo, hi = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    return lo + (hi - lo) * np.random.default_rng(seed).uniform(0.25, 0.75, hand.nq)


def allegro_contacts(hand, q, models):
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    tips = np.array([data.oMf[hand.link_frame_id(f.tip)].translation for f in hand.fingers])
    centre = tips.mean(axis=0)
    contacts = []
    for finger, p, model in zip(hand.fingers, tips, models, strict=True):
        n = (p - centre) / np.linalg.norm(p - centre)
        contacts.append(Contact(finger.tip, p - TIP_RADIUS * n, n, model))
    return contacts


def test_contact_model_is_a_planar_contact_with_the_pad_stiffness():
    model = SMALL.contact_model()
    assert isinstance(model, PlanarContact) and model.mu == 1.0
    assert np.array_equal(model.stiffness_matrix, SMALL.stiffness_matrix())


def test_series_compliance_gives_the_nonlinear_solvers_stiffness_of_a_padded_finger(allegro):
    q = allegro_q(allegro, 3)
    contact = allegro_contacts(allegro, q, [SMALL.contact_model()] * 4)[1]
    Kq = 0.5
    grasp = Grasp(allegro, q, [contact], joint_stiffness=Kq)
    Cf = series_compliance(grasp.J, Kq * np.ones(allegro.nv), SMALL.stiffness_matrix())
    K = grasp.G @ np.linalg.solve(Cf, grasp.G.T)  # Δg_fp = Cf⁻¹ d_bp, mapped to the object
    K_fd = QuasiStaticSolver(grasp).wrench_jacobian()
    assert np.linalg.norm(K - K_fd) <= 1e-6 * np.linalg.norm(K)


def allegro_pad_grasp(hand, pad, q):
    return Grasp(hand, q, allegro_contacts(hand, q, [pad.contact_model()] * 4), joint_stiffness=2.0)


def contact_compliance(grasp, compliance_blocks):
    """Kc⁻¹ + J Kq⁻¹ Jᵗ for the given contact compliances (Kq = 2 N·m/rad)."""
    C = np.zeros((grasp.nc, grasp.nc))
    for s, block in zip(grasp.slices, compliance_blocks, strict=True):
        C[s, s] = block
    return C + grasp.J @ grasp.J.T / 2.0


def structural_stiffness(grasp, compliance_blocks):
    """G (Kc⁻¹ + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ, the closed form at zero contact force."""
    return grasp.G @ np.linalg.solve(contact_compliance(grasp, compliance_blocks), grasp.G.T)


def test_a_small_pad_tends_to_a_point_contact(allegro):
    # Section 4.3.1: bending and torsion stiffness shrink as A² and shear only as A, so the
    # padded grasp tends to point contacts with the pad's translational stiffness; the
    # difference shrinks at least as fast as the ratio of the two, ∝ w² (t = w/2 keeps the
    # proportions; here, where the fingers are softer than the pad, it shrinks as w³).
    q = allegro_q(allegro, 5)
    errors = []
    for w in (2e-3, 1e-3, 5e-4):
        pad = SoftPad(young_modulus=E_RUBBER, width=w, thickness=w / 2, mu=1.0)
        K_pad = allegro_pad_grasp(allegro, pad, q).stiffness().K
        point = PointContact(1.0, stiffness=pad.stiffness_matrix()[:3, :3])
        contacts = allegro_contacts(allegro, q, [point] * 4)
        point_grasp = Grasp(allegro, q, contacts, joint_stiffness=2.0)
        K_point = point_grasp.stiffness().K
        assert K_point == pytest.approx(
            structural_stiffness(point_grasp, [point.compliance()] * 4), rel=1e-9, abs=1e-9
        )
        errors.append(np.linalg.norm(K_pad - K_point) / np.linalg.norm(K_point))
    assert errors[-1] < 2e-5
    assert errors[0] / errors[1] > 4 and errors[1] / errors[2] > 4


def six_joint_fingers_urdf(points):
    """Fingers of three prismatic and three revolute joints (x, y, z) with their tips at points."""
    body = []
    for i, p in enumerate(points):
        parent = "palm"
        for j, (kind, axis) in enumerate(
            [(k, a) for k in ("prismatic", "revolute") for a in ("1 0 0", "0 1 0", "0 0 1")]
        ):
            child = f"f{i}_link{j}"
            xyz = " ".join(map(str, p)) if j == 0 else "0 0 0"
            body.append(
                f'<joint name="f{i}_j{j}" type="{kind}"><parent link="{parent}"/>'
                f'<child link="{child}"/><origin xyz="{xyz}"/><axis xyz="{axis}"/>'
                '<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>'
                f'<link name="{child}"/>'
            )
            parent = child
        body.append(
            f'<joint name="f{i}_tip_joint" type="fixed"><parent link="{parent}"/>'
            f'<child link="f{i}_tip"/></joint><link name="f{i}_tip"/>'
        )
    return f'<robot name="six_joint"><link name="palm"/>{"".join(body)}</robot>'


def test_a_large_pad_tends_to_a_planar_contact_rigid_in_rotation():
    # With E ∝ 1/A the translational stiffness stays fixed while bending and torsion grow as A:
    # the grasp tends to contacts rigid in rotation, G (C_t ⊕ 0 + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ, the
    # difference shrinking as 1/A. The fingers here can turn their tips about every axis, so
    # that limit is finite (Allegro fingers cannot, and the limit blocks object motions).
    points = np.array([[-0.03, 0.0, 0.0], [0.03, 0.01, 0.0], [0.0, -0.03, 0.02]])
    hand = Hand.from_xml(six_joint_fingers_urdf(points))
    normals = points / np.linalg.norm(points, axis=1, keepdims=True)
    errors = []
    # pads whose bending stiffness (107 to 1707 N·m/rad) dwarfs the joints' 2 N·m/rad
    for w in (0.16, 0.32, 0.64):
        pad = SoftPad(young_modulus=E_RUBBER * (0.01 / w) ** 2, width=w, thickness=0.005, mu=1.0)
        contacts = [
            Contact(f"f{i}_tip", p, n, pad.contact_model())
            for i, (p, n) in enumerate(zip(points, normals, strict=True))
        ]
        grasp = Grasp(hand, hand.neutral(), contacts, joint_stiffness=2.0)
        C_rigid_rotation = np.diag(np.r_[pad.compliance().diagonal()[:3], 0, 0, 0])
        K_limit = structural_stiffness(grasp, [C_rigid_rotation] * 3)
        errors.append(np.linalg.norm(grasp.stiffness().K - K_limit) / np.linalg.norm(K_limit))
    assert errors[-1] < 1e-3
    assert errors[0] / errors[1] == pytest.approx(4, rel=0.05)
    assert errors[1] / errors[2] == pytest.approx(4, rel=0.05)


# -- bad input ---------------------------------------------------------------------------------
@pytest.mark.parametrize("nu", [0.6, -1.0, -1.5, float("nan")])
def test_poisson_ratio_outside_minus_one_to_one_half_is_an_error(nu):
    with pytest.raises(InvalidInputError, match="Poisson|poisson_ratio"):
        SoftPad(young_modulus=1e6, poisson_ratio=nu, width=0.01, thickness=0.005)


def test_shear_modulus_below_a_third_of_e_means_nu_above_one_half():
    with pytest.raises(InvalidInputError, match=r"\(-1, 0.5\].*G >= E/3"):
        SoftPad(young_modulus=3e6, shear_modulus=0.9e6, width=0.01, thickness=0.005)
    pad = SoftPad(young_modulus=3e6, shear_modulus=1.25e6, width=0.01, thickness=0.005)
    assert pad.poisson_ratio == pytest.approx(0.2)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(young_modulus=0.0), "young_modulus"),
        (dict(young_modulus=-1e6), "young_modulus"),
        (dict(width=0.0), "width"),
        (dict(height=-0.01), "height"),
        (dict(thickness=0.0), "thickness"),
        (dict(shear_modulus=-1.0), "shear_modulus"),
        (dict(poisson_ratio=0.3, shear_modulus=1e5), "disagrees"),
        (dict(mu=0.5, shear_strength=1e4), "not both"),
        (dict(mu=-0.1), "mu"),
        (dict(shear_strength=0.0), "shear_strength"),
        (dict(torsion="exact"), "torsion"),
    ],
)
def test_bad_pads_are_errors_naming_the_value(kwargs, match):
    base = dict(young_modulus=1e6, width=0.01, thickness=0.005) | kwargs
    with pytest.raises(InvalidInputError, match=match):
        SoftPad(**base)


def test_a_pad_thicker_than_wide_warns_that_the_model_no_longer_holds():
    with pytest.warns(GraspinWarning, match="no longer holds"):
        SoftPad(young_modulus=1e6, width=0.01, height=0.02, thickness=0.015)


def test_limits_need_friction_and_a_pressing_force():
    pad = SoftPad(young_modulus=1e6, width=0.01, thickness=0.005)
    with pytest.raises(InvalidInputError, match="mu or shear_strength"):
        pad.torsion_slip_limit(1.0)
    with pytest.raises(InvalidInputError, match="mu or shear_strength"):
        pad.contact_model()
    with pytest.raises(InvalidInputError, match="normal_force"):
        pad.rolling_moments(-1.0)


def test_series_compliance_checks_shapes():
    with pytest.raises(InvalidInputError, match="pad_stiffness"):
        series_compliance(np.ones((6, 2)), 1.0, np.ones(3))


def test_the_table_4_1_example_prints_the_table(capsys):
    path = Path(__file__).parents[1] / "examples" / "table_4_1.py"
    runpy.run_path(str(path), run_name="__main__")
    out = capsys.readouterr().out
    for row in ("167 N/cm", "2000 N/cm", "0.096 radian", "0.67 Ncm", "5.33 Ncm"):
        assert row in out
