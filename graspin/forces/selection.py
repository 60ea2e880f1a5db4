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

with proxsuite (:mod:`graspin.forces.qp`) for the QP and HiGHS (:mod:`graspin.forces.lp`) for the
LP. The equalities are first reduced to an independent set (G can be rank deficient: two point
contacts do not resist rotation about their line), and a wrench outside G's range is reported as
infeasible before any solve. After the solve the solution is checked, not trusted: equilibrium
residual ≤ 1e-9 relative, every inequality within 1e-9 of its bound relative to the force
scale. An infeasible problem raises :class:`~graspin.exceptions.InfeasibleError` naming the
constraint family that makes it so, found by elastic LPs (HiGHS) with the families added one at
a time (friction cones, then the minimum normal force, then the torque limits, then the
task-wrench rows).

The task-wrench variant (:func:`select_internal_forces_for_wrenches`) keeps a passive hand
inside its cones for every wrench of a set: under a task wrench W_k the contact forces become
f + D W_k, D the force response of the grasp's stiffness
(:func:`graspin.forces.slip.passive_response`), and the rows above are repeated for each f + D W_k.
D comes from the structural stiffness (independent of f, so the problem stays a QP) or, with
``geometric=True``, from the stiffness at the selected forces by a fixed-point iteration. The
constraints are linear in W_k, so the vertices of a box of wrenches
(:func:`wrench_box_vertices`) cover the whole box.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from graspin.contacts.friction import PlanarLimits, friction_used, linearized_cone
from graspin.exceptions import ConvergenceError, InfeasibleError, InvalidInputError
from graspin.forces.lp import LPSolution, solve_lp
from graspin.forces.qp import QPSolution, solve_qp
from graspin.validation import finite_array, nonnegative, readonly

logger = logging.getLogger(__name__)

#: Relative tolerance of the post-solve checks (equilibrium and inequalities).
CHECK_TOL = 1e-9

OBJECTIVES = ("min_squeeze", "sum_normal")


@dataclass(frozen=True)
class InternalForceQP:
    """The QP of the internal-force selection, ready for :func:`graspin.forces.qp.solve_qp`.

    minimise ½ fᵗHf + gᵗf subject to A f = b and l ≤ C f ≤ u, f of shape (nc,).

    Attributes:
        H, g: objective (nc, nc) and (nc,).
        A, b: the independent equilibrium equations (r, nc), (r,): the rows of G f = −W_ext
            along G's r principal directions.
        C, l, u: inequalities (m, nc), (m,), (m,); ±:data:`graspin.forces.qp.INFINITY` for no bound.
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

    def solve(self, *, warm_start: QPSolution | None = None) -> QPSolution | LPSolution:
        """Solve this problem (no checks: see :func:`solve_internal_force_qp`).

        The QP (``min_squeeze``) with proxsuite (:mod:`graspin.forces.qp`); the LP (``sum_normal``,
        H = 0) with HiGHS (:mod:`graspin.forces.lp`), which ignores ``warm_start``.
        """
        if self.objective == "sum_normal":
            return solve_lp(g=self.g, A=self.A, b=self.b, C=self.C, l=self.l, u=self.u)
        return solve_qp(
            H=self.H,
            g=self.g,
            A=self.A,
            b=self.b,
            C=self.C,
            l=self.l,
            u=self.u,
            warm_start=warm_start,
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
        qp: the raw :class:`graspin.forces.qp.QPSolution` (pass it as ``warm_start`` to re-solve),
            a :class:`graspin.forces.lp.LPSolution` for the ``sum_normal`` LP.
        problem: the :class:`InternalForceQP` that was solved.
    """

    forces: np.ndarray
    alpha: np.ndarray
    friction_margin: np.ndarray
    normal_forces: np.ndarray
    torques: np.ndarray
    status: str
    iterations: int
    setup_time: float
    solve_time: float
    wall_time: float
    objective: float
    equilibrium_residual: float
    qp: QPSolution | LPSolution
    problem: InternalForceQP


