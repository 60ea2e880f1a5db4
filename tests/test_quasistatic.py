"""The nonlinear quasi-static solver: reference state, finite motions, and its failures.

Finite motions are checked against references that do not use the solver's equations: a
closed-form energy minimum for Cutkosky & Wright's planar hand (one scalar root per finger), and
on the Allegro hand the three conditions that define the equilibrium, evaluated with Pinocchio here.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import brentq

from graspin.contacts.contact import Contact
from graspin.contacts.models import PointContact, SoftFinger
from graspin.exceptions import ConvergenceError, InvalidInputError
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.hands.synthetic import planar_two_finger_urdf
from graspin.mechanics.quasistatic import QuasiStaticSolver
from graspin.spatial import so3_exp

W, RF = 0.05, 0.03  # rectangle width, tip offset r_f [m]
KA, KB, KC = 1000.0, 800.0, 0.5  # joint springs [N/m, N/m, N·m/rad]
ALLEGRO_JOINTS = {
    "joint_1.0": 0.6, "joint_2.0": 0.6, "joint_3.0": 0.5,
    "joint_5.0": 0.6, "joint_6.0": 0.6, "joint_7.0": 0.5,
    "joint_9.0": 0.6, "joint_10.0": 0.6, "joint_11.0": 0.5,
    "joint_12.0": 1.0, "joint_13.0": 0.4, "joint_14.0": 0.5, "joint_15.0": 0.5,
}  # fmt: skip


def planar_grasp():
    hand = Hand.from_xml(planar_two_finger_urdf(W, RF))
    contacts = [
        Contact("left_tip", [-W / 2, 0, 0], [-1, 0, 0], PointContact(0.5)),
        Contact("right_tip", [W / 2, 0, 0], [1, 0, 0], PointContact(0.5)),
    ]
    return Grasp(hand, hand.neutral(), contacts, joint_stiffness=[KA, KB, KC] * 2)


def squeeze(f):
    return np.array([0.0, 0.0, -f, 0.0, 0.0, -f])


def allegro_grasp(model):
    hand = Hand.from_example("allegro_right")
    q = hand.configuration(ALLEGRO_JOINTS)
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    tips = [f.tip for f in hand.fingers]
    points = np.array([data.oMf[hand.link_frame_id(t)].translation for t in tips])
    centre = points.mean(axis=0)
    contacts = [Contact(t, p, p - centre, model) for t, p in zip(tips, points, strict=True)]
    grasp = Grasp(hand, q, contacts, joint_stiffness=1.5)
    f = np.zeros(grasp.nc)
    for s in grasp.slices:
        f[s.start + 2] = -5.0
    f += 0.5 * np.random.default_rng(3).normal(size=grasp.nc)
    return grasp, f - np.linalg.pinv(grasp.G) @ grasp.G @ f


@pytest.mark.filterwarnings("ignore:contact forces lie outside the friction cone")  # random forces
@pytest.mark.parametrize("which", ["planar", "allegro"])
def test_zero_twist_returns_the_reference_state(which):
    if which == "planar":
        grasp, forces = planar_grasp(), squeeze(5.0)
    else:
        grasp, forces = allegro_grasp(SoftFinger(0.5, 0.01, stiffness=[300, 300, 500, 0.05]))
    result = QuasiStaticSolver(grasp, forces).solve(np.zeros(6))
    np.testing.assert_allclose(result.q, grasp.q, atol=1e-12)
    np.testing.assert_allclose(result.forces, forces, atol=1e-9 * np.abs(forces).max())
    np.testing.assert_allclose(result.wrench, grasp.G @ forces, atol=1e-9 * np.abs(forces).max())
    assert result.iterations == 1  # the reference already solves the equations
    assert result.residual < 1e-13


def planar_rotation_reference(theta, f):
    """Exact equilibrium of the planar hand with the object turned by θ about z [rad].

    Per finger (both give the same q by symmetry): q_a = w/2 (1 − cos θ) + r_f (1 − cos q_c),
    q_b = −w/2 sin θ − r_f sin q_c; U = ½k_a(q_a − f/k_a)² + ½k_b q_b² + ½k_c q_c², minimised
    over q_c; the moment on the object is −dU_total/dθ = −2 ∂U/∂θ at the minimiser.
    """

    def joints(c):
        qa = W / 2 * (1 - np.cos(theta)) + RF * (1 - np.cos(c))
        qb = -W / 2 * np.sin(theta) - RF * np.sin(c)
        return qa, qb

    def dU_dc(c):
        qa, qb = joints(c)
        return (KA * qa - f) * RF * np.sin(c) - KB * qb * RF * np.cos(c) + KC * c

    c = brentq(dU_dc, -1.0, 1.0, xtol=1e-15, rtol=1e-15)
    qa, qb = joints(c)
    dU_dtheta = (KA * qa - f) * W / 2 * np.sin(theta) - KB * qb * W / 2 * np.cos(theta)
    return np.array([qa, qb, c]), -2 * dU_dtheta


@pytest.mark.parametrize("theta", [0.05, 0.3, -0.5])
def test_a_large_rotation_matches_the_exact_energy_minimum(theta):
    f = 5.0
    result = QuasiStaticSolver(planar_grasp(), squeeze(f)).solve([0, 0, 0, 0, 0, theta])
    q_finger, moment = planar_rotation_reference(theta, f)
    np.testing.assert_allclose(result.q[:3], q_finger, atol=1e-12)
    np.testing.assert_allclose(result.q[3:], q_finger, atol=1e-12)
    assert result.wrench[5] == pytest.approx(moment, rel=1e-9)
    np.testing.assert_allclose(result.wrench[[1, 2, 3, 4]], 0.0, atol=1e-9)
    assert result.residual < 1e-10


@pytest.mark.parametrize(
    "model, scale",
    [
        (PointContact(0.5), 0.3),  # rigid tips: 0.6 mm, 0.01 rad double the largest force
        (PointContact(0.5, stiffness=[300.0, 300.0, 500.0]), 1.0),
    ],
)
def test_a_large_allegro_motion_satisfies_the_equilibrium_conditions(model, scale):
    """Twist up to 3 mm and 0.05 rad; checked with Pinocchio here, not the solver's code.

    Each finger contact frame F sits at the moved object point up to the fingertip
    compliance, R_Fᵗ (p_F − p_O) = Kc⁻¹ (λ − λ₀); the springs balance the forces applied at
    the object points, Kq (q − q_ref) + Σ J_lᵗ f + J_aᵗ ((p_O − p_F) × f) = 0; and the wrench
    is the sum of the forces and their moments about the moved O.
    """
    grasp, forces = allegro_grasp(model)
    twist = scale * np.array([0.002, -0.001, 0.0015, 0.03, -0.02, 0.03])
    result = QuasiStaticSolver(grasp, forces).solve(twist)
    assert result.residual < 1e-10

    model_, data = grasp.model, grasp.model.createData()
    pin.computeJointJacobians(model_, data, result.q)
    pin.updateFramePlacements(model_, data)
    origin = grasp.object_origin + twist[:3]
    R = so3_exp(twist[3:])
    Kq = grasp.joint_stiffness
    q_ref = pin.integrate(model_, grasp.q, np.linalg.solve(Kq, grasp.J.T @ forces))
    torque = Kq @ pin.difference(model_, q_ref, result.q)
    wrench = np.zeros(6)
    for c, s, fid in zip(grasp.contacts, grasp.slices, grasp.frame_ids, strict=True):
        placement = data.oMf[fid]
        p_object = origin + R @ (c.point - grasp.object_origin)
        gap = placement.rotation.T @ (placement.translation - p_object)
        np.testing.assert_allclose(
            gap, c.model.compliance() @ (result.forces[s] - forces[s]), atol=1e-13
        )
        force = placement.rotation @ result.forces[s]  # finger on object, world axes
        J = pin.getFrameJacobian(model_, data, fid, pin.LOCAL_WORLD_ALIGNED)
        torque += J[:3].T @ force + J[3:].T @ np.cross(p_object - placement.translation, force)
        wrench += np.concatenate([force, np.cross(p_object - origin, force)])
    np.testing.assert_allclose(torque, 0.0, atol=1e-10 * np.abs(grasp.J.T @ forces).max())
    np.testing.assert_allclose(result.wrench, wrench, atol=1e-10 * np.abs(forces).max())
    # the motion is large: the forces changed far beyond the linear-regime rounding
    assert np.abs(result.forces - forces).max() > 0.1 * np.abs(forces).max()
    assert all(-result.forces[s.start + 2] > 0 for s in grasp.slices)  # every tip still presses


def test_a_rigidly_blocked_motion_does_not_converge():
    solver = QuasiStaticSolver(planar_grasp(), squeeze(5.0))
    with pytest.raises(ConvergenceError, match=r"did not converge.*rigidly blocked"):
        solver.solve([0, 0, 1e-3, 0, 0, 0])  # z: no joint moves the tips out of the plane


@pytest.mark.parametrize("bad", [[np.nan, 0, 0, 0, 0, 0], [0, 0, 0, np.inf, 0, 0]])
def test_a_non_finite_twist_is_an_error(bad):
    with pytest.raises(InvalidInputError, match="object twist must be finite"):
        QuasiStaticSolver(planar_grasp(), squeeze(5.0)).solve(bad)


def test_a_twist_of_the_wrong_shape_is_an_error():
    solver = QuasiStaticSolver(planar_grasp(), squeeze(5.0))
    with pytest.raises(InvalidInputError, match=r"object twist must have shape \(6,\)"):
        solver.solve(np.zeros(3))
    with pytest.raises(InvalidInputError, match=r"directions must have shape \(6, k\)"):
        solver.wrench_jacobian(np.zeros((3, 2)))


def test_no_directions_give_an_empty_jacobian():
    # a grasp that blocks every motion rigidly leaves no direction to differentiate along
    solver = QuasiStaticSolver(planar_grasp(), squeeze(5.0))
    assert solver.wrench_jacobian(np.zeros((6, 0))).shape == (6, 0)


@pytest.mark.parametrize("step", [0.0, -1e-6, np.nan, "1e-6"])
def test_a_bad_step_is_an_error(step):
    solver = QuasiStaticSolver(planar_grasp(), squeeze(5.0))
    with pytest.raises(InvalidInputError, match="step"):
        solver.wrench_jacobian(np.eye(6)[:, :1], step=step)
