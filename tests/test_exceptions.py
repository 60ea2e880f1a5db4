"""The exceptions themselves, and every bad input the issue lists raising a graspin error.

Each error must derive from GraspinError and its one-line message must name the bad value and
what was expected; module-specific error paths are tested beside their module as well.
"""

import pickle

import numpy as np
import pytest

import graspin
from graspin import (
    Contact,
    Grasp,
    GraspinError,
    GraspinWarning,
    Hand,
    InvalidInputError,
    PlanarContact,
    PointContact,
    SoftFinger,
    UnbalancedForcesError,
    UnknownNameError,
    URDFError,
)

W = 0.05  # the two-finger hand's object width [m]


@pytest.fixture(scope="module")
def two_hand():
    return Hand.from_example("cutkosky_two_finger")


def two_contacts(model=None):
    model = PointContact(0.5) if model is None else model
    return [
        Contact("left_tip", [-W / 2, 0, 0], [-1, 0, 0], model),
        Contact("right_tip", [W / 2, 0, 0], [1, 0, 0], model),
    ]


def test_unknown_name_error_lists_the_known_names_and_reads_as_one_line():
    err = UnknownNameError("link", "thumb", ["palm", "index_tip"])
    assert (err.kind, err.name, err.known) == ("link", "thumb", ("palm", "index_tip"))
    assert str(err) == "unknown link 'thumb'; expected one of: palm, index_tip"
    assert "\n" not in str(err)
    # It is also a KeyError, so `except KeyError` around lookups keeps working.
    assert isinstance(err, KeyError) and isinstance(err, GraspinError)


def test_invalid_input_is_a_value_error_so_generic_handlers_still_catch_it():
    assert issubclass(InvalidInputError, ValueError)
    assert issubclass(InvalidInputError, GraspinError)


def test_unbalanced_forces_error_carries_the_residual():
    residual = np.arange(6.0)
    err = UnbalancedForcesError("net wrench", residual)
    assert err.residual is residual
    assert str(err) == "net wrench"


def test_errors_survive_pickling_for_multiprocessing_users():
    err = pickle.loads(pickle.dumps(InvalidInputError("mu must be >= 0, got -1.0")))
    assert str(err) == "mu must be >= 0, got -1.0"


def test_unknown_name_error_survives_pickling():
    err = pickle.loads(pickle.dumps(UnknownNameError("link", "thumb", ["palm", "tip"])))
    assert (err.kind, err.name, err.known) == ("link", "thumb", ("palm", "tip"))
    assert str(err) == "unknown link 'thumb'; expected one of: palm, tip"


def test_unbalanced_forces_error_survives_pickling():
    err = pickle.loads(pickle.dumps(UnbalancedForcesError("net wrench", np.arange(6.0))))
    assert str(err) == "net wrench"
    np.testing.assert_array_equal(err.residual, np.arange(6.0))


def test_graspin_warning_is_a_user_warning_not_an_error():
    assert issubclass(GraspinWarning, UserWarning)
    assert not issubclass(GraspinWarning, GraspinError)


# -- the "Bad input" list ---------------------------------------------------------------
def _missing_urdf(tmp_path, two_hand):
    Hand.from_urdf(tmp_path / "no_such_hand.urdf")


def _unparsable_urdf(tmp_path, two_hand):
    path = tmp_path / "broken.urdf"
    path.write_text("<robot name='broken'><link name='a'></robot")
    Hand.from_urdf(path)


def _unknown_link(tmp_path, two_hand):
    Grasp(
        two_hand,
        two_hand.neutral(),
        [Contact("left_thumb", [0, 0, 0], [1, 0, 0], PointContact(0.5))],
        joint_stiffness=1.0,
    )


def _zero_normal(tmp_path, two_hand):
    Contact("left_tip", [0, 0, 0], [0, 0, 0], PointContact(0.5))


def _negative_mu(tmp_path, two_hand):
    PointContact(-0.2)


def _negative_torsion_mu(tmp_path, two_hand):
    SoftFinger(0.5, -0.01)


