"""Friction pyramids and the used fraction of friction, against the exact cones by hand."""

import numpy as np
import pytest

from graspin.contacts.friction import PlanarLimits, friction_used, linearized_cone, normal_force
from graspin.contacts.models import PlanarContact, PointContact, SoftFinger
from graspin.exceptions import InvalidInputError


@pytest.mark.parametrize("facets", [3, 4, 8, 13])
def test_pyramid_edges_lie_on_the_exact_cone_and_its_faces_touch_the_inscribed_circle(facets):
    mu, fn = 0.7, 2.0
    cone = linearized_cone(PointContact(mu), facets=facets)
    assert cone.matrix.shape == (facets, 3)
    for k in range(facets):
        edge = (2 * k + 1) * np.pi / facets  # between facets k and k+1
        lam = np.array([mu * fn * np.cos(edge), mu * fn * np.sin(edge), -fn])
        values = cone.matrix @ lam
        assert np.all(values <= 1e-12)
        assert np.sum(np.abs(values) < 1e-12) == 2  # on two faces: an edge
        face = 2 * np.pi * k / facets  # the middle of facet k, at the apothem
        apothem = mu * fn * np.cos(np.pi / facets)
        mid = np.array([apothem * np.cos(face), apothem * np.sin(face), -fn])
        assert abs((cone.matrix @ mid)[k]) < 1e-12


def test_points_inside_the_pyramid_are_inside_the_cone_and_the_inscribed_circle_is_inside():
    mu, facets = 0.5, 6
    cone = linearized_cone(PointContact(mu), facets=facets)
    rng = np.random.default_rng(0)
    for _ in range(500):
        fn = rng.uniform(0.1, 5)
        t = rng.uniform(-mu * fn, mu * fn, 2)
        lam = np.array([t[0], t[1], -fn])
        alpha = friction_used(PointContact(mu), lam)
        assert np.isclose(alpha, np.linalg.norm(t) / (mu * fn))
        if np.all(cone.matrix @ lam <= 0):
            assert alpha <= 1 + 1e-12
        if alpha <= np.cos(np.pi / facets):
            assert np.all(cone.matrix @ lam <= 1e-12)


def test_a_pulling_contact_is_outside_every_pyramid_and_its_alpha_is_infinite():
    cone = linearized_cone(PointContact(0.5), facets=4)
    lam = np.array([0.0, 0.0, 1.0])  # n component positive: the finger pulls
    assert np.any(cone.matrix @ lam > 0)
    assert friction_used(PointContact(0.5), lam) == np.inf
    assert cone.normal_row @ lam == -1.0 == normal_force(PointContact(0.5), lam)


def test_soft_finger_torsion_rows_bound_the_moment_about_the_normal():
    model = SoftFinger(0.5, torsion_mu=0.01)
    cone = linearized_cone(model, facets=4)
    assert cone.labels[-2:] == ("torsion +", "torsion -")
    fn = 3.0
    at_limit = np.array([0.0, 0.0, -fn, 0.01 * fn])
    assert np.isclose((cone.matrix @ at_limit)[-2], 0.0)
    assert (cone.matrix @ (at_limit * [1, 1, 1, 1.001]))[-2] > 0
    assert np.isclose(friction_used(model, at_limit), 1.0)
    # tangential and torsional demands are decoupled: the larger ratio counts
    both = np.array([0.5 * 0.5 * fn, 0.0, -fn, 0.8 * 0.01 * fn])
    assert np.isclose(friction_used(model, both), 0.8)


def test_planar_contacts_bound_their_moments_only_when_limits_are_given():
    model = PlanarContact(0.5)
    plain = linearized_cone(model, facets=4)
    assert plain.matrix.shape == (4, 6)
    assert np.all(plain.matrix[:, 3:] == 0)  # m_l, m_m, m_n unbounded
    limits = PlanarLimits(torsion_mu=0.02, half_sizes=(0.03, 0.01))
    cone = linearized_cone(model, facets=4, planar=limits)
    fn = 2.0
    # centre of pressure at the patch's edge along l: m_m = a f_n
    lam = np.array([0, 0, -fn, 0, 0.03 * fn, 0])
    values = dict(zip(cone.labels, cone.matrix @ lam))
    assert np.isclose(values["tilt m_m +"], 0.0) and values["tilt m_l +"] < 0
    assert np.isclose(friction_used(model, lam, planar=limits), 1.0)
    lam = np.array([0, 0, -fn, 0.5 * 0.01 * fn, 0, 0.25 * 0.02 * fn])
    assert np.isclose(friction_used(model, lam, planar=limits), 0.5)


def test_bad_facet_counts_are_rejected():
    with pytest.raises(InvalidInputError, match="facets"):
        linearized_cone(PointContact(0.5), facets=2)
    with pytest.raises(InvalidInputError, match="facets"):
        linearized_cone(PointContact(0.5), facets=4.5)
    with pytest.raises(InvalidInputError, match="half_sizes"):
        PlanarLimits(half_sizes=(-1.0, 0.0))
