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

Conventions as everywhere in graspin: SI units, twists and wrenches [linear; angular], W the
wrench the hand applies to the object [N; N·m about O], K = −∂W/∂δx; contact-force components
in the contact frame (l, m, n), n the object's outward normal (a pressing f_n is negative).
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
import time
import warnings
import zipfile
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from graspin.contacts.contact import Contact
from graspin.contacts.friction import friction_used
from graspin.contacts.models import SoftFinger
from graspin.exceptions import (
    GraspinError,
    GraspinWarning,
    InvalidInputError,
    UnbalancedForcesError,
)
from graspin.fast import kernels
from graspin.grasp import FRICTION_TOL, NORMAL_TOLERANCE
from graspin.hands.hand import UNIT_CIRCLE_TOLERANCE, Hand
from graspin.spatial import skew_stack
from graspin.validation import finite_array, positive, readonly, spd_matrix

logger = logging.getLogger(__name__)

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
    """

    K: np.ndarray
    K_structural: np.ndarray
    eigenvalues: np.ndarray
    n_rigid: np.ndarray
    n_free: np.ndarray
    is_stable: np.ndarray
    critical_load: np.ndarray

    def __len__(self) -> int:
        return self.K.shape[0]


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

    def __init__(self, hand: Hand, contacts: Sequence[Contact], *, joint_stiffness):
        if not isinstance(hand, Hand):
            raise InvalidInputError(f"hand must be a graspin.Hand, got {hand!r}")
        contacts = tuple(contacts)
        if not contacts:
            raise InvalidInputError("an evaluator needs at least one contact, got none")
        for c in contacts:
            if not isinstance(c, Contact):
                raise InvalidInputError(f"contacts must be graspin.Contact objects, got {c!r}")
        self.hand = hand
        self.contacts = contacts
        self.k = k = len(contacts)
        nv = hand.nv
        self.joint_stiffness = Kq = readonly(
            spd_matrix("joint_stiffness", joint_stiffness, nv, "N·m/rad, N/m")
        )
        model = hand.model
        # the velocities that move each contact's link: its frame Jacobian lives on these
        # (one column per joint: Hand admits 1-dof joints only, as the Lie-bracket Hessians
        # of the kernel need)
        chains, self._parent_joints = [], []
        for c in contacts:
            joint = model.frames[hand.link_frame_id(c.link)].parentJoint
            self._parent_joints.append(joint)
            chains.append(sorted(model.joints[j].idx_v for j in model.supports[joint] if j != 0))
        sizes = [c.size for c in contacts]
        self.nc = nc = int(sum(sizes))
        C, Kc = np.zeros((nc, nc)), np.zeros((nc, nc))
        rigid = np.zeros(nc, dtype=bool)
        start = 0
        for c in contacts:
            s = slice(start, start + c.size)
            C[s, s] = c.model.compliance()
            if c.model.is_rigid:
                rigid[s] = True
            else:
                Kc[s, s] = c.model.stiffness_matrix
            start += c.size
        mask = np.zeros((k, nv), dtype=bool)
        for i, columns in enumerate(chains):
            mask[i, columns] = True
        groups = _contact_groups(mask, sizes, Kq)
        grouped = np.zeros(nv, dtype=bool)
        for joints, _ in groups:
            grouped[joints] = True
        others = np.flatnonzero(~grouped)
        others_ev = np.array([np.inf, -np.inf])
        if others.size:
            ev = np.linalg.eigvalsh(Kq[np.ix_(others, others)])
            others_ev = np.array([ev[0], ev[-1]])
        # rolling contacts move their contact points on the links: the exact path
        self._exact_only = any(c.model.rolls for c in contacts)
        self._layout = dict(
            chains=chains,
            components=[(i, j) for i, c in enumerate(contacts) for j in c.model.indices],
            groups=groups, rigid=rigid,
            has_tangent=[c.tangent is not None for c in contacts],
            Kq=Kq, Kq_inv=np.linalg.inv(Kq), C=C, Kc=Kc, others_ev=others_ev,
            local_p=np.zeros((k, 3)), local_R=np.zeros((k, 3, 3)),  # set by from_grasp
            tangents=[np.zeros(3) if c.tangent is None else c.tangent for c in contacts],
            # the friction limits that graspin.contacts.friction.friction_used checks
            mu=[c.model.mu for c in contacts],
            torsion_mu=[c.model.torsion_mu if isinstance(c.model, SoftFinger) else -1.0
                        for c in contacts],
        )
        self._packed = kernels.pack_layout(**self._layout)  # the kernel's two layout arrays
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

    @classmethod
    def from_grasp(cls, grasp) -> StiffnessEvaluator:
        """An evaluator for ``grasp``'s hand, contacts and joint stiffness.

        Its contacts are also attached to their links as at ``grasp.q``, so evaluations that
        give no points and normals move them with the links (fingertips that stay where they
        touch the object on the finger); the object origin stays ``grasp.object_origin``
        unless an evaluation gives another.
        """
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
        ev._packed = kernels.pack_layout(**ev._layout)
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
        q,
        points=None,
        normals=None,
        forces=None,
        *,
        object_origin=None,
        external_wrench=None,
        balance_tol: float = 1e-6,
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
        if kernels.outside_limits(q, *self._q_bounds):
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
        if self._exact_only or points is None and not self._attached:
            return self._evaluate(
                q[None], None if points is None else np.array(points, dtype=float)[None],
                None if normals is None else np.array(normals, dtype=float)[None],
                None if forces is None else lam, None if object_origin is None else origin,
                None if external_wrench is None else wext, analyse=False,
                critical_load=False, balance_tol=balance_tol, single=True,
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
                notes = _new_notes()
                self._note_contacts(out[5], q[None], out[7] if points is None else P, N, out[8],
                                    lam, wext, balance_tol, 0, notes)
                _warn_contacts(notes, "inward", 1, True, stacklevel=3)
            _warn_pulling(out[5], True, self.contacts, lam)
            if status & _CONTACT_CHECKS:
                _warn_contacts(notes, "slipping", 1, True, stacklevel=3)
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
        qs,
        points=None,
        normals=None,
        forces=None,
        *,
        object_origins=None,
        external_wrenches=None,
        analyse: bool = True,
        critical_load: bool = False,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        n_jobs: int = 1,
        progress: bool = False,
        balance_tol: float = 1e-6,
    ) -> BatchStiffness:
        """Stiffness of N grasps at once (see :func:`batch_stiffness` for the arguments)."""
        qs, points, normals, forces, origins, wrenches = self._check(
            qs, points, normals, forces, object_origins, external_wrenches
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
        )
        options = dict(analyse=analyse, critical_load=critical_load,
                       balance_tol=positive("balance_tol", balance_tol))
        arrays = (qs, points, normals, forces, origins, wrenches)
        chunks = self._chunks(arrays, options, chunk_size, n_jobs, progress)
        try:
            for start, part in chunks:
                stop = start + len(part)
                for name in BatchStiffness.__dataclass_fields__:
                    getattr(out, name)[start:stop] = getattr(part, name)
        finally:
            chunks.close()  # an interrupt here ends the worker processes at once
        for name in BatchStiffness.__dataclass_fields__:
            readonly(getattr(out, name))
        return out

    def iter_batch(
        self,
        qs,
        points=None,
        normals=None,
        forces=None,
        *,
        object_origins=None,
        external_wrenches=None,
        analyse: bool = True,
        critical_load: bool = False,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        n_jobs: int = 1,
        progress: bool = False,
        balance_tol: float = 1e-6,
    ) -> Iterator[tuple[int, BatchStiffness]]:
        """Like :meth:`batch`, but yields (first index, results) chunk by chunk, in order.

        Memory stays bounded by ``chunk_size`` whatever N is (inputs may be memory-mapped).
        With ``n_jobs`` > 1, stopping early (``close()`` on the iterator, or leaving a ``for``
        loop that is then garbage-collected) ends the worker processes at once.
        """
        arrays = self._check(qs, points, normals, forces, object_origins, external_wrenches)
        options = dict(analyse=analyse, critical_load=critical_load,
                       balance_tol=positive("balance_tol", balance_tol))
        yield from self._chunks(arrays, options, chunk_size, n_jobs, progress)

    # -- input checks -----------------------------------------------------------------------
    def _check(self, qs, points, normals, forces, origins, wrenches):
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
            if forces is None:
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
    def _chunks(self, arrays, options, chunk_size, n_jobs, progress, first=0):
        """Yield (index, results) chunk by chunk; ``first``: the batch index of row 0."""
        chunk_size = _positive_int("chunk_size", chunk_size)
        n_jobs = _positive_int("n_jobs", n_jobs)
        n = arrays[0].shape[0]
        starts = list(range(0, n, chunk_size))
        bar = _ProgressBar(n) if progress else None

        def piece(start):
            return tuple(None if a is None else a[start : start + chunk_size] for a in arrays)

        # the warnings of all chunks (also from worker processes), issued once at the end
        notes = _new_notes()
        try:
            if n_jobs == 1 or len(starts) < 2:
                for start in starts:
                    part = self._evaluate(*piece(start), **options, offset=first + start,
                                          notes=notes)
                    if bar:
                        bar.update(len(part))
                    yield first + start, part
            else:
                # compile (or load) the kernel here once, not in every worker
                self._evaluate(*(None if a is None else a[:0] for a in arrays), **options)
                with _Workers(self, min(n_jobs, len(starts))) as workers:
                    tasks = ((tuple(None if a is None else np.ascontiguousarray(a)
                                    for a in piece(s)), dict(options, offset=first + s))
                             for s in starts)
                    for start, (part, found) in zip(starts, workers.map(tasks, len(starts)),
                                                    strict=True):
                        for key in notes:
                            notes[key] += found[key]
                        if bar:
                            bar.update(len(part))
                        yield first + start, part
        finally:
            if bar:
                bar.close()  # also on an error or interrupt: its message starts a new line
        # the caller's line: here → _chunks → batch, iter_batch or run_batch_file → caller
        _warn_contacts(notes, "inward", first + n, False, stacklevel=4)
        if notes["pulling"]:
            warnings.warn(
                f"{len(notes['pulling'])} of {first + n} grasps have a contact pulling the object "
                f"(first: grasp {notes['pulling'][0]}); they are treated as bilateral",
                GraspinWarning,
                stacklevel=3,
            )
        _warn_contacts(notes, "slipping", first + n, False, stacklevel=4)
        _warn_ill_conditioned(notes["ill"], first + n, False, stacklevel=4)

    # -- the evaluation ----------------------------------------------------------------------
    def _evaluate(
        self, qs, points, normals, forces, origins, wrenches, *, analyse, critical_load,
        balance_tol, single=False, offset=0, notes=None,
    ) -> BatchStiffness:
        """Evaluate grasps ``offset``, ``offset + 1``, … of a batch (errors name them so).

        Warnings are issued here, or added to ``notes`` (by index in the batch) for the
        batch's caller to issue once.
        """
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
        result = BatchStiffness(
            K=np.empty((n, 6, 6)),
            K_structural=np.empty((n, 6, 6)),
            eigenvalues=np.empty((n, 6)),
            n_rigid=np.full(n, -1),
            n_free=np.empty(n, dtype=np.int64),
            is_stable=np.empty(n, dtype=bool),
            critical_load=np.full(n, np.nan),
        )
        status, frames = np.full(n, kernels.FALLBACK), None
        if not self._exact_only:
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
                # the generalised eigenproblem is per grasp in graspin.mechanics.stiffness; reuse it
                result.critical_load[g] = np.inf if not loaded[g] else self._exact(
                    g, qs, points, normals, frames, forces, origins, centroid, wrenches,
                    balance_tol).critical_load
        ill = []  # (grasp, {finger: σ_min/σ_max}) of ill-conditioned grasps
        for g in exact:
            # the kernel checked the contacts of the grasps it saw; rolling ones it did not see
            single_result = self._exact(g, qs, points, normals, frames, forces, origins,
                                        centroid, wrenches, balance_tol, ill=ill,
                                        status=status if self._exact_only else None)
            self._store(result, g, single_result, analyse, critical_load)
        own = notes is None
        if own:
            notes = _new_notes()
        notes["pulling"] += (offset + np.flatnonzero(status & kernels.PULLING)).tolist()
        notes["ill"] += [(offset + g, found) for g, found in ill]
        self._note_contacts(status, qs, points, normals, frames, forces, wrenches, balance_tol,
                            offset, notes)
        if own:  # the caller's line: stiffness → _evaluate → here → warn
            _warn_contacts(notes, "inward", n, single, stacklevel=4)
            _warn_pulling(status, single, self.contacts, forces, offset, stacklevel=4)
            _warn_contacts(notes, "slipping", n, single, stacklevel=4)
            _warn_ill_conditioned(ill, n, single, stacklevel=4, offset=offset)
        return result

    def _note_contacts(self, status, qs, points, normals, frames, forces, wrenches, balance_tol,
                       offset, notes):
        """Add the grasps with INWARD or SLIPPING to ``notes``: (count, first grasp, details).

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
            notes[key].append((flagged.size, offset + g, details))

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
        from graspin.grasp import Grasp
        from graspin.mechanics.stiffness import finger_conditioning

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
    qs,
    contacts: Sequence[Contact],
    points=None,
    normals=None,
    *,
    joint_stiffness,
    forces=None,
    object_origins=None,
    external_wrenches=None,
    analyse: bool = True,
    critical_load: bool = False,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    n_jobs: int = 1,
    progress: bool = False,
    balance_tol: float = 1e-6,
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
            after contact; a pressing f_n is negative), or None for the structural stiffness.
        object_origins: O per grasp, shape (N, 3) [m]; default the centroid of the points.
        external_wrenches: wrenches (N, 6) the world applies to the object [N; N·m about O].
        analyse: also compute eigenvalues, rigid and free motion counts and stability.
        critical_load: also compute the critical load factor (per grasp, slower).
        chunk_size: grasps evaluated together; bounds the memory.
        n_jobs: worker processes (1: this process; 2 uses both cores of a two-core machine).
        progress: draw a progress bar on stderr.
        balance_tol: relative tolerance of the force-balance check.

    Returns:
        A :class:`BatchStiffness` of N rows.

    Raises:
        InvalidInputError: an array has the wrong shape or is not finite.
        UnbalancedForcesError: the forces of some grasp do not balance (it names the grasp).
        SingularGraspError: the equations of some grasp are singular.
    """
    evaluator = StiffnessEvaluator(hand, contacts, joint_stiffness=joint_stiffness)
    return evaluator.batch(
        qs, points, normals, forces,
        object_origins=object_origins, external_wrenches=external_wrenches, analyse=analyse,
        critical_load=critical_load, chunk_size=chunk_size, n_jobs=n_jobs, progress=progress,
        balance_tol=balance_tol,
    )


def serial_chain_hessians(jacobians) -> np.ndarray:
    """Kinematic Hessians of frames on serial chains of 1-dof joints, from their Jacobians.

    For a frame Jacobian J = [v; ω] (base-aligned axes, columns in Pinocchio's joint order,
    zero for joints that do not carry the frame), H[:, a, b] = ∂J[:, a]/∂q_b is

        [ω_b × v_a; ω_b × ω_a]  for b ≤ a (joint b carries joint a),
        [ω_a × v_b; 0]          for b > a,

    the Lie bracket of the joint twists. :class:`StiffnessEvaluator` uses its contraction
    with the contact forces; this full form is there to check it against Pinocchio.

    Args:
        jacobians: frame Jacobians (k, 6, nv), LOCAL_WORLD_ALIGNED.

    Returns:
        H of shape (k, 6, nv, nv), as ``Grasp.kinematic_hessians``.
    """
    Jf = finite_array("jacobians", jacobians)
    if Jf.ndim != 3 or Jf.shape[1] != 6:
        raise InvalidInputError(f"jacobians must have shape (k, 6, nv), got {Jf.shape}")
    v, w = Jf[:, :3], Jf[:, 3:]
    Wb = skew_stack(np.swapaxes(w, 1, 2))[:, None]  # (k, 1, b, 3, 3): [ω_b]×
    # cross[k, a, b] = ω_b × x_a, laid out (k, 3, a, b)
    wv = np.moveaxis((Wb @ np.swapaxes(v, 1, 2)[:, :, None, :, None])[..., 0], -1, 1)
    ww = np.moveaxis((Wb @ np.swapaxes(w, 1, 2)[:, :, None, :, None])[..., 0], -1, 1)
    nv = Jf.shape[2]
    lower = np.tril(np.ones((nv, nv), dtype=bool))  # b ≤ a
    H = np.empty(Jf.shape[:2] + (nv, nv))
    H[:, :3] = np.where(lower, wv, np.swapaxes(wv, 2, 3))  # above: ω_a × v_b = wv[b, a]
    H[:, 3:] = np.where(lower, ww, 0.0)
    return H


def read_configurations(path, hand: Hand) -> dict[str, np.ndarray]:
    """Read many grasps from ``.npz`` or CSV.

    ``.npz``: array ``q`` (N, nq) [rad, m], optional ``points`` and ``normals`` (N, k, 3)
    [m], ``forces`` (N, nc) [N, N·m], ``object_origins`` (N, 3) [m], ``external_wrenches``
    (N, 6); numeric arrays only (no pickled objects are ever loaded). CSV: one configuration
    per row; a first row of joint names (any order, all of the hand's joints) names the
    columns, otherwise the columns are q in the hand's order.

    Returns:
        The arrays by name (those present), as float arrays.

    Raises:
        InvalidInputError: an unknown suffix, a file that is not what its suffix says
            (binary CSV, random bytes, a truncated archive), unknown keys or columns,
            non-numeric or non-finite values, ragged rows or wrong shapes; the message names
            the file and the key, or the row and column.
    """
    path = Path(path)
    if path.suffix not in (".npz", ".csv"):
        raise InvalidInputError(f"{path}: configurations must be a .npz or .csv file")
    if not path.is_file():  # a directory, a pipe that may never be written, a missing file
        what = "does not exist" if not path.exists() else "is not a regular file"
        raise InvalidInputError(f"{path}: the configurations file {what}")
    configs = _read_npz(path) if path.suffix == ".npz" else _read_csv(path, hand)
    q = configs["q"]
    if q.ndim != 2 or q.shape[1] != hand.nq:
        raise InvalidInputError(
            f"{path}: q must have shape (N, {hand.nq}) (one configuration of the hand's "
            f"{hand.nq} coordinates per row), got {q.shape}"
        )
    for name, array in configs.items():
        if array.ndim == 0 or array.shape[0] != q.shape[0]:
            raise InvalidInputError(
                f"{path}: {name} must have {q.shape[0]} rows (one per configuration of q), got "
                f"shape {array.shape}"
            )
        finite = np.isfinite(array.reshape(array.shape[0], -1)).all(axis=1)
        if not finite.all():
            row = int(np.flatnonzero(~finite)[0])
            raise InvalidInputError(
                f"{path}: {name} must be finite; row {row} is {finite_repr(array[row])}"
            )
    return configs


_CONFIG_KEYS = ("q", "points", "normals", "forces", "object_origins", "external_wrenches")


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    """The numeric arrays of an .npz archive, each error naming the file (and key)."""
    try:
        archive = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise InvalidInputError(f"{path}: not a readable .npz archive ({exc})") from exc
    if not isinstance(archive, np.lib.npyio.NpzFile):  # an .npy file named .npz
        raise InvalidInputError(f"{path}: expected an .npz archive of arrays, got one array")
    with archive:
        unknown = sorted(set(archive.files) - set(_CONFIG_KEYS))
        if unknown or "q" not in archive.files:
            raise InvalidInputError(
                f"{path}: expected arrays {list(_CONFIG_KEYS)} (q required), got {archive.files}"
            )
        configs = {}
        for name in archive.files:
            try:
                array = archive[name]
            except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
                # a truncated or corrupt member, or an object array (never unpickled)
                raise InvalidInputError(f"{path}: array {name!r} cannot be read ({exc})") from exc
            if array.dtype.kind not in "iuf":
                raise InvalidInputError(
                    f"{path}: array {name!r} must hold numbers, got dtype {array.dtype}"
                )
            configs[name] = np.asarray(array, dtype=float)
    return configs


def _read_csv(path: Path, hand: Hand) -> dict[str, np.ndarray]:
    """The configurations q of a CSV file; errors name the file, and the row and column."""
    try:
        with path.open(encoding="utf-8") as stream:
            first = stream.readline()
    except UnicodeDecodeError as exc:
        raise InvalidInputError(f"{path}: not a text CSV file (not UTF-8: {exc})") from exc
    if "\0" in first:
        raise InvalidInputError(f"{path}: not a text CSV file (it holds NUL bytes)")
    cells = [cell.strip() for cell in first.strip().split(",")]
    header = None
    if not all(_is_number(cell) for cell in cells):
        header = cells
        if sorted(header) != sorted(hand.joint_names):
            raise InvalidInputError(
                f"{path}: row 1 must be numbers or a header naming each joint of the hand once; "
                f"expected {list(hand.joint_names)}, got {header}"
            )
    try:
        q = np.loadtxt(path, delimiter=",", skiprows=0 if header is None else 1, ndmin=2,
                       encoding="utf-8")
    except (ValueError, UnicodeDecodeError) as exc:
        raise InvalidInputError(_csv_problem(path, exc)) from exc
    if q.size == 0:
        raise InvalidInputError(f"{path}: no configurations (expected one q per row)")
    if header is not None:
        q = q[:, [header.index(name) for name in hand.joint_names]]
    return {"q": q}


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _csv_problem(path: Path, exc: Exception) -> str:
    """The first bad row and column of a CSV file that np.loadtxt refused, as a message."""
    try:
        with path.open(encoding="utf-8") as stream:
            width = None
            for number, line in enumerate(stream, start=1):
                text = line.split("#", 1)[0].strip()
                if not text:
                    continue
                cells = [cell.strip() for cell in text.split(",")]
                if number == 1 and not all(_is_number(cell) for cell in cells):
                    continue  # the header
                for column, cell in enumerate(cells, start=1):
                    if not _is_number(cell):
                        return (f"{path}: row {number}, column {column}: expected a number, "
                                f"got {cell[:40]!r}")
                if width is None:
                    width = len(cells)
                elif len(cells) != width:
                    return (f"{path}: row {number} has {len(cells)} columns, the rows before it "
                            f"{width} (every row must hold one q)")
    except UnicodeDecodeError as inner:
        return f"{path}: not a text CSV file (not UTF-8: {inner})"
    return f"{path}: cannot be read as CSV ({exc})"


def batch_output_path(out_path) -> Path:
    """The file :func:`run_batch_file` writes for ``out_path``: ``.npz`` is added if missing."""
    out_path = Path(out_path)
    return out_path if out_path.name.endswith(".npz") else out_path.with_name(
        out_path.name + ".npz")


def run_batch_file(
    grasp_file,
    configs_path,
    out_path,
    *,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    n_jobs: int = 1,
    progress: bool = False,
    structural: bool = False,
    overwrite: bool = False,
    resume: bool = False,
) -> int:
    """Stiffness of many configurations of the grasp of a grasp file, written to ``.npz``.

    The grasp file gives the hand, the contacts (links, models, tangents) and Kq. Each row of
    the configurations file (:func:`read_configurations`) gives q and, optionally, contact
    points and normals (otherwise the contacts move with their links as at the file's q),
    forces and origins.

    Contact forces come from the configurations file only: forces selected or balanced at the
    grasp file's q do not balance another configuration. A grasp file with ``[forces]`` and a
    configurations file without them is refused unless ``structural`` is True, which computes
    the structural stiffness (zero contact force) knowingly.

    The output holds ``K``, ``K_structural`` (N, 6, 6), ``eigenvalues`` (N, 6, NaN-padded),
    ``n_rigid``, ``n_free``, ``is_stable`` (N,) and ``q``. Results are computed chunk by chunk
    into memory-mapped files in a folder ``.<output name>.graspin-<pid>.partial`` beside the
    output (memory stays bounded for 10⁶ grasps), then written to a temporary file there and
    moved onto the output in one step (``os.replace``): the output is either the complete
    result or untouched, whatever interrupts the run; the folder is removed on return, error
    and interrupt, and a folder left by a killed run is removed by the next run for the same
    output, or taken over by one with ``resume`` (the finished rows are checkpointed about
    once a second). Unfinished rows are never written to the output. A symbolic link as
    output is replaced by the file, never written through.

    Args:
        grasp_file: the grasp file (TOML).
        configs_path: the configurations (.npz or .csv).
        out_path: the output; ``.npz`` is added if the name lacks it
            (:func:`batch_output_path`).
        chunk_size: grasps per chunk, an integer >= 1.
        n_jobs: worker processes, an integer >= 1.
        progress: draw a progress bar on stderr.
        structural: compute the structural stiffness although the grasp file has forces.
        overwrite: replace an existing output (otherwise refused).
        resume: continue a run for the same output that was killed, from its last checkpoint
            (written about once a second), if its grasp file, configurations and
            ``structural`` are the same (by content); otherwise start afresh.

    Returns:
        The number of grasps evaluated.

    Raises:
        InvalidInputError: a bad configurations file (named), forces of the grasp file that
            the batch would drop, an output that exists (without ``overwrite``) or is one of
            the inputs.
    """
    import shutil

    from graspin.io.grasp_file import load_grasp_file

    out_path = batch_output_path(out_path)
    _check_output(out_path, (grasp_file, configs_path), overwrite)
    spec = load_grasp_file(grasp_file)
    configs = read_configurations(configs_path, spec.grasp.hand)
    if "forces" in configs and structural:
        raise InvalidInputError(
            f"{configs_path}: holds forces, but the structural stiffness (zero force) was asked "
            "for; drop one of them"
        )
    if spec.forces is not None and "forces" not in configs and not structural:
        method = "selected by QP" if spec.internal_forces is not None else "given"
        raise InvalidInputError(
            f"{grasp_file}: [forces] ({method} at the file's q) cannot be used for other "
            "configurations (they balance the object only there), and a batch never drops "
            "them silently: give forces per configuration (array 'forces' (N, "
            f"{spec.grasp.nc}) of an .npz) or ask for the structural stiffness at zero force "
            "(structural=True; graspin batch --structural)"
        )
    evaluator = StiffnessEvaluator.from_grasp(spec.grasp)
    q = configs.pop("q")
    try:
        arrays = evaluator._check(q, configs.get("points"), configs.get("normals"),
                                  configs.get("forces"), configs.get("object_origins"),
                                  configs.get("external_wrenches"))
    except InvalidInputError as exc:
        raise InvalidInputError(f"{configs_path}: {exc}") from exc
    n = q.shape[0]
    shapes = {
        "K": ((n, 6, 6), float),
        "K_structural": ((n, 6, 6), float),
        "eigenvalues": ((n, 6), float),
        "n_rigid": ((n,), int),
        "n_free": ((n,), int),
        "is_stable": ((n,), bool),
    }
    # every run checkpoints (about once a second), so that a killed one can be resumed
    fingerprint = _fingerprint(grasp_file, configs_path, structural)
    previous = _remove_stale_partials(out_path, fingerprint if resume else None)
    partial = _partial_dir(out_path, os.getpid())
    done = 0
    if previous is not None:  # resume: take the killed run's folder over
        previous, done = previous
        os.rename(previous, partial)
        logger.info("resuming %s from configuration %d of %d", out_path, done, n)
    else:
        partial.mkdir()
    chunks = None
    try:
        arrays_out = {
            name: np.lib.format.open_memmap(
                partial / f"{name}.npy", mode="r+" if done else "w+", dtype=dtype, shape=shape
            )
            for name, (shape, dtype) in shapes.items()
        }
        _checkpoint(partial, fingerprint, done, arrays_out)
        options = dict(analyse=True, critical_load=False, balance_tol=1e-6)
        chunks = evaluator._chunks(tuple(None if a is None else a[done:] for a in arrays),
                                   options, chunk_size, n_jobs, progress, first=done)
        saved = time.monotonic()
        for start, part in chunks:
            stop = start + len(part)
            for name, array in arrays_out.items():
                array[start:stop] = getattr(part, name)
            if time.monotonic() - saved > 1.0:
                _checkpoint(partial, fingerprint, stop, arrays_out)  # at most once a second
                saved = time.monotonic()
        for array in arrays_out.values():
            array.flush()
        written = partial / "result.npz"
        with open(written, "wb") as stream:
            np.savez(stream, q=q, **arrays_out)  # streams the memory-mapped arrays into the zip
            stream.flush()
            os.fsync(stream.fileno())
        del arrays_out
        os.replace(written, out_path)  # atomic; a symlink at out_path is replaced, not followed
    except OSError as exc:  # a full disk, a file-size limit: name the output
        raise OSError(exc.errno, f"writing {out_path} failed: {exc.strerror or exc}; the "
                      "output is left as it was") from exc
    finally:
        if chunks is not None:
            chunks.close()  # ends worker processes at once if the loop did not finish
        shutil.rmtree(partial, ignore_errors=True)
    return n


def _check_output(out_path: Path, inputs, overwrite: bool) -> None:
    """Refuse an output that is a directory, one of the inputs, or exists (unless overwrite)."""
    if out_path.is_dir():
        raise InvalidInputError(f"{out_path}: the output is a directory; name a file")
    if not out_path.parent.is_dir():
        raise InvalidInputError(f"{out_path}: the output's folder {out_path.parent} does not exist")
    for path in inputs:
        path = Path(path)
        same = out_path.resolve() == path.resolve()
        if not same and out_path.exists() and path.exists():
            same = os.path.samefile(out_path, path)
        if same:
            raise InvalidInputError(f"{out_path}: the output would overwrite the input {path}")
    if os.path.lexists(out_path) and not overwrite:
        raise InvalidInputError(
            f"{out_path}: the output exists; remove it or allow replacing it (overwrite=True; "
            "graspin batch --force)"
        )


_PARTIAL = ".{name}.graspin-{pid}.partial"


def _partial_dir(out_path: Path, pid: int) -> Path:
    """The working folder of a run for ``out_path`` by process ``pid`` (beside the output)."""
    return out_path.with_name(_PARTIAL.format(name=out_path.name, pid=pid))


def _remove_stale_partials(out_path: Path, fingerprint: str | None = None):
    """Remove working folders that killed runs for ``out_path`` left (their process is gone).

    With a ``fingerprint`` (resume), the newest such folder whose checkpoint has the same
    fingerprint is kept and returned with its number of finished rows: (folder, rows).
    """
    import json
    import shutil

    prefix, suffix = _PARTIAL.split("{pid}")
    prefix = prefix.format(name=out_path.name)
    stale = []
    for path in out_path.parent.iterdir():
        name = path.name
        if not (name.startswith(prefix) and name.endswith(suffix)):
            continue
        pid = name[len(prefix):-len(suffix)]
        if pid.isdigit() and not _alive(int(pid)):
            stale.append(path)
    kept = None
    if fingerprint is not None:
        for path in sorted(stale, key=lambda p: p.stat().st_mtime, reverse=True):
            try:
                state = json.loads((path / _CHECKPOINT).read_text())
            except (OSError, ValueError):
                continue
            if state.get("fingerprint") == fingerprint and isinstance(state.get("rows"), int):
                kept = (path, state["rows"])
                break
    for path in stale:
        if kept is None or path != kept[0]:
            logger.info("removing %s, left by an interrupted run", path)
            shutil.rmtree(path, ignore_errors=True)
    return kept


_CHECKPOINT = "checkpoint.json"


def _checkpoint(partial: Path, fingerprint: str, rows: int, arrays) -> None:
    """Record that rows [0, rows) of the memory-mapped results are final (flushed first)."""
    import json

    for array in arrays.values():
        array.flush()
    temporary = partial / (_CHECKPOINT + ".tmp")
    temporary.write_text(json.dumps({"fingerprint": fingerprint, "rows": int(rows)}))
    os.replace(temporary, partial / _CHECKPOINT)


def _fingerprint(grasp_file, configs_path, structural: bool) -> str:
    """What a resumed run must share with the killed one: its inputs' content and options."""
    import hashlib

    from graspin import __version__

    digest = hashlib.sha256(f"graspin {__version__} structural={structural}".encode())
    for path in (grasp_file, configs_path):
        with open(path, "rb") as stream:
            for block in iter(lambda: stream.read(1 << 20), b""):
                digest.update(block)
        digest.update(b"\0")
    return digest.hexdigest()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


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


def finite_repr(a) -> str:
    """A short text of an array for error messages."""
    text = np.array2string(np.asarray(a), precision=4, threshold=20)
    return text if len(text) < 200 else text[:197] + "..."


def _contact_groups(mask, sizes, Kq):
    """Contacts grouped by shared joints: [(joints, rows)] per group.

    Two contacts whose links share a moving joint belong to one group; the linearised grasp
    equations decouple over the groups when Kq does not couple their joints, so each group's
    equations are factorised alone (much smaller matrices). Otherwise one group holds all.
    """
    k, nv = mask.shape
    group_of = list(range(k))

    def root(i):
        while group_of[i] != i:
            i = group_of[i]
        return i

    for i in range(k):
        for j in range(i):
            if (mask[i] & mask[j]).any():
                group_of[root(i)] = root(j)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    members: dict[int, list[int]] = {}
    for i in range(k):
        members.setdefault(root(i), []).append(i)
    groups = []
    for contacts in members.values():
        joints = np.flatnonzero(mask[contacts].any(axis=0))
        rows = np.concatenate([np.arange(offsets[i], offsets[i + 1]) for i in contacts])
        groups.append((joints, rows))
    for joints, _ in groups:
        others = np.setdiff1d(np.arange(nv), joints)
        if np.any(Kq[np.ix_(joints, others)] != 0):
            return [(np.arange(nv), np.arange(offsets[-1]))]
    return groups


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


def _c(array) -> np.ndarray:
    """``array`` as a writable C-contiguous float ndarray, the one layout the kernel takes.

    Every other layout, or a read-only flag, would compile the kernel once more.
    """
    array = np.asarray(array, dtype=float)
    if not (array.flags.c_contiguous and array.flags.writeable):
        array = array.copy()
    return array


def _raise_unbalanced(status, residual, balance_tol, single, offset=0):
    """UnbalancedForcesError for the first grasp whose forces do not balance (as Grasp's).

    The kernel sets UNBALANCED and PULLING only where it could check (finite input).
    """
    bad = np.flatnonzero(status & kernels.UNBALANCED)
    if not bad.size:
        return
    g = int(bad[0])
    more = f" (and {bad.size - 1} more in its chunk)" if bad.size > 1 else ""
    where = "" if single else f" of grasp {offset + g}{more}"
    raise UnbalancedForcesError(
        f"contact forces{where} do not balance the object: net wrench G f + W_ext = "
        f"{np.array2string(residual[g], precision=4)} [N; N·m], expected zero within "
        f"{balance_tol:g} relative",
        residual[g],
    )


def _warn_ill_conditioned(ill, n, single, stacklevel, offset=0):
    """The ill-conditioning warning of Grasp.stiffness, once per call (a batch: counted).

    ``stacklevel`` as in :func:`warnings.warn`, counted from here (1).
    """
    if not ill:
        return
    g, found = ill[0]
    fingers = ", ".join(f"finger {name!r} (sigma_min/sigma_max = {r:.2g})"
                        for name, r in found.items())
    where = "" if single else f"{len(ill)} of {n} grasps (first: grasp {offset + g}): "
    warnings.warn(
        f"the linearised grasp equations are ill-conditioned: {where}{fingers} near a singular "
        "configuration (e.g. a straight finger); K along the motion it nearly blocks is huge "
        "and changes by orders of magnitude with q, and a slightly different q reports it as "
        "rigid",
        GraspinWarning,
        stacklevel=stacklevel,
    )


def _new_notes() -> dict:
    """A batch's warnings so far, for one warning of each kind at the end.

    "pulling": grasps; "ill": (grasp, fingers); "inward" and "slipping": (count, first grasp,
    its details) per chunk.
    """
    return {"pulling": [], "ill": [], "inward": [], "slipping": []}


def _inward_details(contacts) -> str:
    """The inward normals of grasp._check_normals, as it lists them ("" for none)."""
    if len(contacts) < 2:
        return ""
    points = np.array([c.point for c in contacts])
    centroid = points.mean(axis=0)
    size = max(float(np.max(np.linalg.norm(points - centroid, axis=1))), 1e-300)
    return ", ".join(
        f"contact {i} on {c.link!r} (n·(p − c) = {float(c.normal @ (c.point - centroid)):.3g} m)"
        for i, c in enumerate(contacts)
        if c.normal @ (c.point - centroid) < -NORMAL_TOLERANCE * size
    )


def _slipping_details(contacts, forces, wrench, balance_tol) -> str:
    """The contacts outside their friction cones, as Grasp.contact_forces lists them."""
    scale_f = float(np.abs(forces).sum() + (0.0 if wrench is None else np.abs(wrench[:3]).sum()))
    outside, start = [], 0
    for i, c in enumerate(contacts):
        f = forces[start:start + c.size]
        start += c.size
        if -f[2] < -balance_tol * max(scale_f, 1e-300):
            continue  # pulls: the pulling warning names it
        alpha = friction_used(c.model, f)
        if alpha > 1 + FRICTION_TOL:
            outside.append(f"contact {i} on {c.link!r} (alpha = {alpha:.4g})")
    return ", ".join(outside)


def _contact_status(contacts, forces, wrench, balance_tol) -> int:
    """INWARD, PULLING and SLIPPING bits of one grasp as Grasp's warnings find them."""
    status = kernels.INWARD if _inward_details(contacts) else 0
    if forces is None:
        return status
    scale_f = float(np.abs(forces).sum() + (0.0 if wrench is None else np.abs(wrench[:3]).sum()))
    pull = balance_tol * max(scale_f, 1e-300)
    start = 0
    for c in contacts:
        if forces[start + 2] > pull:  # f_n = −f·n below −pull
            status |= kernels.PULLING
        start += c.size
    if _slipping_details(contacts, forces, wrench, balance_tol):
        status |= kernels.SLIPPING
    return status


_INWARD_TAIL = ("expected the object's outward normals (the finger presses along -normal); "
                "flipped normals make pressing forces pull. Ignore this only for a concave "
                "contact site")
_SLIPPING_TAIL = ("those contacts would slip, while the stiffness and is_stable assume that "
                  "they stick")


def _warn_contacts(notes, key, n, single, stacklevel):
    """The inward-normal ("inward") or friction-cone ("slipping") warning of Grasp, once.

    A batch's counts its grasps and names the first. ``stacklevel`` is counted from here.
    """
    if not notes[key]:
        return
    count = sum(c for c, _, _ in notes[key])
    _, g, details = notes[key][0]
    if key == "inward":
        message = (f"contact normals point toward the centroid c of the contact points at "
                   f"{details}: {_INWARD_TAIL}" if single else
                   f"{count} of {n} grasps have contact normals pointing toward the centroid c "
                   f"of the contact points (first: grasp {g}, at {details}): {_INWARD_TAIL}")
    else:
        message = ("contact forces lie outside the friction cone (used friction alpha > 1) at "
                   f"{details}: {_SLIPPING_TAIL}" if single else
                   f"{count} of {n} grasps have contact forces outside the friction cone (used "
                   f"friction alpha > 1; first: grasp {g}, at {details}): {_SLIPPING_TAIL}")
    warnings.warn(message, GraspinWarning, stacklevel=stacklevel)


def _warn_pulling(status, single, contacts, forces, offset=0, stacklevel=None):
    """The GraspinWarning of Grasp.contact_forces for contacts that pull the object.

    ``stacklevel`` counted from here; by default the caller of ``stiffness`` (single) or of
    ``_evaluate`` through ``_chunks`` and ``batch``.
    """
    pulling = np.flatnonzero(status & kernels.PULLING)
    if not pulling.size:
        return
    if single:
        f_n = -forces[0, np.concatenate([np.array(c.model.indices) == 2 for c in contacts])]
        i = int(np.argmin(f_n))
        message = (f"contact {i} on {contacts[i].link!r} pulls the object (f_n = {f_n[i]:.6g} N "
                   "< 0); it is treated as a bilateral contact")
    else:
        message = (f"{pulling.size} of {status.size} grasps have a contact pulling the object "
                   f"(first: grasp {offset + int(pulling[0])}); they are treated as bilateral")
    if stacklevel is None:  # the caller's line: stiffness → here, or batch → _chunks → _evaluate
        stacklevel = 3 if single else 5
    warnings.warn(message, GraspinWarning, stacklevel=stacklevel)


class _Workers:
    """Worker processes that evaluate chunks, in order, with at most 2 chunks per worker out.

    A plain pipe per worker and one chunk in each at a time (a worker reads its next chunk
    only after sending its result, so neither side can block the other on a full pipe), and
    no helper threads: ending the workers is ``terminate`` and ``join``, whatever state they
    are in. On leaving the ``with`` block by an error, an interrupt (KeyboardInterrupt, the
    CLI's SystemExit on SIGTERM) or a consumer that stops early (GeneratorExit), the workers
    are ended at once, not awaited: queued chunks could take hours.
    """

    def __init__(self, evaluator, n: int):
        import multiprocessing

        context = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
        self.processes, self.connections = [], []
        try:
            for _ in range(n):
                ours, theirs = context.Pipe()
                process = context.Process(
                    target=_worker_main, args=(theirs, evaluator, os.getpid()),
                    name="graspin-batch-worker", daemon=True,
                )
                process.start()
                theirs.close()
                self.processes.append(process)
                self.connections.append(ours)
        except BaseException:
            self.terminate()
            raise

    def __enter__(self):
        return self

    def __exit__(self, kind, value, traceback):
        if kind is None:
            for connection in self.connections:
                with contextlib.suppress(OSError):
                    connection.send(None)  # finish
            for process in self.processes:
                process.join(5.0)
        self.terminate()
        return False

    def map(self, tasks, count: int):
        """The results of ``tasks`` ((arrays, options) per chunk), in order."""
        from multiprocessing.connection import wait

        tasks = iter(tasks)
        idle = list(range(len(self.processes)))
        busy, done = {}, {}  # connection → (worker, chunk); chunk → result
        sent = given = 0
        while given < count:
            while idle and sent < count and sent - given < 2 * len(self.processes):
                worker = idle.pop()
                self.connections[worker].send(next(tasks))
                busy[self.connections[worker]] = (worker, sent)
                sent += 1
            if given in done:
                yield done.pop(given)
                given += 1
                continue
            for connection in wait(list(busy)):
                worker, index = busy.pop(connection)
                try:
                    kind, value = connection.recv()
                except (EOFError, OSError) as exc:
                    code = self.processes[worker].exitcode
                    raise GraspinError(
                        f"a batch worker process ended unexpectedly (exit code {code}, e.g. "
                        "killed for memory): try a smaller chunk_size or fewer jobs"
                    ) from exc
                if kind == "error":
                    raise value
                done[index] = value
                idle.append(worker)

    def terminate(self):
        """End every worker now and wait for it (a second, then SIGKILL)."""
        for process in self.processes:
            if process.is_alive():
                process.terminate()
        for process in self.processes:
            process.join(1.0)
            if process.is_alive():
                process.kill()
                process.join(5.0)
        for connection in self.connections:
            connection.close()
        self.processes, self.connections = [], []


def _worker_main(connection, evaluator, parent: int) -> None:
    """A worker process: evaluate the chunks it receives until told to finish (None)."""
    _worker_init(parent)
    while True:
        try:
            task = connection.recv()
        except (EOFError, OSError):  # the parent is gone
            return
        if task is None:
            return
        arrays, options = task
        try:
            notes = _new_notes()
            part = evaluator._evaluate(*arrays, **options, notes=notes)
            result = ("ok", (part, notes))
        except Exception as exc:  # noqa: BLE001 - handed to the parent, which raises it
            result = ("error", exc)
        connection.send(result)


def _worker_init(parent: int) -> None:
    """A worker process's signals, and a watch on its parent.

    Ctrl-C reaches the whole process group: the workers ignore SIGINT and leave the interrupt
    to the parent, which ends them. A forked worker inherits the CLI's SIGTERM handler; it
    gets the default action back. A worker whose parent dies (SIGKILL) ends too instead of
    lingering as an orphan.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _die_with_parent(parent)


def _die_with_parent(parent: int) -> None:
    """End this process when the process ``parent`` ends (it was forked from it)."""
    if sys.platform.startswith("linux"):
        import ctypes

        try:  # the kernel sends SIGKILL when the parent exits: PR_SET_PDEATHSIG = 1
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before the watch was set up
        os._exit(1)

    def watch():  # elsewhere (and as a second line of defence): poll the parent
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="graspin-parent-watch", daemon=True).start()


class _ProgressBar:
    """A minimal progress bar on stderr (tqdm's when installed)."""

    def __init__(self, total: int):
        self.total, self.done = total, 0
        try:
            from tqdm import tqdm  # optional: not a dependency of graspin

            self._tqdm = tqdm(total=total, unit="grasp", file=sys.stderr)
        except ImportError:
            self._tqdm = None

    def update(self, count: int):
        self.done += count
        if self._tqdm is not None:
            self._tqdm.update(count)
            return
        width = 30
        filled = int(width * self.done / max(self.total, 1))
        sys.stderr.write(
            f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} grasps"
        )
        sys.stderr.flush()

    def close(self):
        if self._tqdm is not None:
            self._tqdm.close()
        elif self.done:  # a bar was drawn: end its line
            sys.stderr.write("\n")
            sys.stderr.flush()


__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "BatchStiffness",
    "StiffnessEvaluator",
    "batch_output_path",
    "batch_stiffness",
    "read_configurations",
    "run_batch_file",
    "serial_chain_hessians",
]