def torque_limit_vector(grasp, torque_limits) -> np.ndarray | None:
    """τ_max (nv,) from None, "urdf" (``hand.model.effortLimit``) or a scalar/array.

    Given limits must be > 0, +inf meaning "no limit" for that joint (a limit of 0 or below
    would otherwise pass unseen as no limit). Only the URDF's entries that are not positive
    and finite (a URDF joint without an effort) mean "no limit".
    """
    if torque_limits is None:
        return None
    nv = grasp.hand.nv
    if isinstance(torque_limits, str):
        if torque_limits != "urdf":
            raise InvalidInputError(
                f"torque_limits must be None, 'urdf' or an array of {nv}, got {torque_limits!r}"
            )
        tau = np.array(grasp.hand.model.effortLimit, dtype=float)
        return np.where((tau > 0) & np.isfinite(tau), tau, np.inf)
    tau = finite_array("torque_limits", torque_limits, posinf=True)
    if tau.ndim == 0:
        tau = np.full(nv, float(tau))
    if tau.shape != (nv,):
        raise InvalidInputError(f"torque_limits must have {nv} entries, got shape {tau.shape}")
    if np.any(~(tau > 0)):
        raise InvalidInputError(
            f"torque_limits must be > 0 [N·m, N] (inf: no limit), got {tau.tolist()}"
        )
    return tau


