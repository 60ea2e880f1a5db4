"""DAQP's active-set wrapper against quadprog, HiGHS and proxsuite; HiGHS's polished vertex.

The references: quadprog (a primal-dual active-set code) on random strictly convex QPs; every
vertex of a random LP enumerated (the exact optimum); proxsuite on the internal-force QPs of
random generated hands (the selection's QP before DAQP took it).
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pytest
from random_hands import random_case
from test_lp import random_lp
from test_qp import quadprog_solution, random_qp

import graspin.forces.selection
from graspin import ForceLimits, GraspinError, build_internal_force_qp, select_internal_forces
from graspin.exceptions import InvalidInputError
from graspin.forces.active_set import ActiveSetModel, solve_active_set
from graspin.forces.lp import polished_vertex, solve_lp
from graspin.forces.qp import solve_qp
from graspin.forces.solution import INFINITY

WEIGHT = np.array([0.0, 0.0, -0.4905, 0.0, 0.0, 0.0])


def clipped(v):
    return np.clip(v, -INFINITY, INFINITY)


@pytest.mark.parametrize("seed", range(8))
def test_the_qp_optimum_is_quadprogs_and_the_multipliers_certify_it(seed):
    H, g, A, b, C, l, u = random_qp(seed)  # noqa: E741
    sol = solve_active_set(H=H, g=g, A=A, b=b, C=C, l=l, u=u)
    assert sol.solved and sol.method == "daqp"
    reference = quadprog_solution(H, g, A, b, C, l, u)
    np.testing.assert_allclose(
        sol.x, reference, rtol=0, atol=1e-9 * max(1, np.abs(reference).max())
    )
    np.testing.assert_allclose(H @ sol.x + g + A.T @ sol.y + C.T @ sol.z, 0.0, atol=1e-9)
    Cx = C @ sol.x
    assert np.all(sol.z[sol.z > 1e-12] > 0) and np.all(Cx[sol.z > 1e-9] >= u[sol.z > 1e-9] - 1e-9)
    assert np.all(Cx[sol.z < -1e-9] <= l[sol.z < -1e-9] + 1e-9)
    assert sol.objective == pytest.approx(0.5 * sol.x @ H @ sol.x + g @ sol.x, rel=1e-12)


def brute_force_lp(g, A, b, C, l, u):  # noqa: E741
    """The least gᵗx over every vertex of {A x = b, l ≤ C x ≤ u} (each square system)."""
    n = g.shape[0]
    bounds = [(r, u[r]) for r in range(C.shape[0]) if np.isfinite(u[r])]
    bounds += [(r, l[r]) for r in range(C.shape[0]) if np.isfinite(l[r])]
    best = np.inf
    for chosen in combinations(bounds, n - A.shape[0]):
        rows = np.vstack([A, C[[r for r, _ in chosen]]])
        if np.linalg.matrix_rank(rows) < n:
            continue
        x = np.linalg.solve(rows, np.concatenate([b, [v for _, v in chosen]]))
        Cx = C @ x
        if np.all(Cx <= u + 1e-10) and np.all(Cx >= l - 1e-10):
            best = min(best, float(g @ x))
    return best


@pytest.mark.parametrize("seed", range(4))
def test_an_lp_optimum_is_the_best_vertex_and_highs_polished_reaches_it(seed):
    g, A, b, C, l, u = random_lp(seed, n=5, n_eq=1, n_in=6)  # noqa: E741
    exact = brute_force_lp(g, A, b, C, l, u)
    sol = solve_active_set(H=None, g=g, A=A, b=b, C=C, l=clipped(l), u=clipped(u))
    assert sol.solved
    assert sol.objective == pytest.approx(exact, rel=1e-11, abs=1e-11)
    highs = solve_lp(g=g, A=A, b=b, C=C, l=l, u=u)
    x = polished_vertex(highs, g=g, A=A, b=b, C=C, l=l, u=u)
    assert float(g @ x) == pytest.approx(exact, rel=1e-11, abs=1e-11)


def test_a_warm_start_gives_the_same_optimum_in_fewer_iterations_and_checks_its_sizes():
    H, g, A, b, C, l, u = random_qp(3)  # noqa: E741
    cold = solve_active_set(H=H, g=g, A=A, b=b, C=C, l=l, u=u)
    warm = solve_active_set(H=H, g=g, A=A, b=b, C=C, l=l, u=u, warm_start=cold)
    np.testing.assert_allclose(warm.x, cold.x, rtol=0, atol=1e-12)
    assert warm.iterations <= cold.iterations
    other = solve_active_set(H=H, g=g, A=A[:1], b=b[:1], C=C, l=l, u=u)
    with pytest.raises(InvalidInputError, match="different sizes"):
        solve_active_set(H=H, g=g, A=A, b=b, C=C, l=l, u=u, warm_start=other)


def test_an_infeasible_problem_is_reported_not_solved():
    # x₀ ≥ 1 and x₀ ≤ −1
    C = np.array([[1.0, 0.0], [1.0, 0.0]])
    sol = solve_active_set(H=np.eye(2), g=np.zeros(2), A=np.zeros((0, 2)), b=np.zeros(0), C=C,
                           l=np.array([1.0, -INFINITY]), u=np.array([INFINITY, -1.0]))  # fmt: skip
    assert not sol.solved and sol.status == "primal_infeasible"


@pytest.mark.parametrize("seed", range(10))
def test_the_selections_forces_are_proxsuites_on_random_hands(seed):
    case = random_case(seed)
    if case.grasp is None:
        pytest.skip(f"no grasp: {case.error!r}")
    for limits in (ForceLimits(min_normal=1.0, torque_limits="urdf"), ForceLimits(0.5, facets=5)):
        try:
            result = select_internal_forces(case.grasp, WEIGHT, limits=limits)
        except GraspinError:
            continue
        p = result.problem
        assert result.qp.method == "daqp"
        reference = solve_qp(H=p.H, g=p.g, A=p.A, b=p.b, C=p.C, l=p.l, u=p.u)
        assert reference.solved
        scale = max(1.0, float(np.abs(reference.x).max()))
        np.testing.assert_allclose(result.forces, reference.x, rtol=0, atol=1e-7 * scale)
        # DAQP's optimum certified by its multipliers (proxsuite's objective is 1e-8 off)
        f, y, z = result.forces, result.qp.y, result.qp.z
        np.testing.assert_allclose(p.H @ f + p.g + p.A.T @ y + p.C.T @ z, 0.0, atol=1e-10)
        Cf = p.C @ f
        assert np.all(np.abs(Cf - p.u)[z > 1e-10] <= 1e-10 * p.scale)
        assert np.all(np.abs(Cf - p.l)[z < -1e-10] <= 1e-10 * p.scale)


def test_where_daqp_finds_no_optimum_proxsuite_answers(monkeypatch):
    from test_slip_analysis import no_optimum

    case = next(c for c in map(random_case, range(20)) if c.grasp is not None)
    limits = ForceLimits(min_normal=0.5)
    expected = select_internal_forces(case.grasp, WEIGHT, limits=limits)
    monkeypatch.setattr(graspin.forces.selection, "solve_stacked", no_optimum)
    # the grasp's kept workspace (it was solved once) finds none either
    monkeypatch.setattr(ActiveSetModel, "solve", lambda self, *args, **kw: no_optimum(None, self.g))
    fallback = select_internal_forces(case.grasp, WEIGHT, limits=limits)
    assert fallback.qp.method == "proxsuite"
    np.testing.assert_allclose(fallback.forces, expected.forces, rtol=0, atol=1e-8)


@pytest.mark.parametrize("seed", range(6))
def test_a_grasp_selected_again_gives_a_fresh_solves_forces_for_every_load(seed):
    # the second selection of a grasp in a thread goes through its kept DAQP workspace,
    # started from the last working set: each load's forces are those of a fresh solve
    case = random_case(seed)
    if case.grasp is None:
        pytest.skip(f"no grasp: {case.error!r}")
    grasp, limits = case.grasp, ForceLimits(min_normal=0.5)
    rng = np.random.default_rng(seed)
    loads = [WEIGHT * s for s in (1.0, 0.5, 2.0)] + [rng.normal(size=6) * 0.05 for _ in range(3)]
    for load in loads:
        try:
            kept = select_internal_forces(grasp, load, limits=limits)
        except GraspinError:  # then a fresh solve finds no forces either
            try:
                p = build_internal_force_qp(grasp, load, limits=limits)
            except GraspinError:
                continue  # a load outside G's range: refused before any solve
            assert not solve_active_set(H=p.H, g=p.g, A=p.A, b=p.b, C=p.C, l=p.l, u=p.u).solved
            continue
        p = kept.problem
        fresh = solve_active_set(H=p.H, g=p.g, A=p.A, b=p.b, C=p.C, l=p.l, u=p.u)
        assert kept.qp.method == "daqp" and fresh.solved
        np.testing.assert_allclose(kept.forces, fresh.x, rtol=0, atol=1e-12 * max(1, p.scale))
    assert p.data.active_set_model() is not None  # this thread's workspace was used


def test_threads_keep_their_own_workspaces_and_get_the_same_forces():
    import threading

    case = next(c for c in map(random_case, range(20)) if c.grasp is not None)
    grasp, limits = case.grasp, ForceLimits(min_normal=0.5)
    expected = [select_internal_forces(grasp, WEIGHT * s, limits=limits).forces
                for s in (1.0, 3.0)]  # fmt: skip
    results, errors = {}, []

    def work(name):
        try:
            results[name] = [select_internal_forces(grasp, WEIGHT * s, limits=limits).forces
                             for _ in range(5) for s in (1.0, 3.0)]  # fmt: skip
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(3)]
    [t.start() for t in threads]
    [t.join() for t in threads]
    assert not errors
    for forces in results.values():
        for k, f in enumerate(forces):
            np.testing.assert_allclose(f, expected[k % 2], rtol=0, atol=1e-12)


def test_the_batch_loop_gives_each_problems_own_optimum():
    from graspin.forces.active_set import solve_each, stacked

    problems = [random_qp(seed, n=6, n_eq=2, n_in=5) for seed in range(5)]
    H = np.stack([p[0] for p in problems])
    rows = np.stack([stacked(p[2], p[4])[0] for p in problems])
    sense = stacked(problems[0][2], problems[0][4])[1]
    upper = np.stack([np.concatenate([p[3], p[6]]) for p in problems])
    lower = np.stack([np.concatenate([p[3], p[5]]) for p in problems])
    g = problems[0][1]  # one linear term for all (the batch's is zero)
    x, solved = solve_each(H, g, rows, sense, upper, lower, np.ones(5))
    assert solved.all()
    for i, (Hi, _, A, b, C, l, u) in enumerate(problems):  # noqa: E741
        one = solve_active_set(H=Hi, g=g, A=A, b=b, C=C, l=l, u=u)
        np.testing.assert_allclose(x[i], one.x, rtol=0, atol=1e-12)
