"""Fast stiffness of many grasps of one hand: a reusable evaluator and a batched API.

A :class:`StiffnessEvaluator` holds one Pinocchio model and data for a hand and a fixed list of
contacts (links and contact models); each grasp gives its own configuration q, contact points,
outward normals and contact forces. Per grasp it runs **one** Pinocchio call,
``computeJointJacobians``; the rest is one call of the compiled kernel of
:mod:`graspin.fast.kernels` for the whole chunk of grasps: contact-frame Jacobians shifted from the
joint Jacobian, the Lie-bracket form of the kinematic Hessians, the structural and geometric
terms, the finger-by-finger Schur complements and, when asked, the analysis.

The results equal :meth:`graspin.grasp.Grasp.stiffness` (tests: to 1e-12 relative). Grasps the
kernel cannot take exactly (rigid contacts whose rows may be dependent, singular or nearly
singular equations, rolling contacts, joints of more than one degree of freedom) are evaluated
through :class:`~graspin.grasp.Grasp`, so results never depend on the path.

A batch's options are one :class:`BatchOptions`; its chunks and worker processes are
:mod:`graspin.fast._parallel`'s, its warnings :mod:`graspin.fast._batch_warnings`' and the contact
layout :mod:`graspin.fast._layout`'s. Batches from files (``graspin batch``) are
:mod:`graspin.io.batch_file`'s.

Conventions as everywhere in graspin: SI units, twists and wrenches [linear; angular], W the
wrench the hand applies to the object [N; N·m about O], K = −∂W/∂δx; contact-force components
in the contact frame (l, m, n), n the object's outward normal (a pressing f_n is negative).
"""

from __future__ import annotations

import dataclasses
import threading
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from graspin.contacts.contact import Contact
from graspin.exceptions import GraspinWarning, InvalidInputError
from graspin.fast import compiled
from graspin.fast._batch_warnings import (
    _contact_status,
    _inward_details,
    _new_findings,
    _raise_unbalanced,
    _slipping_details,
    _warn_contacts,
    _warn_ill_conditioned,
    _warn_pulling,
)
from graspin.fast._layout import contact_layout, pack_layout
from graspin.fast._parallel import evaluate_chunks
from graspin.fast.compiled import kernels  # loaded (numba) at first use
from graspin.fast.forces import check_selection, select_forces, selected_forces, warn_no_forces
from graspin.fast.indices import fill_indices
from graspin.forces.limits import ForceLimits
from graspin.grasp import Grasp
from graspin.hands.hand import UNIT_CIRCLE_TOLERANCE, Hand
from graspin.mechanics.stiffness import finger_conditioning
from graspin.tolerances import DEFAULT_BALANCE_TOL
from graspin.validation import finite_array, positive, readonly, spd_matrix

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

#: Grasps per chunk: bounds the working memory (about 3 kB per grasp for a 16-joint hand, plus
#: the inputs) and how often the progress bar moves.
DEFAULT_CHUNK_SIZE = 1024

_EXACT = kernels.FALLBACK | kernels.BAD_FRAME
_CONTACT_CHECKS = kernels.INWARD | kernels.SLIPPING
_INF = float("inf")


@dataclass(frozen=True)
class BatchStiffness:
    """Stiffness of N grasps; row n belongs to grasp n.

    Attributes:
        K: the full stiffness K = −∂W/∂δx, shape (N, 6, 6) [N/m, N, N·m/rad blocks].
        K_structural: the stiffness at zero contact force, G (Kc⁻¹ + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ,
            shape (N, 6, 6).
        eigenvalues: eigenvalues of K's symmetric part on the motions that are neither
            rigidly blocked nor free (:attr:`graspin.GraspStiffness.eigenvalues`), ascending,
            padded with NaN to shape (N, 6); NaN throughout when ``analyse`` was False.
        n_rigid: number of rigidly blocked object motions, shape (N,); −1 when not analysed.
        n_free: number of object motions that move no contact, shape (N,); −1 likewise.
        is_stable: the stability verdict of :attr:`graspin.GraspStiffness.is_stable`, shape
            (N,); False when not analysed.
        critical_load: the force scale factor at which stability is lost, shape (N,); NaN
            unless asked for (``critical_load=True``).
        epsilon: Ferrari–Canny ε of the 6-D L1 grasp wrench space, shape (N,) [N, moments
            divided by the grasp's link size]; NaN unless asked for (``indices=True``;
            :mod:`graspin.fast.indices`).
        sigma_min_G: σ_min(G), shape (N,); NaN unless asked for.
        softest_eigenvalue: the smallest of ``eigenvalues``, shape (N,); NaN unless asked for.
        forces: with forces selected by QP (``forces=ForceLimits(...)``), the contact forces
            of each grasp (N, nc) [N, N·m] that K was evaluated with, NaN rows where none
            exist; else None.
        force_status: with forces selected by QP, the status of each grasp's selection (N,),
            codes into :data:`graspin.fast.forces.FORCE_STATUS` (0 "ok", 1 "infeasible",
            2 "not_converged"; K, the analysis and the critical load are NaN where not 0);
            else None.
    """

    K: np.ndarray
    K_structural: np.ndarray
    eigenvalues: np.ndarray
    n_rigid: np.ndarray
    n_free: np.ndarray
    is_stable: np.ndarray
    critical_load: np.ndarray
    epsilon: np.ndarray
    sigma_min_G: np.ndarray
    softest_eigenvalue: np.ndarray
    forces: np.ndarray | None = None
    force_status: np.ndarray | None = None

    def __len__(self) -> int:
        return self.K.shape[0]


