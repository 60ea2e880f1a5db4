"""Resistance to slipping: Cutkosky & Wright's Section 2.4 formulas, quasi-static solver, HiGHS."""

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import linprog

from graspin.contacts.contact import Contact
from graspin.contacts.models import PlanarContact, PointContact, SoftFinger
from graspin.exceptions import SingularGraspError
from graspin.forces.limits import ForceLimits
from graspin.forces.selection import build_internal_force_qp, select_internal_forces
from graspin.forces.slip import (
    active_slip,
    force_along,
    moment_about,
    passive_response,
    passive_slip,
)
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.hands.synthetic import cartesian_fingers_urdf
from graspin.mechanics.quasistatic import QuasiStaticSolver
from graspin.spatial import so3_exp

KN, KL = 2000.0, 1000.0  # normal and lateral finger stiffness [N/m] (their k_n = 2 k_l)
R0 = 0.05  # half-size of the square [m]
Z = np.array([0.0, 0.0, 1.0])


def cartesian_grip(points, normals, mu, axes="nlm", stiffness=(KN, KL, KL)):
    """Cutkosky & Wright's fingers of normal and lateral stiffness, O at the origin."""
    points, normals = np.asarray(points, float), np.asarray(normals, float)
    hand = Hand.from_xml(cartesian_fingers_urdf(points, normals, axes=axes))
    contacts = [
        Contact(f"finger{i}_tip", p, n, PointContact(mu))
        for i, (p, n) in enumerate(zip(points, normals))
    ]
    Kq = np.tile(stiffness[: len(axes)], len(points))
    return Grasp(hand, hand.neutral(), contacts, joint_stiffness=Kq, object_origin=np.zeros(3))


def rotated(v, quarter_turns):
    c, s = np.cos(quarter_turns * np.pi / 2), np.sin(quarter_turns * np.pi / 2)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ v


def pinwheel(offset, mu=0.5):
    """Four fingers on the faces of the square, each ``offset`` along its face (β ≠ 0)."""
    points = [rotated(np.array([R0, offset, 0]), k) for k in range(4)]
    normals = [rotated(np.array([1.0, 0, 0]), k) for k in range(4)]
    return cartesian_grip(points, normals, mu)


def squeeze(grasp, fn):
    """Equal pressing forces f_n at every contact, no tangential force."""
    f = np.zeros(grasp.nc)
    for s in grasp.slices:
        f[s] = [0.0, 0.0, -fn]
    return f


def paper_motions(grasp, twist):
    """(δn_i, δl_i) of each contact for an object twist, from the geometry."""
    out = []
    for c in grasp.contacts:
        v = twist[:3] + np.cross(twist[3:], c.point - grasp.object_origin)
        out.append((v @ c.normal, v @ np.cross(Z, c.normal)))  # l in the plane of the grip
    return np.array(out)


def planar_angle(a, b):
    return np.arctan2(np.cross(a, b)[2], a @ b)


def test_the_papers_rotational_and_translational_stiffness_formulas_hold_on_any_planar_grip():
    # three fingers at arbitrary places and angles (Figure 2-1)
    points = np.array([[0.04, 0.01, 0], [-0.03, 0.035, 0], [-0.01, -0.05, 0]])
    normals = np.array([[1.0, 0.3, 0], [-0.6, 1.0, 0], [0.2, -1.0, 0]])
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    grasp = cartesian_grip(points, normals, 0.5)
    K = grasp.stiffness().K_structural
    beta = [planar_angle(n, p) for p, n in zip(points, normals)]  # angle from n_i to r_i
    r = np.linalg.norm(points, axis=1)
    k_theta = np.sum(r**2 * (KN * np.sin(beta) ** 2 + KL * np.cos(beta) ** 2))
    assert np.isclose(K[5, 5], k_theta, rtol=1e-12)
    for theta_q in np.linspace(0, np.pi, 7):
        q = np.array([np.cos(theta_q), np.sin(theta_q), 0])
        phi = [planar_angle(q, n) for n in normals]  # angle between q and n_i
        k_q = np.sum(KN * np.cos(phi) ** 2 + KL * np.sin(phi) ** 2)
        assert np.isclose(q @ K[:3, :3] @ q, k_q, rtol=1e-12)


