"""The wrapper around DAQP's dual active-set method: graspin's small dense QPs and LPs, fast.

It solves

    minimise ½ xᵗHx + gᵗx   subject to   A x = b,   l ≤ C x ≤ u

for H positive definite (the internal-force QP), or H = 0 (an LP, by DAQP's proximal-point
iterations: each a strictly convex QP, ending on a vertex). A grasp's problems are small (a dozen
or two variables, a few dozen rows) and an active-set method solves them exactly, in a few
iterations of one small factorisation each: 6–12 µs for a hand's internal-force QP where
proxsuite, an interior proximal method, took 160–360 µs cold, and 8–27 µs for a slip LP where
HiGHS's simplex took 140–300 µs, mostly its set-up (measured in ``benchmarks/run.py``).

DAQP's answer is taken when it reports an optimum (exit flag 1): its working set then satisfies
the KKT conditions to its tolerances, with the equalities and the active bounds met to rounding.
Anything else (infeasibility, cycling, the iteration limit) comes back with its status and the
caller asks its other solver (proxsuite for QPs, HiGHS for LPs), which also keeps diagnosing
infeasibility as before. Callers check x against the constraints themselves.

The multipliers follow :class:`graspin.forces.solution.Solution`: Hx + g + Aᵗy + Cᵗz = 0, z > 0
where the upper bound is active and z < 0 where the lower one is (DAQP's own signs).
"""

from __future__ import annotations

import numpy as np

from graspin.exceptions import InvalidInputError
from graspin.forces.solution import INFINITY, Solution, frozen_instance

#: DAQP's sense flag of an equality row (an inequality row is 0).
EQUALITY = 5

#: DAQP's primal tolerance relative to the problem's scale (its default is 1e-6 absolute; the
#: selection's checks ask 1e-9 of the scale, so DAQP must not stop at a violation near that).
PRIMAL_TOL = 1e-12

#: DAQP's dual tolerance: a multiplier of the wrong sign below this counts as zero.
DUAL_TOL = 1e-12

#: The proximal weight of LPs (DAQP's ``eps_prox``): any positive value ends on an optimal
#: vertex; with this one the slip LPs of the benchmark hands took 2–10 outer iterations.
LP_PROX = 1e-2

#: Iterations allowed (DAQP's default is 1000; these problems need under 50).
ITER_LIMIT = 1000

_STATUS = {
    1: "solved",
    2: "solved",  # optimal, a soft constraint relaxed (graspin sets none)
    -1: "primal_infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "max_iter_reached",
    -5: "nonconvex",
    -6: "overdetermined_initial_active_set",
}

_solve = None


def _daqp_solve():
    global _solve
    if _solve is None:
        import daqp  # loaded at the first solve, not at import graspin

        _solve = daqp.solve
    return _solve


