"""Grasp.stiffness on the compiled path (graspin.fast.one_off) against the reference code.

The reference is the same call with ``one_off.enabled`` False (the rest of the test suite runs
so, tests/conftest.py). Every grasp the fast path takes must give the reference's result to
1e-12 relative, field by field; every grasp on which the reference raises or warns, and every
grasp the kernels do not model, must be left to the reference.
"""

from __future__ import annotations

import threading
import warnings

import numpy as np
import pinocchio as pin
import pytest
from random_hands import MODEL_NAMES, random_case

from graspin import Contact, Grasp, PointContact, RollingContact, SoftFinger
from graspin.contacts.friction import friction_used
from graspin.exceptions import GraspinWarning, UnbalancedForcesError
from graspin.fast import one_off
from graspin.hands.hand import Hand
from graspin.mechanics.stiffness import GraspStiffness

TOL = 1e-12


@pytest.fixture(autouse=True)
def fast_path(monkeypatch):
    monkeypatch.setattr(one_off, "enabled", True)


def reference(grasp: Grasp, forces, **keywords) -> GraspStiffness:
    """grasp.stiffness on the reference code."""
    saved, one_off.enabled = one_off.enabled, False
    try:
        return grasp.stiffness(forces, **keywords)
    finally:
        one_off.enabled = saved


def fast(grasp: Grasp, forces, *, external_wrench=None, balance_tol=1e-6) -> GraspStiffness | None:
    """The fast path's answer: a result, or None (the reference takes the grasp)."""
    return one_off.stiffness(grasp, forces, external_wrench, balance_tol, False)


def close(a, b, scale) -> None:
    np.testing.assert_allclose(a, b, rtol=0, atol=TOL * scale)


def assert_same(result: GraspStiffness, ref: GraspStiffness) -> None:
    """Every field and lazy analysis of ``result`` equals the reference's to 1e-12 relative."""
    assert type(result) is GraspStiffness
    scale = float(np.abs(ref.K).max())
    close(result.K, ref.K, scale)
    close(result.K_structural, ref.K_structural, float(np.abs(ref.K_structural).max()))
    close(result.K_geometric, ref.K_geometric, scale)
    assert result.rigid.shape == ref.rigid.shape
    assert result.free.shape == ref.free.shape
    close(result.free @ result.free.T, ref.free @ ref.free.T, 1.0)  # bases up to rotation
    np.testing.assert_array_equal(result.origin, ref.origin)
    if ref.forces is None:
        assert result.forces is None
    else:
        np.testing.assert_array_equal(result.forces, ref.forces)
    close(result.eigenvalues, ref.eigenvalues, scale)
    assert result.is_stable == ref.is_stable
    assert result.unstable_modes.shape == ref.unstable_modes.shape
    if np.isfinite(ref.critical_load):
        assert result.critical_load == pytest.approx(ref.critical_load, rel=TOL)
    else:
        assert result.critical_load == ref.critical_load
    for array in (result.K, result.K_structural, result.K_geometric, result.free):
        assert not array.flags.writeable


def tip_grasp(hand: Hand, q, model, joint_stiffness=1.0, **keywords) -> tuple[Grasp, np.ndarray]:
    """Contacts at the fingertips' origins, normals away from their centroid, a squeeze."""
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, np.asarray(q, dtype=float))
    points = np.array([data.oMf[hand.link_frame_id(f.tip)].translation for f in hand.fingers])
    centre = points.mean(axis=0)
    contacts = [Contact(f.tip, p, p - centre, model) for f, p in zip(hand.fingers, points)]
    grasp = Grasp(hand, q, contacts, joint_stiffness=joint_stiffness, **keywords)
    f0 = np.concatenate([np.eye(c.size)[2] * -2.0 for c in contacts])  # f_n = 2 N each
    return grasp, f0 - np.linalg.pinv(grasp.G) @ (grasp.G @ f0)


# -- the benchmark grasps ---------------------------------------------------------------------


def allegro_case(default_grasp):
    grasp = default_grasp
    f0 = np.tile([0.0, 0.0, -5.0], len(grasp.contacts))
    return grasp, f0 - np.linalg.pinv(grasp.G) @ (grasp.G @ f0)


def trifinger_case(trifinger):
    q = np.tile([0.2, 0.6, -1.3], 3)
    grasp, _ = tip_grasp(trifinger, q, PointContact(0.8, stiffness=2e3), 0.5)
    return grasp, np.tile([0.0, 0.0, -2.0], 3)


