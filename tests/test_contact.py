"""Contacts and contact models: the contact frame, selection matrices, friction, stiffness."""

import numpy as np
import pytest

from graspin import (
    Contact,
    ContactModel,
    InvalidInputError,
    PlanarContact,
    PointContact,
    SoftFinger,
)

# The documented component order is [f_l, f_m, f_n, m_l, m_m, m_n].
DOCUMENTED_INDICES = {
    PointContact: [0, 1, 2],
    SoftFinger: [0, 1, 2, 5],
    PlanarContact: list(range(6)),
}


def make_model(cls, **kwargs):
    return SoftFinger(0.5, 0.01, **kwargs) if cls is SoftFinger else cls(0.5, **kwargs)


@pytest.mark.parametrize("normal", [[0, 0, 3.0], [1, 2, -2], [-1e-3, 0, 0], [0.3, -0.4, 1e-9]])
def test_contact_normal_is_normalised(normal):
    c = Contact("tip", [0.1, 0.2, 0.3], normal, PointContact(0.5))
    np.testing.assert_allclose(c.normal, np.array(normal) / np.linalg.norm(normal), rtol=1e-15)


def test_contact_frame_is_orthonormal_right_handed_with_n_third():
    rng = np.random.default_rng(1)
    normals = np.vstack([np.eye(3), -np.eye(3), rng.normal(size=(50, 3))])
    for normal in normals:
        R = Contact("tip", [0, 0, 0], normal, PointContact(0.5)).rotation
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(R[:, 2], normal / np.linalg.norm(normal), atol=1e-15)
        np.testing.assert_allclose(np.cross(R[:, 0], R[:, 1]), R[:, 2], atol=1e-14)


def test_contact_frame_is_deterministic():
    a = Contact("tip", [0, 0, 0], [0.2, 0.3, 0.9], PointContact(0.5))
    b = Contact("tip", [1, 1, 1], [0.2, 0.3, 0.9], SoftFinger(0.1, 0.0))
    np.testing.assert_array_equal(a.rotation, b.rotation)


def test_tangent_sets_the_first_axis_after_removing_its_normal_part():
    c = Contact("tip", [0, 0, 0], [0, 0, 1], PointContact(0.5), tangent=[1, 1, 5])
    np.testing.assert_allclose(c.rotation[:, 0], [2**-0.5, 2**-0.5, 0], atol=1e-15)
    np.testing.assert_allclose(c.rotation[:, 1], [-(2**-0.5), 2**-0.5, 0], atol=1e-15)  # n × l


def test_tangent_parallel_to_the_normal_is_rejected():
    with pytest.raises(InvalidInputError, match="tangent.*parallel to the normal"):
        Contact("tip", [0, 0, 0], [0, 0, 1], PointContact(0.5), tangent=[0, 0, -2])


def test_contact_arrays_are_read_only():
    c = Contact("tip", [0, 0, 0], [0, 0, 1], PointContact(0.5))
    for array in (c.point, c.normal, c.rotation):
        with pytest.raises(ValueError):
            array[0] = 1.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"normal": [0, 0, 0]}, r"normal .*non-zero 3-vector"),
        ({"normal": [0, 0, 1e-13]}, r"normal .*non-zero 3-vector"),
        ({"normal": [0, np.inf, 1]}, r"normal .*finite"),
        ({"normal": [0, 1]}, r"normal .*shape \(3,\), got shape \(2,\)"),
        ({"point": [np.nan, 0, 0]}, r"point .*finite.*nan"),
        ({"point": [0, 0]}, r"point .*shape \(3,\), got shape \(2,\)"),
        ({"point": [[0, 0, 0]]}, r"point .*shape \(3,\), got shape \(1, 3\)"),
        ({"point": ["a", 0, 0]}, r"point .*numeric"),
        ({"model": "point"}, r"contact model must be a graspin contact model.*'point'"),
        ({"model": PointContact}, r"contact model must be a graspin contact model"),
        ({"link": 3}, r"link must be a link name, got 3"),
    ],
)
def test_bad_contact_input_raises_invalid_input(kwargs, message):
    args = {"link": "tip", "point": [0, 0, 0], "normal": [0, 0, 1], "model": PointContact(0.5)}
    args.update(kwargs)
    with pytest.raises(InvalidInputError, match=message):
        Contact(**args)


