"""Internal-force selection by QP: closed forms, a second solver, infeasibility, task wrenches."""

import numpy as np
import pinocchio as pin
import pytest
import quadprog
from scipy.optimize import linprog

import graspin
from graspin.contacts.contact import Contact
from graspin.contacts.friction import friction_used
from graspin.contacts.models import PlanarContact, PointContact, SoftFinger
from graspin.exceptions import InfeasibleError
from graspin.forces.limits import ForceLimits
from graspin.forces.selection import build_internal_force_qp, select_internal_forces
from graspin.forces.slip import passive_slip
from graspin.forces.task_wrenches import select_internal_forces_for_wrenches, wrench_box_vertices
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.hands.synthetic import cartesian_fingers_urdf

TIP_RADIUS = 0.012  # [m]
MIXED = [PointContact(0.5), SoftFinger(0.5, 0.01), PlanarContact(0.8), PointContact(0.3)]
R = 0.05  # half-size of the square held by Cartesian fingers [m]
KN, KL = 2000.0, 1000.0  # normal and lateral finger stiffness [N/m]


def square_grip(mu=0.5, n_fingers=4, model=PointContact):
    """Cartesian fingers on the faces of a square of half-size R, O at its centre."""
    points = np.array([[R, 0, 0], [-R, 0, 0], [0, R, 0], [0, -R, 0]])[:n_fingers]
    normals = points / R
    hand = Hand.from_xml(cartesian_fingers_urdf(points, normals, axes="nlm"))
    contacts = [
        Contact(f"finger{i}_tip", p, n, model(mu)) for i, (p, n) in enumerate(zip(points, normals))
    ]
    return Grasp(
        hand,
        hand.neutral(),
        contacts,
        joint_stiffness=np.tile([KN, KL, KL], n_fingers),
        object_origin=np.zeros(3),
    )


def allegro_grasp(hand, seed=1, models=MIXED):
    lo, hi = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    q = lo + (hi - lo) * np.random.default_rng(seed).uniform(0.25, 0.75, hand.nq)
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    tips = np.array(
        [data.oMf[hand.model.getFrameId(f.tip, pin.BODY)].translation for f in hand.fingers]
    )
    centre = tips.mean(axis=0)
    contacts = []
    for finger, p, model in zip(hand.fingers, tips, models, strict=True):
        n = (p - centre) / np.linalg.norm(p - centre)
        contacts.append(Contact(finger.tip, p - TIP_RADIUS * n, n, model))
    return Grasp(hand, q, contacts, joint_stiffness=2.0)


def quadprog_forces(problem):
    """The same QP solved by quadprog (Goldfarb–Idnani): min ½fᵗHf + gᵗf."""
    big = 1e19
    lower, upper = problem.l > -big, problem.u < big
    M = np.vstack([problem.A, problem.C[lower], -problem.C[upper]]).T
    c = np.concatenate([problem.b, problem.l[lower], -problem.u[upper]])
    return quadprog.solve_qp(
        np.array(problem.H), -np.array(problem.g), M, c, meq=problem.A.shape[0]
    )[0]


def assert_feasible(grasp, result, external_wrench, min_normal, tol=1e-9):
    f = result.forces
    residual = grasp.G @ f + external_wrench
    assert np.linalg.norm(residual) <= tol * (np.abs(f).sum() + np.abs(external_wrench).sum())
    problem = result.problem
    Cf = problem.C @ f
    assert np.all(Cf <= problem.u + tol * problem.scale)
    assert np.all(Cf >= problem.l - tol * problem.scale)
    assert np.all(result.normal_forces >= min_normal * (1 - tol))
    assert np.all(result.alpha <= 1 + 1e-9)


def test_a_square_held_against_gravity_squeezes_just_enough_for_the_inscribed_pyramid():
    grasp = square_grip(mu=0.5)
    weight = 2.0  # [N] along −z; each face carries a quarter along its m axis (±z)
    w_ext = np.array([0, 0, -weight, 0, 0, 0])
    result = select_internal_forces(grasp, w_ext, limits=ForceLimits(min_normal=0.1, facets=8))
    assert result.status == "solved"
    assert_feasible(grasp, result, w_ext, 0.1)
    # the tangential load along m faces facet 2 of 8: |f_m| ≤ μ cos(π/8) f_n
    expected = weight / 4 / (0.5 * np.cos(np.pi / 8))
    np.testing.assert_allclose(result.normal_forces, expected, rtol=1e-8)
    np.testing.assert_allclose(result.alpha, np.cos(np.pi / 8), rtol=1e-8)
    np.testing.assert_allclose(result.friction_margin, 1 - result.alpha)
    np.testing.assert_allclose(result.torques, grasp.J.T @ result.forces)


