"""The linearised grasp equations (graspin.mechanics.equations): ranks, bases, the two solves."""

import numpy as np
import pytest
from random_hands import random_case

from graspin import Contact, Grasp, PointContact, passive_response
from graspin.mechanics.equations import (
    complement,
    indeterminate_forces,
    null_space,
    numerical_rank,
    reduce_constraints,
)
from graspin.tolerances import RANK_TOL

W = 0.05  # the two-finger hand's object width [m]


def test_the_rank_floor_keeps_a_matrix_of_tiny_entries_from_counting_as_full_rank():
    s = np.array([1e-12, 1e-22])
    assert numerical_rank(s) == 0  # relative to max(σ_max, 1)
    assert numerical_rank(s, floor=0.0) == 1  # purely relative
    assert numerical_rank(np.array([3.0, 3.0 * RANK_TOL])) == 1  # the threshold itself is zero
    assert numerical_rank(np.zeros(0)) == 0


def test_null_space_and_complement_are_orthonormal_and_orthogonal():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((2, 6))
    Z = null_space(A)
    assert Z.shape == (6, 4)
    np.testing.assert_allclose(Z.T @ Z, np.eye(4), atol=1e-14)
    np.testing.assert_allclose(A @ Z, 0.0, atol=1e-14)
    B = complement(A.T)
    np.testing.assert_allclose(B.T @ A.T, 0.0, atol=1e-14)
    np.testing.assert_array_equal(complement(np.zeros((6, 0))), np.eye(6))


def test_rigid_and_feasible_motions_split_the_twists_and_the_kept_rows_are_independent(
    two_finger,
):
    contacts = [
        Contact("left_tip", [-W / 2, 0, 0], [-1, 0, 0], PointContact(0.5)),
        Contact("right_tip", [W / 2, 0, 0], [1, 0, 0], PointContact(0.5)),
    ]
    grasp = Grasp(two_finger, two_finger.neutral(), contacts, joint_stiffness=1.0)
    cons = reduce_constraints(grasp.J, -grasp.G.T, grasp.compliance, grasp.rigid_components)
    basis = np.hstack([cons.rigid, cons.feasible])
    np.testing.assert_allclose(basis.T @ basis, np.eye(6), atol=1e-12)
    assert cons.rigid.shape[1] > 0  # the planar fingers cannot follow out-of-plane motions
    s = np.linalg.svd(cons.Aq, compute_uv=False)
    assert numerical_rank(s) == cons.Aq.shape[0]
    # each finger's joints feel its contact's force: no rigid force change is undetermined
    assert indeterminate_forces(grasp.J, grasp.G, grasp.rigid_components).shape == (grasp.nc, 0)


# random cases whose grasp resists every motion (cases 0 and 5 have rigid or free directions,
# where K⁻¹ exists only on some motions)
@pytest.mark.parametrize("seed", [1, 2, 3, 4, 6, 7])
def test_the_passive_response_moves_the_object_by_the_compliance(seed):
    """δx = K⁻¹ δW_ext: the bordered solve and the Schur complement agree."""
    case = random_case(seed)
    grasp = case.grasp
    stiffness = grasp.stiffness(case.forces, external_wrench=case.external_wrench)
    assert stiffness.rigid.shape[1] == stiffness.free.shape[1] == 0
    response = passive_response(
        grasp, case.forces, external_wrench=case.external_wrench, allow_unresisted=True
    )
    np.testing.assert_allclose(
        response.displacement,
        stiffness.compliance,
        rtol=1e-7,
        atol=1e-9 * np.abs(stiffness.compliance).max(),
    )
