"""The fast internal-force QP (layouts, per-grasp data, reused workspaces) against a cold one.

The reference: the problem assembled contact by contact as the selection's text defines it,
solved by a new proxsuite object each time; on random generated hands at several configurations
each, feasible and infeasible ones, cold and warm-started, in one thread and in several.
"""

from __future__ import annotations

import threading
import warnings

import numpy as np
import pytest
from random_hands import random_case, tip_centres

from graspin import (
    Contact,
    ForceLimits,
    Grasp,
    GraspinError,
    GraspinWarning,
    PlanarContact,
    PlanarLimits,
    PointContact,
    SoftFinger,
    build_internal_force_qp,
    select_internal_forces,
    solve_internal_force_qp,
)
from graspin.contacts.friction import friction_used, linearized_cone
from graspin.forces.layout import force_layout
from graspin.forces.limits import (
    FrictionCones,
    MinimumNormalForce,
    TorqueLimits,
    torque_limit_vector,
)
from graspin.forces.qp import QPWorkspace, solve_qp, thread_workspace
from graspin.forces.qp_data import internal_force_qp_data
from graspin.forces.selection import InternalForceQP
from graspin.forces.solution import INFINITY
from graspin.tolerances import EQUILIBRATED_RANK_TOL, TINY

WEIGHT = np.array([0.0, 0.0, -0.4905, 0.0, 0.0, 0.0])  # 50 g [N; N·m about O]
#: Seeds of the random hands: every contact model of the cycle appears.
SEEDS = range(12)
#: Limits: feasible for most hands; at 30 N some hands exceed their joints' effort limits.
LIMITS = [
    ForceLimits(min_normal=1.0, torque_limits="urdf"),
    ForceLimits(min_normal=0.5, facets=5, friction_scale=0.8),
]
#: At 30 N at every tip some random hands exceed their joints' effort limits.
HEAVY = ForceLimits(min_normal=30.0, torque_limits="urdf")
PLANAR = PlanarLimits(torsion_mu=0.01, half_sizes=(0.01, 0.005))


