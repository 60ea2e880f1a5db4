"""Internal forces for a set of task wrenches: a passive hand stays in its cones under each.

Under a task wrench W_k (added to the nominal external wrench; the world applies it to the
object) a passive hand's contact forces become f + D W_k, D the force response of the grasp's
stiffness (:func:`graspin.mechanics.response.passive_response`), and the rows of the nominal
limits are repeated for each f + D W_k (:class:`graspin.forces.limits.TaskWrenches`). D comes
from the structural stiffness (independent of f, so the problem stays a QP) or, with
``geometric=True``, from the stiffness at the selected forces by a fixed-point iteration. The
constraints are linear in W_k, so the vertices of a box of wrenches (:func:`wrench_box_vertices`)
cover the whole box.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from graspin.contacts.friction import friction_used
from graspin.exceptions import ConvergenceError, InfeasibleError, InvalidInputError
from graspin.forces.selection import (
    InternalForces,
    build_internal_force_qp,
    solve_internal_force_qp,
)
from graspin.mechanics.response import PassiveResponse, passive_response
from graspin.validation import finite_array, readonly

if TYPE_CHECKING:
    from graspin.forces.limits import ForceLimits
    from graspin.grasp import Grasp


def wrench_box_vertices(lower: ArrayLike, upper: ArrayLike) -> np.ndarray:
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
        nominal: the :class:`graspin.forces.selection.InternalForces` of the nominal load (its
            QP has the task rows).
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
    grasp: Grasp,
    task_wrenches: ArrayLike,
    external_wrench: ArrayLike | None = None,
    *,
    limits: ForceLimits,
    objective: str = "min_squeeze",
    geometric: bool = False,
    max_iter: int = 30,
) -> TaskInternalForces:
    """Forces for ``external_wrench`` that keep every contact inside its cone for each task wrench.

    Under task wrench W_k (added to ``external_wrench``; the world applies it to the object)
    the passive hand's contact forces become f + D W_k, D the stiffness response of
    :func:`graspin.mechanics.response.passive_response`; the cone, minimum-normal and torque rows
    hold for every k as well as for f itself.

    Args:
        grasp: the grasp.
        task_wrenches: (K, 6) wrenches [N; N·m about O]; for a box use
            :func:`wrench_box_vertices`.
        external_wrench: the nominal wrench the world applies (6,) [N; N·m about O].
        limits: the limits of the forces, nominal and under every task wrench.
        objective: "min_squeeze" or "sum_normal", on the nominal forces.
        geometric: False: D from the structural stiffness (independent of f, one QP). True:
            D at the selected forces (geometric terms), by fixed-point iteration.
        max_iter: iteration limit of the fixed point.

    Raises:
        InfeasibleError: no nominal forces keep every task wrench inside the cones.
        ConvergenceError: the fixed point did not converge.
    """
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
            grasp, external_wrench, limits=limits, objective=objective, task_offsets=offsets
        )
        result = solve_internal_force_qp(grasp, problem)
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
                friction_used(c.model, tf[s], planar=limits.planar)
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


def _check_resisted(response: PassiveResponse, W: np.ndarray) -> None:
    bad = [k for k, w in enumerate(W) if response.unresisted_component(w) is not None]
    if bad:
        k = bad[0]
        raise InfeasibleError(
            f"infeasible: task wrench {k} {np.array2string(W[k], precision=4)} pushes the "
            "object along a motion the grasp does not resist (no contact deforms); a passive "
            "hand cannot hold it"
        )