def stacked(A: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """DAQP's constraint matrix [A; C] (n_eq + n_in, n) and sense flags for ``A`` and ``C``."""
    rows = np.vstack([A, C]) if A.shape[0] else np.ascontiguousarray(C, dtype=float)
    sense = np.zeros(rows.shape[0], dtype=np.int32)
    sense[: A.shape[0]] = EQUALITY
    return rows, sense


def solve_stacked(
    H: np.ndarray,
    g: np.ndarray,
    rows: np.ndarray,
    sense: np.ndarray,
    b: np.ndarray,
    l: np.ndarray,  # noqa: E741
    u: np.ndarray,
    *,
    warm_start: Solution | None = None,
    lp: bool = False,
    scale: float | None = None,
    iter_limit: int = ITER_LIMIT,
) -> Solution:
    """Solve the checked problem given as :func:`stacked` rows (see the module text).

    Args:
        H: Hessian (n, n), positive definite; ignored for an LP (``lp``: H = 0).
        g: linear term (n,).
        rows: [A; C] (n_eq + n_in, n), from :func:`stacked`; A has ``b.shape[0]`` rows.
        sense: DAQP's flags of ``rows`` (n_eq + n_in,), from :func:`stacked`.
        b: equality right-hand side (n_eq,).
        l: the inequalities' lower bounds (n_in,), −:data:`INFINITY` for none.
        u: their upper bounds (n_in,), :data:`INFINITY` for none.
        warm_start: a solution of a problem of the same sizes (DAQP's or proxsuite's): its
            multipliers give the first working set.
        lp: an LP: ``H`` is not read and DAQP's proximal iterations are on.
        scale: the problem's force scale: DAQP's primal tolerance is :data:`PRIMAL_TOL` times
            it; None: the largest finite bound (at least 1).
        iter_limit: DAQP's iteration limit (working-set changes).

    Returns:
        A :class:`Solution` with ``method`` "daqp"; ``status`` "solved" only at DAQP's optimum.

    Raises:
        InvalidInputError: ``warm_start`` comes from a problem of other sizes.
    """
    n_eq, n = b.shape[0], g.shape[0]
    upper = np.concatenate([b, u])
    lower = np.concatenate([b, l])
    if scale is None:
        finite = np.abs(upper[upper < INFINITY])
        scale = max(1.0, float(np.maximum.reduce(finite, initial=0.0)))
    start = None
    if warm_start is not None:
        if warm_start.y.shape != (n_eq,) or warm_start.z.shape != (l.shape[0],):
            raise InvalidInputError("warm_start comes from a problem of different sizes")
        start = np.concatenate([warm_start.y, warm_start.z])
    # DAQP's wrapper takes writable buffers only (it was not seen to write to them): graspin's
    # arrays are read-only and shared, so DAQP gets copies (about 2 µs in all)
    x, fval, flag, info = _daqp_solve()(
        np.zeros((n, n)) if lp else H.copy(),
        g.copy(),
        rows.copy(),
        upper,
        lower,
        sense.copy(),
        primal_tol=PRIMAL_TOL * scale,
        dual_tol=DUAL_TOL,
        iter_limit=iter_limit,
        eps_prox=LP_PROX if lp else 0.0,
        dual_start=start,
    )
    return _solution(x, fval, flag, info, n_eq, g, lp)


def _solution(x, fval, flag, info, n_eq: int, g: np.ndarray, lp: bool) -> Solution:
    lam = info["lam"]
    x.setflags(write=False)
    lam.setflags(write=False)
    return frozen_instance(
        Solution,
        dict(
            x=x,
            y=lam[:n_eq],
            z=lam[n_eq:],
            status=_STATUS.get(flag) or f"daqp exit flag {flag}",
            iterations=int(info["iterations"]),
            setup_time=float(info["setup_time"]),
            solve_time=float(info["solve_time"]),
            # DAQP's value is ½xᵗHx + gᵗx for a QP; an LP's would hold the proximal term
            objective=float(g.dot(x)) if lp else float(fval),
            primal_residual=np.nan,
            dual_residual=np.nan,
            method="daqp",
        ),
    )


def solve_each(
    H: np.ndarray,
    g: np.ndarray,
    rows: np.ndarray,
    sense: np.ndarray,
    upper: np.ndarray,
    lower: np.ndarray,
    scale: np.ndarray,
    *,
    iter_limit: int = ITER_LIMIT,
) -> tuple[np.ndarray, np.ndarray]:
    """Solve N strictly convex QPs of one shape, one after another: the batch's loop.

    Each is :func:`solve_stacked`'s problem, given as DAQP takes it; only the answers are
    kept (no :class:`Solution` per problem: a batch of grasps checks them itself).

    Args:
        H: Hessians (N, n, n), positive definite.
        g: the linear term shared by all (n,).
        rows: [A; C] of each (N, n_eq + n_in, n).
        sense: the rows' flags shared by all (n_eq + n_in,) (:func:`stacked`).
        upper: each problem's [b; u] (N, n_eq + n_in).
        lower: each problem's [b; l] (N, n_eq + n_in).
        scale: each problem's force scale (N,): DAQP's primal tolerance is
            :data:`PRIMAL_TOL` times it.
        iter_limit: DAQP's iteration limit (working-set changes).

    Returns:
        (x (N, n), solved (N,)): the solutions, and where DAQP reports its optimum (elsewhere
        x is NaN).
    """
    solve = _daqp_solve()
    n = g.shape[0]
    x = np.full((H.shape[0], n), np.nan)
    solved = np.zeros(H.shape[0], dtype=bool)
    # writable buffers (DAQP's wrapper takes no read-only ones): the caller's own arrays
    H, g, rows = np.require(H, requirements="W"), np.array(g), np.require(rows, requirements="W")
    upper, lower = np.require(upper, requirements="W"), np.require(lower, requirements="W")
    sense = np.array(sense)
    tolerances = (PRIMAL_TOL * np.asarray(scale, dtype=float)).tolist()
    for i, tol in enumerate(tolerances):
        xi, _, flag, _ = solve(H[i], g, rows[i], upper[i], lower[i], sense, primal_tol=tol,
                               dual_tol=DUAL_TOL, iter_limit=iter_limit, eps_prox=0.0)  # fmt: skip
        if flag in (1, 2):
            x[i] = xi
            solved[i] = True
    return x, solved


class ActiveSetModel:
    """One strictly convex QP's DAQP workspace, set up once and solved again with new bounds.

    ``daqp.Model`` keeps the factorised problem and, between solves, its last working set:
    a problem solved again (the same rows, other equality right-hand side or bounds) starts
    from there, and its Python call costs a third of :func:`solve_stacked`'s. The answer is
    the optimum all the same (unique for a strictly convex QP; equal to rounding to a fresh
    solve, tests/test_active_set.py). Not thread-safe: one per thread.

    Args:
        H, g, rows, sense, b, l, u: as :func:`solve_stacked` (H positive definite); DAQP
            copies them.
    """

    def __init__(self, H, g, rows, sense, b, l, u) -> None:  # noqa: E741
        import daqp

        self.n_eq = b.shape[0]
        self.g = g
        self.model = daqp.Model()
        self.model.setup(H.copy(), g.copy(), rows.copy(), np.concatenate([b, u]),
                         np.concatenate([b, l]), sense.copy())  # fmt: skip
        self._settings = None

    def solve(self, b, l, u, *, scale: float, iter_limit: int = ITER_LIMIT) -> Solution:  # noqa: E741
        """Solve with right-hand side b (n_eq,) and bounds l, u (n_in,) (see the class text)."""
        settings = (PRIMAL_TOL * scale, iter_limit)
        if settings != self._settings:
            self.model.settings = dict(
                primal_tol=settings[0], dual_tol=DUAL_TOL, iter_limit=iter_limit, eps_prox=0.0
            )
            self._settings = settings
        self.model.update(bupper=np.concatenate([b, u]), blower=np.concatenate([b, l]))
        x, fval, flag, info = self.model.solve()
        return _solution(x, fval, flag, info, self.n_eq, self.g, False)


def solve_active_set(
    *,
    H: np.ndarray | None,
    g: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    C: np.ndarray,
    l: np.ndarray,  # noqa: E741
    u: np.ndarray,
    warm_start: Solution | None = None,
) -> Solution:
    """:func:`solve_stacked` of a problem given as (H, g, A, b, C, l, u); H None for an LP.

    The arrays must be float64, of consistent shapes, bounds clipped to ±:data:`INFINITY`
    (the callers build them so; :func:`graspin.forces.qp.solve_qp` checks a user's).
    """
    rows, sense = stacked(A, C)
    return solve_stacked(H, g, rows, sense, b, l, u, warm_start=warm_start, lp=H is None)
