"""How far a grasp's contacts are from slipping: their loads, and the slip margins.

:func:`contact_loads` gives each contact's pressing normal force and the fraction of its friction
it uses; :func:`slip_margins` the extra load along each of nine directions (three forces each way,
three moments) before the first contact slips, for a passive hand (:func:`graspin.passive_slip`:
the servos keep their set points) and a hand that re-optimises its forces within the limits of
their selection (:func:`graspin.active_slip`). This is what ``graspin stiffness`` reports after K.

An analysis that fails along one direction is recorded with its reason and the others are still
computed, so that one failing linear program does not hide the rest of a report. The directions
share one :class:`graspin.SlipAnalysis` (the factorised response, the forces selected at the
external wrench, the kept LP), so nine directions cost little more than one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from graspin.contacts.friction import friction_used
from graspin.exceptions import GraspinError, SingularGraspError
from graspin.forces.limits import ForceLimits
from graspin.forces.slip_analysis import SlipAnalysis
from graspin.tolerances import DEFAULT_BALANCE_TOL

if TYPE_CHECKING:
    from graspin.forces.slip import SlipResult
    from graspin.grasp import Grasp

__all__ = [
    "ACTIVE_LIMITS",
    "ANALYSIS_ERRORS",
    "SLIP_DIRECTIONS",
    "SlipMargin",
    "contact_loads",
    "failure_reason",
    "slip_margins",
]

#: The load directions of the slip margins: (label, wrench direction [N; N·m about O]).
SLIP_DIRECTIONS = (
    ("force +x", (1, 0, 0, 0, 0, 0)),
    ("force -x", (-1, 0, 0, 0, 0, 0)),
    ("force +y", (0, 1, 0, 0, 0, 0)),
    ("force -y", (0, -1, 0, 0, 0, 0)),
    ("force +z", (0, 0, 1, 0, 0, 0)),
    ("force -z", (0, 0, -1, 0, 0, 0)),
    ("moment x", (0, 0, 0, 1, 0, 0)),
    ("moment y", (0, 0, 0, 0, 1, 0)),
    ("moment z", (0, 0, 0, 0, 0, 1)),
)

#: The options of a force selection that the re-optimising hand keeps (its objective is its own).
ACTIVE_LIMITS = ("min_normal", "facets", "friction_scale", "torque_limits")
#: What an analysis may raise and still leave the other analyses of a report standing.
ANALYSIS_ERRORS = (GraspinError, ArithmeticError, ValueError)


def failure_reason(exc: BaseException) -> str:
    """One line: the exception's message, with its type unless it is a graspin error."""
    message = " ".join(str(exc).split())
    return message if isinstance(exc, GraspinError) else f"{type(exc).__name__}: {message}"


@dataclass(frozen=True)
class SlipMargin:
    """The extra load along one direction before the first contact slips.

    Attributes:
        label: e.g. "force -z" or "moment x".
        direction: the unit wrench d (6,) added to the external wrench, W₀ + s·d.
        passive: :class:`graspin.SlipResult` of the passive hand, or None when the grasp does
            not resist d (SingularGraspError).
        active: the same for a hand that re-optimises its forces within the selection's limits,
            None when no limits were given (forces given by value) or d is not resisted.
        active_resisted: False when the re-optimising analysis found d not resisted.
        passive_error: why the passive analysis failed (one line), None when it did not.
        active_error: the same for the re-optimising one.
    """

    label: str
    direction: np.ndarray
    passive: SlipResult | None
    active: SlipResult | None
    active_resisted: bool = True
    passive_error: str | None = None
    active_error: str | None = None


def slip_margins(
    grasp: Grasp,
    forces: np.ndarray,
    *,
    external_wrench: np.ndarray | None = None,
    balance_tol: float = DEFAULT_BALANCE_TOL,
    limits: Mapping[str, Any] | None = None,
    directions: Sequence[tuple[str, Sequence[float]]] = SLIP_DIRECTIONS,
) -> list[SlipMargin]:
    """Passive and re-optimising slip margins of ``forces`` along each of ``directions``.

    The passive hand keeps its servo set points (:func:`graspin.passive_slip` at ``forces``
    and ``external_wrench``); the re-optimising one (:func:`graspin.active_slip`, only with
    ``limits``) chooses new forces within the same limits. An analysis that fails (one of
    :data:`ANALYSIS_ERRORS`) leaves its result None and its reason in ``passive_error`` or
    ``active_error``; the other directions and hands are still computed.

    Args:
        grasp: the grasp.
        forces: contact forces [N, N·m] of shape (nc,) in the column order of ``grasp.G``.
        external_wrench: the wrench the world applies to the object [N; N·m about O] (6,).
        balance_tol: the relative tolerance of the passive analysis' balance check (a grasp
            file's ``[forces] balance_tol``, as for K).
        limits: the options of the forces' selection (a grasp file's
            :attr:`graspin.io.grasp_file.GraspSpec.force_options`); the re-optimising hand
            keeps those of :data:`ACTIVE_LIMITS`. None: no re-optimising hand.
        directions: (label, wrench direction [N; N·m about O]) pairs.

    Returns:
        One :class:`SlipMargin` per direction, in the order of ``directions``.
    """
    # one analysis for every direction: the response is factorised, the forces at W₀ selected
    # and the LP model built once
    active_limits, limits_error = None, None
    if limits is not None:
        try:
            active_limits = ForceLimits(**{k: v for k, v in limits.items() if k in ACTIVE_LIMITS})
        except ANALYSIS_ERRORS as exc:
            limits_error = exc
    prepared = SlipAnalysis(
        grasp,
        forces,
        external_wrench=external_wrench,
        balance_tol=balance_tol,
        limits=active_limits,
    )
    margins = []
    for label, d in directions:
        d = np.array(d, dtype=float)
        passive, passive_error = None, None
        try:
            passive = prepared.passive(d)  # = slip.passive_slip(..., prepared=prepared)
        except SingularGraspError:
            pass  # "not resisted" is a result, not a failure
        except ANALYSIS_ERRORS as exc:
            passive_error = failure_reason(exc)
        active, resisted, active_error = None, True, None
        if limits is not None:
            try:
                if limits_error is not None:
                    raise limits_error
                active = prepared.active(d)  # = slip.active_slip(..., prepared=prepared)
            except SingularGraspError:
                resisted = False
            except ANALYSIS_ERRORS as exc:
                active_error = failure_reason(exc)
        margins.append(SlipMargin(label, d, passive, active, resisted, passive_error, active_error))
    return margins


def contact_loads(grasp: Grasp, forces: np.ndarray) -> list[tuple[float, float]]:
    """(pressing normal force f_n [N], used fraction of friction α) of each contact.

    Args:
        grasp: the grasp.
        forces: contact forces [N, N·m] of shape (nc,) in the column order of ``grasp.G``.
    """
    loads = []
    for c, s in zip(grasp.contacts, grasp.slices, strict=True):
        lam = np.asarray(forces[s])
        f_n = -float(lam[list(c.model.indices).index(2)])  # n component: −f_n (pressing)
        loads.append((f_n, friction_used(c.model, lam)))
    return loads
