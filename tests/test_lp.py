"""The HiGHS wrapper: optima by two methods, KKT with the returned multipliers, checked verdicts."""

import subprocess
import sys

import numpy as np
import pytest

from graspin.exceptions import InvalidInputError
from graspin.forces.lp import INFINITY, solve_lp


def random_lp(seed, n=7, n_eq=2, n_in=14):
    """A bounded feasible LP: an interior point x0 and box rows keep it so."""
    rng = np.random.default_rng(seed)
    x0 = rng.normal(size=n)
    C = np.vstack([rng.normal(size=(n_in, n)), np.eye(n)])
    l = np.concatenate([np.full(n_in, -np.inf), x0 - 3.0])  # noqa: E741
    u = np.concatenate([C[:n_in] @ x0 + rng.uniform(0.1, 1.0, n_in), x0 + 3.0])
    A = rng.normal(size=(n_eq, n))
    return rng.normal(size=n), A, A @ x0, C, l, u


@pytest.mark.parametrize("seed", range(6))
def test_simplex_and_interior_point_agree_and_the_multipliers_certify_the_optimum(seed):
    g, A, b, C, l, u = random_lp(seed)  # noqa: E741
    simplex = solve_lp(g=g, A=A, b=b, C=C, l=l, u=u, method="highs-ds")
    interior = solve_lp(g=g, A=A, b=b, C=C, l=l, u=u, method="highs-ipm")
    assert simplex.solved and interior.solved
    assert simplex.objective == pytest.approx(interior.objective, rel=1e-8, abs=1e-8)
    for sol in (simplex, interior):
        x, y, z = sol.x, sol.y, sol.z
        # stationarity g + Aᵗy + Cᵗz = 0; z ≥ 0 only on upper bounds, ≤ 0 only on lower ones
        np.testing.assert_allclose(g + A.T @ y + C.T @ z, 0.0, atol=1e-8)
        Cx = C @ x
        assert np.all(Cx <= u + 1e-9) and np.all(Cx >= l - 1e-9)
        np.testing.assert_allclose(A @ x, b, atol=1e-9)
        slack_u = np.where(np.isfinite(u), u - Cx, np.inf)
        slack_l = np.where(np.isfinite(l), Cx - l, np.inf)
        assert np.all(np.where(z > 1e-9, slack_u, 0.0) < 1e-7)  # complementarity
        assert np.all(np.where(z < -1e-9, slack_l, 0.0) < 1e-7)
        # weak duality: the dual objective at these multipliers equals the optimum
        dual = -b @ y - np.sum(np.where(z > 0, z * np.where(np.isfinite(u), u, 0.0), 0.0))
        dual += np.sum(np.where(z < 0, -z * np.where(np.isfinite(l), l, 0.0), 0.0))
        assert dual == pytest.approx(sol.objective, rel=1e-7, abs=1e-7)


def test_an_infeasible_lp_is_called_so_only_with_a_measured_violation():
    # x₀ ≥ 1 and x₀ ≤ −1: the least total violation is 2
    C = np.array([[1.0, 0.0], [1.0, 0.0]])
    sol = solve_lp(g=np.zeros(2), C=C, l=[1.0, -np.inf], u=[np.inf, -1.0])
    assert sol.status == "infeasible" and not sol.solved
    assert sol.infeasibility == pytest.approx(2.0 / 1.0)  # relative to the scale 1
    assert np.all(np.isnan(sol.x))


def test_an_infeasible_equality_system_is_measured_too():
    A = np.array([[1.0, 1.0], [1.0, 1.0]])
    sol = solve_lp(g=np.zeros(2), A=A, b=[0.0, 1e-3])
    assert sol.status == "infeasible" and sol.infeasibility == pytest.approx(1e-3, rel=1e-6)


def test_an_unbounded_lp_is_reported_unbounded():
    sol = solve_lp(g=np.array([-1.0, 0.0]), C=np.eye(2), l=[0.0, 0.0])
    assert sol.status == "unbounded" and not sol.solved


