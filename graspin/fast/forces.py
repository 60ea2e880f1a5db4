"""Internal forces of many grasps at once: the QP of select_internal_forces, batched.

For every grasp of a chunk the contact forces f (nc,) solve the problem of
:func:`graspin.select_internal_forces` with the ``"min_squeeze"`` objective,

    minimise    ½ fᵗ Q f               (Q = I on forces, 1/L² on moments, L the grasp size)
    subject to  G f + W_ext = 0        (reduced to G's r principal directions)
                Φᵢ fᵢ ≤ 0              (inscribed friction pyramids, torsion and tilt rows)
                f_n,i ≥ min_normal     (pressing force f_n = −(n component), n outward)
                |Jᵗf| ≤ τ_max          (joint torque limits, where given)

(Cutkosky & Wright, *Mechanical Properties for the Grasp of a Robotic Hand*, Section 2.1: the
contact forces stay inside their friction cones). :func:`build_batch_force_qp` assembles the N
problems with array operations from each grasp's G (6, nc) and J (nc, nv), in the row order of
:func:`graspin.build_internal_force_qp` (tests: the same matrices); the pyramid and normal rows
depend on the contact models only and are shared. :func:`solve_batch_force_qp` solves them one
by one with DAQP (:mod:`graspin.forces.active_set`, as the single-grasp selection does) and
checks every answer as
:func:`graspin.forces.selection.solve_internal_force_qp` does: equilibrium residual and
inequalities within 1e-9 relative. A grasp whose solve fails or whose answer fails a check goes
to the single-grasp path, which proves it infeasible (HiGHS elastic LPs,
:mod:`graspin.forces.infeasibility`) or solves it cold; a batch therefore returns what
:func:`graspin.select_internal_forces` returns, grasp by grasp, and a per-grasp status says
where no forces exist (:data:`FORCE_STATUS`).

:meth:`graspin.StiffnessEvaluator.batch` calls :func:`select_forces` on each chunk when its
``forces`` are a :class:`graspin.ForceLimits` (``graspin batch``: a grasp file's
``[forces] method = "qp"``), then evaluates K with those forces.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from graspin.contacts.contact import Contact
from graspin.contacts.friction import linearized_cone
from graspin.exceptions import (
    ConvergenceError,
    GraspinWarning,
    InfeasibleError,
    InvalidInputError,
)
from graspin.fast.status import JOINT_PLACEMENTS  # the evaluator's placement modes
from graspin.forces import active_set
from graspin.forces.infeasibility import raise_infeasible
from graspin.forces.limits import ForceLimits
from graspin.forces.selection import (
    CHECK_TOL,
    build_internal_force_qp,
    solve_internal_force_qp,
)
from graspin.forces.solution import INFINITY, Solution
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.tolerances import EQUILIBRATED_RANK_TOL, MIN_LINK_SIZE, PARALLEL_TOL, TINY
from graspin.validation import readonly

if TYPE_CHECKING:
    from collections.abc import Sequence

    from graspin.fast.evaluator import BatchStiffness, StiffnessEvaluator

#: The names of the per-grasp force status codes: ``FORCE_STATUS[code]``. 0 "ok": forces
#: found; 1 "infeasible": no forces meet the limits (or the load is outside G's range);
#: 2 "not_converged": the problem is feasible but no solve passed the checks.
FORCE_STATUS = ("ok", "infeasible", "not_converged")
OK, INFEASIBLE, NOT_CONVERGED = 0, 1, 2

#: DAQP's iteration limit (working-set changes) in the batch. Grasp-force problems take
#: 2–20; a grasp that reaches it is settled by the single-grasp path (DAQP's own limit,
#: proxsuite, then the elastic LPs of the diagnosis).
BATCH_MAX_ITER = 100


@dataclass(frozen=True)
class BatchForceQP:
    """The internal-force QPs of N grasps with the same contacts, as stacked arrays.

    Grasp n's problem is that of :func:`graspin.build_internal_force_qp` (objective
    ``"min_squeeze"``): minimise ½ fᵗ diag(weights[n]) f subject to A[n, :rank[n]] f =
    b[n, :rank[n]] and l[n] ≤ C[n] f ≤ u[n].

    Attributes:
        weights: the diagonal of Q (N, nc): 1 on force components, 1/L² on moments [1/m²].
        A, b: the equilibrium equations along G's principal directions (N, 6, nc), (N, 6);
            rows from ``rank[n]`` on are zero.
        rank: the rank of each G (N,).
        C, l, u: the inequalities (N, m, nc), (N, m), (N, m), bounds clipped to
            ±:data:`graspin.forces.solution.INFINITY`: each contact's pyramid rows then its
            normal-force row, contact after contact, then the limited joints' torque rows.
        G: the grasp matrices (N, 6, nc); external_wrench: W_ext (N, 6) [N; N·m about O].
        scale: the force scale of the checks (N,) [N].
        outside: grasps whose W_ext has a component no contact force balances (N,); their
            problem is infeasible before any solve.
    """

    weights: np.ndarray
    A: np.ndarray
    b: np.ndarray
    rank: np.ndarray
    C: np.ndarray
    l: np.ndarray  # noqa: E741
    u: np.ndarray
    G: np.ndarray
    external_wrench: np.ndarray
    scale: np.ndarray
    outside: np.ndarray

    def __len__(self) -> int:
        return self.weights.shape[0]


@dataclass(frozen=True)
class BatchForces:
    """Contact forces of N grasps selected by QP, and where none exist.

    Attributes:
        forces: the forces (N, nc) [N, N·m], contact-frame components in the column order of
            each grasp's G; NaN rows where ``status`` is not 0.
        status: codes (N,) into :data:`FORCE_STATUS` (0 "ok", 1 "infeasible", 2
            "not_converged").
        reasons: the message of the single-grasp path for each grasp without forces
            ({grasp: message}, grasps counted in the chunk).
    """

    forces: np.ndarray
    status: np.ndarray
    reasons: dict

    def apply(self, result: BatchStiffness, offset: int, findings: dict) -> BatchStiffness:
        """``result`` with these forces and status, and NaN where there are none.

        The grasps without forces are added to ``findings["no_forces"]`` as (grasp, status,
        reason), grasps counted from ``offset``.
        """
        bad = self.status != OK
        if bad.any():
            for array in (result.K, result.eigenvalues, result.critical_load):
                array[bad] = np.nan
            result.n_rigid[bad] = -1
            result.n_free[bad] = -1
            result.is_stable[bad] = False
            findings["no_forces"] += [
                (offset + g, int(self.status[g]), self.reasons.get(g, ""))
                for g in np.flatnonzero(bad).tolist()
            ]
        return dataclasses.replace(result, forces=self.forces, force_status=self.status)


def contact_geometry(
    hand: Hand,
    contacts: Sequence[Contact],
    chains: Sequence[Sequence[int]],
    Jw: np.ndarray,
    points: np.ndarray,
    frames: np.ndarray,
    origins: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """G (N, 6, nc), J (N, nc, nv) and the link size L (N,) of N grasps, as Grasp builds them.

    Args:
        hand: the hand.
        contacts: the k contacts (their models' transmitted components).
        chains: the velocity indices of the joints that carry each contact's link.
        Jw: the world joint Jacobians (N, 6, nv) of ``pin.computeJointJacobians``: joint
            twists [v; ω] at the world origin.
        points: the contact points (N, k, 3) [m].
        frames: the contact frames (N, k, 3, 3), columns (l, m, n), n the object's outward
            normal.
        origins: the object origin O of each grasp (N, 3) [m].

    Returns:
        (G, J, L): a force component u of contact i adds the column [u; (p_i − O) × u] to G,
        a moment component [0; u]; J's rows are uᵗ J_l or uᵗ J_a of the contact frame's
        Jacobian, J_l = J_v + ω × p_i and J_a = J_ω on the joints of its chain; L is the
        largest ‖p_i − O‖, at least 1 mm.
    """
    n, nv = Jw.shape[0], hand.nv
    nc = sum(c.size for c in contacts)
    G = np.zeros((n, 6, nc))
    J = np.zeros((n, nc, nv))
    arms = points - origins[:, None, :]
    row = 0
    for i, c in enumerate(contacts):
        mask = np.zeros(nv)
        mask[list(chains[i])] = 1.0
        omega = Jw[:, 3:, :]
        Jl = (Jw[:, :3, :] + np.cross(omega, points[:, i, :, None], axis=1)) * mask
        Ja = omega * mask
        for j in c.model.indices:
            u = frames[:, i, :, j % 3]
            if j < 3:
                G[:, :3, row] = u
                G[:, 3:, row] = np.cross(arms[:, i], u)
                J[:, row] = np.einsum("na,nac->nc", u, Jl)
            else:
                G[:, 3:, row] = u
                J[:, row] = np.einsum("na,nac->nc", u, Ja)
            row += 1
    L = np.maximum(np.linalg.norm(arms, axis=2).max(axis=1), MIN_LINK_SIZE)
    return G, J, L


def frames_from_normals(normals: np.ndarray, tangents: Sequence[np.ndarray | None]) -> np.ndarray:
    """Contact frames (N, k, 3, 3) [l m n] from outward normals (N, k, 3), as Contact builds them.

    n is the unit normal; l the tangent hint (or the world axis least aligned with n) with its
    n component removed, normalised; m = n × l. Zero normals and hints parallel to n give NaN
    frames (Contact refuses them; the single-grasp path says why).
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        norm = np.linalg.norm(normals, axis=2, keepdims=True)
        nrm = np.where(norm >= 1e-12, normals / norm, np.nan)
        frames = np.empty((*normals.shape[:2], 3, 3))
        for i, hint in enumerate(tangents):
            ni = nrm[:, i]
            if hint is None:
                t = np.eye(3)[np.argmin(np.abs(np.nan_to_num(ni, nan=1.0)), axis=1)]
            else:
                t = np.broadcast_to(np.asarray(hint, dtype=float), ni.shape)
            li = t - np.sum(t * ni, axis=1, keepdims=True) * ni
            ln = np.linalg.norm(li, axis=1, keepdims=True)
            bad = ~(ln > PARALLEL_TOL * np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1.0))
            li = np.where(bad, np.nan, li / ln)
            frames[:, i, :, 0] = li
            frames[:, i, :, 1] = np.cross(ni, li)
            frames[:, i, :, 2] = np.where(bad, np.nan, ni)
    return frames