def reference_problem(grasp, external_wrench, limits, objective="min_squeeze") -> InternalForceQP:
    """The internal-force QP built contact by contact, with no cache (``layout`` None).

    The rows in the selection's order: per contact its inscribed pyramid (Φᵢ fᵢ ≤ 0,
    :func:`linearized_cone`), then its normal force (f_n ≥ min_normal); then one row Jᵗ_j per
    joint with a finite limit; the equalities the rows of G along its principal directions.
    """
    nc, G = grasp.nc, np.array(grasp.G)
    w = np.zeros(6) if external_wrench is None else np.array(external_wrench, dtype=float)
    L = grasp.link_size
    weights = np.ones(nc)
    C, lo, hi, relaxed, family, index, label = [], [], [], [], [], [], []
    for i, (c, s) in enumerate(zip(grasp.contacts, grasp.slices)):
        cone = linearized_cone(
            c.model,
            facets=limits.facets,
            friction_scale=limits.friction_scale,
            planar=limits.planar,
        )
        for row, name in zip(cone.matrix, cone.labels):
            full = np.zeros(nc)
            full[s] = row
            C.append(full), lo.append(-np.inf), hi.append(0.0), relaxed.append(-np.inf)
            family.append("cone"), index.append(i), label.append(f"contact {i} {name}")
        full = np.zeros(nc)
        full[s] = cone.normal_row
        C.append(full), lo.append(limits.min_normal), hi.append(np.inf), relaxed.append(0.0)
        family.append("normal"), index.append(i)
        label.append(f"contact {i} f_n >= {limits.min_normal:g} N")
        weights[s] = np.where(np.array(c.model.indices) >= 3, 1.0 / L**2, 1.0)
    tau = torque_limit_vector(grasp, limits.torque_limits)
    cones = FrictionCones(grasp, limits)
    families = [cones, MinimumNormalForce(cones, limits.min_normal)]
    if tau is not None:
        for j in np.flatnonzero(np.isfinite(tau)):
            C.append(np.array(grasp.J)[:, j]), lo.append(-tau[j]), hi.append(tau[j])
            relaxed.append(-tau[j]), family.append("torque"), index.append(int(j))
            label.append(f"joint {grasp.hand.joint_names[j]} |tau| <= {tau[j]:g}")
        families.append(TorqueLimits(grasp, tau))
    U, sv, Vt = np.linalg.svd(G)
    rank = int(np.sum(sv > EQUILIBRATED_RANK_TOL * max(sv.max(), TINY)))
    H, g = np.diag(weights), np.zeros(nc)
    if objective == "sum_normal":
        H = np.zeros((nc, nc))
        for c, s in zip(grasp.contacts, grasp.slices):
            g[s.start + c.model.indices.index(2)] = -1.0
    w_scale = float(np.abs(w[:3]).sum() + np.abs(w[3:]).sum() / L)
    m = len(family)

    def clip(v):
        return np.clip(np.array(v, dtype=float), -INFINITY, INFINITY)

    return InternalForceQP(
        H=H,
        g=g,
        A=sv[:rank, None] * Vt[:rank],
        b=-U[:, :rank].T @ w,
        C=np.array(C).reshape(m, nc),
        l=clip(lo),
        u=clip(hi),
        row_family=tuple(family),
        row_contact=tuple(index),
        row_task=(-1,) * m,
        row_label=tuple(label),
        l_relaxed=clip(relaxed),
        G=G,
        external_wrench=w,
        scale=max(
            limits.min_normal * len(grasp.contacts), float(np.abs(w[:3]).sum()), w_scale, 1e-3
        ),
        objective=objective,
        weights=weights,
        limits=limits,
        families=tuple(families),
    )


def configurations(seed, count=3):
    """Grasps of the random hand ``seed`` at ``count`` nearby configurations, same contacts.

    The first is the generator's; the others move every joint by up to 0.05 rad (or 2 mm) and
    put the contacts again where the tip spheres face the object's centre: the same models,
    other G and J.
    """
    case = random_case(seed)
    if case.error is not None:
        return []
    grasps = [case.grasp]
    rng = np.random.default_rng([41, seed])
    radii = [case.spec.tip_radius(t) for t in case.spec.tips]
    for _ in range(count - 1):
        q = case.q + rng.uniform(-0.05, 0.05, case.q.shape) * np.where(
            np.abs(case.q) < 0.06, 0.04, 1.0
        )
        q = np.clip(q, case.hand.model.lowerPositionLimit, case.hand.model.upperPositionLimit)
        centres = tip_centres(case.hand, q, case.spec.tips)
        centre = centres.mean(axis=0)
        contacts = []
        for tip, c, r, old in zip(case.spec.tips, centres, radii, case.contacts):
            n = (c - centre) / np.linalg.norm(c - centre)
            contacts.append(Contact(tip, c - r * n, n, old.model))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GraspinWarning)  # the geometry is not the point
            try:
                grasps.append(
                    Grasp(
                        case.hand,
                        q,
                        contacts,
                        joint_stiffness=case.joint_stiffness,
                        object_origin=centre,
                    )
                )
            except GraspinError:
                continue
    return grasps


def outcome(fn, *args, **kwargs):
    """``fn(*args, **kwargs)``, or the graspin error it raised."""
    try:
        return fn(*args, **kwargs)
    except GraspinError as exc:
        return exc


