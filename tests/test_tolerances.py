"""The shared tolerances and the force-balance rule (graspin.tolerances)."""

import numpy as np
import pytest

from graspin import Contact, Grasp, PointContact, UnbalancedForcesError
from graspin.tolerances import (
    DEFAULT_BALANCE_TOL,
    MIN_LINK_SIZE,
    balance_residual,
    forces_balance,
    pulling_threshold,
)

W = 0.05  # the two-finger hand's object width [m]


@pytest.fixture
def squeeze_grasp(two_finger):
    contacts = [
        Contact("left_tip", [-W / 2, 0, 0], [-1, 0, 0], PointContact(0.5, stiffness=1e3)),
        Contact("right_tip", [W / 2, 0, 0], [1, 0, 0], PointContact(0.5, stiffness=1e3)),
    ]
    return Grasp(two_finger, two_finger.neutral(), contacts, joint_stiffness=1.0)


def test_the_scales_are_the_summed_forces_and_those_times_the_grasp_size():
    G = np.hstack([np.eye(6)[:, :3], np.eye(6)[:, :3]])
    f = np.array([1.0, 0.0, -2.0, -1.0, 0.0, 2.0])
    w = np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.25])
    residual, scale_f, scale_m = balance_residual(G, f, w, 0.1)
    np.testing.assert_array_equal(residual, G @ f + w)
    assert scale_f == 6.5  # Σ|f| + Σ|W_ext,force|
    assert scale_m == pytest.approx(6.5 * 0.1 + 0.25)  # s_f L + Σ|W_ext,moment|


def test_force_and_moment_residuals_are_judged_separately():
    zero = np.zeros(6)
    assert forces_balance(zero, 0.0, 0.0, DEFAULT_BALANCE_TOL)  # nothing at all balances
    force = np.array([1e-7, 0, 0, 0, 0, 0])
    moment = np.array([0, 0, 0, 0, 0, 1e-7])
    assert forces_balance(force, 1.0, 1.0, 1e-6)
    assert not forces_balance(force, 0.01, 100.0, 1e-6)  # a large moment scale does not help
    assert not forces_balance(moment, 100.0, 0.01, 1e-6)
    assert pulling_threshold(2.0, 1e-6) == -2e-6


def test_grasp_contact_forces_applies_the_rule(squeeze_grasp):
    grasp = squeeze_grasp
    f = np.array([0.0, 0.0, -2.0, 0.0, 0.0, -2.0])  # both fingers press 2 N along x
    np.testing.assert_array_equal(grasp.contact_forces(f), f)
    assert grasp.link_size == pytest.approx(W / 2) and grasp.link_size >= MIN_LINK_SIZE
    # a net force of 6e-6 N against a force scale of 4 N: beyond 1e-6 relative, within 1e-5
    g = f + np.array([0.0, 0.0, 6e-6, 0.0, 0.0, 0.0])
    residual, scale_f, scale_m = balance_residual(grasp.G, g, np.zeros(6), grasp.link_size)
    assert not forces_balance(residual, scale_f, scale_m, DEFAULT_BALANCE_TOL)
    with pytest.raises(UnbalancedForcesError, match="do not balance"):
        grasp.contact_forces(g)
    assert forces_balance(residual, scale_f, scale_m, 1e-5)
    grasp.contact_forces(g, balance_tol=1e-5)