def two_finger_case(two_finger):
    w = 0.05
    model = PointContact(0.5, stiffness=1e3)
    contacts = [
        Contact("left_tip", [-w / 2, 0, 0], [-1.0, 0, 0], model),
        Contact("right_tip", [w / 2, 0, 0], [1.0, 0, 0], model),
    ]
    grasp = Grasp(two_finger, two_finger.neutral(), contacts, joint_stiffness=[100, 100, 1] * 2)
    return grasp, np.array([0.0, 0.0, -1.0] * 2)


CASES = {"allegro": allegro_case, "trifinger": trifinger_case, "two_finger": two_finger_case}


@pytest.fixture(params=sorted(CASES))
def benchmark_case(request, default_grasp, trifinger, two_finger):
    argument = {"allegro": default_grasp, "trifinger": trifinger, "two_finger": two_finger}
    return CASES[request.param](argument[request.param])


def test_the_benchmark_grasps_take_the_fast_path_and_equal_the_reference(benchmark_case):
    grasp, forces = benchmark_case
    rebuilt = Grasp(
        grasp.hand,
        grasp.q,
        grasp.contacts,
        joint_stiffness=grasp.joint_stiffness,
        object_origin=grasp.object_origin,
    )
    result = fast(rebuilt, forces)
    assert result is not None
    ref = reference(grasp, forces)
    assert_same(result, ref)
    assert_same(rebuilt.stiffness(forces), ref)
    # no forces: the structural stiffness, on the fast path too
    structural = fast(rebuilt, None)
    assert structural is not None
    assert_same(structural, reference(grasp, None))
    # scaled forces: the critical load and stability change, still the reference's
    assert_same(fast(rebuilt, 3.0 * forces), reference(grasp, 3.0 * forces))


def test_the_fast_path_needs_none_of_the_grasps_jacobians(default_grasp):
    grasp = Grasp(
        default_grasp.hand,
        default_grasp.q,
        default_grasp.contacts,
        joint_stiffness=3.0,
        object_origin=default_grasp.object_origin,
    )
    _, forces = allegro_case(default_grasp)
    grasp.stiffness(forces)
    for name in ("frame_jacobians", "G", "J", "kinematic_hessians"):
        assert name not in grasp.__dict__, name
    # and the lazily computed ones equal a grasp's that computed them first
    np.testing.assert_array_equal(grasp.J, default_grasp.J)
    np.testing.assert_array_equal(grasp.G, default_grasp.G)
    np.testing.assert_array_equal(grasp.frame_jacobians, default_grasp.frame_jacobians)


@pytest.mark.parametrize("seed", range(14))
def test_random_hands_fast_or_not_equal_the_reference(seed):
    case = random_case(seed)
    if case.grasp is None:
        pytest.skip(f"no grasp: {case.error}")
    grasp, forces, wrench = case.grasp, case.forces, case.external_wrench
    with warnings.catch_warnings():
        warnings.simplefilter("error", GraspinWarning)  # a fast answer has nothing to warn
        result = fast(grasp, forces, external_wrench=wrench)
    name = MODEL_NAMES[seed % len(MODEL_NAMES)]
    if name.startswith("rolling"):
        assert result is None  # the kernels do not model rolling
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraspinWarning)  # the reference's, if any
        ref = reference(grasp, forces, external_wrench=wrench)
        via_grasp = grasp.stiffness(forces, external_wrench=wrench)
    assert_same(via_grasp, ref)
    if result is not None:
        assert_same(result, ref)


def test_random_point_contact_hands_do_take_the_fast_path():
    taken = 0
    for seed in (0, 7, 14, 1, 8, 15):  # point rigid and point compliant, by the model cycle
        case = random_case(seed)
        if case.grasp is None:
            continue
        result = fast(case.grasp, case.forces, external_wrench=case.external_wrench)
        if result is not None:
            taken += 1
            assert_same(
                result, reference(case.grasp, case.forces, external_wrench=case.external_wrench)
            )
    assert taken >= 3


# -- grasps the fast path must leave to the reference ----------------------------------------


def test_a_coupled_hand_takes_the_reference():
    hand = Hand.load("mimic_two_finger")
    grasp, forces = tip_grasp(hand, hand.neutral(), PointContact(0.8, stiffness=1e3))
    assert fast(grasp, forces) is None
    assert_same(grasp.stiffness(forces), reference(grasp, forces))