def build_internal_force_qp(
    grasp,
    external_wrench=None,
    *,
    min_normal: float,
    facets: int = 8,
    friction_scale: float = 1.0,
    torque_limits=None,
    objective: str = "min_squeeze",
    planar: PlanarLimits | None = None,
    task_offsets=None,
) -> InternalForceQP:
    """Assemble the internal-force QP (see the module text) without solving it.

    Args:
        grasp: the :class:`graspin.Grasp`.
        external_wrench: W_ext (6,), the wrench the world applies to the object [N; N·m about
            O], world axes; None for none.
        min_normal: the smallest pressing normal force at every contact [N] (≥ 0).
        facets: faces of each inscribed friction pyramid (≥ 3).
        friction_scale: use s·μ (0 < s ≤ 1) in the cones, leaving a friction margin of at
            least 1 − s at every contact (α ≤ s).
        torque_limits: None, "urdf" (the URDF's effort limits) or τ_max (nv,) [N·m or N].
        objective: "min_squeeze" (½ fᵗQf) or "sum_normal" (Σ f_n, an LP).
        planar: moment limits of planar contacts (default: m_l, m_m, m_n unbounded).
        task_offsets: optional (K, nc) force changes D W_k; every inequality is repeated for
            f + offset_k (the task-wrench variant).

    Raises:
        InfeasibleError: W_ext has a component that no contact force can balance.
    """
    min_normal = nonnegative("min_normal", min_normal)
    if objective not in OBJECTIVES:
        raise InvalidInputError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    nc, G = grasp.nc, np.asarray(grasp.G)
    w = (
        np.zeros(6)
        if external_wrench is None
        else finite_array("external_wrench", external_wrench, (6,))
    )
    tau = torque_limit_vector(grasp, torque_limits)
    L = grasp.link_size

    # objective
    weights = np.ones(nc)
    normal_index = []
    for c, s in zip(grasp.contacts, grasp.slices):
        idx = np.arange(s.start, s.stop)
        weights[idx[3:]] = 1.0 / L**2  # moments [N·m] weigh like forces [N] at arm L
        normal_index.append(s.start + c.model.indices.index(2))
    if objective == "min_squeeze":
        H, g = np.diag(weights), np.zeros(nc)
    else:
        H, g = np.zeros((nc, nc)), np.zeros(nc)
        g[normal_index] = -1.0  # Σ f_n = −Σ λ_n

    # equilibrium, reduced to G's range; a wrench outside it cannot be balanced
    U, sv, Vt = np.linalg.svd(G)
    rank = int(np.sum(sv > 1e-10 * max(sv.max(initial=0.0), 1e-300)))
    w_scale = float(np.abs(w[:3]).sum() + np.abs(w[3:]).sum() / L)
    outside = U[:, rank:].T @ w
    if outside.size and np.linalg.norm(outside) > 1e-9 * max(w_scale, 1e-300) * max(L, 1.0):
        raise InfeasibleError(
            "infeasible: equilibrium: the external wrench "
            f"{np.array2string(w, precision=4)} [N; N·m] has a component "
            f"{np.array2string(U[:, rank:] @ outside, precision=4)} that no contact force "
            "can balance (the contacts transmit no force or moment along it)"
        )
    A = sv[:rank, None] * Vt[:rank]
    b = -U[:, :rank].T @ w

    # inequalities, for the nominal forces (task −1) and each task offset
    offsets = [np.zeros(nc)]
    if task_offsets is not None:
        T = finite_array("task_offsets", task_offsets)
        if T.ndim != 2 or T.shape[1] != nc:
            raise InvalidInputError(f"task_offsets must have shape (K, {nc}), got {T.shape}")
        offsets += list(T)
    rows, lo, hi, lo_relaxed = [], [], [], []
    family, contact, task, label = [], [], [], []
    cones = [
        linearized_cone(c.model, facets=facets, friction_scale=friction_scale, planar=planar)
        for c in grasp.contacts
    ]
    for k, o in enumerate(offsets):
        for i, (cone, s) in enumerate(zip(cones, grasp.slices)):
            for r, name in zip(cone.matrix, cone.labels):
                row = np.zeros(nc)
                row[s] = r
                rows.append(row)
                bound = -r @ o[s]
                lo.append(-np.inf), hi.append(bound), lo_relaxed.append(-np.inf)
                family.append("cone"), contact.append(i), task.append(k - 1)
                label.append(f"contact {i} {name}")
            row = np.zeros(nc)
            row[s] = cone.normal_row
            rows.append(row)
            shift = cone.normal_row @ o[s]
            lo.append(min_normal - shift), hi.append(np.inf), lo_relaxed.append(-shift)
            family.append("normal"), contact.append(i), task.append(k - 1)
            label.append(f"contact {i} f_n >= {min_normal:g} N")
        if tau is not None:
            Jt = np.asarray(grasp.J).T
            for j in range(grasp.hand.nv):
                if not np.isfinite(tau[j]):
                    continue
                shift = Jt[j] @ o
                rows.append(Jt[j])
                lo.append(-tau[j] - shift), hi.append(tau[j] - shift)
                lo_relaxed.append(-tau[j] - shift)
                family.append("torque"), contact.append(j), task.append(k - 1)
                label.append(f"joint {grasp.hand.joint_names[j]} |tau| <= {tau[j]:g}")
    scale = max(min_normal * len(grasp.contacts), float(np.abs(w[:3]).sum()), w_scale, 1e-3)
    from graspin.forces.qp import INFINITY

    clip = lambda v: readonly(np.clip(np.array(v, dtype=float), -INFINITY, INFINITY))  # noqa: E731
    return InternalForceQP(
        H=readonly(H),
        g=readonly(g),
        A=readonly(A),
        b=readonly(b),
        C=readonly(np.array(rows).reshape(-1, nc)),
        l=clip(lo),
        u=clip(hi),
        row_family=tuple(family),
        row_contact=tuple(contact),
        row_task=tuple(task),
        row_label=tuple(label),
        l_relaxed=clip(lo_relaxed),
        G=readonly(G.copy()),
        external_wrench=readonly(w),
        scale=scale,
        objective=objective,
        weights=readonly(weights),
    )


