"""What a QP or LP solver returned: one :class:`Solution` type for DAQP, proxsuite and HiGHS.

The wrappers (:func:`graspin.forces.active_set.solve_active_set`,
:func:`graspin.forces.qp.solve_qp`, :func:`graspin.forces.lp.solve_lp`) solve

    minimise ½ xᵗHx + gᵗx   subject to   A x = b,   l ≤ C x ≤ u

(H = 0 for an LP) and hand back the same fields, with the multipliers in one sign convention
(the Lagrangian ½xᵗHx + gᵗx + yᵗ(Ax − b) + zᵗ(Cx − ·), z > 0 where the upper bound is active,
z < 0 where the lower one is), so callers read a solution without knowing which solver gave it.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")

#: The "no bound" magnitude of both wrappers (proxsuite's convention): bounds at or beyond
#: ±INFINITY mean none; selection problems clip their ±inf bounds to it.
INFINITY = 1e20


@dataclass(frozen=True)
class Solution:
    """A solver's answer to a QP or LP, checked by its wrapper.

    Attributes:
        x: the primal solution (n,) (NaN when HiGHS has none).
        y: multipliers of the equalities (n_eq,), with Hx + g + Aᵗy + Cᵗz = 0 at an optimum.
        z: multipliers of the inequalities (n_in,); positive where the upper bound is active,
            negative where the lower one is.
        status: "solved" or the reason there is no solution: proxsuite's "primal_infeasible",
            "dual_infeasible", "max_iter_reached", "solved_closest_primal_feasible",
            "not_run"; DAQP's "primal_infeasible", "cycling", "unbounded",
            "max_iter_reached", "nonconvex", "overdetermined_initial_active_set"; HiGHS's
            "infeasible", "unbounded", "inaccurate", "failed", "iteration_limit",
            "numerical_difficulties".
        iterations: the solver's iteration count (DAQP: working-set changes; proxsuite: inner
            iterations of all outer ones together; HiGHS: of the attempt that gave the answer).
        setup_time: time to set the problem up [s] (proxsuite's factorisation and
            preconditioning; 0.0 for HiGHS, whose set-up is inside ``solve_time``).
        solve_time: time to solve it [s] (HiGHS: wall-clock time of all attempts, checks
            included).
        objective: ½ xᵗHx + gᵗx at ``x`` (NaN without a solution).
        primal_residual: proxsuite's primal residual (max-norm of the violation); for HiGHS the
            largest violation of an equality or a bound at ``x`` (absolute); NaN for DAQP (its
            callers check x against the rows themselves).
        dual_residual: proxsuite's dual residual; for HiGHS the largest ``|g + Aᵗy + Cᵗz|``;
            NaN for DAQP.
        method: the solver that gave the answer: "daqp", "proxsuite", or the HiGHS method
            ("highs", "highs-ds", "highs-ipm" or "highspy").
        infeasibility: HiGHS only: the elastic LP's optimum relative to the problem's scale,
            computed when a method claimed infeasibility (0 when the problem is feasible); NaN
            where it was not computed (always for proxsuite).
        message: the solver's message (HiGHS), or "".
    """

    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    status: str
    iterations: int
    setup_time: float
    solve_time: float
    objective: float
    primal_residual: float
    dual_residual: float
    method: str
    infeasibility: float = np.nan
    message: str = ""

    @property
    def solved(self) -> bool:
        """True when the solver reports a solution within its tolerances (HiGHS: re-checked)."""
        return self.status == "solved"


def frozen_instance(cls: type[T], values: dict[str, Any]) -> T:
    """An instance of the frozen dataclass ``cls`` holding ``values``, made without ``__init__``.

    A frozen dataclass's ``__init__`` sets each field through ``object.__setattr__`` (about
    0.3 µs a field); the force selection makes three such results per call, a fifth of its
    time. ``values`` must name fields of ``cls`` only; fields left out keep their defaults (class
    attributes: only for dataclasses without ``default_factory`` fields or ``__post_init__``).

    Raises:
        TypeError: ``values`` names something that is not a field of ``cls``.
    """
    names = _FIELD_NAMES.get(cls)
    if names is None:
        names = _FIELD_NAMES[cls] = frozenset(f.name for f in fields(cls))
    if not names.issuperset(values):
        raise TypeError(f"not fields of {cls.__name__}: {sorted(set(values) - names)}")
    instance = object.__new__(cls)
    instance.__dict__.update(values)
    return instance


_FIELD_NAMES: dict[type, frozenset[str]] = {}
