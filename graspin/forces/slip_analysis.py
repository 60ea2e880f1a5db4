"""Slip margins of one grasp along many load directions, with the work that they share done once.

:func:`graspin.passive_slip` and :func:`graspin.active_slip` (Cutkosky & Wright, *Mechanical
Properties for the Grasp of a Robotic Hand*, Section 2.4, in 3D; see :mod:`graspin.forces.slip`)
each answer one direction d. Most of their work does not depend on d, and a report asks nine
directions (:data:`graspin.forces.margins.SLIP_DIRECTIONS`), a planner many more.
:class:`SlipAnalysis` does that work once per grasp and forces:

- **passive hand**: the force check, the geometric terms and the factorisation of the
  linearised equations (:func:`graspin.mechanics.response.solve_response`), solved for the six
  unit wrenches at once. The response is linear in the load, so the force change along any d is
  the product of that (nc, 6) matrix with d; what remains per direction is that product and the
  limits of each contact along the line λ₀ + s δλ;
- **re-optimising hand**: the force selection at the load W₀ (one QP instead of one per
  direction), the rank of G and the LP max s s.t. G f + W₀ + s d = 0, f within the limits, kept
  as one HiGHS model (:class:`graspin.forces.lp.ColumnLP`) whose s column is set to d. An
  answer HiGHS does not certify, or a missing ``highspy``, falls back to
  :func:`graspin.forces.lp.solve_lp`, the checked wrapper that one-off calls used before.

Each direction's :class:`graspin.SlipResult` equals that of the one-direction reference code
(the loads to rounding; the same event, contact and tied contacts, except that at a degenerate
LP optimum the binding rows the re-optimising hand names depend on which optimal vertex the
simplex reaches). No result depends on the other directions asked or their order: each LP is
solved from HiGHS's own start (starting from the previous direction's basis saved under 10 %:
the new column refactorises it and the optima differ).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from graspin.contacts.friction import PlanarLimits, linearized_cone
from graspin.contacts.models import PlanarContact, SoftFinger
from graspin.exceptions import ConvergenceError, InvalidInputError, SingularGraspError

# the LP solvers are looked up on their modules at call time (lp.solve_lp), so that a
# substitute set there (a test counting the solves) is the one called
from graspin.forces import active_set, lp
from graspin.forces.selection import select_internal_forces
from graspin.forces.slip import (
    BINDING_TOL,
    TIE_TOL,
    SlipResult,
    _event_of,
    _linear_crossing,
    _quadratic_crossing,
)
from graspin.forces.solution import INFINITY
from graspin.mechanics.response import check_resisted, solve_response
from graspin.tolerances import DEFAULT_BALANCE_TOL, EQUILIBRATED_RANK_TOL, TINY
from graspin.validation import finite_array, readonly

if TYPE_CHECKING:
    from graspin.forces.limits import ForceLimits
    from graspin.grasp import Grasp

__all__ = ["SlipAnalysis"]


class SlipAnalysis:
    """The passive and re-optimising slip margins of one grasp, prepared for many directions.

    ``SlipAnalysis(grasp, forces, limits=...).passive(d)`` equals
    ``passive_slip(grasp, forces, d)`` and ``.active(d)`` equals ``active_slip(grasp, d,
    limits=...)`` (the same options), for any number of directions d (6,) [N; N·m about O]. The
    shared work (module text) runs on the first call of each kind; an error there (unbalanced
    forces, no forces within the limits at W₀) is raised again by every later call of that
    kind.

    Args:
        grasp: the grasp.
        forces: the contact forces λ₀ (nc,) of the passive hand (balancing
            ``external_wrench``); None: no passive hand.
        external_wrench: W₀ (6,), the wrench already applied.
        limits: the limits of the re-optimising hand; None: no re-optimising hand.
        geometric: include the preload's geometric terms (passive hand).
        frame: "object" or "finger" axes for the passive forces.
        cone: "exact" (Coulomb cones) or "pyramid" (the inscribed pyramids), passive hand.
        facets: faces of the pyramids for ``cone="pyramid"``.
        planar: moment limits of planar contacts (passive hand).
        balance_tol: relative tolerance of the balance check of ``forces``.
        max_load: the cap on s that counts as unbounded (re-optimising hand).
    """

    def __init__(
        self,
        grasp: Grasp,
        forces: ArrayLike | None = None,
        *,
        external_wrench: ArrayLike | None = None,
        limits: ForceLimits | None = None,
        geometric: bool = True,
        frame: str = "object",
        cone: str = "exact",
        facets: int = 8,
        planar: PlanarLimits | None = None,
        balance_tol: float = DEFAULT_BALANCE_TOL,
        max_load: float = 1e6,
    ) -> None:
        if cone not in ("exact", "pyramid"):
            raise InvalidInputError(f"cone must be 'exact' or 'pyramid', got {cone!r}")
        if frame not in ("object", "finger"):
            raise InvalidInputError(f"frame must be 'object' or 'finger', got {frame!r}")
        self.grasp = grasp
        # copies, taken as given: a bad value meets the checks of the reference code (and
        # their errors) when the shared work runs
        self.forces, self.external_wrench = _copy(forces), _copy(external_wrench)
        self.limits = limits
        self.options = dict(geometric=geometric, frame=frame, cone=cone, facets=facets,
                            planar=planar, balance_tol=balance_tol)  # fmt: skip
        self.max_load = float(max_load)
        self._passive: _Passive | BaseException | None = None
        self._active: _Active | BaseException | None = None

    # -- the two hands -----------------------------------------------------------------------
    def passive(self, direction: ArrayLike) -> SlipResult:
        """The largest load along ``direction`` (6,) the passive hand holds (see passive_slip).

        Raises:
            InvalidInputError: no forces were given, or a bad direction.
            SingularGraspError: the load pushes along an unresisted motion.
        """
        if self.forces is None:
            raise InvalidInputError("the passive hand needs contact forces (forces=...)")
        d = _direction(direction)
        if self._passive is None:
            try:
                self._passive = _Passive(self)
            except Exception as exc:  # kept, and raised again for every direction
                self._passive = exc
        if isinstance(self._passive, BaseException):
            raise self._passive
        return self._passive.slip(d)

    def active(self, direction: ArrayLike) -> SlipResult:
        """The largest load along ``direction`` (6,) a re-optimising hand holds (active_slip).

        Raises:
            InvalidInputError: no limits were given, or a bad direction.
            InfeasibleError: not even the load W₀ (s = 0) can be held.
            SingularGraspError: the contacts transmit no wrench along (part of) d.
            ConvergenceError: HiGHS gave no checked optimum of the LP.
        """
        if self.limits is None:
            raise InvalidInputError("the re-optimising hand needs force limits (limits=...)")
        d = _direction(direction)
        if self._active is None:
            try:
                self._active = _Active(self)
            except Exception as exc:  # kept, and raised again for every direction
                self._active = exc
        if isinstance(self._active, BaseException):
            raise self._active
        return self._active.slip(d)

    def matches(self, grasp: Grasp, forces: ArrayLike | None, **options: object) -> bool:
        """Whether this analysis is of ``grasp`` (the same object), ``forces`` and ``options``."""
        if grasp is not self.grasp:
            return False
        if forces is not None and not _same(forces, self.forces):
            return False
        if not _same(options.pop("external_wrench", None), self.external_wrench):
            return False
        if "limits" in options and not _same(options.pop("limits"), self.limits):
            return False
        if "max_load" in options and float(options.pop("max_load")) != self.max_load:
            return False
        return all(self.options[k] == v for k, v in options.items())


class _Friction:
    """The used fractions of friction α of every contact, as friction_used gives them.

    :func:`graspin.contacts.friction.friction_used` per contact, in Python floats on the
    contacts' full 6-vectors (one product with the embedding E): the same demands, order and
    arithmetic, without a NumPy call per contact.
    """

    def __init__(self, grasp: Grasp, planar: PlanarLimits | None) -> None:
        k = len(grasp.contacts)
        self.E = np.zeros((6 * k, grasp.nc))  # each contact's components in its 6-vector
        self.demands = []  # per contact: [(component, coefficient)] beyond the tangential one
        self.mu = []
        for i, (c, s) in enumerate(zip(grasp.contacts, grasp.slices)):
            for j, comp in zip(range(s.start, s.stop), c.model.indices):
                self.E[6 * i + comp, j] = 1.0
            model, demands = c.model, []
            torsion = model.torsion_mu if isinstance(model, SoftFinger) else None
            if isinstance(model, PlanarContact) and planar is not None:
                torsion = planar.torsion_mu
                if planar.half_sizes is not None:
                    a, b = planar.half_sizes
                    demands += [(3, b), (4, a)]
            if torsion is not None:
                demands.append((5, torsion))
            self.demands.append(demands)
            self.mu.append(model.mu)
        self.k = k
        self.mu = np.array(self.mu, dtype=float)
        pairs = [(i, comp, coef) for i, dem in enumerate(self.demands) for comp, coef in dem]
        self.demand_contact = np.array([p[0] for p in pairs], dtype=int)
        self.demand_component = np.array([p[1] for p in pairs], dtype=int)
        self.demand_coefficient = np.array([p[2] for p in pairs], dtype=float)

    def alphas(self, lam: np.ndarray) -> np.ndarray:
        full = (self.E @ lam).reshape(self.k, 6)
        fn = -full[:, 2]
        alpha = _ratio(np.hypot(full[:, 0], full[:, 1]), self.mu * fn)
        if self.demand_contact.size:
            contact = self.demand_contact
            load = np.abs(full[contact, self.demand_component])
            np.maximum.at(alpha, contact, _ratio(load, self.demand_coefficient * fn[contact]))
        if np.minimum.reduce(fn) < 0:
            alpha[fn < 0] = np.inf
        return alpha


def _ratio(load: np.ndarray, capacity: np.ndarray) -> np.ndarray:
    """The ratio load / capacity: ∞ where the capacity is not positive, 0 where no load."""
    if np.minimum.reduce(capacity) > 0:  # the usual case: 0 / capacity is 0 already
        return load / capacity
    ratio = np.divide(load, capacity, out=np.full(load.shape, np.inf), where=capacity > 0)
    ratio[load == 0.0] = 0.0
    return ratio


def _copy(value):
    """A float array copy of ``value``, or ``value`` itself when it is None or no array."""
    if value is None:
        return None
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError):
        return value


def _same(a, b) -> bool:
    """Whether two arguments (arrays, None, ForceLimits) are the same value."""
    if a is b:
        return True
    if a is None or b is None:
        return False
    try:
        if isinstance(a, (np.ndarray, list, tuple)) or isinstance(b, np.ndarray):
            return bool(np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float)))
        return bool(a == b)
    except (TypeError, ValueError):  # e.g. limits holding arrays compared field by field
        return False


def _direction(direction: ArrayLike) -> np.ndarray:
    if type(direction) is np.ndarray and direction.dtype == np.float64 and direction.shape == (6,):
        d = direction.copy()  # a float vector: only its values to check (finite_array's path)
        if not np.isfinite(d).all():
            d = finite_array("direction", direction, (6,))  # its error
    else:
        d = finite_array("direction", direction, (6,))
    if not np.any(d):
        raise InvalidInputError("direction must be a non-zero wrench")
    return d


class _Passive:
    """The passive hand's shared work: λ₀, the response to the six unit wrenches, the limits."""

    def __init__(self, analysis: SlipAnalysis) -> None:
        grasp, o = analysis.grasp, analysis.options
        self.grasp, self.planar = grasp, o["planar"]
        self.lam0 = np.array(
            grasp.contact_forces(
                analysis.forces,
                external_wrench=analysis.external_wrench,
                balance_tol=o["balance_tol"],
            )
        )
        _, dlam, dx, self.unresisted = solve_response(
            grasp, self.lam0, np.eye(6), geometric=o["geometric"], frame=o["frame"]
        )
        self.dlam6, self.dx6 = dlam, dx  # (nc, 6), (6, 6): the response per unit wrench
        self.friction = _Friction(grasp, self.planar)
        self.alpha_now = readonly(self.friction.alphas(self.lam0))
        self.pyramid = o["cone"] == "pyramid"
        k = len(grasp.contacts)
        if self.pyramid:
            rows, labels, owner = [], [], []
            for i, (c, s) in enumerate(zip(grasp.contacts, grasp.slices)):
                pyr = linearized_cone(c.model, facets=o["facets"], planar=self.planar)
                for row, label in zip(pyr.matrix, pyr.labels):
                    full = np.zeros(grasp.nc)
                    full[s] = row
                    rows.append(full), labels.append(label), owner.append(i)
                full = np.zeros(grasp.nc)
                full[s] = -pyr.normal_row
                rows.append(full), labels.append("f_n = 0"), owner.append(i)
            P = np.array(rows)
            self.values0 = (P @ self.lam0).tolist()
            self.rates6 = P @ self.dlam6  # (rows, 6)
            self.labels, self.owner = labels, owner
            self.events = [_event_of(x) if x != "f_n = 0" else "separation" for x in labels]
        else:
            E = self.friction.E  # each contact's components in its full 6-vector
            self.full0 = (E @ self.lam0).reshape(k, 6).tolist()
            self.full6 = E @ self.dlam6  # (6k, 6)
            self.specs = []
            for c in grasp.contacts:
                model, limits = c.model, []
                if isinstance(model, SoftFinger):
                    limits.append((5, model.torsion_mu, "torsion", "torsion"))
                if isinstance(model, PlanarContact) and self.planar is not None:
                    if self.planar.torsion_mu is not None:
                        limits.append((5, self.planar.torsion_mu, "torsion", "torsion"))
                    if self.planar.half_sizes is not None:
                        ha, hb = self.planar.half_sizes
                        limits += [(3, hb, "tilt", "tilt m_l"), (4, ha, "tilt", "tilt m_m")]
                self.specs.append((float(model.mu), limits))

    def slip(self, d: np.ndarray) -> SlipResult:
        check_resisted(self.unresisted, d)
        dlam = self.dlam6 @ d
        found = []  # (load, contact, event, label), in the reference's fixed order
        if self.pyramid:
            rates = (self.rates6 @ d).tolist()
            for v0, rate, i, event, label in zip(
                self.values0, rates, self.owner, self.events, self.labels
            ):
                found.append((_linear_crossing(v0, rate), i, event, label))
        else:
            full1 = (self.full6 @ d).reshape(-1, 6).tolist()
            for i, (f0, f1, (mu, limits)) in enumerate(zip(self.full0, full1, self.specs)):
                found += [(load, i, ev, lab) for load, ev, lab in _limits(f0, f1, mu, limits)]
        load = min((x[0] for x in found), default=np.inf)
        contact, event, label, tied = None, "none", "", ()
        if np.isfinite(load):
            within = [x for x in found if x[0] <= load * (1 + TIE_TOL)]
            _, contact, event, label = within[0]
            tied = tuple(sorted({x[1] for x in within}))
        s = 0.0 if np.isinf(load) else load
        at = self.lam0 + s * dlam
        return SlipResult(
            load=float(load),
            contact=contact,
            event=event,
            limit=label,
            direction=readonly(d),
            alpha=readonly(self.friction.alphas(at)),
            alpha_now=self.alpha_now,
            forces=readonly(at),
            displacement=readonly(s * (self.dx6 @ d)),
            tied_contacts=tied,
        )