def build_batch_force_qp(
    hand: Hand,
    contacts: Sequence[Contact],
    G: ArrayLike,
    J: ArrayLike,
    link_size: ArrayLike,
    external_wrenches: ArrayLike | None = None,
    *,
    limits: ForceLimits,
) -> BatchForceQP:
    """The internal-force QPs of N grasps (see the module text) from their G, J and L.

    Args:
        hand: the hand (its joints' effort limits for ``torque_limits="urdf"``).
        contacts: the k contacts, whose models give the pyramids.
        G: grasp matrices (N, 6, nc).
        J: hand Jacobians (N, nc, nv).
        link_size: the grasps' length scales L (N,) [m].
        external_wrenches: W_ext (N, 6) [N; N·m about O], the wrench the world applies to the
            object; None for none.
        limits: the limits of the forces.

    Raises:
        InvalidInputError: ``limits`` is not a :class:`graspin.ForceLimits`, or a number of
            torque limits that is not nv.
    """
    if not isinstance(limits, ForceLimits):
        raise InvalidInputError(
            "limits must be a graspin.ForceLimits, e.g. ForceLimits(min_normal=1.0), got "
            f"{limits!r}"
        )
    G = np.asarray(G, dtype=float)
    J = np.asarray(J, dtype=float)
    L = np.asarray(link_size, dtype=float)
    n, nc = G.shape[0], G.shape[2]
    w = (
        np.zeros((n, 6))
        if external_wrenches is None
        else np.asarray(external_wrenches, dtype=float)
    )

    weights = np.ones((n, nc))
    start = 0
    for c in contacts:
        weights[:, start + 3 : start + c.size] = 1.0 / L[:, None] ** 2  # moments weigh at arm L
        start += c.size

    # equilibrium, reduced to G's range as build_internal_force_qp reduces it
    with np.errstate(invalid="ignore"):
        U, sv, Vt = np.linalg.svd(np.nan_to_num(G), full_matrices=True)
    top = np.maximum(sv.max(axis=1, initial=0.0), TINY)
    keep = sv > EQUILIBRATED_RANK_TOL * top[:, None]  # (N, min(6, nc)), sorted descending
    rank = keep.sum(axis=1)
    A = np.zeros((n, 6, nc))
    b = np.zeros((n, 6))
    r = sv.shape[1]
    A[:, :r] = np.where(keep[:, :, None], sv[:, :, None] * Vt[:, :r], 0.0)
    proj = -np.einsum("nai,na->ni", U, w)  # −Uᵗ w (N, 6)
    b[:, :r] = np.where(keep, proj[:, :r], 0.0)
    w_scale = np.abs(w[:, :3]).sum(axis=1) + np.abs(w[:, 3:]).sum(axis=1) / L
    beyond = np.arange(6)[None, :] >= rank[:, None]
    outside_norm = np.linalg.norm(np.where(beyond, proj, 0.0), axis=1)
    outside = outside_norm > 1e-9 * np.maximum(w_scale, TINY) * np.maximum(L, 1.0)

    # inequalities: per contact its pyramid rows, then its normal row; then the joints
    rows, lo, hi = [], [], []
    start = 0
    for c in contacts:
        cone = linearized_cone(
            c.model,
            facets=limits.facets,
            friction_scale=limits.friction_scale,
            planar=limits.planar,
        )
        s = slice(start, start + c.size)
        for facet in cone.matrix:
            row = np.zeros(nc)
            row[s] = facet
            rows.append(row)
            lo.append(-np.inf)
            hi.append(0.0)
        row = np.zeros(nc)
        row[s] = cone.normal_row
        rows.append(row)
        lo.append(limits.min_normal)
        hi.append(np.inf)
        start += c.size
    fixed = np.array(rows).reshape(-1, nc)
    tau = _torque_limits(hand, limits)
    limited = np.flatnonzero(np.isfinite(tau)) if tau is not None else np.zeros(0, dtype=int)
    C = np.empty((n, fixed.shape[0] + limited.size, nc))
    C[:, : fixed.shape[0]] = fixed
    C[:, fixed.shape[0] :] = np.swapaxes(J[:, :, limited], 1, 2)  # rows (Jᵗ)_j
    l = np.concatenate([lo, -tau[limited] if tau is not None else []])  # noqa: E741
    u = np.concatenate([hi, tau[limited] if tau is not None else []])
    l = np.broadcast_to(np.clip(l, -INFINITY, INFINITY), (n, l.size))  # noqa: E741
    u = np.broadcast_to(np.clip(u, -INFINITY, INFINITY), (n, u.size))
    k = len(contacts)
    scale = np.maximum.reduce(
        [
            np.full(n, limits.min_normal * k),
            np.abs(w[:, :3]).sum(axis=1),
            w_scale,
            np.full(n, 1e-3),
        ]
    )
    return BatchForceQP(
        weights=weights,
        A=A,
        b=b,
        rank=rank,
        C=C,
        l=l,
        u=u,
        G=G,
        external_wrench=w,
        scale=scale,
        outside=outside,
    )