@dataclass(frozen=True)
class BatchOptions:
    """How a batch of grasps is evaluated: the options of :func:`batch_stiffness`.

    :meth:`StiffnessEvaluator.batch`, :meth:`StiffnessEvaluator.iter_batch` and
    :func:`batch_stiffness` take one as ``options=`` or its fields as keywords
    (``chunk_size=256``); keywords replace the fields of ``options``.

    Attributes:
        analyse: also compute eigenvalues, rigid and free motion counts and stability.
        critical_load: also compute the critical load factor (per grasp, slower).
        chunk_size: grasps evaluated together, an integer >= 1; bounds the memory.
        n_jobs: worker processes, an integer >= 1 (1: this process; 2 uses both cores of a
            two-core machine).
        progress: draw a progress bar on stderr.
        balance_tol: relative tolerance of the force-balance check (Grasp.contact_forces).
        indices: also compute the ranking indices ε, σ_min(G) and the softest eigenvalue
            (:mod:`graspin.fast.indices`: a hull per grasp for ε).

    Raises:
        InvalidInputError: a chunk size or job count that is not an integer >= 1, or a
            balance tolerance that is not a positive number.
    """

    analyse: bool = True
    critical_load: bool = False
    chunk_size: int = DEFAULT_CHUNK_SIZE
    n_jobs: int = 1
    progress: bool = False
    balance_tol: float = DEFAULT_BALANCE_TOL
    indices: bool = False

    def __post_init__(self):
        object.__setattr__(self, "balance_tol", positive("balance_tol", self.balance_tol))
        object.__setattr__(self, "chunk_size", _positive_int("chunk_size", self.chunk_size))
        object.__setattr__(self, "n_jobs", _positive_int("n_jobs", self.n_jobs))

    @classmethod
    def of(cls, options: BatchOptions | None, keywords: dict[str, Any]) -> BatchOptions:
        """``options`` (default ``BatchOptions()``) with ``keywords`` replacing its fields."""
        if options is None:
            return cls(**keywords)
        if not isinstance(options, cls):
            raise InvalidInputError(f"options must be a graspin.BatchOptions, got {options!r}")
        return dataclasses.replace(options, **keywords) if keywords else options


