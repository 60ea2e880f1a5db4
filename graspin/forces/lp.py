"""The one wrapper around HiGHS (``scipy.optimize.linprog``); every LP of graspin goes through it.

It solves

    minimise gᵗx   subject to   A x = b,   l ≤ C x ≤ u

with keyword arguments only, in the shape of :func:`graspin.forces.qp.solve_qp` (H = 0), and
returns the same :class:`graspin.forces.solution.Solution` as the QP wrapper. proxsuite, an
interior QP solver, was seen to call feasible LPs infeasible and never to flag truly infeasible
ones; LPs therefore belong to a simplex/interior-point LP code, and graspin uses HiGHS.

A solver's verdict is checked before it is passed on:

- "solved": the returned x is re-checked against every row; a violation beyond
  :data:`FEASIBILITY_TOL` (relative to the problem's scale) triggers a re-solve by another HiGHS
  method, and the status "inaccurate" if none passes.
- "infeasible": only when the *elastic* LP (every row given a non-negative slack, the sum of the
  slacks minimised) has a positive optimum. That problem is feasible and bounded by construction,
  so its optimum is a measured distance to feasibility
  (:attr:`~graspin.forces.solution.Solution.infeasibility`), not a solver's verdict. If the
  elastic optimum is zero the claim is refuted and the LP is re-solved by another method;
  "failed" if none solves it.
- "unbounded": HiGHS's verdict, after the elastic LP confirmed that the problem is feasible
  (HiGHS's presolve may say "infeasible or unbounded").

scipy is imported on the first solve, not on ``import graspin``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from graspin.exceptions import InvalidInputError
from graspin.forces.solution import INFINITY, Solution
from graspin.validation import readonly

#: HiGHS's primal and dual feasibility tolerances (its smallest allowed values).
HIGHS_TOL = 1e-10
#: Largest row violation of an accepted solution, relative to the problem's scale.
FEASIBILITY_TOL = 1e-8
#: HiGHS methods tried, in order, when the first one's answer fails its check.
FALLBACKS = ("highs-ds", "highs-ipm")

_SCIPY_STATUS = {
    0: "solved",
    1: "iteration_limit",
    2: "infeasible",
    3: "unbounded",
    4: "numerical_difficulties",
}


#: The name of :class:`graspin.forces.solution.Solution` where an LP's answer is meant.
LPSolution = Solution


def solve_lp(
    *,
    g: ArrayLike,
    A: ArrayLike | None = None,
    b: ArrayLike | None = None,
    C: ArrayLike | None = None,
    l: ArrayLike | None = None,  # noqa: E741 (the QP wrapper's name)
    u: ArrayLike | None = None,
    method: str = "highs",
) -> Solution:
    """Solve min gᵗx s.t. A x = b, l ≤ C x ≤ u with HiGHS, and check the answer.

    Args:
        g: linear objective (n,).
        A: equality matrix (n_eq, n), or None.
        b: equality right-hand side (n_eq,), or None.
        C: inequality matrix (n_in, n), or None.
        l: lower bounds (n_in,); None, −inf or ≤ −:data:`INFINITY` for none.
        u: upper bounds (n_in,); None, +inf or ≥ :data:`INFINITY` for none.
        method: the first HiGHS method tried ("highs", "highs-ds" or "highs-ipm"); the others
            of :data:`FALLBACKS` follow when its answer fails a check.

    Returns:
        A :class:`graspin.forces.solution.Solution`; check ``status`` (this function does not
        raise on infeasibility: callers know what the constraints mean and say so).
    """
    if method not in ("highs", *FALLBACKS):
        raise InvalidInputError(
            f"method must be 'highs', 'highs-ds' or 'highs-ipm', got {method!r}"
        )
    g = np.array(g, dtype=float).reshape(-1)
    n = g.shape[0]
    A, b = _pair(A, b, n)
    C = np.zeros((0, n)) if C is None else np.array(C, dtype=float)
    if C.ndim != 2 or C.shape[1] != n:
        raise InvalidInputError(f"LP inequality matrix C must have {n} columns, got {C.shape}")
    m = C.shape[0]
    lo = _bound(l, m, -np.inf)
    hi = _bound(u, m, np.inf)
    if np.any(lo > hi):
        raise InvalidInputError("LP bounds must satisfy l <= u")
    if not (np.all(np.isfinite(g)) and np.all(np.isfinite(A)) and np.all(np.isfinite(b))
            and np.all(np.isfinite(C))):  # fmt: skip
        raise InvalidInputError("LP data must be finite (g, A, b, C)")
    problem = _Problem(g, A, b, C, lo, hi)
    start = time.perf_counter()
    tried = [method] + [f for f in FALLBACKS if f != method]
    first = None
    infeasibility = None
    for attempt in tried:
        res = _linprog(problem, attempt)
        status = _SCIPY_STATUS.get(res.status, "failed")
        message = str(res.message)
        if status == "solved":
            x = np.asarray(res.x, dtype=float)
            if problem.violation(x) <= FEASIBILITY_TOL * problem.scale(x):
                return _solution(problem, res, "solved", attempt, start, 0.0)
            status = "inaccurate"
        elif status in ("infeasible", "unbounded"):
            if infeasibility is None:
                infeasibility = _elastic_infeasibility(problem)
            if infeasibility > FEASIBILITY_TOL:
                # the elastic optimum proves it: no x meets every row
                return _solution(problem, None, "infeasible", attempt, start, infeasibility,
                                 message=res.message)  # fmt: skip
            if status == "unbounded":
                return _solution(problem, None, "unbounded", attempt, start, infeasibility,
                                 message=res.message)  # fmt: skip
            status = "failed"  # "infeasible" refuted: the elastic LP met every row
            message = f"HiGHS ({attempt}) said {message!r}, but the elastic LP meets every row"
        if first is None:
            first = (res, status, attempt, message)
    res, status, attempt, message = first
    x_ok = status == "inaccurate"
    return _solution(problem, res if x_ok else None, status, attempt, start,
                     infeasibility if infeasibility is not None else np.nan,
                     message=message)  # fmt: skip


def _elastic_infeasibility(problem) -> float:
    """Min Σ slacks over the rows of ``problem`` (a :class:`_Problem`), relative to its scale.

    Variables (x, p, q, s_l, s_u) ≥ 0 except x: A x − p + q = b, C x + s_l ≥ l, C x − s_u ≤ u.
    Feasible (x = 0) and bounded below (by 0), so HiGHS's answer is an optimum, not a verdict.
    """
    from scipy.optimize import linprog

    g, A, b, C, lo, hi = problem.g, problem.A, problem.b, problem.C, problem.lo, problem.hi
    n, r = g.shape[0], A.shape[0]
    low, up = np.isfinite(lo), np.isfinite(hi)
    kl, ku = int(low.sum()), int(up.sum())
    width = n + 2 * r + kl + ku
    A_eq = np.hstack([A, -np.eye(r), np.eye(r), np.zeros((r, kl + ku))])
    rows, rhs = [], []
    if kl:  # −C x − s_l ≤ −l
        Cl = np.zeros((kl, width))
        Cl[:, :n] = -C[low]
        Cl[:, n + 2 * r : n + 2 * r + kl] = -np.eye(kl)
        rows.append(Cl), rhs.append(-lo[low])
    if ku:  # C x − s_u ≤ u
        Cu = np.zeros((ku, width))
        Cu[:, :n] = C[up]
        Cu[:, n + 2 * r + kl :] = -np.eye(ku)
        rows.append(Cu), rhs.append(hi[up])
    cost = np.concatenate([np.zeros(n), np.ones(width - n)])
    bounds = [(None, None)] * n + [(0, None)] * (width - n)
    kwargs = {}
    if rows:
        kwargs = dict(A_ub=np.vstack(rows), b_ub=np.concatenate(rhs))
    res = linprog(
        cost,
        A_eq=A_eq if r else None,
        b_eq=b if r else None,
        bounds=bounds,
        method="highs",
        options=_options(),
        **kwargs,
    )
    if res.status != 0:
        return np.nan  # cannot tell; the caller treats NaN as "not proven infeasible"
    return float(res.fun) / problem.scale(np.asarray(res.x[:n]))


@dataclass(frozen=True)
class _Problem:
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    def violation(self, x) -> float:
        Cx = self.C @ x
        return float(
            max(
                np.max(np.abs(self.A @ x - self.b), initial=0.0),
                np.max(Cx - self.hi, initial=0.0),
                np.max(self.lo - Cx, initial=0.0),
            )
        )

    def scale(self, x) -> float:
        """The size of the row values near ``x``: what a violation is compared with."""
        finite = np.concatenate(
            [self.b, self.lo[np.isfinite(self.lo)], self.hi[np.isfinite(self.hi)]]
        )
        rows = np.vstack([self.A, self.C])
        activity = float(np.max(np.abs(rows) @ np.abs(x), initial=0.0)) if rows.size else 0.0
        return max(1.0, float(np.max(np.abs(finite), initial=0.0)), activity)


def _options() -> dict:
    return {
        "primal_feasibility_tolerance": HIGHS_TOL,
        "dual_feasibility_tolerance": HIGHS_TOL,
    }


def _linprog(problem: _Problem, method: str):
    from scipy.optimize import linprog

    low, up = np.isfinite(problem.lo), np.isfinite(problem.hi)
    A_ub = np.vstack([problem.C[up], -problem.C[low]])
    b_ub = np.concatenate([problem.hi[up], -problem.lo[low]])
    r = problem.A.shape[0]
    options = _options()
    if method == "highs-ipm":
        options["ipm_optimality_tolerance"] = 1e-10
    return linprog(
        problem.g,
        A_ub=A_ub if A_ub.shape[0] else None,
        b_ub=b_ub if A_ub.shape[0] else None,
        A_eq=problem.A if r else None,
        b_eq=problem.b if r else None,
        bounds=[(None, None)] * problem.g.shape[0],
        method=method,
        options=options,
    )


def _solution(problem, res, status, method, start, infeasibility, message=None) -> Solution:
    n, r, m = problem.g.shape[0], problem.A.shape[0], problem.C.shape[0]
    if res is None or res.x is None:
        x, y, z = np.full(n, np.nan), np.full(r, np.nan), np.full(m, np.nan)
        objective = primal = dual = np.nan
        iterations = 0 if res is None else int(res.nit)
    else:
        x = np.asarray(res.x, dtype=float)
        low, up = np.isfinite(problem.lo), np.isfinite(problem.hi)
        # scipy's marginals are ∂(optimum)/∂(right-hand side): ≤ 0 for A_ub x ≤ b_ub rows. The
        # Lagrangian gᵗx + yᵗ(Ax − b) + μ_uᵗ(Cx − u) + μ_lᵗ(l − Cx) gives y = −∂/∂b and
        # z = μ_u − μ_l, μ = −marginal of each A_ub row.
        mu = -np.asarray(res.ineqlin.marginals, dtype=float) if m else np.zeros(0)
        z = np.zeros(m)
        z[up] += mu[: int(up.sum())]
        z[low] -= mu[int(up.sum()) :]
        y = -np.asarray(res.eqlin.marginals, dtype=float) if r else np.zeros(0)
        objective = float(problem.g @ x)
        primal = problem.violation(x)
        dual = float(np.max(np.abs(problem.g + problem.A.T @ y + problem.C.T @ z), initial=0.0))
        iterations = int(res.nit)
    return Solution(
        x=readonly(x),
        y=readonly(y),
        z=readonly(z),
        status=status,
        iterations=iterations,
        setup_time=0.0,
        solve_time=time.perf_counter() - start,
        objective=objective,
        primal_residual=primal,
        dual_residual=dual,
        infeasibility=float(infeasibility),
        method=method,
        message=str(message if message is not None else getattr(res, "message", "")),
    )


def _pair(A, b, n):
    if A is None:
        return np.zeros((0, n)), np.zeros(0)
    A = np.array(A, dtype=float)
    b = np.array(b, dtype=float).reshape(-1)
    if A.ndim != 2 or A.shape[1] != n or b.shape != (A.shape[0],):
        raise InvalidInputError(
            f"LP A must have shape (k, {n}) and b shape (k,), got {A.shape} and {b.shape}"
        )
    return A, b


def _bound(value, m, default):
    if value is None:
        return np.full(m, default)
    v = np.array(value, dtype=float).reshape(-1)
    if v.shape != (m,) or np.any(np.isnan(v)):
        raise InvalidInputError(f"LP bounds must have {m} entries and no NaN, got {v.shape}")
    v = v.copy()
    v[v >= INFINITY] = np.inf
    v[v <= -INFINITY] = -np.inf
    return v