def solve_internal_force_qp(
    grasp,
    problem: InternalForceQP,
    *,
    warm_start: QPSolution | None = None,
    planar: PlanarLimits | None = None,
) -> InternalForces:
    """Solve ``problem`` (from :func:`build_internal_force_qp`) and check the solution.

    The ``"sum_normal"`` LP often has a whole face of optima (a symmetric grip can share a load
    among its contacts in many ways, each with the same Σ f_n), and which vertex a simplex
    returns depends on rounding. Its forces are therefore the unique point of that face with
    the least ½ fᵗQf (Q of ``"min_squeeze"``; a second, proxsuite QP with Σ f_n bounded by the
    LP's optimum to 1e-9), and the LP's own vertex where that QP fails its checks.

    Raises:
        InfeasibleError: no forces satisfy the constraints; the message names the family.
        ConvergenceError: the solver stopped without a solution that passes the checks.
    """
    start = time.perf_counter()
    sol = problem.solve(warm_start=warm_start)
    if warm_start is not None and not sol.solved:
        # warm starts after a change of geometry were seen to stall to max_iter: go cold
        logger.debug("warm start ended with %s; re-solving cold", sol.status)
        sol = problem.solve()
    if not sol.solved:
        _raise_infeasible(problem, sol)
    f = np.array(sol.x)
    if problem.objective == "sum_normal" and problem.weights is not None:
        f = _least_squeeze_optimum(problem, sol)
    residual = _equilibrium_residual(problem, f)
    if residual > CHECK_TOL:
        # one projection onto the equalities (a tiny least-squares correction)
        f = f + np.linalg.lstsq(problem.A, problem.b - problem.A @ f, rcond=None)[0]
        residual = _equilibrium_residual(problem, f)
    violation = _worst_violation(problem, f)
    if residual > CHECK_TOL or violation > CHECK_TOL * problem.scale:
        raise ConvergenceError(
            f"the QP solution fails its checks: equilibrium residual {residual:.3g} (expected "
            f"<= {CHECK_TOL:g} relative), worst inequality violation {violation:.3g} N "
            f"(expected <= {CHECK_TOL * problem.scale:.3g}); solver status {sol.status}"
        )
    wall = time.perf_counter() - start
    alpha = np.array(
        [friction_used(c.model, f[s], planar=planar) for c, s in zip(grasp.contacts, grasp.slices)]
    )
    normals = np.array(
        [-f[s][c.model.indices.index(2)] for c, s in zip(grasp.contacts, grasp.slices)]
    )
    return InternalForces(
        forces=readonly(f),
        alpha=readonly(alpha),
        friction_margin=readonly(1.0 - alpha),
        normal_forces=readonly(normals),
        torques=readonly(np.asarray(grasp.J).T @ f),
        status=sol.status,
        iterations=sol.iterations,
        setup_time=sol.setup_time,
        solve_time=sol.solve_time,
        wall_time=wall,
        objective=float(0.5 * f @ problem.H @ f + problem.g @ f),
        equilibrium_residual=residual,
        qp=sol,
        problem=problem,
    )


def select_internal_forces(
    grasp,
    external_wrench=None,
    *,
    min_normal: float,
    facets: int = 8,
    friction_scale: float = 1.0,
    torque_limits=None,
    objective: str = "min_squeeze",
    planar: PlanarLimits | None = None,
    warm_start: QPSolution | InternalForces | None = None,
) -> InternalForces:
    """Contact forces that hold the object as gently as the limits allow (see the module text).

    Args:
        grasp: the :class:`graspin.Grasp`.
        external_wrench: the wrench the world applies to the object (6,) [N; N·m about O],
            world axes (e.g. gravity [0, 0, −m g, 0, 0, 0] with O at the centre of mass).
        min_normal: smallest pressing normal force at each contact [N].
        facets: faces of the inscribed friction pyramids.
        friction_scale: use s·μ in the cones (α ≤ s; see :func:`build_internal_force_qp`).
        torque_limits: None, "urdf" or τ_max (nv,).
        objective: "min_squeeze" or "sum_normal".
        planar: moment limits of planar contacts.
        warm_start: a previous result (or its ``.qp``) to start from.

    Returns:
        :class:`InternalForces`; ``grasp.stiffness(result.forces, external_wrench=...)`` is
        the stiffness at these forces.

    Raises:
        InfeasibleError: no forces satisfy the limits; the message says which family.
    """
    problem = build_internal_force_qp(
        grasp,
        external_wrench,
        min_normal=min_normal,
        facets=facets,
        friction_scale=friction_scale,
        torque_limits=torque_limits,
        objective=objective,
        planar=planar,
    )
    if isinstance(warm_start, InternalForces):
        warm_start = warm_start.qp
    return solve_internal_force_qp(grasp, problem, warm_start=warm_start, planar=planar)


