"""SlipAnalysis (the slip margins' fast path) against the reference code it replaced.

Every direction's result of the prepared analysis, of passive_slip/active_slip and of
slip_margins must be the reference's (graspin.forces.slip._reference_passive_slip and
_reference_active_slip: one direction from scratch, the LP through solve_lp): loads to 1e-9
relative, the same event, contact, limit and tied contacts, the same errors with the same
messages. On the benchmark grasps, the nine CLI directions, random hands, and the cases where
it is easy to get wrong: infinite margins, unresisted directions, pyramids, planar and soft
contacts, a failing set-up.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from random_hands import FORMATS, random_case
from test_slip import COMPLIANT, allegro_grasp, gripper_grasp, pinwheel, squeeze

import graspin.forces.active_set
import graspin.forces.lp
import graspin.forces.slip_analysis
from graspin import SlipAnalysis, active_slip, passive_response, passive_slip
from graspin.contacts.friction import PlanarLimits
from graspin.exceptions import GraspinError, InvalidInputError, UnbalancedForcesError
from graspin.forces.limits import ForceLimits
from graspin.forces.lp import ColumnLP, column_lp_available, solve_lp
from graspin.forces.margins import SLIP_DIRECTIONS, slip_margins
from graspin.forces.selection import select_internal_forces
from graspin.forces.slip import _reference_active_slip, _reference_passive_slip

ROOT = Path(__file__).resolve().parents[1]
DIRECTIONS = [np.array(d, dtype=float) for _, d in SLIP_DIRECTIONS]
#: The options of the re-optimising hand in the default grasp file.
FILE_LIMITS = ForceLimits(min_normal=1.0, friction_scale=0.8, torque_limits="urdf")


def benchmark_grasps():
    """The three grasps of benchmarks/run.py (Allegro's default, TriFinger, two fingers)."""
    spec = importlib.util.spec_from_file_location("slip_bench_run", ROOT / "benchmarks" / "run.py")
    run = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run)
    return {name: make() for name, make in run.HANDS.items()}


GRASPS = benchmark_grasps()


def outcome(call):
    """("ok", result) or ("error", type, message) of ``call()``."""
    try:
        return ("ok", call())
    except GraspinError as exc:
        return ("error", type(exc), str(exc))


