"""Why an internal-force problem is infeasible: the constraint family, its contact, how much.

A solver's verdict is not proof (proxsuite, with tight infeasibility tolerances, runs to
max_iter instead), so each constraint family of the problem (:mod:`graspin.forces.limits`) is
tested in turn by an elastic LP that is feasible by construction: the families before it hold
exactly, its own rows (or, for the friction cones, the equilibrium) get slacks s ≥ 0, and Σ s is
minimised by HiGHS (:func:`graspin.forces.lp.solve_lp`). A positive optimum certifies that the
family cannot be met together with the earlier ones; the rows with the largest slacks at that
optimum say which contacts or joints miss by how much (an example: where several compromises are
as good, the LP picks one).

The order: the friction cones (with f_n ≥ 0) against the equilibrium, then the minimum normal
force, then the joint torque limits, then the task-wrench rows.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NoReturn

import numpy as np

from graspin.exceptions import ConvergenceError, InfeasibleError
from graspin.forces.limits import ConstraintRows
from graspin.forces.lp import solve_lp

if TYPE_CHECKING:
    from graspin.forces.selection import InternalForceQP
    from graspin.forces.solution import Solution

#: The elastic optimum (relative to the problem's force scale) above which a family counts as
#: the cause of the infeasibility.
GAP_TOL = 1e-7


def raise_infeasible(problem: InternalForceQP, sol: Solution) -> NoReturn:
    """Find the constraint family that makes ``problem`` infeasible, and raise saying so.

    Args:
        problem: the problem whose solve failed.
        sol: the failed solver's answer (named when no family is to blame).

    Raises:
        InfeasibleError: "infeasible: <family>: <what it means> (relative violation at best
            <gap>)", then the worst rows at that best compromise.
        ConvergenceError: every family is feasible, so the solver failed on a feasible problem.
    """
    families = problem.families
    if not families:  # a problem made by hand, not by build_internal_force_qp: nothing to test
        raise ConvergenceError(
            f"the internal-force QP ended with status {sol.status!r} after {sol.iterations} "
            "iterations (the problem lists no constraint families to diagnose)"
        )
    family = np.array(problem.row_family)
    task = np.array(problem.row_task)
    masks = [f.selects(family, task) for f in families]
    # first: the friction cones with f_n ≥ 0 (the per-contact rows at their relaxed bounds)
    # against the equilibrium
    first = np.zeros(len(family), dtype=bool)
    for f, mask in zip(families, masks):
        if f.per_contact:
            first |= mask
    gap, x = _elastic_gap(problem, first, problem.l_relaxed, None)
    if gap > GAP_TOL:
        nc = problem.G.shape[1]
        unbalanced = problem.G @ x[:nc] + problem.external_wrench
        raise InfeasibleError(
            f"infeasible: {families[0].name}: {families[0].advice} (relative violation at best "
            f"{gap:.3g}); at best the wrench {np.array2string(unbalanced, precision=4)} "
            "[N; N·m] stays unbalanced"
        )
    hard = masks[0].copy()
    for f, soft in zip(families[1:], masks[1:]):
        if soft.any():
            gap, x = _elastic_gap(problem, hard, problem.l, soft)
            if gap > GAP_TOL:
                nc = problem.G.shape[1]
                worst = f.explain(_rows(problem, soft), x[nc:], problem.scale)
                raise InfeasibleError(
                    f"infeasible: {f.name}: {f.advice} (relative violation at best {gap:.3g})"
                    + (f"; at best {worst}" if worst else "")
                )
        hard = hard | soft
    raise ConvergenceError(
        f"the internal-force QP ended with status {sol.status!r} after {sol.iterations} "
        "iterations although each constraint family is feasible"
    )


def _rows(problem: InternalForceQP, mask: np.ndarray) -> ConstraintRows:
    """The rows of ``problem`` under ``mask``, as the families gave them."""
    picked = np.flatnonzero(mask)
    return ConstraintRows(
        C=problem.C[picked],
        l=problem.l[picked],
        u=problem.u[picked],
        l_relaxed=problem.l_relaxed[picked],
        family=tuple(problem.row_family[k] for k in picked),
        index=tuple(problem.row_contact[k] for k in picked),
        task=tuple(problem.row_task[k] for k in picked),
        label=tuple(problem.row_label[k] for k in picked),
    )


def _elastic_gap(problem: InternalForceQP, hard, lo, soft) -> tuple[float, np.ndarray]:
    """Min Σ s (relative to the force scale) with slacks s ≥ 0 on ``soft`` rows, or on A f = b.

    An LP solved by HiGHS (:func:`graspin.forces.lp.solve_lp`): feasible (large slacks) and bounded
    below (by 0) by construction, so its optimum measures the violation, not a solver's verdict.

    Returns:
        (the relative optimum, the LP's solution (f, slacks)).
    """
    nc = problem.H.shape[0]
    r = problem.A.shape[0]
    n_hard = int(hard.sum())
    if soft is None:  # slacks on the equilibrium: A f − p + q = b, p, q ≥ 0
        k = 2 * r
        A = np.hstack([problem.A, -np.eye(r), np.eye(r)])
        C = np.vstack(
            [
                np.hstack([problem.C[hard], np.zeros((n_hard, k))]),
                np.hstack([np.zeros((k, nc)), np.eye(k)]),  # p, q ≥ 0
            ]
        )
        lower = np.concatenate([lo[hard], np.zeros(k)])
        upper = np.concatenate([problem.u[hard], np.full(k, np.inf)])
    else:
        k = int(soft.sum())
        A = np.hstack([problem.A, np.zeros((r, k))])
        Cs = problem.C[soft]
        C = np.vstack(
            [
                np.hstack([problem.C[hard], np.zeros((n_hard, k))]),
                np.hstack([Cs, -np.eye(k)]),  # C f − s ≤ u
                np.hstack([Cs, np.eye(k)]),  # C f + s ≥ l
                np.hstack([np.zeros((k, nc)), np.eye(k)]),  # s ≥ 0
            ]
        )
        lower = np.concatenate([lo[hard], np.full(k, -np.inf), problem.l[soft], np.zeros(k)])
        upper = np.concatenate(
            [problem.u[hard], problem.u[soft], np.full(k, np.inf), np.full(k, np.inf)]
        )
    g = np.concatenate([np.zeros(nc), np.ones(k)])
    sol = solve_lp(g=g, A=A, b=problem.b, C=C, l=lower, u=upper)
    if not sol.solved:
        raise ConvergenceError(
            f"the elastic feasibility LP ended with status {sol.status!r} ({sol.message}); "
            "cannot tell which constraint makes the force selection infeasible"
        )
    return float(max(sol.objective, 0.0) / problem.scale), np.array(sol.x)