def wrench_box_vertices(lower, upper) -> np.ndarray:
    """The vertices (K, 6) of the box lower ≤ W ≤ upper of wrenches [N; N·m].

    Components with lower == upper are not split, so a box of forces only has at most 8
    vertices.
    """
    lo = finite_array("lower", lower, (6,))
    hi = finite_array("upper", upper, (6,))
    if np.any(lo > hi):
        raise InvalidInputError(f"wrench box needs lower <= upper, got {lo} and {hi}")
    free = [i for i in range(6) if hi[i] > lo[i]]
    vertices = []
    for corner in range(2 ** len(free)):
        v = lo.copy()
        for bit, i in enumerate(free):
            if corner >> bit & 1:
                v[i] = hi[i]
        vertices.append(v)
    return np.array(vertices)


@dataclass(frozen=True)
class TaskInternalForces:
    """Nominal forces that keep a passive hand in its cones for every task wrench of a set.

    Attributes:
        nominal: the :class:`InternalForces` of the nominal load (its QP has the task rows).
        task_wrenches: the task wrenches (K, 6) [N; N·m about O], added to the nominal one.
        response: D (nc, 6), contact-force change per unit external wrench.
        task_forces: the contact forces f + D W_k under each task wrench (K, nc).
        task_alpha: used fraction of friction (exact cone) under each task wrench (K, k).
        iterations: fixed-point iterations (1 without geometric terms).
    """

    nominal: InternalForces
    task_wrenches: np.ndarray
    response: np.ndarray
    task_forces: np.ndarray
    task_alpha: np.ndarray
    iterations: int


def select_internal_forces_for_wrenches(
    grasp,
    task_wrenches,
    external_wrench=None,
    *,
    min_normal: float,
    facets: int = 8,
    friction_scale: float = 1.0,
    torque_limits=None,
    objective: str = "min_squeeze",
    planar: PlanarLimits | None = None,
    geometric: bool = False,
    max_iter: int = 30,
) -> TaskInternalForces:
    """Forces for ``external_wrench`` that keep every contact inside its cone for each task wrench.

    Under task wrench W_k (added to ``external_wrench``; the world applies it to the object)
    the passive hand's contact forces become f + D W_k, D the stiffness response of
    :func:`graspin.forces.slip.passive_response`; the cone, minimum-normal and torque rows hold for
    every k as well as for f itself.

    Args:
        task_wrenches: (K, 6) wrenches [N; N·m about O]; for a box use
            :func:`wrench_box_vertices`.
        grasp: the grasp.
        external_wrench: the nominal wrench the world applies (6,) [N; N·m about O].
        min_normal: smallest pressing normal force [N], nominal and under every task wrench.
        facets: faces of the inscribed friction pyramids.
        friction_scale: use s·μ in the cones (α ≤ s; see :func:`build_internal_force_qp`).
        torque_limits: None, "urdf" or τ_max (nv,), nominal and under every task wrench.
        objective: "min_squeeze" or "sum_normal", on the nominal forces.
        planar: moment limits of planar contacts.
        geometric: False: D from the structural stiffness (independent of f, one QP). True:
            D at the selected forces (geometric terms), by fixed-point iteration.
        max_iter: iteration limit of the fixed point.

    Raises:
        InfeasibleError: no nominal forces keep every task wrench inside the cones.
        ConvergenceError: the fixed point did not converge.
    """
    from graspin.forces.slip import passive_response

    W = finite_array("task_wrenches", task_wrenches)
    if W.ndim != 2 or W.shape[1] != 6:
        raise InvalidInputError(f"task_wrenches must have shape (K, 6), got {W.shape}")
    forces = None
    result = None
    for iteration in range(1, max_iter + 1):  # noqa: B007 (reported below)
        response = passive_response(
            grasp,
            forces if geometric else None,
            np.eye(6),
            external_wrench=external_wrench if geometric else None,
            geometric=geometric,
            allow_unresisted=True,
        )
        D = response.forces
        offsets = W @ D.T
        # a task wrench along an unresisted motion cannot be held passively
        _check_resisted(response, W)
        problem = build_internal_force_qp(
            grasp,
            external_wrench,
            min_normal=min_normal,
            facets=facets,
            friction_scale=friction_scale,
            torque_limits=torque_limits,
            objective=objective,
            planar=planar,
            task_offsets=offsets,
        )
        result = solve_internal_force_qp(grasp, problem, planar=planar)
        if not geometric:
            break
        if forces is not None and np.linalg.norm(result.forces - forces) <= 1e-10 * max(
            np.linalg.norm(result.forces), 1e-300
        ):
            break
        forces = np.array(result.forces)
    else:
        raise ConvergenceError(
            f"task-wrench force selection with geometric terms did not settle in {max_iter} "
            "iterations"
        )
    task_forces = result.forces[None, :] + offsets
    task_alpha = np.array(
        [
            [
                friction_used(c.model, tf[s], planar=planar)
                for c, s in zip(grasp.contacts, grasp.slices)
            ]
            for tf in task_forces
        ]
    )
    return TaskInternalForces(
        nominal=result,
        task_wrenches=readonly(W),
        response=readonly(np.array(D)),
        task_forces=readonly(task_forces),
        task_alpha=readonly(task_alpha),
        iterations=iteration,
    )