def test_a_moment_slips_the_square_at_the_papers_m_e_max():
    mu, fn = 0.5, 3.0
    grasp = pinwheel(0.0, mu)  # fingers at the face centres: β = 0
    k_theta = 4 * R0**2 * KL
    result = passive_slip(grasp, squeeze(grasp, fn), moment_about(Z), geometric=False)
    # m_e,max = −k_θ μ_j f_nj / (k_lj r_j cos β_j), in magnitude
    assert np.isclose(result.load, k_theta * mu * fn / (KL * R0), rtol=1e-10)
    assert result.event == "slip"
    np.testing.assert_allclose(result.alpha, 1.0, rtol=1e-10)  # all four fingers at once
    assert result.tied_contacts == (0, 1, 2, 3) and result.contact == 0
    np.testing.assert_allclose(
        result.displacement, [0, 0, 0, 0, 0, result.load / k_theta], atol=1e-12
    )


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_moment_on_an_offset_grip_adds_the_normal_force_change_the_paper_leaves_out(sign):
    mu, fn, offset = 0.5, 3.0, 0.02
    grasp = pinwheel(offset, mu)
    k_theta = grasp.stiffness().K_structural[5, 5]
    f0 = squeeze(grasp, fn)  # the offsets give it a moment: a preload W₀ balances it
    result = passive_slip(
        grasp, f0, sign * moment_about(Z), external_wrench=-grasp.G @ f0, geometric=False
    )
    # per unit moment the object turns 1/k_θ (the pinwheel's symmetry decouples translation)
    dn, dl = paper_motions(grasp, sign * np.array([0, 0, 0, 0, 0, 1 / k_theta])).T
    # slip: k_l |δl| s = μ (f_n + k_n δn s); their α_i uses f_n alone
    rate = KL * np.abs(dl) - mu * KN * dn
    expected = np.where(rate > 0, mu * fn / np.where(rate > 0, rate, 1.0), np.inf)
    assert np.isclose(result.load, expected.min(), rtol=1e-10)
    beta = planar_angle(np.array([1.0, 0, 0]), np.array([R0, offset, 0]))
    paper = k_theta * mu * fn / (KL * np.hypot(R0, offset) * abs(np.cos(beta)))
    ratio = 1 / (1 - mu * KN * dn[0] / (KL * abs(dl[0])))
    assert np.isclose(result.load, paper * ratio, rtol=1e-10)
    assert not np.isclose(result.load, paper, rtol=1e-3)


@pytest.mark.parametrize("theta_q", np.linspace(0, np.pi / 2, 5))
def test_a_force_slips_the_square_at_the_papers_f_e_max_extended_by_the_normal_change(theta_q):
    mu, fn = 0.4, 3.0
    grasp = pinwheel(0.0, mu)
    k_q = 2 * KN + 2 * KL  # the square's translational stiffness is isotropic
    q = np.array([np.cos(theta_q), np.sin(theta_q), 0])
    result = passive_slip(grasp, squeeze(grasp, fn), force_along(q), geometric=False)
    dn, dl = paper_motions(grasp, np.concatenate([q / k_q, np.zeros(3)])).T
    with np.errstate(divide="ignore"):
        slip = np.where(
            KL * np.abs(dl) - mu * KN * dn > 0, mu * fn / (KL * np.abs(dl) - mu * KN * dn), np.inf
        )
        separation = np.where(dn < 0, fn / (-KN * dn), np.inf)
    first = np.minimum(slip, separation)  # each contact's first limit
    assert np.isclose(result.load, first.min(), rtol=1e-10)
    # symmetric fingers reach their limits together: the result names every one of them (a
    # choice among them would be rounding's), and the lowest index as its contact
    tied = tuple(int(i) for i in np.flatnonzero(np.isclose(first, first.min(), rtol=1e-6)))
    assert result.tied_contacts == tied and result.contact == tied[0]
    if theta_q == 0:
        # the fingers on y = ±R0 (contacts 1 and 3) have φ = 90° and no normal change: the
        # paper's formula is exact, and both slip at once
        assert np.isclose(result.load, k_q * mu * fn / KL, rtol=1e-10)
        assert tied == (1, 3) and result.event == "slip"
    at = result.forces
    for i, s in enumerate(grasp.slices):
        fl = at[s][:2]
        assert np.isclose(result.alpha[i], np.linalg.norm(fl) / (mu * -at[s][2]), rtol=1e-10)