def assert_same_outcome(fast, reference, context, *, same_start=False):
    """The same forces, checks and status, and with ``same_start`` the same iterations.

    ``same_start``: both are a grasp's first, cold solve in this thread (a grasp solved again
    starts from its own kept working set instead).
    """
    if isinstance(reference, Exception):
        assert type(fast) is type(reference), f"{context}: {fast!r} vs {reference!r}"
        assert str(fast) == str(reference), context
        return
    assert not isinstance(fast, Exception), f"{context}: {fast!r}, the reference solved it"
    scale = reference.problem.scale
    np.testing.assert_allclose(fast.forces, reference.forces, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(fast.alpha, reference.alpha, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(fast.normal_forces, reference.normal_forces, atol=1e-10 * scale)
    np.testing.assert_allclose(fast.torques, reference.torques, atol=1e-10 * scale)
    assert fast.status == reference.status, context
    if same_start:
        assert fast.iterations == reference.iterations, context
    assert fast.objective == pytest.approx(reference.objective, rel=1e-9, abs=1e-12)


def assert_same_problem(fast, reference):
    for name in ("H", "g", "A", "b", "C", "l", "u", "l_relaxed", "weights", "G"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(reference, name), name)
    for name in ("row_family", "row_contact", "row_task", "row_label", "objective"):
        assert getattr(fast, name) == getattr(reference, name), name
    assert fast.scale == pytest.approx(reference.scale, rel=1e-15)
    assert [f.name for f in fast.families] == [f.name for f in reference.families]


@pytest.mark.parametrize("seed", SEEDS)
def test_the_fast_path_gives_the_cold_references_forces_or_diagnosis(seed):
    grasps = configurations(seed)
    if not grasps:
        pytest.skip(f"seed {seed}: the generator's grasp is refused")
    checked = 0
    for limits in LIMITS:
        previous_fast = previous_reference = None
        for k, grasp in enumerate(grasps):
            context = f"seed {seed}, {limits}, configuration {k}"
            reference_problem_k = outcome(reference_problem, grasp, WEIGHT, limits)
            fast_problem = outcome(build_internal_force_qp, grasp, WEIGHT, limits=limits)
            if isinstance(reference_problem_k, Exception):
                assert str(fast_problem) == str(reference_problem_k)
                continue
            assert_same_problem(fast_problem, reference_problem_k)
            # cold, then warm-started from the previous configuration's answer (same layout)
            for warm in (False, True):
                start_fast = previous_fast.qp if warm and previous_fast is not None else None
                start_ref = previous_reference.qp if start_fast is not None else None
                fast = outcome(
                    select_internal_forces, grasp, WEIGHT, limits=limits, warm_start=start_fast
                )
                reference = outcome(
                    solve_internal_force_qp, grasp, reference_problem_k, warm_start=start_ref
                )
                assert_same_outcome(fast, reference, f"{context}, warm {warm}", same_start=not warm)
                checked += 1
            if not isinstance(reference, Exception):
                previous_fast, previous_reference = fast, reference
    assert checked >= 2 * len(LIMITS)


def test_infeasible_problems_get_the_same_status_and_diagnosis_as_cold_ones():
    seen = set()
    for seed in range(8):
        for grasp in configurations(seed, 2):
            limits = HEAVY
            fast = outcome(select_internal_forces, grasp, WEIGHT, limits=limits)
            problem = reference_problem(grasp, WEIGHT, limits)
            reference = outcome(solve_internal_force_qp, grasp, problem)
            assert_same_outcome(fast, reference, f"seed {seed}", same_start=True)
            seen.add(type(reference).__name__)
    assert "InfeasibleError" in seen and "InternalForces" in seen


def test_planar_and_soft_finger_moment_limits_on_a_square_match_the_reference():
    from test_internal_forces import square_grip

    models = [PlanarContact(0.6), SoftFinger(0.5, 0.01), PointContact(0.4), PlanarContact(0.7)]
    for limits in (
        ForceLimits(min_normal=0.5, planar=PLANAR),
        ForceLimits(min_normal=0.5, planar=PlanarLimits(half_sizes=(0.02, 0.01))),
        ForceLimits(min_normal=0.5, torque_limits=50.0),
    ):
        grip = square_grip(mu=0.5)
        contacts = [Contact(c.link, c.point, c.normal, m) for c, m in zip(grip.contacts, models)]
        grasp = Grasp(
            grip.hand,
            grip.q,
            contacts,
            joint_stiffness=grip.joint_stiffness,
            object_origin=np.zeros(3),
        )
        for w in (WEIGHT, np.array([0.3, 0.2, -1.0, 0.01, -0.02, 0.005])):
            problem = reference_problem(grasp, w, limits)
            assert_same_problem(build_internal_force_qp(grasp, w, limits=limits), problem)
            fast = outcome(select_internal_forces, grasp, w, limits=limits)
            assert_same_outcome(fast, outcome(solve_internal_force_qp, grasp, problem), "square")
            for objective in ("sum_normal",):
                lp = reference_problem(grasp, w, limits, objective)
                fast_lp = build_internal_force_qp(grasp, w, limits=limits, objective=objective)
                assert_same_problem(fast_lp, lp)


@pytest.mark.parametrize(
    "models",
    [
        [PointContact(0.5), SoftFinger(0.4, 0.02), PlanarContact(0.8), PointContact(0.3)],
        [PointContact(0.5), PointContact(0.7), PointContact(0.6), PointContact(0.3)],
        # μ = 0: a capacity of 0, so a tangential load makes α infinite
        [PointContact(0.5), SoftFinger(0.4, 0.0), PlanarContact(0.8), PointContact(0.0)],
    ],
)
def test_the_layouts_alpha_is_friction_used_exactly(models):
    from test_internal_forces import square_grip

    rng = np.random.default_rng(5)
    grip = square_grip(mu=0.5)
    contacts = [Contact(c.link, c.point, c.normal, m) for c, m in zip(grip.contacts, models)]
    grasp = Grasp(grip.hand, grip.q, contacts, joint_stiffness=grip.joint_stiffness)
    for planar in (None, PLANAR):
        layout = force_layout(grasp, ForceLimits(min_normal=0.1, planar=planar))
        for trial in range(40):
            f = rng.normal(size=grasp.nc)
            for c, s in grasp.contact_blocks:
                normal = s.start + c.model.indices.index(2)
                if trial % 4:
                    f[normal] = -abs(f[normal])  # pressing (else some pull)
                if trial % 5 == 0:
                    f[s.start : s.start + 2] = 0.0  # no tangential load
            expected = [
                friction_used(c.model, f[s], planar=planar) for c, s in grasp.contact_blocks
            ]
            np.testing.assert_array_equal(layout.friction_used(f), expected)


def test_a_workspace_gives_a_fresh_qps_answer_and_iterations_whatever_it_solved_before():
    # three allegro-like problems of one size, solved in turn in one workspace and fresh
    grasps = configurations(1, 3)
    limits = ForceLimits(min_normal=1.0, torque_limits="urdf")
    problems = [build_internal_force_qp(g, WEIGHT, limits=limits) for g in grasps]
    sizes = (problems[0].g.shape[0], problems[0].b.shape[0], problems[0].l.shape[0])
    workspace = QPWorkspace(*sizes)
    previous = None
    for p in problems * 2:
        for start in (None, previous):
            arrays = dict(H=p.H, g=p.g, A=p.A, b=p.b, C=p.C, l=p.l, u=p.u, warm_start=start)
            reused = solve_qp(**arrays, workspace=workspace)
            fresh = solve_qp(**arrays)
            # the same iterations: equal to rounding (a re-solve without update is not
            # bit-identical, 1e-15 apart)
            np.testing.assert_allclose(reused.x, fresh.x, rtol=0, atol=1e-12)
            np.testing.assert_allclose(reused.z, fresh.z, rtol=0, atol=1e-12)
            assert reused.iterations == fresh.iterations and reused.status == fresh.status
            previous = fresh
    # writable arrays are passed to proxsuite again every time: changing one in place counts
    H = np.array(problems[0].H)
    arrays = dict(g=problems[0].g, A=problems[0].A, b=problems[0].b, C=problems[0].C)
    first = solve_qp(H=H, **arrays, l=problems[0].l, u=problems[0].u, workspace=workspace)
    H *= 2.0
    second = solve_qp(H=H, **arrays, l=problems[0].l, u=problems[0].u, workspace=workspace)
    np.testing.assert_allclose(second.x, first.x, atol=1e-9)  # same minimiser, ½ → 1 times
    assert second.objective == pytest.approx(2 * first.objective, rel=1e-9)


def test_a_workspace_refuses_a_problem_of_other_sizes():
    from graspin import InvalidInputError

    workspace = QPWorkspace(2, 0, 0)
    with pytest.raises(InvalidInputError, match=r"workspace holds QPs of sizes \(2, 0, 0\)"):
        solve_qp(H=np.eye(3), g=np.zeros(3), workspace=workspace)


def test_workspaces_are_per_thread_and_threads_get_the_sequential_answers():
    grasps = [g for seed in (1, 2) for g in configurations(seed, 3)]
    limits = ForceLimits(min_normal=1.0, torque_limits="urdf")
    expected = [outcome(select_internal_forces, g, WEIGHT, limits=limits) for g in grasps]
    results: dict[tuple[int, int], object] = {}
    seen_workspaces: dict[int, QPWorkspace] = {}
    barrier = threading.Barrier(4)

    def work(t):
        barrier.wait()
        for repeat in range(3):
            for i, g in enumerate(grasps):
                results[t, repeat * len(grasps) + i] = outcome(
                    select_internal_forces, g, WEIGHT, limits=limits
                )
        layout = force_layout(grasps[0], limits)
        p = build_internal_force_qp(grasps[0], WEIGHT, limits=limits)
        seen_workspaces[t] = thread_workspace(layout, *p.g.shape, *p.b.shape, *p.l.shape)

    threads = [threading.Thread(target=work, args=(t,)) for t in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len({id(w) for w in seen_workspaces.values()}) == 4
    for (t, k), result in results.items():
        assert_same_outcome(result, expected[k % len(grasps)], f"thread {t}, call {k}")


def test_the_per_grasp_data_is_kept_and_rebuilt_when_the_grasp_changes():
    grasp = configurations(3, 1)[0]
    limits = ForceLimits(min_normal=1.0)
    data = internal_force_qp_data(grasp, limits)
    assert internal_force_qp_data(grasp, limits) is data
    assert internal_force_qp_data(grasp, ForceLimits(min_normal=2.0)) is not data
    assert data.layout is force_layout(grasp, ForceLimits(min_normal=1.0))
    # the grasp's G is read-only; a grasp given another G gets new data
    grasp.G = np.array(grasp.G) * 1.0
    assert internal_force_qp_data(grasp, limits) is not data
    for name in ("H", "A", "C", "l", "u", "weights", "range_basis", "null_basis"):
        assert not getattr(data, name).flags.writeable, name


def test_a_grasp_keeps_the_data_of_a_few_limits_only():
    from graspin.forces.qp_data import MAX_LIMITS_PER_GRASP

    grasp = configurations(4, 1)[0]
    kept = [
        internal_force_qp_data(grasp, ForceLimits(min_normal=1.0 + k))
        for k in range(MAX_LIMITS_PER_GRASP + 1)
    ]
    assert (
        internal_force_qp_data(grasp, ForceLimits(min_normal=1.0 + MAX_LIMITS_PER_GRASP))
        is (kept[-1])
    )
    assert internal_force_qp_data(grasp, ForceLimits(min_normal=1.0)) is not kept[0]
    np.testing.assert_array_equal(
        internal_force_qp_data(grasp, ForceLimits(min_normal=1.0)).A, kept[0].A
    )