def test_infinite_bounds_and_the_qp_wrappers_infinity_mean_no_bound():
    for big in (np.inf, INFINITY, 10 * INFINITY):
        sol = solve_lp(g=np.array([1.0]), C=np.eye(1), l=[-2.0], u=[big])
        assert sol.solved and sol.x[0] == pytest.approx(-2.0) and sol.z[0] == pytest.approx(-1.0)


def test_the_solution_is_read_only_and_arguments_are_keyword_only():
    sol = solve_lp(g=np.array([1.0]), C=np.eye(1), l=[0.0])
    with pytest.raises(ValueError):
        sol.x[0] = 1.0
    with pytest.raises(TypeError):
        solve_lp(np.array([1.0]))


def test_inconsistent_data_is_rejected():
    with pytest.raises(InvalidInputError, match="columns"):
        solve_lp(g=np.zeros(2), C=np.eye(3))
    with pytest.raises(InvalidInputError, match="l <= u"):
        solve_lp(g=np.zeros(1), C=np.eye(1), l=[1.0], u=[0.0])
    with pytest.raises(InvalidInputError, match="shape"):
        solve_lp(g=np.zeros(2), A=np.eye(2), b=np.zeros(3))
    with pytest.raises(InvalidInputError, match="finite"):
        solve_lp(g=np.array([np.nan]))
    with pytest.raises(InvalidInputError, match="method"):
        solve_lp(g=np.zeros(1), method="simplex")


def test_import_graspin_does_not_load_scipy_optimize():
    code = "import sys, graspin; print('scipy.optimize' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def _lying_first_attempt(monkeypatch, status, x=None):
    """The first HiGHS attempt answers ``status`` (and ``x``); later ones are HiGHS's own."""
    import types

    import graspin.forces.lp

    real, calls = graspin.forces.lp._linprog, []

    def linprog(problem, method):
        calls.append(method)
        if len(calls) == 1:
            return types.SimpleNamespace(status=status, x=x, nit=0, message="made up")
        return real(problem, method)

    monkeypatch.setattr(graspin.forces.lp, "_linprog", linprog)
    return calls


def test_a_false_infeasibility_verdict_is_refuted_and_solved_by_another_method(monkeypatch):
    g, A, b, C, l, u = random_lp(3)  # noqa: E741
    calls = _lying_first_attempt(monkeypatch, status=2)
    sol = solve_lp(g=g, A=A, b=b, C=C, l=l, u=u)
    assert sol.solved and sol.method == "highs-ds" and calls == ["highs", "highs-ds"]
    reference = solve_lp(g=g, A=A, b=b, C=C, l=l, u=u, method="highs-ipm")
    assert sol.objective == pytest.approx(reference.objective, rel=1e-8)


def test_a_solution_that_violates_a_row_is_not_accepted(monkeypatch):
    g, A, b, C, l, u = random_lp(4)  # noqa: E741
    calls = _lying_first_attempt(monkeypatch, status=0, x=np.full(g.shape, 1e3))
    sol = solve_lp(g=g, A=A, b=b, C=C, l=l, u=u)
    assert sol.solved and calls == ["highs", "highs-ds"]
    assert sol.primal_residual < 1e-9


def test_an_lp_no_method_solves_keeps_the_first_verdict(monkeypatch):
    import graspin.forces.lp

    def never(problem, method):
        import types

        return types.SimpleNamespace(status=4, x=None, nit=0, message="numerical trouble")

    monkeypatch.setattr(graspin.forces.lp, "_linprog", never)
    g, A, b, C, l, u = random_lp(5)  # noqa: E741
    sol = solve_lp(g=g, A=A, b=b, C=C, l=l, u=u)
    assert sol.status == "numerical_difficulties" and not sol.solved
    assert sol.message == "numerical trouble" and np.all(np.isnan(sol.x))