def _joint_stiffness_wrong_shape(tmp_path, two_hand):
    Grasp(two_hand, two_hand.neutral(), two_contacts(), joint_stiffness=np.ones(5))


def _joint_stiffness_not_pd(tmp_path, two_hand):
    Grasp(two_hand, two_hand.neutral(), two_contacts(), joint_stiffness=[1, 1, -1, 1, 1, 1])


def _nan_in_q(tmp_path, two_hand):
    q = two_hand.neutral()
    q[2] = np.nan
    Grasp(two_hand, q, two_contacts(), joint_stiffness=1.0)


def _nan_in_point(tmp_path, two_hand):
    Contact("left_tip", [np.nan, 0, 0], [1, 0, 0], PointContact(0.5))


def _nan_in_stiffness(tmp_path, two_hand):
    PlanarContact(0.5, stiffness=[1, 1, np.nan, 1, 1, 1])


def _nan_in_forces(tmp_path, two_hand):
    grasp = Grasp(two_hand, two_hand.neutral(), two_contacts(), joint_stiffness=1.0)
    grasp.stiffness([0, 0, np.nan, 0, 0, 0])


def _unbalanced_forces(tmp_path, two_hand):
    grasp = Grasp(two_hand, two_hand.neutral(), two_contacts(), joint_stiffness=1.0)
    grasp.stiffness([0, 0, -1.0, 0, 0, 0])


BAD_INPUTS = [
    (_missing_urdf, URDFError, r"no_such_hand\.urdf.*does not exist"),
    (_unparsable_urdf, URDFError, r"broken\.urdf.*does not parse"),
    (_unknown_link, UnknownNameError, r"'left_thumb'.*left_tip"),
    (_zero_normal, InvalidInputError, r"normal.*non-zero.*\[0\.0, 0\.0, 0\.0\]"),
    (_negative_mu, InvalidInputError, r"mu must be >= 0, got -0\.2"),
    (_negative_torsion_mu, InvalidInputError, r"torsion_mu must be >= 0, got -0\.01"),
    (_joint_stiffness_wrong_shape, InvalidInputError, r"joint_stiffness.*6.*shape \(5,\)"),
    (_joint_stiffness_not_pd, InvalidInputError, r"joint_stiffness.*positive definite.*-1"),
    (_nan_in_q, InvalidInputError, r"configuration q.*finite.*nan"),
    (_nan_in_point, InvalidInputError, r"contact point.*finite.*nan"),
    (_nan_in_stiffness, InvalidInputError, r"stiffness.*finite.*nan"),
    (_nan_in_forces, InvalidInputError, r"forces.*finite.*nan"),
    (_unbalanced_forces, UnbalancedForcesError, r"do not balance.*expected zero"),
]


@pytest.mark.parametrize(
    ("make", "error", "message"), BAD_INPUTS, ids=[b[0].__name__.strip("_") for b in BAD_INPUTS]
)
def test_bad_input_raises_a_graspin_error_naming_value_and_expectation(
    make, error, message, tmp_path, two_hand
):
    with pytest.raises(error, match=message) as info:
        make(tmp_path, two_hand)
    assert isinstance(info.value, GraspinError)
    assert "\n" not in str(info.value).strip(), "the CLI prints errors as one line"


def test_a_contact_far_from_its_link_warns_with_the_distance(two_hand):
    far = [Contact("left_tip", [-W / 2, 0.1, 0], [-1, 0, 0], PointContact(0.5))]
    # 0.1 m from the tip's centre, whose collision sphere has a radius of 1 mm
    with pytest.warns(GraspinWarning, match=r"contact 0 .* 0\.099 m from the geometry of link"):
        Grasp(two_hand, two_hand.neutral(), far, joint_stiffness=1.0)


def test_every_error_class_is_reachable_from_the_package_namespace():
    for name in (
        "GraspinError",
        "InvalidInputError",
        "URDFError",
        "UnknownNameError",
        "UnbalancedForcesError",
        "SingularGraspError",
    ):
        assert issubclass(getattr(graspin, name), GraspinError)
