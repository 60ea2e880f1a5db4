"""Selection of contact forces by QP: balance the load, stay in the friction cones, squeeze little.

The contact forces f (shape (nc,), the components of ``grasp.G``'s columns, finger on object,
contact frames) solve

    minimise    ½ fᵗ Q f               ("min_squeeze", Q = I on forces, 1/L² on moments, L the
                                         grasp size: a force of 1 N and a moment of L·1 N weigh
                                         alike)
             or Σᵢ f_n,i               ("sum_normal", an LP)
    subject to  G f + W_ext = 0        (W_ext the wrench the world applies to the object)
                Φᵢ fᵢ ≤ 0              (inscribed friction pyramids, torsion and tilt limits,
                                         :mod:`graspin.contacts.friction`)
                f_n,i ≥ min_normal     (pressing force f_n = −(n component), n outward)
                |Jᵗf| ≤ τ_max          (joint torque limits, optional)

with the limits of a :class:`graspin.forces.limits.ForceLimits`, solved by DAQP's active-set
method (:mod:`graspin.forces.active_set`; proxsuite, :mod:`graspin.forces.qp`, where DAQP finds
no optimum) for the QP and HiGHS (:mod:`graspin.forces.lp`) for the LP. The
inequalities are the rows of the constraint families of :mod:`graspin.forces.limits`, stacked.
The equalities are first reduced to an independent set (G can be rank deficient: two point
contacts do not resist rotation about their line), and a wrench outside G's range is reported as
infeasible before any solve. After the solve the solution is checked, not trusted: equilibrium
residual ≤ 1e-9 relative, every inequality within 1e-9 of its bound relative to the force
scale. An infeasible problem raises :class:`~graspin.exceptions.InfeasibleError` naming the
constraint family that makes it so and its worst rows (:mod:`graspin.forces.infeasibility`).

Variants: forces that stay in the cones under a set of task wrenches
(:mod:`graspin.forces.task_wrenches`), and the most stable forces
(:mod:`graspin.forces.stability`).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from graspin.contacts.friction import friction_used
from graspin.exceptions import ConvergenceError, InfeasibleError, InvalidInputError
from graspin.forces.active_set import solve_stacked, stacked
from graspin.forces.infeasibility import raise_infeasible
from graspin.forces.layout import ForceLayout
from graspin.forces.limits import (
    ConstraintFamily,
    ConstraintRows,
    ForceLimits,
    TaskWrenches,
)
from graspin.forces.lp import solve_lp
from graspin.forces.qp import solve_qp, thread_workspace
from graspin.forces.qp_data import InternalForceQPData, internal_force_qp_data
from graspin.forces.solution import INFINITY, Solution, frozen_instance
from graspin.tolerances import TINY
from graspin.validation import finite_array, readonly

if TYPE_CHECKING:
    from graspin.grasp import Grasp

logger = logging.getLogger(__name__)

#: Relative tolerance of the post-solve checks (equilibrium and inequalities).
CHECK_TOL = 1e-9

OBJECTIVES = ("min_squeeze", "sum_normal")


@dataclass(frozen=True)
class InternalForceQP:
    """The QP of the internal-force selection, ready for :func:`graspin.forces.qp.solve_qp`.

    minimise ½ fᵗHf + gᵗf subject to A f = b and l ≤ C f ≤ u, f of shape (nc,). The rows of C
    are those of :attr:`families`, stacked (:func:`graspin.forces.limits.stack_rows`).

    Attributes:
        H, g: objective (nc, nc) and (nc,).
        A, b: the independent equilibrium equations (r, nc), (r,): the rows of G f = −W_ext
            along G's r principal directions.
        C, l, u: inequalities (m, nc), (m,), (m,); ±:data:`graspin.forces.solution.INFINITY`
            for no bound.
        row_family: the family of each row of C: "cone", "normal" or "torque".
        row_contact: the contact (for "cone" and "normal") or joint (for "torque") of each row.
        row_task: the task wrench each row belongs to (-1: the nominal forces themselves).
        row_label: a readable label of each row.
        l_relaxed: ``l`` with the minimum normal force replaced by 0 (used in diagnoses).
        G: the grasp matrix (6, nc); external_wrench: W_ext (6,) [N; N·m about O].
        scale: a force scale [N] for the relative checks.
        objective: the objective's name.
        weights: the diagonal of Q (nc,) of ``"min_squeeze"`` (1 on forces, 1/L² on moments),
            also the tie-break of ``"sum_normal"`` (see :func:`solve_internal_force_qp`).
        limits: the :class:`graspin.ForceLimits` the rows come from.
        families: the constraint families (:mod:`graspin.forces.limits`) whose rows C holds,
            in diagnosis order: friction cones, minimum normal force, then the torque limits
            and the task wrenches where given.
        layout: the :class:`graspin.forces.layout.ForceLayout` the problem was built from
            (None for a problem made by hand): where proxsuite solves it, :meth:`solve` does so
            in that layout's proxsuite workspace of this thread instead of a new solver object
            (the same answer). Not compared.
        data: the grasp's :class:`graspin.forces.qp_data.InternalForceQPData` the problem
            was built from (None for a problem made by hand or with task wrenches): its
            stacked rows are DAQP's. Not compared.
    """

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray  # noqa: E741
    u: np.ndarray
    row_family: tuple[str, ...]
    row_contact: tuple[int, ...]
    row_task: tuple[int, ...]
    row_label: tuple[str, ...]
    l_relaxed: np.ndarray
    G: np.ndarray
    external_wrench: np.ndarray
    scale: float
    objective: str
    weights: np.ndarray | None = None
    limits: ForceLimits | None = None
    families: tuple[ConstraintFamily, ...] = ()
    layout: ForceLayout | None = field(default=None, compare=False, repr=False)
    data: InternalForceQPData | None = field(default=None, compare=False, repr=False)

    def solve(self, *, warm_start: Solution | None = None) -> Solution:
        """Solve this problem (no checks: see :func:`solve_internal_force_qp`).

        The QP (``min_squeeze``) with DAQP's active-set method (:mod:`graspin.forces.active_set`),
        and where DAQP reports no optimum (an infeasible problem, cycling) with proxsuite
        (:mod:`graspin.forces.qp`), whose answer is then the one returned; the LP
        (``sum_normal``, H = 0) with HiGHS (:mod:`graspin.forces.lp`), which ignores
        ``warm_start``. A grasp's QP solved again in the same thread starts from its own last
        working set (:meth:`graspin.forces.qp_data.InternalForceQPData.active_set_model`)
        rather than from ``warm_start``: the same optimum, to rounding.

        Raises:
            InvalidInputError: ``warm_start`` comes from a problem of other sizes.
        """
        if self.objective == "sum_normal":
            return solve_lp(g=self.g, A=self.A, b=self.b, C=self.C, l=self.l, u=self.u)
        data = self.data
        if data is not None:
            model = data.active_set_model()
            if model is not None:  # solved here before: from its last working set
                sol = model.solve(self.b, self.l, self.u, scale=self.scale)
                if sol.solved:
                    return sol
            rows, sense, lower, upper = data.rows, data.sense, self.l, self.u
        else:  # a problem made by hand: its bounds may be ±inf
            rows, sense = stacked(self.A, self.C)
            lower = np.clip(self.l, -INFINITY, INFINITY)
            upper = np.clip(self.u, -INFINITY, INFINITY)
        sol = solve_stacked(
            self.H, self.g, rows, sense, self.b, lower, upper,
            warm_start=warm_start, scale=self.scale,
        )  # fmt: skip
        if sol.solved:
            return sol
        workspace = None
        if self.layout is not None:
            workspace = thread_workspace(
                self.layout, self.g.shape[0], self.b.shape[0], self.l.shape[0]
            )
        return solve_qp(
            H=self.H,
            g=self.g,
            A=self.A,
            b=self.b,
            C=self.C,
            l=self.l,
            u=self.u,
            warm_start=warm_start,
            workspace=workspace,
        )


@dataclass(frozen=True)
class InternalForces:
    """Contact forces selected by QP, and how close each contact is to its limits.

    Attributes:
        forces: contact forces f (nc,) [N, N·m], the components of ``grasp.G``'s columns.
        alpha: used fraction of friction α of each contact (k,), with the exact (circular)
            cone: α = ‖t‖/(μ f_n) (and the torsion and tilt ratios where the model has
            them, the largest counts); α ≤ 1 always holds here since the pyramids are
            inscribed. Cutkosky & Wright's α_i (Section 2.1).
        friction_margin: 1 − α of each contact (k,): 0 at the onset of slip.
        normal_forces: pressing normal force f_n of each contact (k,) [N].
        torques: joint torques Jᵗf (nv,) [N·m or N] that hold the forces.
        status: the solver's status ("solved").
        iterations: solver iterations.
        setup_time, solve_time: the solver's timings [s] (HiGHS: all in ``solve_time``).
        wall_time: wall-clock time of the solve call, checks included [s].
        objective: the objective's value at ``forces``.
        equilibrium_residual: ‖G f + W_ext‖ relative to the force scale.
        qp: the solver's raw :class:`graspin.forces.solution.Solution` (DAQP's or proxsuite's:
            pass it as ``warm_start`` to re-solve; HiGHS's for the ``sum_normal`` LP).
        problem: the :class:`InternalForceQP` that was solved.

    ``alpha``, ``friction_margin``, ``normal_forces`` and ``torques`` are computed on first
    use, from the product of the forces with the problem's read-out rows (a planner that
    selects forces for many grasps reads the forces only).
    """

    forces: np.ndarray
    status: str
    iterations: int
    setup_time: float
    solve_time: float
    wall_time: float
    objective: float
    equilibrium_residual: float
    qp: Solution
    problem: InternalForceQP
    #: (layout, the read-out's contact components, its Jᵗf part), read by the properties
    _readout: tuple = field(default=None, compare=False, repr=False)

    @cached_property
    def alpha(self) -> np.ndarray:  # noqa: D102 (the class text)
        layout, components, _ = self._readout
        return readonly(layout.alpha(self.forces, components))

    @cached_property
    def friction_margin(self) -> np.ndarray:  # noqa: D102
        return readonly(1.0 - self.alpha)

    @cached_property
    def normal_forces(self) -> np.ndarray:  # noqa: D102
        layout, components, _ = self._readout
        return readonly(-components[2 * layout.normal_index.shape[0] :])

    @cached_property
    def torques(self) -> np.ndarray:  # noqa: D102
        return self._readout[2]


def build_internal_force_qp(
    grasp: Grasp,
    external_wrench: ArrayLike | None = None,
    *,
    limits: ForceLimits,
    objective: str = "min_squeeze",
    task_offsets: ArrayLike | None = None,
) -> InternalForceQP:
    """Assemble the internal-force QP (see the module text) without solving it.

    Args:
        grasp: the grasp.
        external_wrench: W_ext (6,), the wrench the world applies to the object [N; N·m about
            O], world axes; None for none.
        limits: the limits of the forces (minimum normal force, pyramids, torque and planar
            limits).
        objective: "min_squeeze" (½ fᵗQf) or "sum_normal" (Σ f_n, an LP).
        task_offsets: optional (K, nc) force changes D W_k; every inequality is repeated for
            f + offset_k (the task-wrench variant).

    Raises:
        InvalidInputError: ``limits`` is not a :class:`graspin.ForceLimits`, or a value is out
            of range.
        InfeasibleError: W_ext has a component that no contact force can balance.
    """
    limits = _check_limits(limits)
    if objective not in OBJECTIVES:
        raise InvalidInputError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    data = internal_force_qp_data(grasp, limits)
    layout, nc = data.layout, grasp.nc

    if objective == "min_squeeze":
        H, g = data.H, layout.zeros
    else:
        H, g = layout.zeros_hessian, layout.sum_normal  # Σ f_n = −Σ λ_n, an LP

    # equilibrium, reduced to G's range; a wrench outside it cannot be balanced
    if external_wrench is None:
        w, force_scale, w_scale, b = layout.no_wrench, 0.0, 0.0, layout.zeros[: data.A.shape[0]]
    else:
        w = readonly(finite_array("external_wrench", external_wrench, (6,)))
        L = grasp.link_size if data.link_size is None else data.link_size
        force_scale = float(np.abs(w[:3]).sum())
        w_scale = force_scale + float(np.abs(w[3:]).sum()) / L
        outside = data.null_basis.T @ w
        if outside.size and np.linalg.norm(outside) > 1e-9 * max(w_scale, TINY) * max(L, 1.0):
            raise InfeasibleError(
                "infeasible: equilibrium: the external wrench "
                f"{np.array2string(w, precision=4)} [N; N·m] has a component "
                f"{np.array2string(data.null_basis @ outside, precision=4)} that no contact "
                "force can balance (the contacts transmit no force or moment along it)"
            )
        b = readonly(data.rhs(w))
    scale = max(limits.min_normal * len(grasp.contacts), force_scale, w_scale, 1e-3)

    # inequalities: the families' rows for the nominal forces (task −1), then for each task
    # offset (the same families at f + D W_k)
    nominal = layout.rows
    C, lower, upper, relaxed = data.C, data.l, data.u, data.l_relaxed
    tags = (nominal.family, nominal.index, nominal.task, nominal.label)
    families = data.families
    if task_offsets is not None:
        T = finite_array("task_offsets", task_offsets)
        if T.ndim != 2 or T.shape[1] != nc:
            raise InvalidInputError(f"task_offsets must have shape (K, {nc}), got {T.shape}")
        tasks = TaskWrenches(families, T)
        rows = ConstraintRows.concatenate(
            [ConstraintRows(C, lower, upper, relaxed, *tags), _clipped(tasks.rows())], nc
        )
        C, lower, upper, relaxed = (readonly(v) for v in (rows.C, rows.l, rows.u, rows.l_relaxed))
        tags = (rows.family, rows.index, rows.task, rows.label)
        families = (*families, tasks)

    return frozen_instance(
        InternalForceQP,
        dict(
            H=H,
            g=g,
            A=data.A,
            b=b,
            C=C,
            l=lower,
            u=upper,
            row_family=tags[0],
            row_contact=tags[1],
            row_task=tags[2],
            row_label=tags[3],
            l_relaxed=relaxed,
            G=data.G,
            external_wrench=w,
            scale=scale,
            objective=objective,
            weights=data.weights,
            limits=limits,
            families=families,
            layout=layout,
            data=data if task_offsets is None else None,  # C is data.C only without tasks
        ),
    )


def _clipped(rows: ConstraintRows) -> ConstraintRows:
    """``rows`` with their ±inf bounds at ±:data:`graspin.forces.solution.INFINITY`."""

    def clip(v):
        return np.clip(np.array(v, dtype=float), -INFINITY, INFINITY)

    return ConstraintRows(
        rows.C,
        clip(rows.l),
        clip(rows.u),
        clip(rows.l_relaxed),
        rows.family,
        rows.index,
        rows.task,
        rows.label,
    )


def _check_limits(limits) -> ForceLimits:
    if not isinstance(limits, ForceLimits):
        raise InvalidInputError(
            "limits must be a graspin.ForceLimits, e.g. ForceLimits(min_normal=1.0), got "
            f"{limits!r}"
        )
    return limits


def solve_internal_force_qp(
    grasp: Grasp,
    problem: InternalForceQP,
    *,
    warm_start: Solution | None = None,
) -> InternalForces:
    """Solve ``problem`` (from :func:`build_internal_force_qp`) and check the solution.

    The ``"sum_normal"`` LP often has a whole face of optima (a symmetric grip can share a load
    among its contacts in many ways, each with the same Σ f_n), and which vertex a simplex
    returns depends on rounding. Its forces are therefore the unique point of that face with
    the least ½ fᵗQf (Q of ``"min_squeeze"``; a second, proxsuite QP with Σ f_n bounded by the
    LP's optimum to 1e-9), and the LP's own vertex where that QP fails its checks.

    Args:
        grasp: the grasp ``problem`` was built for.
        problem: the QP, from :func:`build_internal_force_qp`.
        warm_start: a previous QP solution (DAQP's or proxsuite's) of a problem of the same
            sizes.

    Raises:
        InfeasibleError: no forces satisfy the constraints; the message names the family and
            its rows that fail worst.
        ConvergenceError: the solver stopped without a solution that passes the checks.
    """
    start = time.perf_counter()
    sol = problem.solve(warm_start=warm_start)
    if warm_start is not None and not sol.solved:
        # warm starts after a change of geometry were seen to stall to max_iter: go cold
        logger.debug("warm start ended with %s; re-solving cold", sol.status)
        sol = problem.solve()
    if not sol.solved:
        raise_infeasible(problem, sol)
    f, objective = sol.x, sol.objective
    if problem.objective == "sum_normal" and problem.weights is not None:
        f = _least_squeeze_optimum(problem, sol)
        objective = None
    data = problem.data
    if data is not None:  # every product with f at once, the same checks
        readout = data.readout.dot(f)
        readout.setflags(write=False)
        m, nv = problem.C.shape[0], grasp.J.shape[1]
        residual = _equilibrium_residual_of(problem, data, f, readout[:6])
    else:
        residual = _equilibrium_residual(problem, f)
    if residual > CHECK_TOL:
        # one projection onto the equalities (a tiny least-squares correction)
        f = f + np.linalg.lstsq(problem.A, problem.b - problem.A @ f, rcond=None)[0]
        residual = _equilibrium_residual(problem, f)
        objective, data = None, None
    if data is not None:  # [C; −C] f − [u; −l] from the same product
        violation = max(float(np.maximum.reduce(readout[6 : 6 + 2 * m] - data.bounds)), 0.0)
    else:
        violation = _worst_violation(problem, f)
    if residual > CHECK_TOL or violation > CHECK_TOL * problem.scale:
        raise ConvergenceError(
            f"the QP solution fails its checks: equilibrium residual {residual:.3g} (expected "
            f"<= {CHECK_TOL:g} relative), worst inequality violation {violation:.3g} N "
            f"(expected <= {CHECK_TOL * problem.scale:.3g}); solver status {sol.status}"
        )
    wall = time.perf_counter() - start
    if objective is None:
        objective = float(0.5 * f.dot(problem.H.dot(f)) + problem.g.dot(f))
    values = dict(
        forces=f if not f.flags.writeable else readonly(f),
        status=sol.status,
        iterations=sol.iterations,
        setup_time=sol.setup_time,
        solve_time=sol.solve_time,
        wall_time=wall,
        objective=objective,
        equilibrium_residual=residual,
        qp=sol,
        problem=problem,
    )
    if data is not None:  # α, f_n and Jᵗf read from the one product, when first asked
        # (read-only views of readout)
        values["_readout"] = (
            data.layout,
            readout[6 + 2 * m + nv :],
            readout[6 + 2 * m : 6 + 2 * m + nv],
        )
        return frozen_instance(InternalForces, values)
    planar = None if problem.limits is None else problem.limits.planar
    alpha = np.array(
        [friction_used(c.model, f[s], planar=planar) for c, s in zip(grasp.contacts, grasp.slices)]
    )
    normals = np.array(
        [-f[s][c.model.indices.index(2)] for c, s in zip(grasp.contacts, grasp.slices)]
    )
    torques = f.dot(grasp.J)  # Jᵗf
    result = frozen_instance(InternalForces, values)
    # computed here (a problem made by hand has no read-out rows): the properties' values
    result.__dict__.update(
        alpha=readonly(alpha),
        friction_margin=readonly(1.0 - alpha),
        normal_forces=readonly(normals),
        torques=readonly(torques),
    )
    return result


def select_internal_forces(
    grasp: Grasp,
    external_wrench: ArrayLike | None = None,
    *,
    limits: ForceLimits,
    objective: str = "min_squeeze",
    warm_start: Solution | InternalForces | None = None,
) -> InternalForces:
    """Contact forces that hold the object as gently as the limits allow (see the module text).

    Args:
        grasp: the grasp.
        external_wrench: the wrench the world applies to the object (6,) [N; N·m about O],
            world axes (e.g. gravity [0, 0, −m g, 0, 0, 0] with O at the centre of mass).
        limits: the limits of the forces, e.g. ``ForceLimits(min_normal=1.0)``.
        objective: "min_squeeze" or "sum_normal".
        warm_start: a previous result (or its ``.qp``) to start from.

    Returns:
        :class:`InternalForces`; ``grasp.stiffness(result.forces, external_wrench=...)`` is
        the stiffness at these forces.

    Raises:
        InfeasibleError: no forces satisfy the limits; the message says which family.
    """
    problem = build_internal_force_qp(grasp, external_wrench, limits=limits, objective=objective)
    if isinstance(warm_start, InternalForces):
        warm_start = warm_start.qp
    return solve_internal_force_qp(grasp, problem, warm_start=warm_start)


def _least_squeeze_optimum(problem: InternalForceQP, sol: Solution) -> np.ndarray:
    """The forces with the least ½ fᵗQf among the LP's optima (``sol`` the LP's vertex)."""
    bound = sol.objective + 1e-9 * max(1.0, abs(sol.objective))
    C = np.vstack([problem.C, problem.g])
    lower = np.concatenate([problem.l, [-np.inf]])
    upper = np.concatenate([problem.u, [bound]])
    nc = problem.g.shape[0]
    second = solve_qp(
        H=np.diag(problem.weights), g=np.zeros(nc), A=problem.A, b=problem.b, C=C, l=lower, u=upper
    )
    f = np.array(second.x)
    if (
        second.solved
        and _equilibrium_residual(problem, f) <= CHECK_TOL
        and _worst_violation(problem, f) <= CHECK_TOL * problem.scale
        and problem.g @ f <= bound + CHECK_TOL * problem.scale
    ):
        return f
    logger.debug("least-squeeze tie-break of the sum_normal LP ended with %s", second.status)
    return np.array(sol.x)


# -- checks ----------------------------------------------------------------------------------
def _equilibrium_residual(problem: InternalForceQP, f: np.ndarray) -> float:
    w = problem.external_wrench
    r = problem.G.dot(f) + w
    scale = max(float(np.abs(f).sum() + np.abs(w).sum()), 1e-300)
    return math.sqrt(r.dot(r)) / scale  # ‖r‖ / scale


def _equilibrium_residual_of(
    problem: InternalForceQP, data: InternalForceQPData, f: np.ndarray, Gf: np.ndarray
) -> float:
    """:func:`_equilibrium_residual` with G f given, in fewer numpy calls (no wrench: no sums)."""
    w = problem.external_wrench
    size = np.abs(f).dot(data.layout.ones)  # |f|₁
    if w is not data.layout.no_wrench:
        Gf = Gf + w
        size += np.abs(w).sum()
    return math.sqrt(Gf.dot(Gf)) / max(float(size), 1e-300)  # ‖G f + W_ext‖ / scale


def _worst_violation(problem: InternalForceQP, f: np.ndarray) -> float:
    Cf = problem.C.dot(f)
    if not Cf.size:
        return 0.0
    return max(float(np.maximum.reduce(np.maximum(Cf - problem.u, problem.l - Cf))), 0.0)