def test_the_structural_response_is_the_compliance_formula():
    grasp = pinwheel(0.015)
    resp = passive_response(grasp, None, np.eye(6)[:, [0, 1, 5]], geometric=False)
    C = np.linalg.inv(
        grasp.compliance + grasp.J @ np.linalg.solve(grasp.joint_stiffness, grasp.J.T)
    )
    np.testing.assert_allclose(resp.forces, -C @ grasp.G.T @ resp.displacement, atol=1e-9)
    # the force change balances the load, and the motion is K⁻¹ on the resisted modes
    np.testing.assert_allclose(grasp.G @ resp.forces, -resp.wrenches, atol=1e-10)
    K = grasp.stiffness().K
    np.testing.assert_allclose(K @ resp.displacement, resp.wrenches, atol=1e-9)


def test_a_load_along_an_unresisted_motion_is_reported():
    grasp = cartesian_grip([[R0, 0, 0], [-R0, 0, 0]], [[1, 0, 0], [-1, 0, 0]], 0.5)
    with pytest.raises(SingularGraspError, match="does not resist"):
        passive_slip(grasp, squeeze(grasp, 1.0), moment_about([1, 0, 0]))
    # loads in the plane are fine
    assert passive_slip(grasp, squeeze(grasp, 1.0), force_along([0, 1, 0])).load > 0


def test_rigid_over_constrained_contacts_give_minimum_norm_internal_forces():
    # planar fingers (joints n, l) with 3-component rigid point contacts: f_m is indeterminate
    grasp = cartesian_grip(
        [[R0, 0, 0], [-R0, 0, 0], [0, R0, 0], [0, -R0, 0]],
        [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]],
        0.5,
        axes="nl",
    )
    assert grasp.stiffness().rigid.shape[1] == 3  # z, θx, θy blocked
    resp = passive_response(grasp, None, np.eye(6)[:, [0, 1, 5]], geometric=False)
    np.testing.assert_allclose(grasp.G @ resp.forces, -resp.wrenches, atol=1e-10)
    m_components = [s.start + 1 for s in grasp.slices]
    np.testing.assert_allclose(resp.forces[m_components], 0.0, atol=1e-12)
    # in the plane it is the full-finger grip's response
    full = cartesian_grip(
        [[R0, 0, 0], [-R0, 0, 0], [0, R0, 0], [0, -R0, 0]],
        [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]],
        0.5,
    )
    ref = passive_response(full, None, np.eye(6)[:, [0, 1, 5]], geometric=False)
    np.testing.assert_allclose(resp.forces, ref.forces, atol=1e-10)


COMPLIANT = [
    PointContact(0.5, stiffness=800.0),
    SoftFinger(0.5, 0.01, stiffness=[800.0, 800.0, 900.0, 0.05]),
    PlanarContact(0.8, stiffness=[700.0, 800.0, 900.0, 0.05, 0.06, 0.05]),
    PointContact(0.3, stiffness=[600.0, 700.0, 800.0]),
]