def _torque_limits(hand: Hand, limits: ForceLimits) -> np.ndarray | None:
    """τ_max (nv,) as :func:`graspin.forces.limits.torque_limit_vector` reads ``limits``."""
    value = limits.torque_limits
    if value is None:
        return None
    if isinstance(value, str):  # "urdf": entries that are not positive and finite mean none
        tau = np.array(hand.model.effortLimit, dtype=float)
        return np.where((tau > 0) & np.isfinite(tau), tau, np.inf)
    tau = np.array(value, dtype=float)
    if tau.ndim == 0:
        tau = np.full(hand.nv, float(tau))
    if tau.shape != (hand.nv,):
        raise InvalidInputError(f"torque_limits must have {hand.nv} entries, got shape {tau.shape}")
    return tau


def solve_batch_force_qp(problem: BatchForceQP) -> tuple[np.ndarray, np.ndarray]:
    """Solve the N QPs one after another with DAQP, and check each answer.

    DAQP solves one of these QPs in 5–15 µs (:mod:`graspin.forces.active_set`), less than
    proxsuite's batched parallel solve took per QP on two threads (124–170 µs); it holds the
    GIL, so a batch's parallelism is its worker processes (``n_jobs``).

    Args:
        problem: the QPs, from :func:`build_batch_force_qp`.

    Returns:
        (forces (N, nc), passed (N,)): the solutions, and which passed the checks of
        :func:`graspin.forces.selection.solve_internal_force_qp` (solved, equilibrium residual
        ≤ 1e-9 relative after at most one least-squares projection, every inequality within
        1e-9 of the force scale). Rows that did not pass hold NaN.
    """
    n, nc = problem.weights.shape
    finite = np.isfinite(problem.G).all(axis=(1, 2)) & np.isfinite(problem.weights).all(axis=1)
    todo = np.flatnonzero(finite & ~problem.outside)
    forces = np.full((n, nc), np.nan)
    solved = np.zeros(n, dtype=bool)
    if not todo.size:
        return forces, solved
    m = problem.C.shape[1]
    ranks = problem.rank[todo]
    for r in np.unique(ranks):  # grasps of one rank of G: problems of one shape
        group = todo[ranks == r]
        rows = np.concatenate([problem.A[group, :r], problem.C[group]], axis=1)
        b = problem.b[group, :r]
        upper = np.concatenate([b, problem.u[group]], axis=1)
        lower = np.concatenate([b, problem.l[group]], axis=1)
        H = np.zeros((group.size, nc, nc))
        H[:, np.arange(nc), np.arange(nc)] = problem.weights[group]
        sense = np.zeros(r + m, dtype=np.int32)
        sense[:r] = active_set.EQUALITY
        x, ok = active_set.solve_each(H, np.zeros(nc), rows, sense, upper, lower,
                                      problem.scale[group], iter_limit=BATCH_MAX_ITER)  # fmt: skip
        forces[group], solved[group] = x, ok
    passed = solved & _checks(problem, forces)
    forces[~passed] = np.nan
    return forces, passed