def test_compliant_synergies_take_the_reference_and_rigid_ones_the_fast_path(default_grasp):
    grasp, forces = allegro_case(default_grasp)
    S = np.random.default_rng(3).normal(size=(grasp.hand.nv, 2))
    for stiffness, taken in ((None, True), ([2.0, 3.0], False)):
        g = Grasp(
            grasp.hand,
            grasp.q,
            grasp.contacts,
            joint_stiffness=3.0,
            object_origin=grasp.object_origin,
            synergies=S,
            synergy_stiffness=stiffness,
        )
        result = fast(g, forces)
        assert (result is not None) == taken
        ref = reference(g, forces)
        assert_same(g.stiffness(forces), ref)
        if taken:
            assert_same(result, ref)


@pytest.mark.parametrize(
    "model",
    [
        RollingContact(0.5, finger_radius=0.012, object_radius=0.035),
        PointContact(0.5, stiffness=[500.0, 500.0, 800.0], spring="zero_length"),
    ],
)
def test_rolling_contacts_and_zero_length_springs_take_the_reference(model, default_grasp):
    contacts = [Contact(c.link, c.point, c.normal, model) for c in default_grasp.contacts]
    grasp = Grasp(
        default_grasp.hand,
        default_grasp.q,
        contacts,
        joint_stiffness=3.0,
        object_origin=default_grasp.object_origin,
    )
    _, forces = allegro_case(default_grasp)
    assert fast(grasp, forces) is None
    assert_same(grasp.stiffness(forces), reference(grasp, forces))


def test_forces_as_lists_take_the_fast_path_and_non_numbers_the_reference(default_grasp):
    from graspin.exceptions import InvalidInputError

    grasp, forces = allegro_case(default_grasp)
    as_list = fast(grasp, forces.tolist())
    assert as_list is not None
    assert_same(as_list, reference(grasp, forces))
    flags = [True] * forces.size  # booleans are not forces
    assert fast(grasp, flags) is None
    with pytest.raises(InvalidInputError, match="numeric"):
        grasp.stiffness(flags)
    assert fast(grasp, ["a"] * forces.size) is None
    with pytest.raises(InvalidInputError, match="numeric"):
        grasp.stiffness(["a"] * forces.size)


def test_projected_or_badly_given_forces_take_the_reference(default_grasp):
    grasp, forces = allegro_case(default_grasp)
    assert one_off.stiffness(grasp, forces, None, 1e-6, True) is None  # project=True
    assert fast(grasp, forces[:-1]) is None
    assert fast(grasp, np.where(np.arange(forces.size) == 0, np.nan, forces)) is None
    assert fast(grasp, forces, balance_tol=-1.0) is None
    assert fast(grasp, None, external_wrench=np.zeros(6)) is None


# -- warnings and errors are the reference's -------------------------------------------------


def test_pulling_forces_warn_as_on_the_reference(trifinger):
    grasp, forces = trifinger_case(trifinger)
    assert fast(grasp, -forces) is None
    with pytest.warns(GraspinWarning, match="pulls the object"):
        result = grasp.stiffness(-forces)
    with pytest.warns(GraspinWarning, match="pulls the object"):
        assert_same(result, reference(grasp, -forces))


def test_forces_outside_the_friction_cone_warn_as_on_the_reference(trifinger):
    grasp, forces = trifinger_case(trifinger)
    # 3 N tangential on 2 N normal at mu = 0.8, balancing an external wrench
    slipping = forces + np.tile([3.0, 0.0, 0.0], 3)
    wrench = -grasp.G @ slipping
    alphas = [friction_used(c.model, slipping[s]) for c, s in grasp.contact_blocks]
    assert min(alphas) > 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraspinWarning)
        assert fast(grasp, slipping, external_wrench=wrench) is None
        assert fast(grasp, forces, external_wrench=np.zeros(6)) is not None  # the wrench: taken
    with pytest.warns(GraspinWarning, match="friction cone"):
        grasp.stiffness(slipping, external_wrench=wrench)


def test_unbalanced_forces_raise_as_on_the_reference(trifinger):
    grasp, forces = trifinger_case(trifinger)
    assert fast(grasp, forces + 1.0) is None
    with pytest.raises(UnbalancedForcesError, match="do not balance"):
        grasp.stiffness(forces + 1.0)