def assert_same(fast, reference, motion_scale=0.0):
    """Two passive outcomes agree: the same error, or the same SlipResult (1e-9 relative).

    ``motion_scale``: the largest object motion per unit load [m or rad per N or N·m], the
    scale of the displacement's rounding where the load's own motion is small.
    """
    assert fast[0] == reference[0], (fast, reference)
    if fast[0] == "error":
        assert fast[1:] == reference[1:]
        return
    a, b = fast[1], reference[1]
    if np.isinf(b.load):
        assert np.isinf(a.load)
    else:
        assert a.load == pytest.approx(b.load, rel=1e-9, abs=1e-12)
    assert (a.contact, a.event, a.limit, a.tied_contacts) == (
        b.contact,
        b.event,
        b.limit,
        b.tied_contacts,
    )
    # the forces at the limit (alpha is a function of them, ill-conditioned where f_n → 0)
    scale = max(1.0, float(np.abs(b.forces).max()))
    np.testing.assert_allclose(a.forces, b.forces, rtol=1e-9, atol=1e-9 * scale)
    np.testing.assert_allclose(a.alpha_now, b.alpha_now, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(a.direction, b.direction)
    if b.displacement is None:
        assert a.displacement is None
    else:
        size = max(float(np.abs(b.displacement).max()), motion_scale * b.load, 1e-300)
        np.testing.assert_allclose(a.displacement, b.displacement, rtol=1e-9, atol=1e-9 * size)


def assert_same_optimum(fast, reference, grasp, d, limits, external_wrench):
    """Two re-optimising outcomes agree: the same error, or the same optimal load (1e-9).

    At a degenerate optimum (a symmetric hand: several joints or facets bind at once) the LP has
    several optimal vertices and multipliers, and two simplex codes need not reach the same: so
    the forces and the binding rows named are checked against the problem itself (they hold
    the load within every limit, the named limit binds, its contact is among the tied ones),
    not against the reference's choice.
    """
    assert fast[0] == reference[0], (fast, reference)
    if fast[0] == "error":
        assert fast[1:] == reference[1:]
        return
    a, b = fast[1], reference[1]
    assert a.event == b.event
    np.testing.assert_allclose(a.alpha_now, b.alpha_now, rtol=1e-12, atol=1e-12)
    if np.isinf(b.load):
        assert np.isinf(a.load) and a.contact is None and a.tied_contacts == ()
        return
    assert a.load == pytest.approx(b.load, rel=1e-9, abs=1e-12)
    problem = select_internal_forces(grasp, external_wrench, limits=limits).problem
    w0 = problem.external_wrench
    scale = problem.scale + a.load
    f = np.asarray(a.forces)
    np.testing.assert_allclose(grasp.G @ f + w0 + a.load * d, 0.0, atol=1e-9 * scale)
    Cf = problem.C @ f
    assert np.all(Cf <= problem.u + 1e-9 * scale) and np.all(Cf >= problem.l - 1e-9 * scale)
    row = problem.row_label.index(a.limit)
    gap = min(abs(problem.u[row] - Cf[row]), abs(Cf[row] - problem.l[row]))
    assert gap <= 1e-8 * scale  # the named limit binds
    assert a.contact is None or a.contact in a.tied_contacts


def compare_passive(grasp, forces, directions, **options):
    prepared = SlipAnalysis(grasp, forces, **options)
    kept = ("external_wrench", "geometric", "frame", "balance_tol")
    unit = passive_response(grasp, forces, np.eye(6), allow_unresisted=True,
                            **{k: v for k, v in options.items() if k in kept})  # fmt: skip
    motion_scale = float(np.abs(unit.displacement).max())
    for d in directions:
        reference = outcome(lambda d=d: _reference_passive_slip(grasp, forces, d, **options))
        assert_same(outcome(lambda d=d: prepared.passive(d)), reference, motion_scale)
        one_off = outcome(lambda d=d: passive_slip(grasp, forces, d, **options))
        assert_same(one_off, reference, motion_scale)


def compare_active(grasp, directions, *, limits, external_wrench=None):
    kw = dict(limits=limits, external_wrench=external_wrench)
    prepared = SlipAnalysis(grasp, **kw)
    for d in directions:
        reference = outcome(lambda d=d: _reference_active_slip(grasp, d, **kw))
        for fast in (prepared.active, lambda d: active_slip(grasp, d, **kw)):
            assert_same_optimum(outcome(lambda d=d, fast=fast: fast(d)), reference, grasp, d, **kw)


@pytest.mark.parametrize("name", GRASPS)
def test_the_benchmark_grasps_nine_directions_equal_the_reference(name):
    grasp, forces = GRASPS[name]
    compare_passive(grasp, forces, DIRECTIONS)
    compare_passive(grasp, forces, DIRECTIONS, geometric=False, frame="finger")
    compare_passive(grasp, forces, DIRECTIONS, cone="pyramid", facets=6)
    torques = "urdf" if name != "cutkosky_two_finger" else 2.0
    for limits in (ForceLimits(min_normal=0.5, torque_limits=torques), ForceLimits(1.0)):
        compare_active(grasp, DIRECTIONS, limits=limits)


def test_the_default_grasp_files_margins_equal_the_reference():
    from graspin.io.grasp_file import default_grasp_path, load_grasp_file

    spec = load_grasp_file(default_grasp_path())
    grasp, w0 = spec.grasp, spec.external_wrench
    margins = spec.slip_margins()
    for m, d in zip(margins, DIRECTIONS, strict=True):
        passive = _reference_passive_slip(grasp, spec.forces, d, external_wrench=w0)
        active = _reference_active_slip(grasp, d, external_wrench=w0, limits=FILE_LIMITS)
        assert_same(("ok", m.passive), ("ok", passive))
        assert_same_optimum(("ok", m.active), ("ok", active), grasp, d, FILE_LIMITS, w0)


def test_directions_off_the_axes_and_scaled_equal_the_reference():
    grasp, forces = GRASPS["allegro_right"]
    rng = np.random.default_rng(5)
    directions = [rng.normal(size=6) * 10 ** rng.uniform(-2, 2) for _ in range(6)]
    compare_passive(grasp, forces, directions)
    compare_active(grasp, directions, limits=ForceLimits(0.5, torque_limits="urdf"))


def test_infinite_margins_and_unresisted_directions_are_the_references():
    # two opposed point contacts: no moment about their line is resisted; the re-optimising
    # hand without torque limits holds any load in the plane of the squeeze (force closure)
    grasp, forces = GRASPS["cutkosky_two_finger"]
    compare_passive(grasp, forces, DIRECTIONS)
    compare_active(grasp, DIRECTIONS, limits=ForceLimits(1.0))
    fast = outcome(lambda: SlipAnalysis(grasp, forces).passive(DIRECTIONS[6]))
    assert fast[0] == "error" and "does not resist" in fast[2]
    # a pinwheel without torque limits holds any moment: inf for both
    square = pinwheel(0.0)
    assert SlipAnalysis(square, limits=ForceLimits(1.0)).active(DIRECTIONS[8]).load == np.inf
    compare_active(square, DIRECTIONS, limits=ForceLimits(1.0))
    # the square's fingers lie in z = 0 and resist z by their lateral springs alone
    f = squeeze(square, 2.0)
    compare_passive(square, f, DIRECTIONS, geometric=False)


def test_soft_planar_and_compliant_contacts_and_planar_limits_equal_the_reference():
    grasp = allegro_grasp()  # point, soft-finger, planar and anisotropic point contacts
    assert [type(c.model) for c in grasp.contacts] == [type(m) for m in COMPLIANT]
    forces = select_internal_forces(grasp, limits=ForceLimits(min_normal=1.0)).forces
    planar = PlanarLimits(torsion_mu=0.01, half_sizes=(0.01, 0.008))
    compare_passive(grasp, forces, DIRECTIONS, planar=planar)
    compare_passive(grasp, forces, DIRECTIONS, cone="pyramid", planar=planar)
    compare_active(grasp, DIRECTIONS, limits=ForceLimits(1.0, torque_limits="urdf", planar=planar))


def test_the_three_finger_gripper_under_load_equals_the_reference():
    grasp = gripper_grasp()
    w0 = np.array([0, 0, -0.5, 0, 0, 0])
    limits = ForceLimits(min_normal=1.0, torque_limits="urdf")
    compare_active(grasp, DIRECTIONS, limits=limits, external_wrench=w0)
    forces = select_internal_forces(grasp, w0, limits=limits).forces
    compare_passive(grasp, forces, DIRECTIONS, external_wrench=w0)


@pytest.mark.parametrize("seed", range(12))
def test_random_hands_equal_the_reference(seed):
    case = random_case(seed, fmt=FORMATS[seed % len(FORMATS)])
    if case.grasp is None:
        pytest.skip(f"no grasp: {case.error!r}")
    grasp, w0 = case.grasp, case.external_wrench
    compare_passive(grasp, case.forces, DIRECTIONS, external_wrench=w0)
    weight = np.array([0, 0, -0.4905, 0, 0, 0])
    compare_active(grasp, DIRECTIONS, limits=ForceLimits(1.0, torque_limits="urdf"),
                   external_wrench=weight)  # fmt: skip


def test_the_margins_do_not_depend_on_the_directions_asked_before():
    grasp, forces = GRASPS["trifinger_edu"]
    limits = {"min_normal": 0.5, "torque_limits": "urdf"}
    forward = slip_margins(grasp, forces, limits=limits)
    backward = slip_margins(grasp, forces, limits=limits, directions=SLIP_DIRECTIONS[::-1])
    for a, b in zip(forward, backward[::-1], strict=True):
        assert a.label == b.label
        assert_same(("ok", a.passive), ("ok", b.passive))
        # each LP from HiGHS's own start: the same vertex, to the last digits
        assert a.active.load == pytest.approx(b.active.load, rel=1e-12)
        assert (a.active.limit, a.active.tied_contacts) == (b.active.limit, b.active.tied_contacts)
        np.testing.assert_allclose(a.active.forces, b.active.forces, rtol=1e-9, atol=1e-9)


def test_a_failing_set_up_is_raised_again_for_every_direction():
    grasp, forces = GRASPS["trifinger_edu"]
    prepared = SlipAnalysis(
        grasp, forces + 0.5, limits=ForceLimits(min_normal=1e4, torque_limits="urdf")
    )
    for d in DIRECTIONS[:3]:
        with pytest.raises(UnbalancedForcesError, match="do not balance"):
            prepared.passive(d)
        with pytest.raises(GraspinError, match="min_normal|infeasible|no contact forces"):
            prepared.active(d)
    margins = slip_margins(grasp, forces + 0.5, limits={"min_normal": 1e4, "torque_limits": "urdf"})
    assert all(m.passive is None and "do not balance" in m.passive_error for m in margins)
    assert len({m.active_error for m in margins}) == 1 and margins[0].active_error


def test_a_prepared_analysis_of_another_grasp_or_other_options_is_refused():
    grasp, forces = GRASPS["trifinger_edu"]
    other, other_forces = GRASPS["cutkosky_two_finger"]
    prepared = SlipAnalysis(grasp, forces, limits=ForceLimits(0.5))
    d = DIRECTIONS[0]
    assert passive_slip(grasp, forces, d, prepared=prepared).load > 0
    with pytest.raises(InvalidInputError, match="prepared"):
        passive_slip(other, other_forces, d, prepared=prepared)
    with pytest.raises(InvalidInputError, match="prepared"):
        passive_slip(grasp, 2 * forces, d, prepared=prepared)
    with pytest.raises(InvalidInputError, match="prepared"):
        passive_slip(grasp, forces, d, geometric=False, prepared=prepared)
    with pytest.raises(InvalidInputError, match="prepared"):
        active_slip(grasp, d, limits=ForceLimits(0.7), prepared=prepared)
    with pytest.raises(InvalidInputError, match="needs force limits"):
        SlipAnalysis(grasp, forces).active(d)
    with pytest.raises(InvalidInputError, match="needs contact forces"):
        SlipAnalysis(grasp, limits=ForceLimits(0.5)).passive(d)
    with pytest.raises(InvalidInputError, match="non-zero"):
        prepared.passive(np.zeros(6))
    with pytest.raises(InvalidInputError, match="cone"):
        SlipAnalysis(grasp, forces, cone="round")


def allegro_active_equals_the_reference():
    """The re-optimising hand of the Allegro grasp along DIRECTIONS, against the reference."""
    grasp, _ = GRASPS["allegro_right"]
    limits = ForceLimits(0.5, torque_limits="urdf")
    prepared = SlipAnalysis(grasp, limits=limits)
    for d in DIRECTIONS:
        reference = ("ok", _reference_active_slip(grasp, d, limits=limits))
        assert_same_optimum(("ok", prepared.active(d)), reference, grasp, d, limits, None)


def no_optimum(*args, **kwargs):
    """DAQP's answer where it finds no optimum (cycling): the callers must ask HiGHS."""
    from graspin.forces.solution import Solution

    nan = np.full(args[1].shape[0], np.nan)
    return Solution(x=nan, y=nan[:6], z=nan, status="cycling", iterations=0, setup_time=0.0,
                    solve_time=0.0, objective=np.nan, primal_residual=np.nan,
                    dual_residual=np.nan, method="daqp")  # fmt: skip


def test_without_daqp_optimum_nor_highspy_the_re_optimising_hand_uses_solve_lp(monkeypatch):
    calls = []

    def counted(**kwargs):
        calls.append(1)
        return solve_lp(**kwargs)

    monkeypatch.setattr(graspin.forces.active_set, "solve_stacked", no_optimum)
    monkeypatch.setattr(graspin.forces.lp, "column_lp_available", lambda: False)
    monkeypatch.setattr(graspin.forces.lp, "solve_lp", counted)
    allegro_active_equals_the_reference()
    assert len(calls) == 2 * len(DIRECTIONS)  # the fast path's and the reference's


@pytest.mark.skipif(not column_lp_available(), reason="highspy is not installed")
@pytest.mark.parametrize("seed", range(8))
def test_the_kept_highs_model_solves_each_column_as_solve_lp_does(seed):
    from test_lp import random_lp

    g, A, b, C, l, u = random_lp(seed)  # noqa: E741
    rng = np.random.default_rng([7, seed])
    kept = ColumnLP(g=g, A=A, b=b, C=C, l=l, u=u, column=2)
    for _ in range(4):
        column = A[:, 2] + 0.1 * rng.normal(size=A.shape[0])
        A2 = A.copy()
        A2[:, 2] = column
        reference = solve_lp(g=g, A=A2, b=b, C=C, l=l, u=u)
        sol = kept.solve(column)
        assert sol.solved == reference.solved, (sol.status, reference.status)
        if not reference.solved:
            continue
        assert sol.objective == pytest.approx(reference.objective, rel=1e-9, abs=1e-9)
        # the multipliers certify the optimum: stationarity, signs, complementarity
        np.testing.assert_allclose(g + A2.T @ sol.y + C.T @ sol.z, 0.0, atol=1e-8)
        Cx = C @ sol.x
        assert np.all(Cx <= u + 1e-9) and np.all(Cx >= l - 1e-9)
        np.testing.assert_allclose(A2 @ sol.x, b, atol=1e-9)
        assert np.all(np.where(sol.z > 1e-9, u - Cx, 0.0) < 1e-7)
        assert np.all(np.where(sol.z < -1e-9, Cx - l, 0.0) < 1e-7)


@pytest.mark.parametrize("planar", [None, PlanarLimits(torsion_mu=0.01, half_sizes=(0.01, 0.008))])
def test_the_used_friction_of_every_contact_model_is_friction_useds(planar):
    from graspin.contacts.friction import friction_used
    from graspin.forces.slip_analysis import _Friction

    grasp = allegro_grasp()  # point, soft-finger, planar and anisotropic point contacts
    friction = _Friction(grasp, planar)
    rng = np.random.default_rng(3)
    for trial in range(40):
        lam = rng.normal(size=grasp.nc) * 10 ** rng.uniform(-3, 1)
        if trial % 4 == 0:
            lam[grasp.slices[1]] = 0.0  # a contact carrying nothing: alpha = 0
        for s in grasp.slices[: trial % 3]:
            lam[s.start + 2] = -abs(lam[s.start + 2])  # pressing (f_n > 0) at some contacts
        expected = [
            friction_used(c.model, lam[s], planar=planar)
            for c, s in zip(grasp.contacts, grasp.slices)
        ]
        np.testing.assert_array_equal(friction.alphas(lam), expected)


@pytest.mark.skipif(not column_lp_available(), reason="highspy is not installed")
def test_without_daqp_optimum_the_kept_highs_model_answers(monkeypatch):
    calls = []
    real = ColumnLP.solve

    def counted(self, column_values):
        calls.append(1)
        return real(self, column_values)

    monkeypatch.setattr(graspin.forces.active_set, "solve_stacked", no_optimum)
    monkeypatch.setattr(ColumnLP, "solve", counted)
    allegro_active_equals_the_reference()
    assert len(calls) == len(DIRECTIONS)


@pytest.mark.skipif(not column_lp_available(), reason="highspy is not installed")
def test_an_answer_the_kept_model_does_not_certify_goes_to_solve_lp(monkeypatch):
    from graspin.forces.solution import Solution

    calls = []
    real = solve_lp

    def counted(**kwargs):
        calls.append(1)
        return real(**kwargs)

    def uncertified(self, column_values):
        nan = np.full(self._problem.g.shape[0], np.nan)
        return Solution(x=nan, y=nan[:6], z=nan, status="inaccurate", iterations=0,
                        setup_time=0.0, solve_time=0.0, objective=np.nan,
                        primal_residual=np.nan, dual_residual=np.nan, method="highspy")  # fmt: skip

    monkeypatch.setattr(graspin.forces.active_set, "solve_stacked", no_optimum)
    monkeypatch.setattr(graspin.forces.lp, "solve_lp", counted)
    monkeypatch.setattr(ColumnLP, "solve", uncertified)
    grasp, _ = GRASPS["trifinger_edu"]
    limits = ForceLimits(0.5, torque_limits="urdf")
    prepared = SlipAnalysis(grasp, limits=limits)
    for d in DIRECTIONS[:4]:
        reference = ("ok", _reference_active_slip(grasp, d, limits=limits))
        assert_same_optimum(("ok", prepared.active(d)), reference, grasp, d, limits, None)
    assert len(calls) == 2 * 4  # each direction: the fallback's solve_lp and the reference's


def test_bad_forces_and_wrenches_meet_the_references_errors():
    grasp, forces = GRASPS["trifinger_edu"]
    d = DIRECTIONS[0]
    for bad in (forces[:-1], np.where(np.arange(grasp.nc) == 2, np.nan, forces), 2 * forces):
        assert_same(
            outcome(lambda bad=bad: passive_slip(grasp, bad, d)),
            outcome(lambda bad=bad: _reference_passive_slip(grasp, bad, d)),
        )
    w = np.array([0.0, 0, 1.0, 0, 0, 0])
    assert_same(
        outcome(lambda: passive_slip(grasp, forces, d, external_wrench=w)),
        outcome(lambda: _reference_passive_slip(grasp, forces, d, external_wrench=w)),
    )
    assert_same(
        outcome(lambda: passive_slip(grasp, forces, d, external_wrench=[np.inf] * 6)),
        outcome(lambda: _reference_passive_slip(grasp, forces, d, external_wrench=[np.inf] * 6)),
    )
    limits = ForceLimits(0.5)
    assert_same(
        outcome(lambda: active_slip(grasp, d, limits=limits, external_wrench=[1.0, 2.0])),
        outcome(
            lambda: _reference_active_slip(grasp, d, limits=limits, external_wrench=[1.0, 2.0])
        ),
    )


def test_a_coupled_grasp_with_compliant_synergies_equals_the_reference():
    # the passive response on the coupled, synergy-driven joint space (graspin.mechanics
    # .actuation); passive_response itself is checked against the solver in test_synergies
    from test_synergies import coupled_allegro, default_spec, regrasp

    spec = default_spec()
    hand, Kq = coupled_allegro(spec.grasp)
    S = np.random.default_rng(3).normal(size=(hand.nv, 2))
    grasp = regrasp(spec.grasp, hand=hand, joint_stiffness=Kq, synergies=S,
                    synergy_stiffness=[0.5, 2.0])  # fmt: skip
    plain = regrasp(spec.grasp, hand=hand, joint_stiffness=Kq)
    forces = spec.forces
    compare_passive(grasp, forces, DIRECTIONS, external_wrench=spec.external_wrench)
    soft = SlipAnalysis(grasp, forces, external_wrench=spec.external_wrench)
    stiff = SlipAnalysis(plain, forces, external_wrench=spec.external_wrench)
    d = DIRECTIONS[0]
    assert soft.passive(d).load != pytest.approx(stiff.passive(d).load, rel=1e-6)  # felt