def _checks(problem: BatchForceQP, f: np.ndarray) -> np.ndarray:
    """The post-solve checks of the single-grasp path, per grasp; ``f`` is projected in place.

    As :func:`graspin.forces.selection.solve_internal_force_qp`: a residual above 1e-9 gets one
    least-squares projection onto the equalities, then residual and inequalities are checked.
    """
    with np.errstate(invalid="ignore"):
        residual = _residual(problem, f)
        for g in np.flatnonzero(residual > CHECK_TOL):
            r = int(problem.rank[g])
            A, b = problem.A[g, :r], problem.b[g, :r]
            f[g] = f[g] + np.linalg.lstsq(A, b - A @ f[g], rcond=None)[0]
        residual = _residual(problem, f)
        Cf = np.einsum("nmc,nc->nm", problem.C, f)
        violation = np.maximum(
            np.max(Cf - problem.u, axis=1, initial=0.0),
            np.max(problem.l - Cf, axis=1, initial=0.0),
        )
        return (residual <= CHECK_TOL) & (violation <= CHECK_TOL * problem.scale)


def _residual(problem: BatchForceQP, f: np.ndarray) -> np.ndarray:
    r = np.einsum("nac,nc->na", problem.G, f) + problem.external_wrench
    scale = np.maximum(np.abs(f).sum(axis=1) + np.abs(problem.external_wrench).sum(axis=1), 1e-300)
    return np.linalg.norm(r, axis=1) / scale