def allegro_grasp(seed=3):
    hand = Hand.from_example("allegro_right")
    lo, hi = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    q = lo + (hi - lo) * np.random.default_rng(seed).uniform(0.25, 0.75, hand.nq)
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    tips = np.array(
        [data.oMf[hand.model.getFrameId(f.tip, pin.BODY)].translation for f in hand.fingers]
    )
    centre = tips.mean(axis=0)
    contacts = []
    for finger, p, model in zip(hand.fingers, tips, COMPLIANT, strict=True):
        n = (p - centre) / np.linalg.norm(p - centre)
        contacts.append(Contact(finger.tip, p - 0.012 * n, n, model))
    return Grasp(hand, q, contacts, joint_stiffness=2.0)


def object_frame_forces(grasp, q, lam, twist):
    """Contact components turned into the displaced object's contact frames (physical moments)."""
    data = grasp.model.createData()
    pin.framesForwardKinematics(grasp.model, data, q)
    R_obj = so3_exp(twist[3:])
    out = np.zeros_like(lam)
    for c, s, fid in zip(grasp.contacts, grasp.slices, grasp.frame_ids):
        full = np.zeros(6)
        full[list(c.model.indices)] = lam[s]
        R_F = data.oMf[fid].rotation
        R_rel = (R_obj @ c.rotation).T @ R_F
        moment = pin.Jlog3(R_rel).T @ full[3:]  # the physical moment, finger axes
        out[s] = np.concatenate([R_rel @ full[:3], R_rel @ moment])[list(c.model.indices)]
    return out


@pytest.mark.parametrize("frame", ["finger", "object"])
def test_the_loaded_response_matches_central_differences_of_the_quasi_static_solver(frame):
    grasp = allegro_grasp()
    forces = select_internal_forces(grasp, limits=ForceLimits(min_normal=1.0)).forces
    d = np.array([0.3, -0.2, 0.5, 0.01, -0.02, 0.015])
    resp = passive_response(grasp, forces, d, frame=frame)
    dx = resp.displacement[:, 0]
    # the motion is K⁻¹ d at these forces
    K = grasp.stiffness(forces)
    np.testing.assert_allclose(K.K @ dx, d, rtol=0, atol=1e-9 * np.abs(d).max())
    solver = QuasiStaticSolver(grasp, forces)
    t = 1e-4 / np.linalg.norm(dx)
    plus, minus = solver.solve(t * dx), solver.solve(-t * dx)
    if frame == "finger":
        fd = (plus.forces - minus.forces) / (2 * t)
    else:
        fd = (
            object_frame_forces(grasp, plus.q, plus.forces, t * dx)
            - object_frame_forces(grasp, minus.q, minus.forces, -t * dx)
        ) / (2 * t)
    np.testing.assert_allclose(resp.forces[:, 0], fd, rtol=0, atol=1e-6 * np.abs(fd).max())
    dq = pin.difference(grasp.model, minus.q, plus.q) / (2 * t)
    np.testing.assert_allclose(resp.joints[:, 0], dq, rtol=0, atol=1e-6 * np.abs(dq).max())


def highs_load(grasp, d, w0, limits, *, cap=1e6, method="highs-ipm"):
    """Largest s with G f + W₀ + s d = 0 within the force selection rows, by HiGHS directly."""
    problem = build_internal_force_qp(grasp, w0, limits=limits)
    nc, big = grasp.nc, 1e19
    lower, upper = problem.l > -big, problem.u < big
    C = np.hstack([problem.C, np.zeros((problem.C.shape[0], 1))])
    ref = linprog(
        np.r_[np.zeros(nc), -1.0],
        A_ub=np.vstack([C[upper], -C[lower]]),
        b_ub=np.r_[problem.u[upper], -problem.l[lower]],
        A_eq=np.hstack([grasp.G, d[:, None]]),
        b_eq=-w0,
        bounds=[(None, None)] * nc + [(0, cap)],
        method=method,
    )
    assert ref.status == 0, ref.message
    return -ref.fun, problem