@pytest.mark.parametrize("cls", [PointContact, SoftFinger, PlanarContact])
def test_selection_matrices_are_rows_of_the_identity_with_documented_indices(cls):
    model = make_model(cls)
    expected = DOCUMENTED_INDICES[cls]
    assert list(model.indices) == expected
    assert model.size == len(expected)
    np.testing.assert_array_equal(model.selection, np.eye(6)[expected])
    names = ["f_l", "f_m", "f_n", "m_l", "m_m", "m_n"]
    assert model.component_names == tuple(names[i] for i in expected)
    assert isinstance(model, ContactModel)


@pytest.mark.parametrize("cls", [PointContact, SoftFinger, PlanarContact])
def test_stiffness_scalar_vector_and_matrix(cls):
    n = len(DOCUMENTED_INDICES[cls])
    assert make_model(cls).is_rigid and make_model(cls).stiffness_matrix is None
    np.testing.assert_array_equal(make_model(cls).compliance(), np.zeros((n, n)))

    scalar = make_model(cls, stiffness=250.0)
    np.testing.assert_array_equal(scalar.stiffness_matrix, 250.0 * np.eye(n))
    diagonal = np.arange(1.0, n + 1)
    vector = make_model(cls, stiffness=diagonal)
    np.testing.assert_array_equal(vector.stiffness_matrix, np.diag(diagonal))
    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n))
    spd = A @ A.T + n * np.eye(n)
    matrix = make_model(cls, stiffness=spd)
    np.testing.assert_allclose(matrix.stiffness_matrix, spd, rtol=1e-15)
    np.testing.assert_allclose(matrix.compliance() @ spd, np.eye(n), atol=1e-12)
    assert not matrix.is_rigid
    with pytest.raises(ValueError):
        matrix.stiffness_matrix[0, 0] = 1.0


@pytest.mark.parametrize("cls", [PointContact, SoftFinger, PlanarContact])
def test_bad_stiffness_is_rejected_naming_shape_or_eigenvalue(cls):
    n = len(DOCUMENTED_INDICES[cls])
    with pytest.raises(InvalidInputError, match=r"positive definite.*smallest eigenvalue is -1"):
        make_model(cls, stiffness=-1.0)
    with pytest.raises(InvalidInputError, match="positive definite"):
        make_model(cls, stiffness=np.zeros(n))
    with pytest.raises(
        InvalidInputError,
        match=rf"a vector of {n} or a {n}x{n} matrix.*"
        rf"got shape \({n + 1},\)",
    ):
        make_model(cls, stiffness=np.ones(n + 1))
    with pytest.raises(InvalidInputError, match=r"got shape \(2, 2\)"):
        make_model(cls, stiffness=np.eye(2))
    nonsymmetric = np.eye(n)
    nonsymmetric[0, 1] = 0.5
    with pytest.raises(InvalidInputError, match="symmetric"):
        make_model(cls, stiffness=nonsymmetric)
    indefinite = np.eye(n)
    indefinite[0, 1] = indefinite[1, 0] = 2.0  # eigenvalues 3 and -1
    with pytest.raises(InvalidInputError, match="smallest eigenvalue is -1"):
        make_model(cls, stiffness=indefinite)


@pytest.mark.parametrize("mu", [-0.1, np.nan, "high"])
def test_friction_must_be_a_nonnegative_number(mu):
    with pytest.raises(InvalidInputError, match="mu"):
        PointContact(mu)
    with pytest.raises(InvalidInputError, match="mu"):
        SoftFinger(mu, 0.01)
    with pytest.raises(InvalidInputError, match="mu"):
        PlanarContact(mu)


def test_zero_friction_is_allowed_and_values_are_kept():
    assert PointContact(0.0).mu == 0.0
    soft = SoftFinger(0.7, 0.004, stiffness=10.0)
    assert (soft.mu, soft.torsion_mu) == (0.7, 0.004)
    with pytest.raises(InvalidInputError, match=r"SoftFinger torsion_mu must be >= 0, got -0\.5"):
        SoftFinger(0.7, -0.5)