def select_chunk_forces(
    evaluator: StiffnessEvaluator,
    qs: np.ndarray,
    Jw: np.ndarray,
    points: np.ndarray,
    frames: np.ndarray,
    origins: np.ndarray,
    wrenches: np.ndarray | None,
    limits: ForceLimits,
) -> BatchForces:
    """The QP forces of a chunk of an evaluator's grasps (the hook of its batch).

    The batched solve takes every grasp it can; each other grasp (failed solve or checks, a
    load outside G's range, a bad contact frame) goes through the single-grasp path on its
    :class:`graspin.Grasp`: its infeasibility is proved by the elastic LPs of
    :func:`graspin.forces.infeasibility.raise_infeasible`, or it is solved cold by
    :func:`graspin.forces.selection.solve_internal_force_qp`.

    Args:
        evaluator: the evaluator (hand, contacts, chains, Kq).
        qs: configurations (N, nq).
        Jw: their world joint Jacobians (N, 6, nv).
        points: contact points (N, k, 3) [m].
        frames: contact frames (N, k, 3, 3), columns (l, m, n).
        origins: object origins (N, 3) [m].
        wrenches: W_ext (N, 6) [N; N·m about O], or None.
        limits: the limits of the forces.
    """
    contacts = evaluator.contacts
    G, J, L = contact_geometry(
        evaluator.hand, contacts, evaluator._layout["chains"], Jw, points, frames, origins
    )
    problem = build_batch_force_qp(evaluator.hand, contacts, G, J, L, wrenches, limits=limits)
    forces, passed = solve_batch_force_qp(problem)
    status = np.where(passed, OK, NOT_CONVERGED).astype(np.int8)
    reasons = {}
    for g in np.flatnonzero(~passed):
        code, f, reason = _single(
            evaluator,
            qs[g],
            points[g],
            frames[g],
            origins[g],
            None if wrenches is None else wrenches[g],
            limits,
        )
        status[g] = code
        if code == OK:
            forces[g] = f
        else:
            reasons[int(g)] = reason
    return BatchForces(forces=forces, status=status, reasons=reasons)