def test_the_re_optimising_hand_agrees_with_highs():
    grasp = pinwheel(0.01, mu=0.5)
    d = force_along([1.0, 0.4, 0.0])
    result = active_slip(grasp, d, limits=ForceLimits(min_normal=1.0, torque_limits=40.0))
    load, _ = highs_load(grasp, d, np.zeros(6), ForceLimits(min_normal=1.0, torque_limits=40.0),
                         cap=None, method="highs")
    assert np.isclose(result.load, load, rtol=1e-6)
    f = result.forces
    np.testing.assert_allclose(grasp.G @ f + result.load * d, 0, atol=1e-9 * result.load)
    # it holds at least what the passive hand at the same minimum squeeze holds (same pyramid)
    f0 = select_internal_forces(grasp, limits=ForceLimits(min_normal=1.0)).forces
    passive = passive_slip(grasp, f0, d, geometric=False, cone="pyramid")
    assert result.load >= passive.load


def three_finger_gripper_urdf(effort=2.0, tip_radius=0.01, lengths=(0.05, 0.04, 0.03)):
    """Three planar fingers at 120° on a palm, 3 revolute joints each, sphere fingertips."""
    parts = ['<robot name="three_finger_gripper">', '<link name="palm"/>']
    inertial = (
        '<inertial><mass value="0.05"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" '
        'ixz="0" iyz="0"/></inertial>'
    )
    for i in range(3):
        phi = 2 * np.pi * i / 3
        parent, xyz, rpy = "palm", f"{0.04 * np.cos(phi):.9f} {0.04 * np.sin(phi):.9f} 0", phi
        for j in range(3):
            link = f"f{i}_l{j}" if j < 2 else f"f{i}_tip"
            parts.append(
                f'<joint name="f{i}_j{j}" type="revolute"><parent link="{parent}"/>'
                f'<child link="{link}"/><origin xyz="{xyz}" rpy="0 0 {rpy:.12f}"/>'
                f'<axis xyz="0 1 0"/><limit lower="-1.6" upper="1.6" effort="{effort}" '
                'velocity="1"/></joint>'
            )
            tip = (
                f'<collision><origin xyz="0 0 {lengths[2]}"/><geometry><sphere '
                f'radius="{tip_radius}"/></geometry></collision>'
            )
            parts.append(f'<link name="{link}">{inertial}{tip if j == 2 else ""}</link>')
            parent, xyz, rpy = link, f"0 0 {lengths[j]}", 0.0
    return "\n".join(parts + ["</robot>"])


def three_finger_contacts(hand, q, tip_radius=0.01, tip_offset=0.03):
    """(link, point, normal) where each sphere tip touches the ball through the three tips."""
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    centres = np.array(
        [
            data.oMf[hand.model.getFrameId(f.tip, pin.BODY)].act(np.array([0, 0, tip_offset]))
            for f in hand.fingers
        ]
    )
    ball = centres.mean(axis=0)
    normals = (centres - ball) / np.linalg.norm(centres - ball, axis=1)[:, None]
    points = centres - tip_radius * normals
    return [(f.tip, p, n) for f, p, n in zip(hand.fingers, points, normals)], ball


GRIPPER_Q = np.tile([-0.3, -0.5, -0.4], 3)  # each finger curled inwards [rad]


def gripper_grasp(mu=0.5):
    hand = Hand.from_xml(three_finger_gripper_urdf())
    found, ball = three_finger_contacts(hand, GRIPPER_Q)
    contacts = [Contact(link, p, n, PointContact(mu)) for link, p, n in found]
    return Grasp(hand, GRIPPER_Q, contacts, joint_stiffness=5.0, object_origin=ball)


UNIT_WRENCHES = [sign * e for e in np.eye(6)[:3] for sign in (1.0, -1.0)] + list(np.eye(6)[3:])




