"""Resistance to slipping: the largest external wrench along a direction before a contact slips.

Cutkosky & Wright's Section 2.4 in 3D. The world applies W_ext(s) = W₀ + s·d to the object (d a
wrench direction [N; N·m about O], s ≥ 0 the load). Two hands:

**Passive** (:func:`passive_slip`): the hand keeps its servo set points; the contact forces change
by the grasp's stiffness, δλ per unit load from :func:`graspin.mechanics.response.passive_response`
(the linearised equations of :mod:`graspin.mechanics.equations` with the external wrench on the
right; rigid contacts, unresisted loads and the object-frame correction of the forces are
described there).

The contact forces along the load are λ(s) = λ₀ + s δλ; the first limit reached ends it:
slip (‖t‖ = μ f_n with the exact cone, or a pyramid facet with ``cone="pyramid"``),
torsional slip (|m_n| = torsion_mu f_n), tilt of a planar contact, or separation (f_n = 0).
With λ_t,0 = 0, δf_n = 0 at the worst contact this is Cutkosky & Wright's m_e,max = k_θ μ f_n/(k_l r
|cos β|) for a moment and f_e,max = k_q μ f_n/(k_l |sin φ|) for a force (Section 2.4).

**Re-optimising** (:func:`active_slip`): the hand chooses new forces for each load; the largest
load is the LP  max s  s.t.  G f + W₀ + s d = 0, f in the linearised cones, f_n ≥ min_normal,
|Jᵗf| ≤ τ_max (the internal-force QP of :mod:`graspin.forces.selection` with the wrench scaled),
solved by HiGHS (:mod:`graspin.forces.lp`).

The external wrench is fixed in world axes and acts at O (it moves with the object).

Both functions run through :class:`graspin.SlipAnalysis` (:mod:`graspin.forces.slip_analysis`),
which does once per grasp what every direction shares; pass one as ``prepared`` to reuse it.
The code they ran before, one direction from scratch, is kept as ``_reference_passive_slip`` and
``_reference_active_slip``, the references the fast path is tested against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from graspin.contacts.friction import PlanarLimits, friction_used, linearized_cone
from graspin.contacts.models import PlanarContact, SoftFinger
from graspin.exceptions import (
    ConvergenceError,
    InvalidInputError,
    SingularGraspError,
)

# the LP wrapper is looked up on its module at call time (lp.solve_lp), so that a substitute set
# there (a test counting the solves) is the one called
from graspin.forces import lp
from graspin.forces.selection import select_internal_forces
from graspin.mechanics.response import passive_response
from graspin.tolerances import DEFAULT_BALANCE_TOL, EQUILIBRATED_RANK_TOL, TINY
from graspin.validation import finite_array, readonly, unit_vector

if TYPE_CHECKING:
    from graspin.forces.limits import ForceLimits
    from graspin.forces.slip_analysis import SlipAnalysis
    from graspin.grasp import Grasp

#: Relative tolerance within which two contacts' limit loads count as tied (passive hand).
TIE_TOL = 1e-9
#: Relative size of a row multiplier that counts as binding (re-optimising hand).
BINDING_TOL = 1e-6


def force_along(direction: ArrayLike) -> np.ndarray:
    """The unit wrench [d; 0] of a force along ``direction`` (3,), applied at O."""
    return np.concatenate([unit_vector("force direction", direction), np.zeros(3)])


def moment_about(axis: ArrayLike) -> np.ndarray:
    """The unit wrench [0; a] of a pure moment about ``axis`` (3,) (a free vector)."""
    return np.concatenate([np.zeros(3), unit_vector("moment axis", axis)])


@dataclass(frozen=True)
class SlipResult:
    """The largest load along a wrench direction before a contact reaches a limit.

    Attributes:
        load: the largest s ≥ 0 [N for a force direction, N·m for a moment, generally the
            units of ``direction`` times s]; inf when no limit is ever reached.
        contact: the contact that reaches its limit first (None when ``load`` is inf).
        event: "slip", "torsion", "tilt", "separation" (passive) or "limit" (active), "none".
        limit: label of the limit reached, e.g. "facet 3" or "exact cone".
        direction: the wrench direction d (6,).
        alpha: used fraction of friction of each contact at the limit (k,) (exact cones).
        alpha_now: the same at s = 0 (k,).
        forces: the contact forces at the limit (nc,) (at s = 0 when ``load`` is inf); for
            the re-optimising hand one optimal set (the LP's vertex: others may hold the
            same load), and ``alpha`` is that set's.
        displacement: the object twist at the limit (6,) [m; rad] (passive; None otherwise).
        tied_contacts: every contact that reaches a limit at ``load``, ascending. Passive: the
            contacts whose first limit lies within a relative :data:`TIE_TOL` of ``load`` (a
            symmetric grasp often has several, and rounding alone would pick one); ``contact``
            is the lowest of them, ``event`` and ``limit`` its first limit in the order
            separation, slip, torsion, tilt (pyramid: facets, then separation).
            Re-optimising: the contacts with a binding row (a multiplier above
            :data:`BINDING_TOL` of the largest); ``contact`` is the contact of the largest
            multiplier's row (the first row among those within :data:`BINDING_TOL` of it). At
            a degenerate optimum the multipliers are not unique, so neither is that choice.
            Empty when ``load`` is inf.
    """

    load: float
    contact: int | None
    event: str
    limit: str
    direction: np.ndarray
    alpha: np.ndarray
    alpha_now: np.ndarray
    forces: np.ndarray
    displacement: np.ndarray | None
    tied_contacts: tuple[int, ...] = ()


def passive_slip(
    grasp: Grasp,
    forces: ArrayLike,
    direction: ArrayLike,
    *,
    external_wrench: ArrayLike | None = None,
    geometric: bool = True,
    frame: str = "object",
    cone: str = "exact",
    facets: int = 8,
    planar: PlanarLimits | None = None,
    balance_tol: float = DEFAULT_BALANCE_TOL,
    prepared: SlipAnalysis | None = None,
) -> SlipResult:
    """The largest load along ``direction`` a passive hand holds before a contact slips.

    Args:
        grasp: the grasp.
        forces: the contact forces λ₀ (nc,) before the load (balancing ``external_wrench``).
        direction: the wrench direction d (6,) [N; N·m about O] (see :func:`force_along`,
            :func:`moment_about`); the load is W₀ + s d.
        external_wrench: W₀ (6,), the wrench already applied.
        geometric: include the preload's geometric terms (see :func:`passive_response`).
        frame: "object" or "finger" axes for the forces (see :func:`passive_response`).
        cone: "exact" (Coulomb cones) or "pyramid" (the inscribed pyramids).
        facets: faces of the pyramids for ``cone="pyramid"``.
        planar: moment limits of planar contacts.
        balance_tol: relative tolerance of the balance check of ``forces`` (see
            :meth:`graspin.Grasp.contact_forces`).
        prepared: a :class:`graspin.SlipAnalysis` of this grasp, these forces and options,
            whose shared work (the factorised response) is reused; None: one is made here.

    Raises:
        SingularGraspError: the load pushes along an unresisted motion.
        InvalidInputError: ``prepared`` is of another grasp, other forces or options.
    """
    from graspin.forces.slip_analysis import SlipAnalysis

    options = dict(external_wrench=external_wrench, geometric=geometric, frame=frame, cone=cone,
                   facets=facets, planar=planar, balance_tol=balance_tol)  # fmt: skip
    if prepared is None:
        prepared = SlipAnalysis(grasp, forces, **options)
    elif not prepared.matches(grasp, forces, **options):
        raise InvalidInputError(
            "prepared must be a SlipAnalysis of this grasp, these forces and these options"
        )
    return prepared.passive(direction)


def _reference_passive_slip(
    grasp: Grasp,
    forces: ArrayLike,
    direction: ArrayLike,
    *,
    external_wrench: ArrayLike | None = None,
    geometric: bool = True,
    frame: str = "object",
    cone: str = "exact",
    facets: int = 8,
    planar: PlanarLimits | None = None,
    balance_tol: float = DEFAULT_BALANCE_TOL,
) -> SlipResult:
    """:func:`passive_slip` as it was computed before :class:`graspin.SlipAnalysis`.

    One direction, everything from scratch: the response solved for d alone, each contact's
    limits from its components. Kept as the reference the fast path is tested against.
    """
    if cone not in ("exact", "pyramid"):
        raise InvalidInputError(f"cone must be 'exact' or 'pyramid', got {cone!r}")
    d = finite_array("direction", direction, (6,))
    if not np.any(d):
        raise InvalidInputError("direction must be a non-zero wrench")
    response = passive_response(
        grasp,
        forces,
        d,
        external_wrench=external_wrench,
        geometric=geometric,
        frame=frame,
        balance_tol=balance_tol,
    )
    lam0 = np.array(
        grasp.contact_forces(forces, external_wrench=external_wrench, balance_tol=balance_tol)
    )
    dlam = response.forces[:, 0]
    found = []  # (load, contact, event, label), contact by contact, each in its fixed order
    for i, (c, s) in enumerate(zip(grasp.contacts, grasp.slices)):
        if cone == "exact":
            candidates = _exact_limits(c.model, lam0[s], dlam[s], planar)
        else:
            pyr = linearized_cone(c.model, facets=facets, planar=planar)
            candidates = [
                (_linear_crossing(row @ lam0[s], row @ dlam[s]), _event_of(label), label)
                for row, label in zip(pyr.matrix, pyr.labels)
            ]
            candidates.append(
                (
                    _linear_crossing(-pyr.normal_row @ lam0[s], -pyr.normal_row @ dlam[s]),
                    "separation",
                    "f_n = 0",
                )
            )
        found += [(load, i, event, label) for load, event, label in candidates]
    load = min((x[0] for x in found), default=np.inf)
    contact, event, label, tied = None, "none", "", ()
    if np.isfinite(load):
        # ties are physics (a symmetric grip reaches several limits at once), not rounding:
        # every limit within TIE_TOL counts, and the first of them in a fixed order is reported
        within = [x for x in found if x[0] <= load * (1 + TIE_TOL)]
        _, contact, event, label = within[0]
        tied = tuple(sorted({x[1] for x in within}))
    at = lam0 + (0.0 if np.isinf(load) else load) * dlam
    return SlipResult(
        load=float(load),
        contact=contact,
        event=event,
        limit=label,
        direction=readonly(d),
        alpha=readonly(_alphas(grasp, at, planar)),
        alpha_now=readonly(_alphas(grasp, lam0, planar)),
        forces=readonly(at),
        displacement=readonly((0.0 if np.isinf(load) else load) * response.displacement[:, 0]),
        tied_contacts=tied,
    )


def active_slip(
    grasp: Grasp,
    direction: ArrayLike,
    *,
    limits: ForceLimits,
    external_wrench: ArrayLike | None = None,
    max_load: float = 1e6,
    prepared: SlipAnalysis | None = None,
) -> SlipResult:
    """The largest load along ``direction`` a hand that re-optimises its forces can hold.

    The LP max s s.t. G f + W₀ + s d = 0 and the limits of
    :func:`graspin.forces.selection.select_internal_forces`. ``load`` is inf when s reaches
    ``max_load`` (the cones alone can hold any load along d, e.g. force closure without
    torque limits).

    Args:
        grasp: the grasp.
        direction: the wrench direction d (6,) [N; N·m about O].
        limits: the limits the re-optimised forces obey (those of the selection of W₀'s forces).
        external_wrench: W₀ (6,), the wrench already applied.
        max_load: the cap on s that counts as unbounded.
        prepared: a :class:`graspin.SlipAnalysis` of this grasp with these limits and
            options, whose shared work (the selection at W₀, the kept LP) is reused; None:
            one is made here.

    Raises:
        InvalidInputError: ``prepared`` is of another grasp, other limits or options.
        InfeasibleError: not even the load W₀ (s = 0) can be held.
        SingularGraspError: the contacts transmit no wrench along (part of) d.
        ConvergenceError: HiGHS gave no checked optimum of the LP (W₀ being feasible, it is
            never infeasible).
    """
    from graspin.forces.slip_analysis import SlipAnalysis

    if prepared is None:
        prepared = SlipAnalysis(
            grasp, external_wrench=external_wrench, limits=limits, max_load=max_load
        )
    elif not prepared.matches(
        grasp, None, external_wrench=external_wrench, limits=limits, max_load=max_load
    ):
        raise InvalidInputError(
            "prepared must be a SlipAnalysis of this grasp, these limits and these options"
        )
    return prepared.active(direction)


def _reference_active_slip(
    grasp: Grasp,
    direction: ArrayLike,
    *,
    limits: ForceLimits,
    external_wrench: ArrayLike | None = None,
    max_load: float = 1e6,
) -> SlipResult:
    """:func:`active_slip` as it was computed before :class:`graspin.SlipAnalysis`.

    One direction, everything from scratch: the force selection at W₀ and the LP through
    :func:`graspin.forces.lp.solve_lp`. Kept as the reference the fast path is tested against.
    """
    d = finite_array("direction", direction, (6,))
    if not np.any(d):
        raise InvalidInputError("direction must be a non-zero wrench")
    # raises InfeasibleError when s = 0 already fails
    base = select_internal_forces(grasp, external_wrench, limits=limits)
    problem = base.problem  # the same limits, extended below by the load's scale s
    nc = grasp.nc
    G = np.asarray(grasp.G)
    w0 = problem.external_wrench
    unlimited = SlipResult(
        load=np.inf,
        contact=None,
        event="none",
        limit="",
        direction=readonly(d),
        alpha=readonly(np.array(base.alpha)),
        alpha_now=readonly(np.array(base.alpha)),
        forces=readonly(np.array(base.forces)),
        displacement=None,
    )
    # s d must lie in G's range (G f = −W₀ − s d): a part outside it pins s to 0, and that is
    # "not resisted" (as for the passive hand), not a load of 0 limited by some contact
    U, sv, _ = np.linalg.svd(G)
    rank = int(np.sum(sv > EQUILIBRATED_RANK_TOL * max(sv.max(initial=0.0), TINY)))
    outside = U[:, rank:] @ (U[:, rank:].T @ d)
    if np.linalg.norm(outside) > 1e-9 * np.linalg.norm(d):
        raise SingularGraspError(
            f"no contact force balances a load along {d.tolist()}: its component "
            f"{np.array2string(outside, precision=4)} is a wrench the contacts do not transmit"
        )
    # variables (f, s): G f + s d = −W₀, the problem's rows on f, 0 ≤ s ≤ max_load. A ray of
    # forces that holds d within the cones (force closure without torque limits) drives s to
    # the cap, which counts as unbounded
    A = np.hstack([G, d[:, None]])
    C = np.zeros((problem.C.shape[0] + 1, nc + 1))
    C[:-1, :nc] = problem.C
    C[-1, -1] = 1.0
    lo = np.concatenate([problem.l, [0.0]])
    hi = np.concatenate([problem.u, [max_load]])
    g = np.zeros(nc + 1)
    g[-1] = -1.0
    sol = lp.solve_lp(g=g, A=A, b=-w0, C=C, l=lo, u=hi)
    if not sol.solved:
        # (base.forces, s = 0) meets every row, so no failure here means "infeasible"
        raise ConvergenceError(
            f"the re-optimising slip LP along {d.tolist()} ended with status {sol.status!r} "
            f"({sol.message}), although the load W₀ alone is held (s = 0 is feasible)"
        )
    x = lp.polished_vertex(sol, g=g, A=A, b=-w0, C=C, l=lo, u=hi)
    f, s = x[:nc], max(float(x[-1]), 0.0)  # not -0.0 at s = 0
    if s >= max_load * (1 - 1e-9):
        return unlimited
    # the binding contacts: rows with a multiplier; the largest names the limiting one
    z = np.abs(np.asarray(sol.z[:-1]))
    top = float(z.max(initial=0.0))
    if top <= 0.0:
        # no limit binds, so only the equilibrium holds s (at 0): d is not transmitted, to
        # within the rank tolerance above
        raise SingularGraspError(
            f"no contact force balances a load along {d.tolist()}: the equilibrium alone "
            f"stops it at s = {s:.3g} (no friction, normal-force or torque limit binds)"
        )
    binding = np.flatnonzero(z > BINDING_TOL * top)
    k = int(np.flatnonzero(z >= top * (1 - BINDING_TOL))[0])
    family, who = problem.row_family[k], problem.row_contact[k]
    tied = sorted({problem.row_contact[j] for j in binding if problem.row_family[j] != "torque"})
    return SlipResult(
        load=s,
        contact=who if family != "torque" else None,
        event="limit",
        limit=problem.row_label[k],
        direction=readonly(d),
        alpha=readonly(_alphas(grasp, f, limits.planar)),
        alpha_now=readonly(np.array(base.alpha)),
        forces=readonly(f),
        displacement=None,
        tied_contacts=tuple(tied),
    )


# -- limits along a line λ₀ + s δλ -----------------------------------------------------------
def _linear_crossing(value0: float, rate: float) -> float:
    """Smallest s ≥ 0 with value0 + s·rate = 0 for a quantity that must stay ≤ 0."""
    if value0 > 0:
        return 0.0
    if rate <= 0:
        return np.inf
    return -value0 / rate


def _event_of(label: str) -> str:
    if label.startswith("facet"):
        return "slip"
    return "torsion" if label.startswith("torsion") else "tilt"


def _exact_limits(model, lam0, dlam, planar):
    full0, full1 = np.zeros(6), np.zeros(6)
    full0[list(model.indices)], full1[list(model.indices)] = lam0, dlam
    n0, n1 = -full0[2], -full1[2]
    out = [(_linear_crossing(-n0, -n1), "separation", "f_n = 0")]
    # ‖t₀ + s t₁‖² = μ²(n₀ + s n₁)²
    t0, t1, mu = full0[:2], full1[:2], model.mu
    a = t1 @ t1 - mu**2 * n1**2
    b = 2 * (t0 @ t1 - mu**2 * n0 * n1)
    c = t0 @ t0 - mu**2 * n0**2
    out.append((_quadratic_crossing(a, b, c, n0, n1), "slip", "exact cone"))
    limits = []
    if isinstance(model, SoftFinger):
        limits.append((5, model.torsion_mu, "torsion", "torsion"))
    if isinstance(model, PlanarContact) and planar is not None:
        if planar.torsion_mu is not None:
            limits.append((5, planar.torsion_mu, "torsion", "torsion"))
        if planar.half_sizes is not None:
            ha, hb = planar.half_sizes
            limits += [(3, hb, "tilt", "tilt m_l"), (4, ha, "tilt", "tilt m_m")]
    for comp, coefficient, event, label in limits:
        for sign in (1.0, -1.0):
            # sign·m − coefficient·f_n ≤ 0
            value0 = sign * full0[comp] - coefficient * n0
            rate = sign * full1[comp] - coefficient * n1
            out.append((_linear_crossing(value0, rate), event, label))
    return out


def _quadratic_crossing(a, b, c, n0, n1) -> float:
    """Smallest s ≥ 0 where a s² + b s + c crosses 0 upward with n₀ + s n₁ ≥ 0 (c ≤ 0 inside)."""
    scale = max(abs(a), abs(b), abs(c), 1e-300)
    if c > 1e-14 * scale:
        return 0.0
    if abs(a) <= 1e-14 * scale:
        roots = [-c / b] if b > 0 else []
    else:
        disc = b * b - 4 * a * c
        # A (near) double root touches the cone without leaving it: a path tangent to the cone,
        # or one through its apex (the force vanishes: separation, which the caller detects).
        if disc <= 1e-9 * b * b:
            return np.inf
        sq = math.sqrt(disc)
        # numerically stable pair of roots
        q = -0.5 * (b + math.copysign(sq, b))
        roots = [q / a] + ([c / q] if q != 0 else [])
    valid = [s for s in roots if s >= 0 and n0 + s * n1 >= -1e-12 * max(abs(n0), 1e-300)]
    # the quadratic's value must rise through zero there (leaving the cone, not entering it)
    valid = [s for s in valid if 2 * a * s + b >= 0]
    return float(min(valid)) if valid else np.inf


def _alphas(grasp: Grasp, lam: np.ndarray, planar: PlanarLimits | None) -> np.ndarray:
    return np.array(
        [
            friction_used(c.model, lam[s], planar=planar)
            for c, s in zip(grasp.contacts, grasp.slices)
        ]
    )