def _single(evaluator, q, points, frames, origin, wrench, limits):
    """(status, forces or None, reason) of one grasp through the single-grasp path."""
    with warnings.catch_warnings():
        # geometry and pulling warnings are the batch's, raised once for it
        warnings.simplefilter("ignore", GraspinWarning)
        try:
            contacts = [
                Contact(c.link, p, R[:, 2], c.model, tangent=R[:, 0])
                for c, p, R in zip(evaluator.contacts, points, frames, strict=True)
            ]
            grasp = Grasp(
                evaluator.hand,
                q,
                contacts,
                joint_stiffness=evaluator.joint_stiffness,
                object_origin=origin,
            )
            problem = build_internal_force_qp(grasp, wrench, limits=limits)
        except InfeasibleError as exc:  # a load outside G's range
            return INFEASIBLE, None, str(exc)
        # (a bad contact frame raises Contact's InvalidInputError here, as the batch would)
        failed = Solution(
            x=readonly(np.zeros(grasp.nc)),
            y=readonly(np.zeros(0)),
            z=readonly(np.zeros(0)),
            status="max_iter_reached",
            iterations=BATCH_MAX_ITER,
            setup_time=0.0,
            solve_time=0.0,
            objective=float("nan"),
            primal_residual=float("nan"),
            dual_residual=float("nan"),
            method="daqp",
        )
        try:
            raise_infeasible(problem, failed)
        except InfeasibleError as exc:
            return INFEASIBLE, None, str(exc)
        except ConvergenceError:
            pass  # feasible: solve it cold, with the single-grasp path's iterations
        try:
            return OK, np.array(solve_internal_force_qp(grasp, problem).forces), ""
        except InfeasibleError as exc:
            return INFEASIBLE, None, str(exc)
        except ConvergenceError as exc:
            return NOT_CONVERGED, None, str(exc)