SLIP_GRASPS = {
    # the gripper whose slip LPs proxsuite called infeasible (3 of 9)
    "three-finger gripper": (
        gripper_grasp,
        np.array([0, 0, -0.5, 0, 0, 0]),
        ForceLimits(min_normal=1.0, torque_limits="urdf"),
    ),
    "pinwheel": (
        lambda: pinwheel(0.01), np.zeros(6), ForceLimits(min_normal=1.0, torque_limits=40.0)
    ),
    "allegro": (
        allegro_grasp,
        np.array([0, 0, -0.3, 0, 0, 0]),
        ForceLimits(min_normal=0.5, friction_scale=0.8, torque_limits="urdf"),
    ),
}


@pytest.mark.parametrize("name", SLIP_GRASPS)
def test_every_slip_lp_optimum_is_feasible_and_matches_an_interior_point_solve(name):
    make, w0, limits = SLIP_GRASPS[name]
    grasp = make()
    for d in UNIT_WRENCHES:
        result = active_slip(grasp, d, external_wrench=w0, limits=limits)
        reference, problem = highs_load(grasp, d, w0, limits)
        if np.isinf(result.load):
            assert reference >= 1e6 * (1 - 1e-9)  # the cap: no limit along d
            continue
        assert result.load == pytest.approx(reference, rel=1e-7)
        # a primal certificate: the returned forces hold W₀ + s d within every limit
        f = result.forces
        scale = problem.scale + result.load
        np.testing.assert_allclose(grasp.G @ f + w0 + result.load * d, 0, atol=1e-9 * scale)
        Cf = problem.C @ f
        assert np.all(Cf <= problem.u + 1e-9 * scale) and np.all(Cf >= problem.l - 1e-9 * scale)
        # the named contact is one of those whose limits bind
        if result.contact is not None:
            assert result.contact in result.tied_contacts


def test_a_re_optimising_hand_cannot_hold_a_wrench_no_contact_transmits():
    # two opposed point contacts transmit no moment about their line: s stays 0 by equilibrium
    # alone, which is "not resisted" (as for the passive hand), not a load limited by a contact
    grasp = cartesian_grip([[R0, 0, 0], [-R0, 0, 0]], [[1, 0, 0], [-1, 0, 0]], 0.5)
    with pytest.raises(SingularGraspError, match="do not transmit"):
        active_slip(
            grasp, moment_about([1, 0, 0]), limits=ForceLimits(min_normal=1.0, torque_limits=40.0)
        )
    with pytest.raises(SingularGraspError, match="do not transmit"):
        active_slip(
            grasp, [0, 0, 0, 1.0, 0, 1e-3], limits=ForceLimits(min_normal=1.0, torque_limits=40.0)
        )
    held = active_slip(
        grasp, force_along([0, 1, 0]), limits=ForceLimits(min_normal=1.0, torque_limits=40.0)
    )
    assert 0 < held.load < np.inf and held.tied_contacts


def test_a_re_optimising_hand_without_torque_limits_holds_any_moment():
    grasp = pinwheel(0.0)
    assert active_slip(grasp, moment_about(Z), limits=ForceLimits(min_normal=1.0)).load == np.inf


def test_a_force_path_through_the_cone_apex_is_no_slip():
    from graspin.forces.slip import _quadratic_crossing

    # f(s) = (1 − s)·(0.2, 0, 1) with μ = 0.5: |f_t|² − μ² f_n² = (0.04 − 0.25)(1 − s)², a double
    # root at s = 1 where the force vanishes: the contact separates there, it does not slip
    a, b, c = -0.21, 0.42, -0.21
    assert _quadratic_crossing(a, b, c, 1.0, -1.0) == np.inf
    # a path that does leave the cone is still found
    assert _quadratic_crossing(1.0, 0.0, -1.0, 1.0, 0.0) == pytest.approx(1.0)