def test_with_no_load_every_contact_presses_with_the_minimum():
    grasp = square_grip()
    result = select_internal_forces(grasp, limits=ForceLimits(min_normal=1.5))
    np.testing.assert_allclose(result.normal_forces, 1.5, rtol=1e-9)
    np.testing.assert_allclose(result.alpha, 0.0, atol=1e-9)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_allegro_optimum_agrees_with_quadprog(seed, allegro):
    grasp = allegro_grasp(allegro, seed)
    w_ext = np.array([0.3, -0.2, -1.0, 0.01, 0.0, 0.005])
    result = select_internal_forces(grasp, w_ext, limits=ForceLimits(min_normal=0.5, facets=6))
    assert_feasible(grasp, result, w_ext, 0.5)
    reference = quadprog_forces(result.problem)
    np.testing.assert_allclose(
        result.forces, reference, rtol=0, atol=1e-6 * np.abs(reference).max()
    )


def test_the_sum_of_normal_forces_agrees_with_highs(allegro):
    grasp = allegro_grasp(allegro, 4, models=[PointContact(0.6)] * 4)
    w_ext = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
    result = select_internal_forces(
        grasp, w_ext, limits=ForceLimits(min_normal=0.2), objective="sum_normal"
    )
    assert_feasible(grasp, result, w_ext, 0.2)
    p = result.problem
    big = 1e19
    lower, upper = p.l > -big, p.u < big
    ref = linprog(
        p.g,
        A_ub=np.vstack([p.C[upper], -p.C[lower]]),
        b_ub=np.concatenate([p.u[upper], -p.l[lower]]),
        A_eq=p.A,
        b_eq=p.b,
        bounds=[(None, None)] * grasp.nc,
        method="highs",
    )
    assert ref.status == 0
    assert abs(result.objective - ref.fun) <= 1e-6 * abs(ref.fun)
    assert np.isclose(result.objective, result.normal_forces.sum())


def test_the_sum_of_normal_forces_is_an_lp_solved_by_highs_and_its_tie_broken_by_symmetry():
    from graspin.forces.lp import LPSolution

    grasp = square_grip(mu=0.5)
    w_ext = np.array([0, 0, -1.0, 0, 0, 0])  # 1 N down, well inside the pyramids
    result = select_internal_forces(
        grasp, w_ext, limits=ForceLimits(min_normal=1.0), objective="sum_normal"
    )
    assert isinstance(result.qp, LPSolution) and result.status == "solved"
    assert result.qp.dual_residual < 1e-12
    assert_feasible(grasp, result, w_ext, 1.0)
    # every contact at the minimum, Σ f_n = 4 N; any split of the weight among the four faces
    # is optimal (the LP's vertex is one of them, by rounding): the least-squeeze one is the
    # symmetric split, a quarter along each face's m axis (±z)
    assert result.qp.objective == pytest.approx(4.0, rel=1e-12)
    np.testing.assert_allclose(result.normal_forces, 1.0, rtol=1e-9)
    np.testing.assert_allclose(np.abs(result.forces.reshape(4, 3)), [[0, 0.25, 1]] * 4, atol=1e-9)


def test_an_infeasible_sum_of_normal_forces_names_the_family():
    grasp = square_grip(mu=0.0)
    with pytest.raises(InfeasibleError, match="friction cones"):
        select_internal_forces(
            grasp, [0, 0, -1.0, 0, 0, 0], limits=ForceLimits(min_normal=1.0), objective="sum_normal"
        )
    with pytest.raises(InfeasibleError, match="joint torque limits"):
        select_internal_forces(
            square_grip(),
            limits=ForceLimits(min_normal=150.0, torque_limits="urdf"),
            objective="sum_normal",
        )