class StiffnessEvaluator:
    """Evaluates grasp stiffness for one hand and one contact layout at many grasps.

    The contact layout (which link each contact is on, and its contact model) is fixed; each
    evaluation gives the joint configuration, the contact points and normals and the forces.
    Build it once and call :meth:`stiffness` (one grasp) or :meth:`batch` (many).

    Args:
        hand: the hand.
        contacts: the contacts; only their ``link``, ``model`` and ``tangent`` are used here
            (points and normals come with each evaluation, except through :meth:`from_grasp`).
        joint_stiffness: servo stiffness Kq: a scalar, a per-joint vector (nv) or an nv×nv
            symmetric positive-definite matrix [N·m/rad, N/m].

    Attributes:
        nc: number of transmitted contact components (the length of a force vector).
        k: number of contacts.
    """

    def __init__(
        self, hand: Hand, contacts: Sequence[Contact], *, joint_stiffness: ArrayLike
    ) -> None:
        if not isinstance(hand, Hand):
            raise InvalidInputError(f"hand must be a graspin.Hand, got {hand!r}")
        contacts = tuple(contacts)
        if not contacts:
            raise InvalidInputError("an evaluator needs at least one contact, got none")
        for c in contacts:
            if not isinstance(c, Contact):
                raise InvalidInputError(f"contacts must be graspin.Contact objects, got {c!r}")
        if hand.coupling is not None:
            # the kernels assemble K in the plain joint space: a coupled hand would get a
            # silently wrong K there (graspin.mechanics.actuation)
            raise InvalidInputError(
                f"the batch evaluator does not model joint couplings, and hand {hand.path.name!r} "
                f"has {hand.coupling.m} ({hand.coupling!r}): compute its stiffness with "
                "graspin.Grasp(...).stiffness(forces), which reduces the joints by them"
            )
        self.hand = hand
        self.contacts = contacts
        self.k = k = len(contacts)
        nv = hand.nv
        self.joint_stiffness = Kq = readonly(
            spd_matrix("joint_stiffness", joint_stiffness, nv, "N·m/rad, N/m")
        )
        self.nc = nc = int(sum(c.size for c in contacts))
        self._layout, self._parent_joints = contact_layout(hand, contacts, Kq)
        # rolling contacts move their contact points on the links: the exact path
        # rolling and zero-length springs: terms the kernels do not build
        self._exact_only = any(c.model.rolls or c.model.zero_length for c in contacts)
        self._packed = pack_layout(**self._layout)  # the kernel's two layout arrays
        self._no_forces = np.zeros((0, nc))
        self._no_wrench = np.zeros((0, 6))
        self._no_points = np.zeros((0, k, 3))
        self._no_placements = np.zeros((0, k, 4, 4))
        self._attached = False
        self._one_origin = np.zeros((1, 3))
        self._origin = None  # the default object origin (from_grasp), else the centroid
        # Pinocchio data and the single-grasp path's buffers are written by every evaluation:
        # each thread gets its own (_thread_state), so one evaluator can be shared by threads.
        self._local = threading.local()
        self._joint_checks = None  # built by _check_configurations at first use
        self._continuous = hand.nq != hand.nv  # Hand admits 1-dof joints only
        self._q_bounds = _configuration_bounds(hand.model)
        compiled.start()  # compile or load the kernels in the background meanwhile

    @classmethod
    def from_grasp(cls, grasp: Grasp) -> StiffnessEvaluator:
        """An evaluator for ``grasp``'s hand, contacts and joint stiffness.

        Its contacts are also attached to their links as at ``grasp.q``, so evaluations that
        give no points and normals move them with the links (fingertips that stay where they
        touch the object on the finger); the object origin stays ``grasp.object_origin``
        unless an evaluation gives another.
        """
        if grasp.synergy_stiffness is not None:
            raise InvalidInputError(
                f"the batch evaluator does not model compliant synergies, and the grasp has "
                f"{grasp.synergies.shape[1]} with synergy_stiffness: compute its stiffness "
                "with grasp.stiffness(forces) (rigid synergy actuators, synergy_stiffness=None, "
                "change no stiffness and are accepted)"
            )
        ev = cls(grasp.hand, grasp.contacts, joint_stiffness=grasp.joint_stiffness)
        model = grasp.hand.model
        data = model.createData()
        pin.forwardKinematics(model, data, grasp.q)
        local_p, local_R = [], []
        for c, joint in zip(grasp.contacts, ev._parent_joints, strict=True):
            oMi = data.oMi[joint]
            local_p.append(oMi.rotation.T @ (c.point - oMi.translation))
            local_R.append(oMi.rotation.T @ c.rotation)
        ev._layout.update(local_p=np.array(local_p), local_R=np.array(local_R))
        ev._packed = pack_layout(**ev._layout)
        ev._attached = True
        ev._origin = np.array(grasp.object_origin)
        ev._one_origin = ev._origin[None].copy()
        return ev

    def __getstate__(self):
        state = dict(self.__dict__)
        del state["_local"]  # per-thread Pinocchio data and buffers are rebuilt, not pickled
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._local = threading.local()

    def _thread_state(self):
        """This thread's (Pinocchio data, kernel outputs for n = 1, joint placements (1, k))."""
        try:
            return self._local.state
        except AttributeError:
            k = self.k
            out = (np.empty((1, 6, 6)), np.empty((1, 6, 6)), np.empty((1, 6)),
                   np.empty(1, dtype=np.int64), np.empty(1, dtype=bool),
                   np.empty(1, dtype=np.int64), np.empty((1, 6)), np.empty((1, k, 3)),
                   np.empty((1, k, 3, 3)))
            state = self._local.state = (self.hand.model.createData(), out,
                                         np.empty((1, k, 4, 4)))
            return state

    # -- public API ------------------------------------------------------------------------
    def stiffness(
        self,
        q: ArrayLike,
        points: ArrayLike | None = None,
        normals: ArrayLike | None = None,
        forces: ArrayLike | None = None,
        *,
        object_origin: ArrayLike | None = None,
        external_wrench: ArrayLike | None = None,
        balance_tol: float = DEFAULT_BALANCE_TOL,
    ) -> np.ndarray:
        """The full stiffness K (6, 6) of one grasp, re-evaluated at a new configuration.

        Equals ``Grasp(hand, q, contacts, ...).stiffness(forces).K`` for contacts at
        ``points`` with ``normals`` (and this evaluator's links, models, tangents and Kq),
        without building the Grasp or analysing K. With ``forces`` None it is the structural
        stiffness.

        Args:
            q: joint configuration (nq,).
            points: contact points (k, 3) [m], base frame; None: attached to the links (only
                for an evaluator made by :meth:`from_grasp`).
            normals: outward object normals (k, 3) at the points; None likewise.
            forces: contact forces (nc,) [N, N·m], contact-frame components, or None.
            object_origin: O (3,) [m]; default the centroid of the points (the grasp's O for
                an evaluator made by :meth:`from_grasp`).
            external_wrench: the wrench (6,) the world applies to the object [N; N·m about O],
                which the forces must balance.
            balance_tol: relative tolerance of the balance check.

        Returns:
            K of shape (6, 6).

        Raises:
            InvalidInputError, UnbalancedForcesError, SingularGraspError: as Grasp.stiffness.
        """
        # Few Python-level calls: on this path they, not the arithmetic, are the cost; the
        # kernel writes into buffers kept for it.
        if type(balance_tol) is not float or not 0.0 < balance_tol < _INF:
            balance_tol = positive("balance_tol", balance_tol)  # raises, or converts an int
        q = np.asarray(q, dtype=float)
        if q.shape != (self.hand.nq,) or not np.isfinite(q).all():
            finite_array("joint configuration q", q, (self.hand.nq,))  # raises, naming it
        if self._continuous:  # (cos, sin) off the unit circle would scale links: refused
            self._check_configurations(q[None], limits=False)
        ready = compiled.use_kernels()  # not yet: the exact path (graspin.fast.compiled)
        if (kernels.outside_limits(q, *self._q_bounds) if ready
                else _outside(q, *self._q_bounds)):
            self.hand.check_configuration(q, stacklevel=3)  # Grasp's warning, word for word
        if (points is None) != (normals is None):
            raise InvalidInputError("give both points and normals, or neither")
        if forces is None:
            if external_wrench is not None:
                raise InvalidInputError(
                    "an external_wrench needs contact forces that balance it")
            lam = self._no_forces
        else:
            lam = np.array(forces, dtype=float, ndmin=2)
            if lam.shape != (1, self.nc):
                raise InvalidInputError(
                    f"contact forces must have shape ({self.nc},), got {np.shape(forces)}"
                )
        # (non-finite values are sent to the exact path by the kernel, which names them)
        wext = self._no_wrench if external_wrench is None else _row(
            "external_wrench", external_wrench, 6)
        if object_origin is not None:
            origin, centroid = _row("object_origin", object_origin, 3), False
        else:
            origin, centroid = self._one_origin, self._origin is None
        if self._exact_only or points is None and not self._attached or not ready:
            return self._evaluate(
                q[None], None if points is None else np.array(points, dtype=float)[None],
                None if normals is None else np.array(normals, dtype=float)[None],
                None if forces is None else lam, None if object_origin is None else origin,
                None if external_wrench is None else wext, analyse=False,
                critical_load=False, balance_tol=balance_tol, single=True, exact=not ready,
            ).K[0]
        try:  # inlined _thread_state: this path's cost is its Python-level calls
            data, out, placements = self._local.state
        except AttributeError:
            data, out, placements = self._thread_state()
        Jw = pin.computeJointJacobians(self.hand.model, data, q)[None]
        if points is None:
            mode, P, N = kernels.JOINT_PLACEMENTS, self._no_points, self._no_points
            H = placements
            for i, j in enumerate(self._parent_joints):
                H[0, i] = data.oMi[j].homogeneous
        else:
            mode, H = kernels.POINTS_AND_NORMALS, self._no_placements
            P = np.array(points, dtype=float, ndmin=3)
            N = np.array(normals, dtype=float, ndmin=3)
            if P.shape != (1, self.k, 3) or N.shape != (1, self.k, 3):
                raise InvalidInputError(
                    f"contact points and normals must have shape ({self.k}, 3), got "
                    f"{np.shape(points)} and {np.shape(normals)}"
                )
        kernels.evaluate(Jw, mode, P, N, H, origin, centroid, lam, wext, float(balance_tol),
                         False, *self._packed, *out)
        status = int(out[5][0])
        if status:
            _raise_unbalanced(out[5], out[6], balance_tol, True)
            if status & _CONTACT_CHECKS:
                findings = _new_findings()
                self._note_contacts(out[5], q[None], out[7] if points is None else P, N, out[8],
                                    lam, wext, balance_tol, 0, findings)
                _warn_contacts(findings, "inward", 1, True, stacklevel=3)
            _warn_pulling(out[5], True, self.contacts, lam)
            if status & _CONTACT_CHECKS:
                _warn_contacts(findings, "slipping", 1, True, stacklevel=3)
            if status & _EXACT:
                ill = []
                K = self._exact(
                    0, q[None], out[7] if points is None else P, N, out[8],
                    None if forces is None else lam, origin, centroid,
                    None if external_wrench is None else wext, balance_tol, ill=ill,
                ).K
                _warn_ill_conditioned(ill, 1, True, stacklevel=3)
                return K
        return out[0][0].copy()

    def batch(
        self,
        qs: ArrayLike,
        points: ArrayLike | None = None,
        normals: ArrayLike | None = None,
        forces: ArrayLike | ForceLimits | None = None,
        *,
        object_origins: ArrayLike | None = None,
        external_wrenches: ArrayLike | None = None,
        options: BatchOptions | None = None,
        **keywords: Any,
    ) -> BatchStiffness:
        """Stiffness of N grasps at once (see :func:`batch_stiffness` for the arguments)."""
        force_limits, forces = selected_forces(forces)
        qs, points, normals, forces, origins, wrenches = self._check(
            qs, points, normals, forces, object_origins, external_wrenches,
            selecting=force_limits is not None,
        )
        n = qs.shape[0]
        out = BatchStiffness(
            K=np.empty((n, 6, 6)),
            K_structural=np.empty((n, 6, 6)),
            eigenvalues=np.full((n, 6), np.nan),
            n_rigid=np.full(n, -1, dtype=int),
            n_free=np.full(n, -1, dtype=int),
            is_stable=np.zeros(n, dtype=bool),
            critical_load=np.full(n, np.nan),
            epsilon=np.full(n, np.nan),
            sigma_min_G=np.full(n, np.nan),
            softest_eigenvalue=np.full(n, np.nan),
            **({} if force_limits is None else dict(
                forces=np.empty((n, self.nc)), force_status=np.empty(n, dtype=np.int8))),
        )
        options = BatchOptions.of(options, keywords)
        arrays = (qs, points, normals, forces, origins, wrenches)
        chunks = self._chunks(arrays, options, force_limits=force_limits)
        fields = [name for name in BatchStiffness.__dataclass_fields__
                  if getattr(out, name) is not None]
        try:
            for start, part in chunks:
                stop = start + len(part)
                for name in fields:
                    getattr(out, name)[start:stop] = getattr(part, name)
        finally:
            chunks.close()  # an interrupt here ends the worker processes at once
        for name in fields:
            readonly(getattr(out, name))
        return out

    def iter_batch(
        self,
        qs: ArrayLike,
        points: ArrayLike | None = None,
        normals: ArrayLike | None = None,
        forces: ArrayLike | ForceLimits | None = None,
        *,
        object_origins: ArrayLike | None = None,
        external_wrenches: ArrayLike | None = None,
        options: BatchOptions | None = None,
        **keywords: Any,
    ) -> Iterator[tuple[int, BatchStiffness]]:
        """Like :meth:`batch`, but yields (first index, results) chunk by chunk, in order.

        Memory stays bounded by ``chunk_size`` whatever N is (inputs may be memory-mapped).
        With ``n_jobs`` > 1, stopping early (``close()`` on the iterator, or leaving a ``for``
        loop that is then garbage-collected) ends the worker processes at once.
        """
        force_limits, forces = selected_forces(forces)
        arrays = self._check(qs, points, normals, forces, object_origins, external_wrenches,
                             selecting=force_limits is not None)
        yield from self._chunks(arrays, BatchOptions.of(options, keywords),
                                force_limits=force_limits)

    # -- input checks -----------------------------------------------------------------------
    def _check(self, qs, points, normals, forces, origins, wrenches, *, selecting=False):
        nq = self.hand.nq
        qs = _stack("configurations qs", qs, (nq,))
        self._check_configurations(qs)
        n = qs.shape[0]
        if (points is None) != (normals is None):
            raise InvalidInputError("give both points and normals, or neither")
        if points is None:
            if not self._attached:
                raise InvalidInputError(
                    "points and normals are needed (shape (N, k, 3)); only an evaluator made "
                    "by StiffnessEvaluator.from_grasp attaches contacts to links"
                )
        else:
            points = _stack("contact points", points, (self.k, 3), n)
            normals = _stack("contact normals", normals, (self.k, 3), n)
        if forces is not None:
            forces = _stack("contact forces", forces, (self.nc,), n)
        if origins is not None:
            origins = _stack("object origins", origins, (3,), n)
        if wrenches is not None:
            if forces is None and not selecting:
                raise InvalidInputError("external wrenches need contact forces that balance them")
            wrenches = _stack("external wrenches", wrenches, (6,), n)
        return qs, points, normals, forces, origins, wrenches

    def _check_configurations(self, qs, *, limits: bool = True):
        """Hand.check_configuration for N rows at once, with one warning for the batch.

        Raises for a continuous joint off the unit circle; warns once, counting the rows, for
        joints outside their limits (unless ``limits`` is False).
        """
        if self._joint_checks is None:
            model, circle, single = self.hand.model, [], []
            for j in range(1, model.njoints):
                joint = model.joints[j]
                if joint.nq == 2 and joint.nv == 1:
                    circle.append((joint.idx_q, model.names[j]))
                elif joint.nq == 1:
                    single.append((joint.idx_q, model.names[j]))
            idx = np.array([i for i, _ in single], dtype=int)
            lower, upper = model.lowerPositionLimit[idx], model.upperPositionLimit[idx]
            slack = 1e-9 * np.where(np.isfinite(lower), np.maximum(1.0, np.abs(lower)), 1.0)
            self._joint_checks = (circle, single, idx, lower - slack, upper + slack)
        circle, single, idx, lower, upper = self._joint_checks
        for i, name in circle:
            norm = np.hypot(qs[:, i], qs[:, i + 1])
            bad = np.flatnonzero(np.abs(norm - 1.0) > UNIT_CIRCLE_TOLERANCE)
            if bad.size:
                g = int(bad[0])
                raise InvalidInputError(
                    f"continuous joint {name!r}: q[{i}:{i + 2}] must be (cos θ, sin θ), on the "
                    f"unit circle; configuration {g} has ({qs[g, i]:.6g}, {qs[g, i + 1]:.6g}) "
                    f"of norm {norm[g]:.6g}" + (f" (and {bad.size - 1} more)" if bad.size > 1
                                                else "")
                )
        if idx.size and limits:
            outside = (qs[:, idx] < lower) | (qs[:, idx] > upper)
            rows = np.flatnonzero(outside.any(axis=1))
            if rows.size:
                g = int(rows[0])
                a = int(np.flatnonzero(outside[g])[0])
                name, lo, hi = single[a][1], self.hand.model.lowerPositionLimit[idx[a]], \
                    self.hand.model.upperPositionLimit[idx[a]]
                warnings.warn(
                    f"{rows.size} of {qs.shape[0]} configurations have joints outside their "
                    f"limits [rad or m] (first: configuration {g}, {name!r} = "
                    f"{qs[g, idx[a]]:.6g}, limits [{lo:.6g}, {hi:.6g}])",
                    GraspinWarning,
                    stacklevel=4,
                )

    # -- chunking, processes, progress ------------------------------------------------------
    def _chunks(self, arrays, options: BatchOptions, first: int = 0, force_limits=None):
        """Yield (index, results) chunk by chunk; ``first``: the batch index of row 0.

        The warnings of all chunks (also from worker processes) are issued once at the end.
        With ``force_limits`` (a :class:`graspin.ForceLimits`) each chunk's forces are
        selected by QP (:mod:`graspin.fast.forces`).
        """
        n = arrays[0].shape[0]
        findings = _new_findings()
        selection = {} if force_limits is None else dict(
            force_limits=check_selection(self, force_limits))
        yield from evaluate_chunks(
            self, arrays,
            dict(analyse=options.analyse, critical_load=options.critical_load,
                 balance_tol=options.balance_tol, indices=options.indices, **selection),
            options.chunk_size, options.n_jobs, options.progress, findings, first,
        )
        warn_no_forces(findings, first + n, stacklevel=4)
        # the caller's line: here → _chunks → batch, iter_batch or run_batch_file → caller
        _warn_contacts(findings, "inward", first + n, False, stacklevel=4)
        if findings["pulling"]:
            warnings.warn(
                f"{len(findings['pulling'])} of {first + n} grasps have a contact pulling the "
                f"object (first: grasp {findings['pulling'][0]}); they are treated as bilateral",
                GraspinWarning,
                stacklevel=3,
            )
        _warn_contacts(findings, "slipping", first + n, False, stacklevel=4)
        _warn_ill_conditioned(findings["ill"], first + n, False, stacklevel=4)

    # -- the evaluation ----------------------------------------------------------------------
    def _evaluate(
        self, qs, points, normals, forces, origins, wrenches, *, analyse, critical_load,
        balance_tol, single=False, offset=0, findings=None, indices=False, exact=False,
        force_limits=None,
    ) -> BatchStiffness:
        """Evaluate grasps ``offset``, ``offset + 1``, … of a batch (errors name them so).

        Warnings are issued here, or added to ``findings`` (by index in the batch) for the
        batch's caller to issue once. ``exact``: every grasp takes the exact path. With
        ``force_limits`` the forces are selected by QP first
        (:func:`graspin.fast.forces.select_forces`).
        """
        exact_only = self._exact_only or exact
        n, k, nv = qs.shape[0], self.k, self.hand.nv
        model, data = self.hand.model, self._thread_state()[0]
        if points is None and not self._attached:
            raise InvalidInputError(
                "points and normals are needed (shape (k, 3)); only an evaluator made by "
                "StiffnessEvaluator.from_grasp attaches contacts to links"
            )
        # Kinematics: one Pinocchio call per grasp (world joint Jacobians at the world origin;
        # it also places the joints, data.oMi, for contacts riding on their links).
        attached = points is None
        placements = np.empty((n, k, 4, 4)) if attached else self._no_placements
        if single:
            Jw = pin.computeJointJacobians(model, data, qs[0])[None]
        else:
            Jw = np.empty((n, 6, nv))
        for g in range(n):
            if not single:
                Jw[g] = pin.computeJointJacobians(model, data, qs[g])
            if attached:
                for i, j in enumerate(self._parent_joints):
                    placements[g, i] = data.oMi[j].homogeneous
        if attached:
            mode, points, normals = kernels.JOINT_PLACEMENTS, self._no_points, self._no_points
        else:
            mode = kernels.POINTS_AND_NORMALS
        centroid = origins is None and self._origin is None
        if origins is None:
            origins = np.broadcast_to(self._origin if self._origin is not None else np.zeros(3),
                                      (n, 3))
        selection = None
        if force_limits is not None:  # each grasp's forces by QP (graspin.fast.forces)
            selection, forces, wrenches = select_forces(
                self, qs, Jw, mode, points, normals, placements, origins, centroid, wrenches,
                force_limits)
        result = BatchStiffness(
            K=np.empty((n, 6, 6)),
            K_structural=np.empty((n, 6, 6)),
            eigenvalues=np.empty((n, 6)),
            n_rigid=np.full(n, -1),
            n_free=np.empty(n, dtype=np.int64),
            is_stable=np.empty(n, dtype=bool),
            critical_load=np.full(n, np.nan),
            epsilon=np.full(n, np.nan),
            sigma_min_G=np.full(n, np.nan),
            softest_eigenvalue=np.full(n, np.nan),
        )
        status, frames = np.full(n, kernels.FALLBACK), None
        if not exact_only:
            residual, points_used, frames = np.empty((n, 6)), np.empty((n, k, 3)), np.empty(
                (n, k, 3, 3))
            kernels.evaluate(
                Jw, mode, _c(points), _c(normals), placements, _c(origins), centroid,
                self._no_forces if forces is None else _c(forces),
                self._no_wrench if wrenches is None else _c(wrenches),
                float(balance_tol), bool(analyse), *self._packed,
                result.K, result.K_structural, result.eigenvalues, result.n_free,
                result.is_stable, status, residual, points_used, frames,
            )
            if analyse:
                result.n_rigid[result.n_free >= 0] = 0
            if mode == kernels.JOINT_PLACEMENTS:
                points = points_used
            _raise_unbalanced(status, residual, balance_tol, single, offset)
        else:  # as the kernel leaves a grasp it sends to the exact path
            result.K[:] = result.K_structural[:] = result.eigenvalues[:] = np.nan
            result.n_free[:] = -1
            result.is_stable[:] = False
        exact = np.flatnonzero(status & _EXACT)
        if critical_load:
            loaded = np.zeros(n, dtype=bool) if forces is None else np.any(forces != 0, axis=1)
            for g in np.flatnonzero((status & _EXACT) == 0):
                # the generalised eigenproblem is per grasp in graspin.mechanics.equations; reuse it
                result.critical_load[g] = np.inf if not loaded[g] else self._exact(
                    g, qs, points, normals, frames, forces, origins, centroid, wrenches,
                    balance_tol).critical_load
        ill = []  # (grasp, {finger: σ_min/σ_max}) of ill-conditioned grasps
        for g in exact:
            # the kernel checked the contacts of the grasps it saw; rolling ones it did not see
            single_result = self._exact(g, qs, points, normals, frames, forces, origins,
                                        centroid, wrenches, balance_tol, ill=ill,
                                        status=status if exact_only else None)
            self._store(result, g, single_result, analyse, critical_load)
        own = findings is None
        if own:
            findings = _new_findings()
        if selection is not None:
            result = selection.apply(result, offset, findings)
        findings["pulling"] += (offset + np.flatnonzero(status & kernels.PULLING)).tolist()
        findings["ill"] += [(offset + g, found) for g, found in ill]
        self._note_contacts(status, qs, points, normals, frames, forces, wrenches, balance_tol,
                            offset, findings)
        if own:  # the caller's line: stiffness → _evaluate → here → warn
            _warn_contacts(findings, "inward", n, single, stacklevel=4)
            _warn_pulling(status, single, self.contacts, forces, offset, stacklevel=4)
            _warn_contacts(findings, "slipping", n, single, stacklevel=4)
            _warn_ill_conditioned(ill, n, single, stacklevel=4, offset=offset)
        if indices:  # ranking indices (graspin.fast.indices), after the exact grasps' K
            fill_indices(self, result, qs, points, normals, frames, origins, centroid)
        return result

    def _note_contacts(self, status, qs, points, normals, frames, forces, wrenches, balance_tol,
                       offset, findings):
        """Add the grasps with INWARD or SLIPPING to ``findings``: (count, first grasp, details).

        The details (which contacts, n·(p − c) or α) are those of the first such grasp, worked
        out here as Grasp works them out: only one grasp per chunk pays for them.
        """
        for key, bit in (("inward", kernels.INWARD), ("slipping", kernels.SLIPPING)):
            flagged = np.flatnonzero(status & bit)
            if not flagged.size:
                continue
            g = int(flagged[0])
            contacts = self._grasp_contacts(g, qs, points, normals, frames)
            details = _inward_details(contacts) if key == "inward" else _slipping_details(
                contacts, forces[g], None if wrenches is None or not wrenches.shape[0]
                else wrenches[g], balance_tol)
            findings[key].append((flagged.size, offset + g, details))

    def _grasp_contacts(self, g, qs, points, normals, frames):
        """Grasp g's contacts as the fast path placed them (given, or riding on links)."""
        if normals.shape[0]:  # the caller's points and normals, with the tangent hints
            return [Contact(c.link, p, nrm, c.model, tangent=c.tangent)
                    for c, p, nrm in zip(self.contacts, points[g], normals[g], strict=True)]
        if frames is not None:  # contacts riding on their links, as the kernel placed them
            return [Contact(c.link, p, R[:, 2], c.model, tangent=R[:, 0])
                    for c, p, R in zip(self.contacts, points[g], frames[g], strict=True)]
        return self._attached_contacts(qs[g])

    def _exact(self, g, qs, points, normals, frames, forces, origins, centroid, wrenches,
               balance_tol, *, ill=None, status=None):
        """Grasp g through the exact single-grasp path, :class:`graspin.grasp.Grasp`.

        Its ill-conditioned fingers (:func:`graspin.mechanics.stiffness.finger_conditioning`) are
        appended to ``ill`` as (g, {finger: σ_min/σ_max}), for one warning per call. The
        kernel takes no grasp with such a finger (its certificate of the rigid rows needs
        σ_min above 1e-6 σ_max), so the exact path sees them all. With ``status``, the
        PULLING, INWARD and SLIPPING bits of Grasp's warnings are added to ``status[g]``
        (for grasps the kernel did not check).
        """
        contacts = self._grasp_contacts(g, qs, points, normals, frames)
        if status is not None:
            status[g] |= _contact_status(
                contacts, None if forces is None else forces[g],
                None if wrenches is None else wrenches[g], balance_tol)
        with warnings.catch_warnings():
            # geometry and pulling warnings were raised (or not) for the batch already
            warnings.simplefilter("ignore", GraspinWarning)
            grasp = Grasp(
                self.hand, qs[g], contacts, joint_stiffness=self.joint_stiffness,
                object_origin=None if centroid else origins[g],
            )
            if ill is not None:
                found = finger_conditioning(grasp)
                if found:
                    ill.append((g, found))
            return grasp.stiffness(None if forces is None else forces[g],
                                   external_wrench=None if wrenches is None else wrenches[g],
                                   balance_tol=balance_tol)

    def _attached_contacts(self, q):
        """The contacts riding on their links at q (for an evaluator made by from_grasp)."""
        data = self._thread_state()[0]
        pin.forwardKinematics(self.hand.model, data, q)
        contacts = []
        local = self._layout["local_p"], self._layout["local_R"]
        for c, j, p, R in zip(self.contacts, self._parent_joints, *local, strict=True):
            oMi = data.oMi[j]
            frame = oMi.rotation @ R
            contacts.append(Contact(c.link, oMi.rotation @ p + oMi.translation, frame[:, 2],
                                    c.model, tangent=frame[:, 0]))
        return contacts

    @staticmethod
    def _store(result, g, single, analyse, critical_load):
        result.K[g] = single.K
        result.K_structural[g] = single.K_structural
        if analyse:
            m = single.eigenvalues.size
            result.eigenvalues[g, :m] = single.eigenvalues
            result.n_rigid[g] = single.rigid.shape[1]
            result.n_free[g] = single.free.shape[1]
            result.is_stable[g] = single.is_stable
        if critical_load:
            result.critical_load[g] = single.critical_load