@pytest.mark.parametrize("q_value", [1e-6, 1e-7])
def test_an_ill_conditioned_finger_warns_as_on_the_reference(q_value, trifinger):
    q = np.tile([0.2, 0.6, -1.3], 3)
    q[1:3] = [0.0, q_value]  # finger 0 nearly straight
    grasp, _ = tip_grasp(trifinger, q, PointContact(0.8))
    assert fast(grasp, None) is None
    with pytest.warns(GraspinWarning, match=r"ill-conditioned: finger 'finger_tip_link_0'"):
        grasp.stiffness()


def test_a_finger_just_above_the_margin_takes_the_fast_path(trifinger):
    # bent fingers, rigid contacts: the conditioning check passes and the result is the same
    grasp, forces = tip_grasp(trifinger, np.tile([0.2, 0.6, -1.3], 3), PointContact(0.8))
    result = fast(grasp, forces)
    assert result is not None
    assert_same(result, reference(grasp, forces))


# -- the kept evaluators ---------------------------------------------------------------------


def test_one_evaluator_per_layout_and_joint_stiffness(default_grasp):
    grasp = default_grasp
    again = Grasp(
        grasp.hand,
        grasp.q,
        grasp.contacts,
        joint_stiffness=grasp.joint_stiffness,
        object_origin=grasp.object_origin,
    )
    assert one_off.evaluator_for(again) is one_off.evaluator_for(grasp)
    stiffer = Grasp(
        grasp.hand, grasp.q, grasp.contacts, joint_stiffness=4.0, object_origin=grasp.object_origin
    )
    assert one_off.evaluator_for(stiffer) is not one_off.evaluator_for(grasp)
    other_model = [Contact(c.link, c.point, c.normal, PointContact(0.5)) for c in grasp.contacts]
    moved = Grasp(
        grasp.hand,
        grasp.q,
        other_model,
        joint_stiffness=grasp.joint_stiffness,
        object_origin=grasp.object_origin,
    )
    assert one_off.evaluator_for(moved) is not one_off.evaluator_for(grasp)
    # the kept evaluator holds the hand, contacts and Kq it was built for
    ev = one_off.evaluator_for(stiffer)
    np.testing.assert_array_equal(ev.joint_stiffness, stiffer.joint_stiffness)
    assert ev.hand is grasp.hand