def test_soft_finger_and_planar_limits_hold_and_torque_limits_bind(allegro):
    grasp = allegro_grasp(allegro, 2)
    w_ext = np.array([0.0, 0.0, -2.0, 0.0, 0.02, 0.0])
    free = select_internal_forces(grasp, w_ext, limits=ForceLimits(min_normal=0.5))
    # a limit just below the free optimum's largest torque binds (at 0.97 it is infeasible)
    tau = 0.995 * np.abs(free.torques).max()
    limited = select_internal_forces(
        grasp, w_ext, limits=ForceLimits(min_normal=0.5, torque_limits=tau)
    )
    assert_feasible(grasp, limited, w_ext, 0.5)
    assert np.abs(limited.torques).max() <= tau * (1 + 1e-9)
    assert limited.objective >= free.objective - 1e-12
    soft = grasp.slices[1]
    assert abs(limited.forces[soft][3]) <= 0.01 * limited.normal_forces[1] * (1 + 1e-9)


def test_urdf_torque_limits_come_from_the_effort_limits(allegro):
    grasp = allegro_grasp(allegro, 3)
    problem = build_internal_force_qp(
        grasp, limits=ForceLimits(min_normal=0.1, torque_limits="urdf")
    )
    rows = [i for i, fam in enumerate(problem.row_family) if fam == "torque"]
    np.testing.assert_allclose(problem.u[rows], allegro.model.effortLimit)
    np.testing.assert_allclose(problem.C[rows], grasp.J.T)


def test_a_warm_start_gives_the_same_answer(allegro):
    grasp = allegro_grasp(allegro, 5)
    w_ext = np.array([0.1, 0.0, -1.0, 0.0, 0.0, 0.0])
    cold = select_internal_forces(grasp, w_ext, limits=ForceLimits(min_normal=0.5))
    warm = select_internal_forces(grasp, w_ext, limits=ForceLimits(min_normal=0.5), warm_start=cold)
    np.testing.assert_allclose(warm.forces, cold.forces, rtol=0, atol=1e-9)
    assert warm.iterations <= cold.iterations
    again = build_internal_force_qp(grasp, w_ext, limits=ForceLimits(min_normal=0.5)).solve()
    np.testing.assert_allclose(again.x, cold.qp.x, atol=1e-12)


def test_a_wrench_no_contact_transmits_is_infeasible_at_equilibrium():
    grasp = square_grip(n_fingers=2)  # two opposed point contacts: no moment about their line
    with pytest.raises(InfeasibleError, match="equilibrium"):
        select_internal_forces(grasp, [0, 0, 0, 0.1, 0, 0], limits=ForceLimits(min_normal=1.0))


def test_weight_on_frictionless_contacts_is_infeasible_for_the_cones():
    grasp = square_grip(mu=0.0)
    with pytest.raises(InfeasibleError, match="friction cones"):
        select_internal_forces(grasp, [0, 0, -1.0, 0, 0, 0], limits=ForceLimits(min_normal=1.0))


def test_a_minimum_normal_force_beyond_the_torque_limits_is_infeasible():
    grasp = square_grip()
    with pytest.raises(InfeasibleError, match="joint torque limits"):
        select_internal_forces(
            grasp, limits=ForceLimits(min_normal=150.0, torque_limits="urdf")
        )  # effort 100 N
    # a single finger cannot press at all without pushing the object away
    single = square_grip(n_fingers=1)
    with pytest.raises(InfeasibleError, match="minimum normal force"):
        select_internal_forces(single, limits=ForceLimits(min_normal=1.0))


def test_task_wrench_forces_keep_every_box_vertex_inside_the_cones():
    grasp = square_grip(mu=0.5)
    box = wrench_box_vertices([-1, -1, 0, 0, 0, -0.02], [1, 1, 0, 0, 0, 0.02])
    assert box.shape == (8, 6)
    tasks = select_internal_forces_for_wrenches(
        grasp, box, limits=ForceLimits(min_normal=0.5, facets=8)
    )
    nominal = tasks.nominal.forces
    worst = np.inf
    for w in box:
        # the passive hand's first slip along the vertex (structural model, same pyramid)
        slip = passive_slip(grasp, nominal, w, geometric=False, cone="pyramid", facets=8)
        assert slip.load >= 1 - 1e-8
        worst = min(worst, slip.load)
        np.testing.assert_allclose(
            tasks.task_forces[list(map(tuple, box)).index(tuple(w))],
            nominal + tasks.response @ w,
        )
    assert abs(worst - 1.0) < 1e-7  # some vertex is at its limit: no more squeeze than needed
    assert np.all(tasks.task_alpha <= 1 + 1e-9)
    plain = select_internal_forces(grasp, limits=ForceLimits(min_normal=0.5))
    assert tasks.nominal.objective > plain.objective


