"""ForceLimits and the constraint families: validation, row order, and their own diagnoses."""

import numpy as np
import pytest

from graspin import ForceLimits, InfeasibleError, InvalidInputError, PlanarLimits
from graspin.contacts.contact import Contact
from graspin.contacts.friction import linearized_cone
from graspin.contacts.models import PlanarContact, PointContact, SoftFinger
from graspin.forces.limits import (
    FrictionCones,
    MinimumNormalForce,
    TaskWrenches,
    TorqueLimits,
    stack_rows,
    torque_limit_vector,
)
from graspin.forces.selection import build_internal_force_qp, select_internal_forces
from graspin.forces.task_wrenches import select_internal_forces_for_wrenches, wrench_box_vertices
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.hands.synthetic import cartesian_fingers_urdf

R = 0.05  # half-size of the square held by Cartesian fingers [m]


def square_grip(models, n_fingers=4):
    """Cartesian fingers on the faces of a square of half-size R, O at its centre."""
    points = np.array([[R, 0, 0], [-R, 0, 0], [0, R, 0], [0, -R, 0]])[:n_fingers]
    normals = points / R
    hand = Hand.from_xml(cartesian_fingers_urdf(points, normals, axes="nlm"))
    contacts = [
        Contact(f"finger{i}_tip", p, n, m)
        for i, (p, n, m) in enumerate(zip(points, normals, models))
    ]
    return Grasp(
        hand,
        hand.neutral(),
        contacts,
        joint_stiffness=np.tile([2000.0, 1000.0, 1000.0], n_fingers),
        object_origin=np.zeros(3),
    )


MIXED = [PointContact(0.5), SoftFinger(0.5, 0.01), PlanarContact(0.8), PointContact(0.3)]


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(min_normal=-1.0), "min_normal"),
        (dict(min_normal="1"), "min_normal"),
        (dict(min_normal=1.0, facets=2), "facets"),
        (dict(min_normal=1.0, facets=8.0), "facets"),
        (dict(min_normal=1.0, friction_scale=0.0), "friction_scale"),
        (dict(min_normal=1.0, friction_scale=1.5), "friction_scale"),
        (dict(min_normal=1.0, torque_limits="effort"), "torque_limits"),
        (dict(min_normal=1.0, torque_limits=[1.0, 0.0]), "torque_limits must be > 0"),
        (dict(min_normal=1.0, torque_limits=[[1.0]]), "torque_limits"),
        (dict(min_normal=1.0, planar=(0.01, 0.02)), "planar"),
    ],
)
def test_force_limits_refuse_bad_values_at_construction_naming_them(kwargs, name):
    with pytest.raises(InvalidInputError, match=name):
        ForceLimits(**kwargs)


def test_force_limits_are_frozen_values_and_store_arrays_as_tuples():
    limits = ForceLimits(min_normal=1, torque_limits=np.array([5.0, np.inf]))
    assert limits.min_normal == 1.0 and isinstance(limits.min_normal, float)
    assert limits.torque_limits == (5.0, np.inf)
    assert limits == ForceLimits(min_normal=1.0, torque_limits=[5.0, np.inf])
    with pytest.raises(AttributeError):
        limits.min_normal = 2.0
    assert ForceLimits(min_normal=0.5, torque_limits=3).torque_limits == 3.0


def test_the_number_of_torque_limits_is_checked_against_the_hand():
    grasp = square_grip(MIXED)
    with pytest.raises(InvalidInputError, match="torque_limits must have 12 entries"):
        build_internal_force_qp(grasp, limits=ForceLimits(min_normal=1.0, torque_limits=[1.0] * 3))
    np.testing.assert_array_equal(torque_limit_vector(grasp, 2.0), np.full(12, 2.0))


def test_a_selection_without_force_limits_says_what_to_pass():
    with pytest.raises(InvalidInputError, match=r"limits must be a graspin.ForceLimits"):
        select_internal_forces(square_grip(MIXED), limits={"min_normal": 1.0})