def _check_resisted(response, W):
    bad = [k for k, w in enumerate(W) if response.unresisted_component(w) is not None]
    if bad:
        k = bad[0]
        raise InfeasibleError(
            f"infeasible: task wrench {k} {np.array2string(W[k], precision=4)} pushes the "
            "object along a motion the grasp does not resist (no contact deforms); a passive "
            "hand cannot hold it"
        )


def _least_squeeze_optimum(problem: InternalForceQP, sol) -> np.ndarray:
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


# -- checks and diagnosis ----------------------------------------------------------------------
def _equilibrium_residual(problem: InternalForceQP, f) -> float:
    r = problem.G @ f + problem.external_wrench
    scale = max(float(np.abs(f).sum() + np.abs(problem.external_wrench).sum()), 1e-300)
    return float(np.linalg.norm(r) / scale)


def _worst_violation(problem: InternalForceQP, f) -> float:
    Cf = problem.C @ f
    return float(max(np.max(Cf - problem.u, initial=0.0), np.max(problem.l - Cf, initial=0.0)))


def _raise_infeasible(problem: InternalForceQP, sol: QPSolution | LPSolution):
    """Find the constraint family that makes ``problem`` infeasible, and raise saying so.

    A solver's verdict is not proof (proxsuite, with tight infeasibility tolerances, runs to
    max_iter instead), so each family is tested by an elastic LP that is feasible by
    construction: the families before it hold exactly, its own rows (or, for the first, the
    equilibrium) get slacks s ≥ 0, and Σ s is minimised by HiGHS. A positive optimum certifies
    that the family cannot be met together with the earlier ones.
    """
    fam = np.array(problem.row_family)
    task = np.array(problem.row_task)
    nominal = task < 0
    cones = (fam == "cone") & nominal
    normals = (fam == "normal") & nominal
    torques = (fam == "torque") & nominal
    tasks = ~nominal
    lo_relaxed = np.where(normals, problem.l_relaxed, problem.l)
    steps = [
        (
            "friction cones",
            "no contact forces inside the friction cones balance the external wrench",
            cones | normals,
            lo_relaxed,
            None,
        ),
        (
            "minimum normal force",
            "the friction cones cannot hold every normal force at the "
            "minimum while balancing the load (lower min_normal)",
            cones,
            problem.l,
            normals,
        ),
        (
            "joint torque limits",
            "the joint torques needed exceed the torque limits (lower "
            "min_normal or the load, or raise the limits)",
            cones | normals,
            problem.l,
            torques,
        ),
        (
            "task wrenches",
            "the passive force changes of some task wrench drive a contact out "
            "of its cone (or past a limit) whatever the nominal forces",
            cones | normals | torques,
            problem.l,
            tasks,
        ),
    ]
    for name, detail, hard, lo, soft in steps:
        if soft is not None and not soft.any():
            continue
        gap = _elastic_gap(problem, hard, lo, soft)
        if gap > 1e-7:
            raise InfeasibleError(
                f"infeasible: {name}: {detail} (relative violation at best {gap:.3g})"
            )
    raise ConvergenceError(
        f"the internal-force QP ended with status {sol.status!r} after {sol.iterations} "
        "iterations although each constraint family is feasible"
    )