def test_task_wrenches_with_geometric_terms_converge_and_hold():
    grasp = square_grip(mu=0.5)
    box = wrench_box_vertices([-1, -1, 0, 0, 0, 0], [1, 1, 0, 0, 0, 0])
    tasks = select_internal_forces_for_wrenches(
        grasp, box, limits=ForceLimits(min_normal=0.5), geometric=True
    )
    for w in box:
        slip = passive_slip(grasp, tasks.nominal.forces, w, geometric=True, cone="pyramid")
        assert slip.load >= 1 - 1e-7


def test_task_wrenches_along_an_unresisted_motion_are_infeasible():
    grasp = square_grip(n_fingers=2)
    with pytest.raises(InfeasibleError, match="does not resist"):
        select_internal_forces_for_wrenches(
            grasp, [[0, 0, 0, 0.1, 0, 0]], limits=ForceLimits(min_normal=1.0)
        )


def test_friction_used_matches_the_reported_alpha(allegro):
    grasp = allegro_grasp(allegro, 6)
    result = select_internal_forces(
        grasp, [0, 0, -1.0, 0, 0, 0], limits=ForceLimits(min_normal=0.3)
    )
    for c, s, a in zip(grasp.contacts, grasp.slices, result.alpha):
        assert a == friction_used(c.model, result.forces[s])


def test_the_most_stable_squeeze_of_two_fingers_is_the_gentlest_one_friction_allows():
    # Cutkosky & Wright, Section 2.4.2: across the grip the stiffness is 2r(k_l r − f_n)
    from graspin.forces.stability import select_stable_internal_forces, stability_margin

    grasp = square_grip(mu=0.5, n_fingers=2)
    w_ext = np.array([0, -2.0, 0, 0, 0, 0])  # carried tangentially along l = ±y
    result = select_stable_internal_forces(
        grasp, w_ext, limits=ForceLimits(min_normal=0.5), max_normal=30.0
    )
    fn = 1.0 / (0.5 * np.cos(np.pi / 8))
    np.testing.assert_allclose(-result.forces[[2, 5]], fn, rtol=1e-8)
    # rotations count at the grasp size L = R: 2R(k_l R − f_n)/R² [N/m]
    assert np.isclose(result.margin, 2 * KL - 2 * fn / R, rtol=1e-9)
    assert np.isclose(stability_margin(grasp, result.forces, external_wrench=w_ext), result.margin)


def test_the_most_stable_internal_forces_beat_every_sampled_feasible_choice():
    from graspin.forces.stability import select_stable_internal_forces, stability_margin

    points = np.array([[0.04, 0.01, 0], [-0.03, 0.035, 0], [-0.01, -0.05, 0]])
    normals = np.array([[1.0, 0.3, 0], [-0.6, 1.0, 0], [0.2, -1.0, 0]])
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    hand = Hand.from_xml(cartesian_fingers_urdf(points, normals, axes="nlm"))
    contacts = [
        Contact(f"finger{i}_tip", p, n, PointContact(0.6))
        for i, (p, n) in enumerate(zip(points, normals))
    ]
    grasp = Grasp(
        hand,
        hand.neutral(),
        contacts,
        joint_stiffness=np.tile([KN, KL, KL], 3),
        object_origin=np.zeros(3),
    )
    w_ext = np.array([0, 0, -3.0, 0, 0, 0])
    result = select_stable_internal_forces(
        grasp, w_ext, limits=ForceLimits(min_normal=0.5), max_normal=20.0
    )
    assert result.margin > result.start_margin  # the gentlest forces are not the most stable
    p = result.start.problem
    upper = np.array(p.u)
    upper[[k for k, fam in enumerate(p.row_family) if fam == "normal"]] = 20.0
    Cf = p.C @ result.forces
    assert np.all(Cf <= upper + 1e-9 * p.scale) and np.all(Cf >= p.l - 1e-9 * p.scale)
    assert np.linalg.norm(grasp.G @ result.forces + w_ext) < 1e-9
    N = np.linalg.svd(grasp.G)[2][6:].T  # internal forces
    rng = np.random.default_rng(0)
    sampled = 0
    for _ in range(1500):
        f = result.forces + N @ rng.normal(size=N.shape[1]) * rng.uniform(0, 10)
        if np.all(p.C @ f <= upper) and np.all(p.C @ f >= p.l):
            sampled += 1
            assert stability_margin(grasp, f, external_wrench=w_ext) <= result.margin + 1e-9
    assert sampled > 50