# -- the evaluator's hook -------------------------------------------------------------------
def selected_forces(forces) -> tuple[ForceLimits | None, ArrayLike | None]:
    """A batch's ``forces``: (limits, None) for a ForceLimits, else (None, forces)."""
    if isinstance(forces, ForceLimits):
        return forces, None
    return None, forces


def check_selection(evaluator: StiffnessEvaluator, limits: ForceLimits) -> ForceLimits:
    """Refuse what the batched selection cannot take, before any chunk runs.

    Raises:
        InvalidInputError: contacts that roll or have zero-length springs (their grasps take
            the single-grasp path throughout: select each one's forces with
            :func:`graspin.select_internal_forces`), or torque limits of the wrong length.
    """
    if evaluator._exact_only:
        raise InvalidInputError(
            "forces selected by QP in a batch need contacts that neither roll nor have "
            "zero-length springs; select each grasp's forces with "
            "graspin.select_internal_forces and give them as forces=(N, nc) instead"
        )
    _torque_limits(evaluator.hand, limits)
    return limits


def select_forces(
    evaluator: StiffnessEvaluator,
    qs: np.ndarray,
    Jw: np.ndarray,
    mode: int,
    points: np.ndarray,
    normals: np.ndarray,
    placements: np.ndarray,
    origins: np.ndarray,
    centroid: bool,
    wrenches: np.ndarray | None,
    limits: ForceLimits,
) -> tuple[BatchForces, np.ndarray, np.ndarray | None]:
    """A chunk's QP forces from the evaluator's kinematics (its ``_evaluate`` calls this).

    Contacts are placed as the kernel places them: given points and normals (with the
    contacts' tangent hints), or riding on their joints' frames (``placements`` (N, k, 4, 4)
    with the evaluator's contact placements in them); O is the centroid of the points where
    ``centroid``, else ``origins``.

    Returns:
        (the selection, the forces for the kernel (N, nc), the wrenches for the kernel): zero
        forces and zero wrench where no forces exist, so that those grasps still give their
        structural stiffness (their K is then set to NaN by :meth:`BatchForces.apply`).
    """
    if mode == JOINT_PLACEMENTS:
        rotation, translation = placements[:, :, :3, :3], placements[:, :, :3, 3]
        layout = evaluator._layout
        P = np.einsum("nkab,kb->nka", rotation, layout["local_p"]) + translation
        frames = np.einsum("nkab,kbc->nkac", rotation, layout["local_R"])
    else:
        P = points
        frames = frames_from_normals(normals, [c.tangent for c in evaluator.contacts])
    origin = P.mean(axis=1) if centroid else np.asarray(origins)
    selection = select_chunk_forces(evaluator, qs, Jw, P, frames, origin, wrenches, limits)
    ok = selection.status == OK
    kernel_forces = np.where(ok[:, None], selection.forces, 0.0)
    kernel_wrenches = None if wrenches is None else np.where(ok[:, None], wrenches, 0.0)
    return selection, kernel_forces, kernel_wrenches


def warn_no_forces(findings: dict, n: int, stacklevel: int) -> None:
    """One GraspinWarning for the grasps of a batch without forces, counting them."""
    found = findings.get("no_forces")
    if not found:
        return
    counts = [sum(1 for _, code, _ in found if code == c) for c in (INFEASIBLE, NOT_CONVERGED)]
    g, code, reason = found[0]
    warnings.warn(
        f"{len(found)} of {n} grasps have no contact forces within the limits "
        f"({counts[0]} infeasible, {counts[1]} not converged): their K and analysis are NaN "
        f"(first: grasp {g}, {FORCE_STATUS[code]}: {reason})",
        GraspinWarning,
        stacklevel=stacklevel,
    )


__all__ = [
    "FORCE_STATUS",
    "BatchForceQP",
    "build_batch_force_qp",
    "contact_geometry",
    "frames_from_normals",
    "solve_batch_force_qp",
]