def _limits(full0: list, full1: list, mu: float, limits: list) -> list:
    """The exact limits of one contact along full0 + s·full1 (6-vectors, as Python floats).

    Those of :func:`graspin.forces.slip._exact_limits`, in the same order and arithmetic.
    """
    n0, n1 = -full0[2], -full1[2]
    out = [(_linear_crossing(-n0, -n1), "separation", "f_n = 0")]
    t0l, t0m, t1l, t1m = full0[0], full0[1], full1[0], full1[1]
    a = (t1l * t1l + t1m * t1m) - mu**2 * n1**2
    b = 2 * ((t0l * t1l + t0m * t1m) - mu**2 * n0 * n1)
    c = (t0l * t0l + t0m * t0m) - mu**2 * n0**2
    out.append((_quadratic_crossing(a, b, c, n0, n1), "slip", "exact cone"))
    for comp, coefficient, event, label in limits:
        for sign in (1.0, -1.0):
            value0 = sign * full0[comp] - coefficient * n0
            rate = sign * full1[comp] - coefficient * n1
            out.append((_linear_crossing(value0, rate), event, label))
    return out


class _Active:
    """The re-optimising hand's shared work: the selection at W₀, G's range, the kept LP."""

    def __init__(self, analysis: SlipAnalysis) -> None:
        grasp = self.grasp = analysis.grasp
        self.limits, self.max_load = analysis.limits, analysis.max_load
        # raises InfeasibleError when s = 0 already fails
        self.base = select_internal_forces(grasp, analysis.external_wrench, limits=analysis.limits)
        problem = self.problem = self.base.problem
        nc = self.nc = grasp.nc
        G = self.G = np.asarray(grasp.G)
        self.w0 = problem.external_wrench
        if problem.data is not None:  # the selection's own SVD of G
            self.outside = problem.data.null_basis
        else:
            U, sv, _ = np.linalg.svd(G)
            rank = int(np.sum(sv > EQUILIBRATED_RANK_TOL * max(sv.max(initial=0.0), TINY)))
            self.outside = U[:, rank:]
        C = np.zeros((problem.C.shape[0] + 1, nc + 1))
        C[:-1, :nc] = problem.C
        C[-1, -1] = 1.0
        self.C = C
        # ±inf at ±INFINITY (DAQP's and the LP wrappers' "no bound"): the cap may be inf
        self.lo = np.concatenate([problem.l, [0.0]])
        self.hi = np.clip(np.concatenate([problem.u, [self.max_load]]), -INFINITY, INFINITY)
        self.g = np.zeros(nc + 1)
        self.g[-1] = -1.0
        self.alpha_now = readonly(np.array(self.base.alpha))
        self.friction = _Friction(grasp, self.limits.planar)
        # DAQP's stacked rows [G d; C] (d set per direction) and their bounds
        self.rows = np.vstack([np.hstack([G, np.zeros((6, 1))]), C])
        self.sense = np.zeros(self.rows.shape[0], dtype=np.int32)
        self.sense[:6] = active_set.EQUALITY
        self.b = -self.w0
        self.row_lo = np.concatenate([self.b, self.lo])
        self.row_hi = np.concatenate([self.b, self.hi])
        # the problem's own bounds (not the cap on s): DAQP's tolerance is relative to them
        finite = np.abs(np.concatenate([self.row_lo[:-1], self.row_hi[:-1]]))
        self.bound_scale = max(1.0, float(finite[finite < INFINITY].max(initial=0.0)))
        self._kept = None  # the HiGHS model, built where DAQP first gives no answer

    def slip(self, d: np.ndarray) -> SlipResult:
        nc = self.nc
        # s d must lie in G's range (G f = −W₀ − s d): a part outside it is "not resisted"
        outside = self.outside @ (self.outside.T @ d) if self.outside.shape[1] else None
        if outside is not None and np.linalg.norm(outside) > 1e-9 * np.linalg.norm(d):
            raise SingularGraspError(
                f"no contact force balances a load along {d.tolist()}: its component "
                f"{np.array2string(outside, precision=4)} is a wrench the contacts do not transmit"
            )
        sol = self._active_set(d)
        if sol is None and lp.column_lp_available():
            if self._kept is None:
                A = np.hstack([self.G, np.zeros((6, 1))])
                self._kept = lp.ColumnLP(g=self.g, A=A, b=-self.w0, C=self.C, l=self.lo,
                                         u=self.hi, column=nc)  # fmt: skip
            sol = self._kept.solve(d)
        if sol is None or not sol.solved:
            A = np.hstack([self.G, d[:, None]])
            sol = lp.solve_lp(g=self.g, A=A, b=-self.w0, C=self.C, l=self.lo, u=self.hi)
        if not sol.solved:
            raise ConvergenceError(
                f"the re-optimising slip LP along {d.tolist()} ended with status "
                f"{sol.status!r} ({sol.message}), although the load W₀ alone is held (s = 0 "
                "is feasible)"
            )
        f, s = np.array(sol.x[:nc]), max(float(sol.x[-1]), 0.0)  # not -0.0 at s = 0
        if s >= self.max_load * (1 - 1e-9):
            return SlipResult(
                load=np.inf,
                contact=None,
                event="none",
                limit="",
                direction=readonly(d),
                alpha=self.alpha_now,
                alpha_now=self.alpha_now,
                forces=readonly(np.array(self.base.forces)),
                displacement=None,
            )
        problem = self.problem
        z = np.abs(np.asarray(sol.z[:-1]))
        top = float(z.max(initial=0.0))
        if top <= 0.0:
            raise SingularGraspError(
                f"no contact force balances a load along {d.tolist()}: the equilibrium alone "
                f"stops it at s = {s:.3g} (no friction, normal-force or torque limit binds)"
            )
        values = z.tolist()  # a few dozen rows: plain Python is quicker than NumPy calls
        binding = [j for j, v in enumerate(values) if v > BINDING_TOL * top]
        k = next(j for j in binding if values[j] >= top * (1 - BINDING_TOL))
        family, who = problem.row_family[k], problem.row_contact[k]
        tied = sorted(
            {problem.row_contact[j] for j in binding if problem.row_family[j] != "torque"}
        )
        return SlipResult(
            load=s,
            contact=who if family != "torque" else None,
            event="limit",
            limit=problem.row_label[k],
            direction=readonly(d),
            alpha=readonly(self.friction.alphas(f)),
            alpha_now=self.alpha_now,
            forces=readonly(f),
            displacement=None,
            tied_contacts=tuple(tied),
        )

    def _active_set(self, d: np.ndarray):
        """DAQP's answer to the LP along ``d``, or None where it has no certified optimum.

        Taken as HiGHS's answers are (:class:`graspin.forces.lp.ColumnLP`): optimal by the
        solver, and every row met to :data:`graspin.forces.lp.FEASIBILITY_TOL` of the scale.
        """
        rows = self.rows.copy()  # its own copy: an analysis may serve several threads
        rows[:6, -1] = d
        sol = active_set.solve_stacked(None, self.g, rows, self.sense, self.b, self.lo, self.hi,
                            lp=True, scale=self.bound_scale)  # fmt: skip
        if not sol.solved:
            return None
        x = sol.x
        activity = rows @ x
        violation = np.maximum.reduce(np.maximum(activity - self.row_hi, self.row_lo - activity))
        scale = max(self.bound_scale, float(np.maximum.reduce(np.abs(rows) @ np.abs(x))))
        return sol if violation <= lp.FEASIBILITY_TOL * scale else None