def test_a_friction_scale_leaves_the_asked_friction_margin():
    grasp = square_grip(mu=0.5)
    w_ext = np.array([0, 0, -2.0, 0, 0, 0])
    result = select_internal_forces(
        grasp, w_ext, limits=ForceLimits(min_normal=0.1, friction_scale=0.8)
    )
    expected = 2.0 / 4 / (0.8 * 0.5 * np.cos(np.pi / 8))
    np.testing.assert_allclose(result.normal_forces, expected, rtol=1e-8)
    np.testing.assert_allclose(result.friction_margin, 1 - 0.8 * np.cos(np.pi / 8), rtol=1e-8)


def test_the_task_wrench_optimum_agrees_with_quadprog(allegro):
    grasp = allegro_grasp(allegro, 2, models=[PointContact(0.6)] * 4)
    grasp = Grasp(grasp.hand, grasp.q, grasp.contacts, joint_stiffness=2.0)
    box = wrench_box_vertices([-0.2, -0.2, -0.2, 0, 0, 0], [0.2, 0.2, 0.2, 0, 0, 0])
    tasks = select_internal_forces_for_wrenches(
        grasp, box, [0, 0, -1.0, 0, 0, 0], limits=ForceLimits(min_normal=0.5)
    )
    reference = quadprog_forces(tasks.nominal.problem)
    np.testing.assert_allclose(
        tasks.nominal.forces, reference, rtol=0, atol=1e-6 * np.abs(reference).max()
    )
    assert np.all(tasks.task_alpha <= 1 + 1e-9)


def test_task_wrenches_too_large_for_the_torque_limits_are_infeasible():
    grasp = square_grip(mu=0.5)
    # ±200 N moves the square 33 mm: a face along the load gains 67 N, and to hold 33 N
    # tangentially under the crosswise load it needs 72 N of squeeze: 139 N > 100 N
    box = wrench_box_vertices([-200, -200, 0, 0, 0, 0], [200, 200, 0, 0, 0, 0])
    select_internal_forces(
        grasp, limits=ForceLimits(min_normal=0.5, torque_limits=100.0)
    )  # nominally fine
    with pytest.raises(InfeasibleError, match="task wrenches"):
        select_internal_forces_for_wrenches(
            grasp, box, limits=ForceLimits(min_normal=0.5, torque_limits=100.0)
        )


def test_the_example_prints_values_next_to_their_closed_forms(capsys):
    import runpy
    from pathlib import Path

    path = Path(__file__).parents[1] / "examples" / "internal_forces.py"
    runpy.run_path(str(path), run_name="__main__")
    out = capsys.readouterr().out
    assert "m_e,max = 0.240000 N·m   (k_θ μ f_n / (k_l r) = 0.240000)" in out
    assert "f_e,max = 7.200000 N     (k_q μ f_n / k_l = 7.200000)" in out
    assert "[1.352990 1.352990 1.352990 1.352990] N   (w / (4 μ cos(π/8)) = 1.352990)" in out


def test_graspin_select_internal_forces_is_the_qp_selection(allegro):
    grasp = allegro_grasp(allegro)
    weight = np.array([0.0, 0.0, -0.5, 0.0, 0.0, 0.0])
    by_method = graspin.select_internal_forces(grasp, weight, limits=ForceLimits(min_normal=0.5))
    by_function = select_internal_forces(grasp, weight, limits=ForceLimits(min_normal=0.5))
    np.testing.assert_allclose(by_method.forces, by_function.forces, atol=1e-9)
    assert_feasible(grasp, by_method, weight, 0.5)