def _elastic_gap(problem: InternalForceQP, hard, lo, soft) -> float:
    """Min Σ s (relative to the force scale) with slacks s ≥ 0 on ``soft`` rows, or on A f = b.

    An LP solved by HiGHS (:func:`graspin.forces.lp.solve_lp`): feasible (large slacks) and bounded
    below (by 0) by construction, so its optimum measures the violation, not a solver's verdict.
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
    return float(max(sol.objective, 0.0) / problem.scale)


# -- the most stable internal forces -----------------------------------------------------------
@dataclass(frozen=True)
class StableInternalForces:
    """Internal forces that maximise the grasp's stability margin within the friction limits.

    Attributes:
        forces: the contact forces (nc,) [N, N·m].
        margin: the stability margin at ``forces`` [N/m] (see :func:`stability_margin`).
        start_margin: the margin at the gentlest forces (the ``min_squeeze`` QP's), where the
            search starts [N/m].
        start: the :class:`InternalForces` of the gentlest forces.
        iterations: outer iterations used.
    """

    forces: np.ndarray
    margin: float
    start_margin: float
    start: InternalForces
    iterations: int


def stability_margin(grasp, forces, *, external_wrench=None) -> float:
    """The smallest stiffness of the grasp at ``forces`` over its resisted motions [N/m].

    The smallest λ of K_sym v = λ T v on the modes of ``grasp.stiffness(forces)`` (the motions
    neither rigidly blocked nor free), K_sym the symmetric part of K and T = diag(1, 1, 1, L²,
    L², L²), L the grasp size: rotations count by how far they move a point at distance L, so
    the margin is in N/m whatever the motion. Positive: infinitesimally stable.
    """
    st = grasp.stiffness(forces, external_wrench=external_wrench)
    return _margin(st.K, st.modes, grasp.link_size)


def _margin(K, modes, L) -> float:
    if modes.shape[1] == 0:
        return np.inf
    T = np.diag([1.0, 1.0, 1.0, L * L, L * L, L * L])
    S = 0.5 * (K + K.T)
    A, B = modes.T @ S @ modes, modes.T @ T @ modes
    Lc = np.linalg.cholesky(B)
    Linv = np.linalg.inv(Lc)
    return float(np.linalg.eigvalsh(Linv @ A @ Linv.T)[0])


def _margin_band(K, modes, L, band):
    """Eigenvalues within ``band`` of the smallest and their vectors (in motion space)."""
    T = np.diag([1.0, 1.0, 1.0, L * L, L * L, L * L])
    S = 0.5 * (K + K.T)
    A, B = modes.T @ S @ modes, modes.T @ T @ modes
    Linv = np.linalg.inv(np.linalg.cholesky(B))
    w, V = np.linalg.eigh(Linv @ A @ Linv.T)
    keep = w <= w[0] + band
    return w[keep], modes @ (Linv.T @ V[:, keep])  # B-orthonormal eigenvectors


def select_stable_internal_forces(
    grasp,
    external_wrench=None,
    *,
    min_normal: float,
    max_normal: float | None = None,
    facets: int = 8,
    friction_scale: float = 1.0,
    torque_limits=None,
    planar: PlanarLimits | None = None,
    max_iter: int = 60,
) -> StableInternalForces:
    """Contact forces within the limits that maximise :func:`stability_margin`.

    Cutkosky & Wright's rule of thumb (Sections 2.4.2 and 7: squeezing harder can destabilise a
    grasp) made quantitative: among the forces that balance the load inside the friction pyramids,
    with min_normal ≤ f_n ≤ max_normal and |Jᵗf| ≤ τ_max, find those whose smallest stiffness
    over the resisted motions is largest. A proximal cutting-plane (bundle) method: at each
    iterate the eigenvalues near the smallest are linearised in the internal forces (central
    differences of K along a basis of G's null space) and the QP

        max t − (ρ/2)‖Δf‖²   s.t.   t ≤ λ_i + ∇λ_iᵗ Δf,   f + Δf within the limits

    gives the step; ρ grows when a step does not improve the margin. When K is affine in the
    forces (fingers whose Jacobian does not change, such as Cutkosky & Wright's Cartesian
    fingers) the margin is concave and this converges to the global optimum; otherwise to a local
    one.

    Args:
        grasp: the grasp.
        external_wrench: the wrench the world applies (6,) [N; N·m about O].
        min_normal: smallest pressing force [N].
        max_normal: largest pressing force [N]; needed (or ``torque_limits``) when squeezing
            harder would stiffen the grasp without bound.
        facets: faces of the friction pyramids.
        friction_scale: use s·μ in the cones (α ≤ s; see :func:`build_internal_force_qp`).
        torque_limits: None, "urdf" or τ_max (nv,).
        planar: moment limits of planar contacts.
        max_iter: iteration limit.

    Raises:
        InfeasibleError: the limits cannot be met at all.
        ConvergenceError: no convergence within ``max_iter``.
    """
    start = select_internal_forces(
        grasp,
        external_wrench,
        min_normal=min_normal,
        facets=facets,
        friction_scale=friction_scale,
        torque_limits=torque_limits,
        planar=planar,
    )
    problem = start.problem
    C, lo, hi = np.array(problem.C), np.array(problem.l), np.array(problem.u)
    if max_normal is not None:
        rows = [k for k, fam in enumerate(problem.row_family) if fam == "normal"]
        hi[rows] = float(max_normal)
    w = problem.external_wrench
    L = grasp.link_size
    _, sv, Vt = np.linalg.svd(np.asarray(grasp.G))
    rank = int(np.sum(sv > 1e-10 * sv.max()))
    N = Vt[rank:].T  # internal forces (nc, p)
    f = np.array(start.forces)
    if N.shape[1] == 0:
        margin = stability_margin(grasp, f, external_wrench=w)
        return StableInternalForces(readonly(f), margin, margin, start, 0)
    scale = max(float(np.abs(f).max()), 1e-3)
    st = grasp.stiffness(f, external_wrench=w)
    modes = np.array(st.modes)
    value = _margin(st.K, modes, L)
    start_margin = value
    rho = 1.0 / scale**2 * max(abs(value), 1.0)
    p = N.shape[1]
    for iteration in range(1, max_iter + 1):
        K = np.asarray(grasp.stiffness(f, external_wrench=w).K)
        band = 1e-3 * max(abs(value), 1e-6) + 1e-9
        lams, vecs = _margin_band(K, modes, L, band)
        h = 1e-6 * scale
        grads = np.zeros((lams.size, p))
        for j in range(p):
            dK = (
                np.asarray(grasp.stiffness(f + h * N[:, j], external_wrench=w).K)
                - np.asarray(grasp.stiffness(f - h * N[:, j], external_wrench=w).K)
            ) / (2 * h)
            dS = 0.5 * (dK + dK.T)
            grads[:, j] = np.einsum("ai,ab,bi->i", vecs, dS, vecs)
        improved = False
        for _ in range(30):
            # variables (Δz (p), t): max t − (ρ/2)‖Δz‖²
            H = np.zeros((p + 1, p + 1))
            H[:p, :p] = rho * np.eye(p)
            g = np.zeros(p + 1)
            g[-1] = -1.0
            cut = np.hstack([-grads, np.ones((lams.size, 1))])  # t − ∇λᵗΔz ≤ λ
            CN = np.hstack([C @ N, np.zeros((C.shape[0], 1))])
            Cf = C @ f
            sol = solve_qp(
                H=H,
                g=g,
                C=np.vstack([cut, CN]),
                l=np.concatenate([np.full(lams.size, -np.inf), lo - Cf]),
                u=np.concatenate([lams, hi - Cf]),
            )
            if not sol.solved:
                raise ConvergenceError(
                    f"stability search: step QP ended with status {sol.status!r}"
                )
            dz, t = np.array(sol.x[:p]), float(sol.x[-1])
            predicted = t - value
            if predicted <= 1e-9 * max(abs(value), 1.0):
                return StableInternalForces(readonly(f), value, start_margin, start, iteration)
            trial = f + N @ dz
            new = _margin(np.asarray(grasp.stiffness(trial, external_wrench=w).K), modes, L)
            if new >= value + 0.1 * predicted:
                f, value, improved = trial, new, True
                rho = max(rho / 2, 1e-12)
                break
            rho *= 10
        if not improved:
            return StableInternalForces(readonly(f), value, start_margin, start, iteration)
    raise ConvergenceError(
        f"stability search did not converge in {max_iter} iterations (margin {value:.6g} N/m)"
    )