def _configuration_bounds(model) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (nq,) of q that Hand.check_configuration accepts without a warning.

    The same slack as Hand's; a continuous joint's (cos, sin) coordinates are unbounded here
    (the unit circle has its own check).
    """
    lower = np.full(model.nq, -np.inf)
    upper = np.full(model.nq, np.inf)
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.nq == 1:
            i = joint.idx_q
            lo, hi = float(model.lowerPositionLimit[i]), float(model.upperPositionLimit[i])
            slack = 1e-9 * max(1.0, abs(lo) if np.isfinite(lo) else 1.0)
            lower[i], upper[i] = lo - slack, hi + slack
    return lower, upper


def batch_stiffness(
    hand: Hand,
    qs: ArrayLike,
    contacts: Sequence[Contact],
    points: ArrayLike | None = None,
    normals: ArrayLike | None = None,
    *,
    joint_stiffness: ArrayLike,
    forces: ArrayLike | ForceLimits | None = None,
    object_origins: ArrayLike | None = None,
    external_wrenches: ArrayLike | None = None,
    options: BatchOptions | None = None,
    **keywords: Any,
) -> BatchStiffness:
    """Stiffness of N grasps of one hand with the same contact layout, vectorised.

    Grasp n is ``Grasp(hand, qs[n], [Contact(c.link, points[n, i], normals[n, i], c.model,
    tangent=c.tangent) for i, c in enumerate(contacts)], joint_stiffness=joint_stiffness,
    object_origin=object_origins[n])`` and row n of the result equals its
    ``.stiffness(forces[n], external_wrench=external_wrenches[n])``.

    Args:
        hand: the hand.
        qs: joint configurations, shape (N, nq).
        contacts: the k contacts: their links, contact models and tangent hints (their points
            and normals are not used; for contacts that move with the links use
            ``StiffnessEvaluator.from_grasp(grasp).batch(qs)``).
        points: contact points, shape (N, k, 3) [m], base frame.
        normals: outward object normals at the points, shape (N, k, 3).
        joint_stiffness: Kq: scalar, vector (nv) or matrix (nv, nv) [N·m/rad, N/m].
        forces: contact forces, shape (N, nc) [N, N·m] (contact-frame components, contact
            after contact; a pressing f_n is negative), or None for the structural stiffness,
            or a :class:`graspin.ForceLimits`: each grasp's forces are then selected by the QP
            of :func:`graspin.select_internal_forces` (objective ``"min_squeeze"``, balancing
            ``external_wrenches``) in proxsuite's parallel batch solve
            (:mod:`graspin.fast.forces`), and the result's ``forces`` and ``force_status`` say
            which grasps have them (K and the analysis are NaN where none exist, with one
            GraspinWarning counting them). Contacts that roll or have zero-length springs are
            refused there.
        object_origins: O per grasp, shape (N, 3) [m]; default the centroid of the points.
        external_wrenches: wrenches (N, 6) the world applies to the object [N; N·m about O].
        options: how the batch is evaluated (:class:`BatchOptions`: analysis, critical load,
            chunks, processes, progress bar, balance tolerance); default ``BatchOptions()``.
        **keywords: fields of :class:`BatchOptions` that replace those of ``options``, e.g.
            ``chunk_size=256, n_jobs=2``.

    Returns:
        A :class:`BatchStiffness` of N rows.

    Raises:
        InvalidInputError: an array has the wrong shape or is not finite, or an option is
            invalid.
        UnbalancedForcesError: the forces of some grasp do not balance (it names the grasp).
        SingularGraspError: the equations of some grasp are singular.
    """
    evaluator = StiffnessEvaluator(hand, contacts, joint_stiffness=joint_stiffness)
    return evaluator.batch(
        qs, points, normals, forces,
        object_origins=object_origins, external_wrenches=external_wrenches, options=options,
        **keywords,
    )


# -- helpers -------------------------------------------------------------------------------
def _stack(name: str, value, shape: tuple[int, ...], n: int | None = None) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim != len(shape) + 1 or array.shape[1:] != shape:
        raise InvalidInputError(
            f"{name} must have shape (N, {', '.join(map(str, shape))}), got {array.shape}"
        )
    if n is not None and array.shape[0] != n:
        raise InvalidInputError(f"{name} must have {n} rows (one per configuration), got "
                                f"{array.shape[0]}")
    if not np.isfinite(array).all():
        bad = int(np.flatnonzero(~np.isfinite(array).reshape(array.shape[0], -1).all(axis=1))[0])
        raise InvalidInputError(f"{name} must be finite; row {bad} is {finite_repr(array[bad])}")
    return array


def finite_repr(a: ArrayLike) -> str:
    """A short text of an array for error messages."""
    text = np.array2string(np.asarray(a), precision=4, threshold=20)
    return text if len(text) < 200 else text[:197] + "..."


def _positive_int(name: str, value) -> int:
    """``value`` as an int >= 1; a bool, a float (2.7) or a string is refused, not truncated."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise InvalidInputError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _row(name: str, value, size: int) -> np.ndarray:
    """``value`` (size,) as a (1, size) float array."""
    array = np.array(value, dtype=float, ndmin=2)
    if array.shape != (1, size):
        raise InvalidInputError(f"{name} must have shape ({size},), got {np.shape(value)}")
    return array


def _outside(q, lower, upper) -> bool:
    """``kernels.outside_limits`` before the kernels are ready."""
    return bool(np.any(q < lower) or np.any(q > upper))


def _c(array) -> np.ndarray:
    """``array`` as a writable C-contiguous float ndarray, the one layout the kernel takes.

    Every other layout, or a read-only flag, would compile the kernel once more.
    """
    array = np.asarray(array, dtype=float)
    if not (array.flags.c_contiguous and array.flags.writeable):
        array = array.copy()
    return array


__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "BatchOptions",
    "BatchStiffness",
    "StiffnessEvaluator",
    "batch_stiffness",
]
