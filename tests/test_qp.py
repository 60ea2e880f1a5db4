"""The proxsuite wrapper against quadprog and HiGHS, on random convex problems."""

import numpy as np
import pytest
import quadprog
from scipy.optimize import linprog

from graspin.exceptions import InvalidInputError
from graspin.forces.qp import INFINITY, solve_qp


def random_qp(seed, n=8, n_eq=2, n_in=6):
    """A strictly convex QP with a known interior point x0, so that it is feasible."""
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    H = M @ M.T + 0.1 * np.eye(n)
    g = rng.normal(size=n)
    A = rng.normal(size=(n_eq, n))
    x0 = rng.normal(size=n)
    C = rng.normal(size=(n_in, n))
    l = C @ x0 - rng.uniform(0.1, 1.0, n_in)  # noqa: E741
    u = C @ x0 + rng.uniform(0.1, 1.0, n_in)
    return H, g, A, A @ x0, C, l, u


def quadprog_solution(H, g, A, b, C, l, u):  # noqa: E741
    # quadprog: min ½xᵗGx − aᵗx s.t. Mᵗx ≥ c, the first meq rows equalities
    M = np.vstack([A, C, -C]).T
    c = np.concatenate([b, l, -u])
    return quadprog.solve_qp(H, -g, M, c, meq=A.shape[0])[0]


@pytest.mark.parametrize("seed", range(5))
def test_the_optimum_agrees_with_quadprog(seed):
    H, g, A, b, C, l, u = random_qp(seed)  # noqa: E741
    sol = solve_qp(H=H, g=g, A=A, b=b, C=C, l=l, u=u)
    assert sol.solved
    reference = quadprog_solution(H, g, A, b, C, l, u)
    np.testing.assert_allclose(
        sol.x, reference, rtol=0, atol=1e-6 * max(1, np.abs(reference).max())
    )
    # KKT: stationarity Hx + g + Aᵗy + Cᵗz = 0 with the returned multipliers
    stationarity = H @ sol.x + g + A.T @ sol.y + C.T @ sol.z
    assert np.abs(stationarity).max() < 1e-8
    assert np.abs(A @ sol.x - b).max() < 1e-9
    assert np.all(C @ sol.x <= u + 1e-9) and np.all(C @ sol.x >= l - 1e-9)


def test_a_linear_program_agrees_with_highs():
    rng = np.random.default_rng(11)
    n = 6
    C = rng.normal(size=(12, n))
    x0 = rng.normal(size=n)
    u = C @ x0 + rng.uniform(0.1, 1.0, 12)
    g = rng.normal(size=n)
    bounds_lo, bounds_hi = -5.0, 5.0  # keep the LP bounded
    Cb = np.vstack([C, np.eye(n)])
    lo = np.concatenate([np.full(12, -np.inf), np.full(n, bounds_lo)])
    hi = np.concatenate([u, np.full(n, bounds_hi)])
    sol = solve_qp(H=np.zeros((n, n)), g=g, C=Cb, l=lo, u=hi)
    assert sol.solved
    ref = linprog(g, A_ub=C, b_ub=u, bounds=[(bounds_lo, bounds_hi)] * n, method="highs")
    assert ref.status == 0
    assert abs(sol.objective - ref.fun) <= 1e-6 * max(1.0, abs(ref.fun))


def test_infeasible_constraints_are_not_reported_as_solved():
    # x₀ ≥ 1 and x₀ ≤ −1. With eps_primal_inf = 1e-12 proxsuite 0.8 runs to max_iter rather
    # than say PRIMAL_INFEASIBLE; callers certify infeasibility themselves.
    C = np.array([[1.0, 0.0], [1.0, 0.0]])
    sol = solve_qp(
        H=np.eye(2), g=np.zeros(2), C=C, l=[1.0, -np.inf], u=[np.inf, -1.0], max_iter=200
    )
    assert sol.status in ("primal_infeasible", "max_iter_reached")
    assert not sol.solved


def test_a_warm_start_from_the_solution_returns_it_in_fewer_iterations():
    H, g, A, b, C, l, u = random_qp(3)  # noqa: E741
    cold = solve_qp(H=H, g=g, A=A, b=b, C=C, l=l, u=u)
    warm = solve_qp(H=H, g=g, A=A, b=b, C=C, l=l, u=u, warm_start=cold)
    assert warm.solved
    np.testing.assert_allclose(warm.x, cold.x, rtol=0, atol=1e-9)
    assert warm.iterations <= cold.iterations


def test_infinite_bounds_are_clipped_to_proxsuites_infinity():
    sol = solve_qp(H=np.eye(1), g=np.array([-2.0]), C=np.eye(1), l=[-np.inf], u=[np.inf])
    assert sol.solved and abs(sol.x[0] - 2.0) < 1e-9
    assert INFINITY == 1e20


def test_arguments_are_keyword_only():
    with pytest.raises(TypeError):
        solve_qp(np.eye(2), np.zeros(2))  # l and u swapped places once in proxsuite's API


def test_inconsistent_shapes_are_rejected():
    with pytest.raises(InvalidInputError, match="Hessian"):
        solve_qp(H=np.eye(3), g=np.zeros(2))
    with pytest.raises(InvalidInputError, match="l <= u"):
        solve_qp(H=np.eye(1), g=np.zeros(1), C=np.eye(1), l=[1.0], u=[0.0])
    with pytest.raises(InvalidInputError, match="different sizes"):
        first = solve_qp(H=np.eye(1), g=np.zeros(1))
        solve_qp(H=np.eye(2), g=np.zeros(2), warm_start=first)
