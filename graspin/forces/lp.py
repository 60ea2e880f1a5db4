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

:class:`ColumnLP` is the fast path for a family of LPs that differ in one column of A (the slip
LPs, one per load direction): it calls HiGHS through ``highspy`` (HiGHS's own Python bindings)
on one model that it keeps, with that column replaced, and presolve off (the LPs have a dozen
variables). Its answers pass the same
row check; anything else is left to :func:`solve_lp`. Without ``highspy`` it is not available
(:func:`column_lp_available`) and callers use :func:`solve_lp`.

scipy and highspy are imported on the first solve, not on ``import graspin``.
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


def polished_vertex(
    sol: Solution,
    *,
    g: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    C: np.ndarray,
    l: np.ndarray,  # noqa: E741
    u: np.ndarray,
    max_tries: int = 5000,
) -> np.ndarray:
    """The optimal vertex of a solved LP met exactly, near HiGHS's answer ``sol``.

    HiGHS meets rows to its tolerance on its own scaled problem, which was seen to leave rows
    2e-9 of their bound beyond it and a slip load 1e-9 off the exact vertex; at a degenerate
    optimum its multipliers may even name a row that does not bind at the exact vertex. The
    exact optimum is a vertex of the rows near their bounds at HiGHS's x: each set of them that
    completes the equalities to a square system of full rank gives a point; of the points that
    meet every row to 1e-12 of the scale (the largest row value at x), the one with the least
    gᵗx is returned (x itself where none does, or where more than ``max_tries`` sets would have
    to be tried).

    Args:
        sol: a solved LP's :class:`Solution`.
        g: that LP's objective (n,).
        A: its equalities (n_eq, n).
        b: their right-hand side (n_eq,).
        C: its inequalities (n_in, n).
        l: their lower bounds (n_in,).
        u: their upper bounds (n_in,) (bounds ±inf or clipped to ±:data:`INFINITY`).
        max_tries: the most square systems solved.
    """
    from itertools import combinations
    from math import comb

    x = np.asarray(sol.x, dtype=float)
    n = x.shape[0]
    problem = _Problem(g, A, b, C, np.asarray(l, dtype=float), np.asarray(u, dtype=float))
    # the size of the row values at x (a far bound such as a cap on the load does not count)
    activity = np.abs(np.vstack([A, C])) @ np.abs(x)
    scale = max(1.0, float(np.abs(b).max(initial=0.0)), float(activity.max(initial=0.0)))
    Cx = C @ x
    near_upper = np.flatnonzero(np.abs(Cx - problem.hi) <= 1e-7 * scale)
    near_lower = np.flatnonzero(np.abs(Cx - problem.lo) <= 1e-7 * scale)
    candidates = [(r, problem.hi[r]) for r in near_upper] + [(r, problem.lo[r]) for r in near_lower]
    need = n - np.linalg.matrix_rank(A) if A.size else n
    if need > len(candidates) or comb(len(candidates), need) > max_tries:
        return x
    best, best_value = x, np.inf
    for chosen in combinations(candidates, need):
        rows = np.vstack([A, C[[r for r, _ in chosen]]])
        if np.linalg.matrix_rank(rows) < n:
            continue
        rhs = np.concatenate([b, [bound for _, bound in chosen]])
        vertex = np.linalg.lstsq(rows, rhs, rcond=None)[0]
        if problem.violation(vertex) > 1e-12 * scale:
            continue
        value = float(g @ vertex)
        if value < best_value:
            best, best_value = vertex, value
    return best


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


# -- the fast path: one kept HiGHS model, one column changed per solve -------------------------
def column_lp_available() -> bool:
    """Whether ``highspy`` (HiGHS's Python bindings, for :class:`ColumnLP`) can be imported."""
    try:
        import highspy  # noqa: F401
    except ImportError:
        return False
    return True


#: HiGHS's options for :class:`ColumnLP`: quiet, no presolve (a dozen variables), the primal
#: simplex (0.65–0.94 of the dual simplex's time on the slip LPs, measured in one process), the
#: tolerances of :func:`solve_lp`.
COLUMN_LP_OPTIONS = (
    ("output_flag", False),
    ("presolve", "off"),
    ("simplex_strategy", 4),
    ("primal_feasibility_tolerance", HIGHS_TOL),
    ("dual_feasibility_tolerance", HIGHS_TOL),
)


class ColumnLP:
    """min gᵗx s.t. A x = b, l ≤ C x ≤ u, solved again and again with one column of A changed.

    The model is built once; :meth:`solve` sets the ``column`` of A (its entries in the
    equality rows), passes the model to HiGHS and solves it (:data:`COLUMN_LP_OPTIONS`: the
    primal simplex, presolve off, the tolerances :data:`HIGHS_TOL` of :func:`solve_lp`) from
    HiGHS's own start, so that an answer does not depend on the solves before it. An answer
    is "solved" only when HiGHS calls it optimal and x meets every row to
    :data:`FEASIBILITY_TOL` of the problem's scale; any other status means "ask
    :func:`solve_lp`", which checks infeasibility and unboundedness claims (this class makes
    none).

    Args:
        g: objective (n,).
        A: equalities (n_eq, n); the entries in ``column`` are replaced by :meth:`solve`.
        b: equality right-hand side (n_eq,).
        C: inequality rows (n_in, n).
        l: lower bounds (n_in,), −inf or ≤ −:data:`INFINITY` for none.
        u: upper bounds (n_in,), +inf or ≥ :data:`INFINITY` for none.
        column: the column of A that changes between solves.

    Raises:
        ImportError: ``highspy`` is not installed (see :func:`column_lp_available`).
    """

    def __init__(
        self,
        *,
        g: ArrayLike,
        A: ArrayLike,
        b: ArrayLike,
        C: ArrayLike,
        l: ArrayLike,  # noqa: E741
        u: ArrayLike,
        column: int,
    ) -> None:
        import highspy

        g = np.array(g, dtype=float).reshape(-1)
        n = g.shape[0]
        A, b = _pair(A, b, n)
        C = np.array(C, dtype=float)
        m = C.shape[0]
        self._problem = _Problem(g, A.copy(), b, C, _bound(l, m, -np.inf), _bound(u, m, np.inf))
        self._column = int(column)
        h = highspy.Highs()
        for option, value in COLUMN_LP_OPTIONS:
            h.setOptionValue(option, value)
        rows = np.vstack([A, C])
        nr = rows.shape[0]
        lp = highspy.HighsLp()
        lp.num_col_, lp.num_row_ = n, nr
        lp.col_cost_ = g
        lp.col_lower_ = np.full(n, -highspy.kHighsInf)
        lp.col_upper_ = np.full(n, highspy.kHighsInf)
        lp.row_lower_ = np.concatenate([b, self._problem.lo])
        lp.row_upper_ = np.concatenate([b, self._problem.hi])
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.num_col_, lp.a_matrix_.num_row_ = n, nr
        # dense column-wise storage: the changing column's zeros stay entries to change
        lp.a_matrix_.start_ = np.arange(0, (n + 1) * nr, nr, dtype=np.int32)
        lp.a_matrix_.index_ = np.tile(np.arange(nr, dtype=np.int32), n)
        self._values = rows.T.reshape(-1)
        lp.a_matrix_.value_ = self._values
        h.passModel(lp)
        self._highs, self._lp, self._optimal = h, lp, highspy.HighsModelStatus.kOptimal
        self._rows, self._abs_rows = rows, np.abs(rows)
        self._row_lo, self._row_hi = lp.row_lower_, lp.row_upper_
        lo, hi = self._problem.lo, self._problem.hi
        finite = np.concatenate(
            [np.abs(b), np.abs(lo[np.isfinite(lo)]), np.abs(hi[np.isfinite(hi)])]
        )
        self._bound_scale = max(1.0, float(finite.max(initial=0.0)))

    def solve(self, column_values: ArrayLike) -> Solution:
        """Solve with A's column set to ``column_values`` (n_eq,); see the class text."""
        start = time.perf_counter()
        values = np.asarray(column_values, dtype=float)
        h, c, problem, rows = self._highs, self._column, self._problem, self._rows
        r = problem.A.shape[0]
        rows[:r, c] = values
        self._abs_rows[:r, c] = np.abs(values)
        problem.A[:, c] = values
        # the model passed again, whole, rather than changed in place: HiGHS drops entries set
        # to zero and appends them again later, so the column's order (and at a degenerate
        # optimum the vertex and multipliers) would depend on the solves before; each solve
        # from HiGHS's own start (the previous basis saved under 10 % here: the new column
        # refactorises it, and the optima differ)
        lp, start_c = self._lp, c * rows.shape[0]
        self._values[start_c : start_c + r] = values  # column-wise: column c's equality rows
        lp.a_matrix_.value_ = self._values
        h.passModel(lp)
        h.run()
        status = h.getModelStatus()
        if status != self._optimal:
            return _solution(problem, None, "failed", "highspy", start, np.nan,
                             message=h.modelStatusToString(status))  # fmt: skip
        sol = h.getSolution()
        x = np.asarray(sol.col_value, dtype=float)
        # HiGHS's row duals π satisfy g − [A; C]ᵗπ = the reduced costs, zero for these free
        # columns: y = −π on the equalities and z = −π on C (z > 0 at an upper bound)
        dual = -np.asarray(sol.row_dual, dtype=float)
        # the row check of solve_lp (_Problem.violation and .scale), in fewer steps
        activity = rows @ x
        primal = float(max(np.max(activity - self._row_hi), np.max(self._row_lo - activity), 0.0))
        scale = max(self._bound_scale, float(np.max(self._abs_rows @ np.abs(x))))
        if not primal <= FEASIBILITY_TOL * scale:
            return _solution(problem, None, "inaccurate", "highspy", start, np.nan,
                             message=f"a row is violated by {primal:.3g}")  # fmt: skip
        return Solution(
            x=readonly(x),
            y=readonly(dual[:r]),
            z=readonly(dual[r:]),
            status="solved",
            iterations=0,
            setup_time=0.0,
            solve_time=time.perf_counter() - start,
            objective=float(problem.g @ x),
            primal_residual=primal,
            dual_residual=float(np.max(np.abs(problem.g + rows.T @ dual))),
            method="highspy",
            infeasibility=0.0,
        )