def test_the_qp_stacks_each_contacts_rows_together_then_the_joints():
    grasp = square_grip(MIXED)
    planar = PlanarLimits(torsion_mu=0.01, half_sizes=(0.01, 0.005))
    limits = ForceLimits(min_normal=0.5, torque_limits=50.0, planar=planar)
    problem = build_internal_force_qp(grasp, limits=limits)
    expected = []
    for i, c in enumerate(grasp.contacts):
        cone = linearized_cone(c.model, planar=planar)
        expected += [("cone", i)] * len(cone.labels) + [("normal", i)]
    expected += [("torque", j) for j in range(grasp.hand.nv)]
    assert list(zip(problem.row_family, problem.row_contact)) == expected
    assert [type(f) for f in problem.families] == [FrictionCones, MinimumNormalForce, TorqueLimits]
    assert problem.limits is limits
    # each family's rows are its own block of the stack, values unchanged
    cones, normal, torques = problem.families
    for family, kind in ((cones, "cone"), (normal, "normal"), (torques, "torque")):
        rows = family.rows()
        mask = np.array(problem.row_family) == kind
        np.testing.assert_array_equal(problem.C[mask], rows.C)
        np.testing.assert_array_equal(problem.u[mask], np.clip(rows.u, -1e20, 1e20))


def test_task_wrench_rows_repeat_the_nominal_stack_shifted_by_each_offset():
    grasp = square_grip([PointContact(0.5)] * 4)
    limits = ForceLimits(min_normal=0.5, torque_limits=100.0)
    offsets = np.random.default_rng(0).normal(size=(3, grasp.nc))
    problem = build_internal_force_qp(grasp, limits=limits, task_offsets=offsets)
    nominal = [f for f in problem.families if not isinstance(f, TaskWrenches)]
    tasks = problem.families[-1]
    assert isinstance(tasks, TaskWrenches)
    for k, o in enumerate(offsets):
        shifted = stack_rows(nominal, o, k)
        mask = np.array(problem.row_task) == k
        np.testing.assert_array_equal(problem.C[mask], shifted.C)
        # l ≤ C(f + o) ≤ u in f: the bounds move by C o
        base = stack_rows(nominal, np.zeros(grasp.nc), -1)
        finite = np.isfinite(base.u)
        np.testing.assert_allclose(shifted.u[finite], base.u[finite] - (base.C @ o)[finite])


def test_a_torque_limit_diagnosis_names_the_joints_and_by_how_much():
    grasp = square_grip([PointContact(0.5)] * 4)
    # every finger's normal joint must push 150 N against a limit of 100 N
    with pytest.raises(InfeasibleError) as err:
        select_internal_forces(grasp, limits=ForceLimits(min_normal=150.0, torque_limits="urdf"))
    message = str(err.value)
    assert message.startswith("infeasible: joint torque limits:")
    assert "; at best joint finger0_n by 50 N·m (or N)" in message


def test_a_minimum_normal_force_diagnosis_names_the_contact():
    single = square_grip([PointContact(0.5)], n_fingers=1)
    with pytest.raises(InfeasibleError, match=r"minimum normal force: .*; at best contact 0 short "
                       r"of 1 N by 1 N"):  # fmt: skip
        select_internal_forces(single, limits=ForceLimits(min_normal=1.0))


def test_a_friction_cone_diagnosis_gives_the_wrench_left_unbalanced():
    grasp = square_grip([PointContact(0.0)] * 4)
    with pytest.raises(InfeasibleError, match=r"friction cones: .*at best the wrench \[ *0\. +0\. "
                       r"+-1\. +0\. +0\. +0\.\] \[N; N·m\] stays unbalanced"):  # fmt: skip
        select_internal_forces(grasp, [0, 0, -1.0, 0, 0, 0], limits=ForceLimits(min_normal=1.0))


def test_a_task_wrench_diagnosis_names_the_task_and_the_row():
    grasp = square_grip([PointContact(0.5)] * 4)
    box = wrench_box_vertices([-200, -200, 0, 0, 0, 0], [200, 200, 0, 0, 0, 0])
    limits = ForceLimits(min_normal=0.5, torque_limits=100.0)
    with pytest.raises(InfeasibleError, match=r"task wrenches: .*; at best task wrench \d: joint "):
        select_internal_forces_for_wrenches(grasp, box, limits=limits)