def test_threads_share_the_kept_evaluator_and_get_the_reference_results(default_grasp):
    grasp, forces = allegro_case(default_grasp)
    scales = np.linspace(0.5, 2.0, 8)
    refs = [reference(grasp, s * forces) for s in scales]
    results: dict[int, list] = {}

    def work(t):
        results[t] = [
            Grasp(
                grasp.hand,
                grasp.q,
                grasp.contacts,
                joint_stiffness=3.0,
                object_origin=grasp.object_origin,
            ).stiffness(s * forces)
            for s in scales
        ]

    threads = [threading.Thread(target=work, args=(t,)) for t in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for t in range(4):
        for result, ref in zip(results[t], refs, strict=True):
            assert_same(result, ref)


def test_disabled_the_fast_path_is_never_taken(default_grasp):
    grasp, forces = allegro_case(default_grasp)
    one_off.enabled = False
    assert fast(grasp, forces) is None


# -- the conditioning check against finger_conditioning's SVD --------------------------------


def reference_ratios(grasp: Grasp) -> list[float]:
    """σ_min/σ_max of each finger's rigid block of the reference J, as finger_conditioning."""
    rows_of: dict = {}
    for c, s in grasp.contact_blocks:
        finger = grasp.hand.finger_of(c.link)
        if finger is not None and c.model.is_rigid:
            rows_of.setdefault(finger.name, (finger, []))[1].extend(range(s.start, s.stop))
    ratios = []
    for finger, rows in rows_of.values():
        sv = np.linalg.svd(grasp.J[np.ix_(rows, list(finger.velocity_indices))], compute_uv=False)
        ratios.append(sv.min() / sv.max())
    return ratios


def conditioning_verdict(grasp: Grasp) -> bool:
    """The fast path's verdict (graspin.fast.one_off._well_conditioned) on ``grasp``."""
    entry = one_off._entry(grasp)
    data = grasp.hand.model.createData()
    Jw = pin.computeJointJacobians(grasp.hand.model, data, grasp.q)
    P = np.array([c.point for c in grasp.contacts])
    R = np.array([c.rotation for c in grasp.contacts])
    return one_off._well_conditioned(entry, Jw, one_off._velocity_maps(P), R)


@pytest.mark.parametrize("model", [PointContact(0.8), SoftFinger(0.8, 0.01)])
def test_the_conditioning_check_agrees_with_the_svd_of_the_reference_jacobian(model, trifinger):
    verdicts = []
    for q_value in (0.3, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-8):
        q = np.tile([0.2, 0.6, -1.3], 3)
        q[1:3] = [0.0, q_value]  # finger 0 bent by q_value from straight
        grasp, _ = tip_grasp(trifinger, q, model)
        ratios = reference_ratios(grasp)
        if abs(np.log10(min(ratios) / 1e-5)) < 0.05:
            continue  # within rounding of the margin: either verdict is right
        expected = min(ratios) > 1e-5
        assert conditioning_verdict(grasp) == expected, (q_value, ratios)
        verdicts.append(expected)
    assert True in verdicts
    if isinstance(model, PointContact):  # a straight finger's torsion row keeps its rank
        assert False in verdicts  # both sides of the margin were seen


@pytest.mark.parametrize("seed", [0, 2, 7, 9, 14, 16])  # point rigid and soft-finger rigid
def test_the_conditioning_check_on_random_hands(seed):
    case = random_case(seed)
    if case.grasp is None:
        pytest.skip(f"no grasp: {case.error}")
    ratios = reference_ratios(case.grasp)
    assert ratios  # rigid contacts on fingers
    assert conditioning_verdict(case.grasp) == (min(ratios) > 1e-5)


def test_the_eigenvalue_call_is_numpys():
    rng = np.random.default_rng(5)
    for shape in ((6, 6), (4, 3, 3), (2, 4, 4)):
        a = rng.normal(size=shape)
        a = a + np.swapaxes(a, -1, -2)
        np.testing.assert_array_equal(one_off._eigvalsh(a), np.linalg.eigvalsh(a))


def test_finite_arrays_of_floats_are_checked_as_any_other_value():
    from graspin.exceptions import InvalidInputError
    from graspin.validation import finite_array

    big = np.full(3, 1e308)  # finite, but its sum overflows: the full check accepts it
    np.testing.assert_array_equal(finite_array("x", big, (3,)), big)
    for size in (3, 100):  # Python's sum, NumPy's check
        good = np.linspace(-1.0, 1.0, size)
        out = finite_array("x", good, (size,))
        np.testing.assert_array_equal(out, good)
        assert out is not good  # a copy, as for any value
        for bad in (np.nan, np.inf, -np.inf):
            values = good.copy()
            values[size // 2] = bad
            with pytest.raises(InvalidInputError, match="must be finite"):
                finite_array("x", values, (size,))
        with pytest.raises(InvalidInputError, match="must have shape"):
            finite_array("x", good, (size + 1,))


def test_a_grasp_given_its_own_g_takes_the_reference(default_grasp):
    grasp, forces = allegro_case(default_grasp)
    again = Grasp(
        grasp.hand, grasp.q, grasp.contacts, joint_stiffness=3.0, object_origin=grasp.object_origin
    )
    again.G  # noqa: B018 - computed (read-only): the fast path still applies
    assert fast(again, forces) is not None
    again.G = np.array(grasp.G)  # assigned: the reference reads it
    assert fast(again, forces) is None


def test_the_kernels_compile_only_once_a_few_one_off_evaluations_ask(default_grasp, monkeypatch):
    # kernels not ready: the reference answers, and the compile starts at the START_AFTER-th
    # call (a command evaluating one K never loads numba)
    from graspin.fast import compiled

    started = []
    monkeypatch.setattr(compiled, "use_kernels", lambda: False)
    monkeypatch.setattr(compiled, "start", lambda: started.append(1))
    monkeypatch.setattr(one_off, "_waiting", 0)
    grasp, forces = allegro_case(default_grasp)
    for call in range(1, one_off.START_AFTER + 2):
        assert fast(grasp, forces) is None  # the reference's turn
        assert len(started) == max(0, call - one_off.START_AFTER + 1)


@pytest.mark.parametrize("bad", ["3.0", True, [True] * 16])
def test_a_kept_joint_stiffness_does_not_admit_its_value_written_as_a_string_or_bool(
    bad, default_grasp
):
    from graspin.exceptions import InvalidInputError

    hand, q, contacts = default_grasp.hand, default_grasp.q, default_grasp.contacts
    Grasp(hand, q, contacts, joint_stiffness=3.0 if bad == "3.0" else 1.0)  # kept now
    with pytest.raises(InvalidInputError):
        Grasp(hand, q, contacts, joint_stiffness=bad)
