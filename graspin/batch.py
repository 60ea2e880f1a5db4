"""Fast stiffness of many grasps of one hand: a reusable evaluator and stacked linear algebra.

A :class:`StiffnessEvaluator` holds one Pinocchio model and data for a hand and a fixed list of
contacts (links and contact models); each grasp gives its own configuration q, contact points,
outward normals and contact forces. Per grasp it runs **one** Pinocchio call,
``computeJointJacobians``; everything else is NumPy on stacks of grasps (leading axis N):

- the contact-frame Jacobians are the world joint Jacobian shifted to each contact point,
  J_p = [J_v − [p]× J_ω; J_ω] on the joints that carry the contact's link;
- the kinematic Hessians of those serial chains follow from the Jacobian columns (Lie
  brackets): ∂J_a/∂q_b = [ω_b × v_a; ω_b × ω_a] for b ≤ a (b carries a) and [ω_a × v_b; 0]
  for b > a, so their contraction with the forces is a pair of triangular masks of
  Σ J_ωᵗ[f]×J_v and Σ J_ωᵗ[m]×J_ω (checked against Pinocchio in tests/test_batch.py);
- the Schur complement K = L_xx − [L_xq Axᵗ] KKT⁻¹ [L_qx; Ax] of :mod:`graspin.stiffness`
  is taken in two positive-definite stages (joints, then contact multipliers) by stacked
  Cholesky factorisations of bordered matrices (see :func:`_bordered_gram`);
- when every finger carries one contact of the same shape (:class:`_StackPlan`), the KKT
  matrix is block diagonal over the fingers: each finger is one small matrix of a stack of
  n·k, its geometric terms are formed on its own joints only and both Schur stages are one
  signed Cholesky pass (:func:`_quasidefinite_schur`).

The results equal :meth:`graspin.grasp.Grasp.stiffness` (tests: to 1e-12 relative). Grasps the
fast path cannot take exactly (rigid contacts with dependent rows, finger-side terms that are
not positive definite, rolling contacts) are evaluated through :class:`~graspin.grasp.Grasp`,
so results never depend on the path.

Conventions as everywhere in graspin: SI units, twists and wrenches [linear; angular], W the
wrench the hand applies to the object [N; N·m about O], K = −∂W/∂δx; contact-force components
in the contact frame (l, m, n), n the object's outward normal (a pressing f_n is negative).
"""

from __future__ import annotations

import logging
import os
import sys
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from graspin.contact import Contact
from graspin.exceptions import (
    GraspinWarning,
    InvalidInputError,
    UnbalancedForcesError,
)
from graspin.hand import Hand
from graspin.spatial import skew_stack
from graspin.stiffness import RANK_TOL
from graspin.validation import finite_array, readonly, spd_matrix

logger = logging.getLogger(__name__)

#: Grasps per chunk: bounds the working memory (about 60 kB per grasp for a 16-joint hand);
#: small enough that the stacked arrays stay in cache (256 was fastest of 32–2048 here).
DEFAULT_CHUNK_SIZE = 256

# The border of a bordered Cholesky factorisation only has to keep the matrix positive
# definite; its value never enters the columns we read (see _bordered_gram).
_BORDER = 1e150
_EYE3 = np.eye(3)
# Up to this many pivots, _bordered_gram factorises column by column across the stack.
_COLUMN_STEPS_MAX = 6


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


@dataclass(frozen=True)
class _StackPlan:
    """Index arrays for evaluating every finger of a grasp as one stack of small matrices.

    It exists when each group of :func:`_contact_groups` holds one contact, every group moves
    the same number p of joints and every contact transmits the same s components with the
    same rigid ones: then the k fingers' equations are k independent (p + s)-sized systems of
    equal shape, stacked with the grasps along one axis (n·k small matrices), and nothing is
    formed over all nv joints.
    """

    cols: np.ndarray  # (k, p) the joints of each contact's finger, ascending
    lower: np.ndarray  # (p, p) b ≤ a: joint b carries joint a
    Kq: np.ndarray  # (k, p, p)
    Kq_inv: np.ndarray  # (k, p, p)
    C: np.ndarray  # (k, s, s) contact compliances
    indices: np.ndarray  # (s,) transmitted components among [f_l, f_m, f_n, m_l, m_m, m_n]
    rigid: bool  # all contacts rigid (else all compliant)
    kq_min: np.ndarray  # (k,) smallest eigenvalue of each finger's Kq
    forces_only: bool  # indices == (0, 1, 2): no moment rows or columns

    @classmethod
    def build(cls, groups, contacts, mask, Kq, C, rigid, rolls) -> _StackPlan | None:
        k = len(contacts)
        if rolls or len(groups) != k:
            return None
        chains = mask.reshape(k, -1) > 0
        cols = [np.flatnonzero(chain) for chain in chains]
        indices = [tuple(c.model.indices) for c in contacts]
        size = len(indices[0])
        rigid_of = rigid.reshape(k, size) if rigid.size == k * size else None
        if (
            len({c.size for c in cols}) != 1
            or len(set(indices)) != 1
            or rigid_of is None
            or (rigid_of != rigid_of[0]).any()
            or rigid_of[0].any() != rigid_of[0].all()
        ):
            return None
        cols = np.array(cols)
        if cols.shape[1] == 0:
            return None
        # each group is one contact's chain, and Kq does not couple the groups (else one group)
        for joints, rows, *_ in groups:
            i = int(rows[0]) // size
            if rows.size != size or not np.array_equal(joints, cols[i]):
                return None
        p = cols.shape[1]
        Kq_s = np.stack([Kq[np.ix_(c, c)] for c in cols])
        C_s = np.stack([C[i * size:(i + 1) * size, i * size:(i + 1) * size] for i in range(k)])
        return cls(
            cols=cols,
            lower=np.tril(np.ones((p, p), dtype=bool)),
            Kq=Kq_s,
            Kq_inv=np.linalg.inv(Kq_s),
            C=C_s,
            indices=np.array(indices[0]),
            rigid=bool(rigid_of[0].all()),
            kq_min=np.linalg.eigvalsh(Kq_s)[:, 0],
            forces_only=indices[0] == (0, 1, 2),
        )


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
        self.k = len(contacts)
        nv = hand.nv
        self.joint_stiffness = readonly(
            spd_matrix("joint_stiffness", joint_stiffness, nv, "N·m/rad, N/m")
        )
        model = hand.model
        # which velocities move each contact's link: its frame Jacobian lives on these columns
        mask = np.zeros((self.k, nv))
        self._parent_joints = []
        for i, c in enumerate(contacts):
            joint = model.frames[hand.link_frame_id(c.link)].parentJoint
            self._parent_joints.append(joint)
            for j in model.supports[joint]:
                if j != 0:
                    mask[i, model.joints[j].idx_v] = 1.0
        self._mask = mask[:, None, :]  # (k, 1, nv)
        # transmitted components: positions in the stacked [f; m] of every contact (6k)
        self._selected = np.concatenate(
            [6 * i + np.array(c.model.indices, dtype=int) for i, c in enumerate(contacts)]
        )
        self.nc = int(self._selected.size)
        # every contact transmits exactly f_l, f_m, f_n (point contacts): a cheaper assembly
        self._forces_only = all(tuple(c.model.indices) == (0, 1, 2) for c in contacts)
        C = np.zeros((self.nc, self.nc))
        rigid = np.zeros(self.nc, dtype=bool)
        start = 0
        for c in contacts:
            s = slice(start, start + c.size)
            C[s, s] = c.model.compliance()
            rigid[s] = c.model.is_rigid
            start += c.size
        self._C = C
        self._rigid = rigid
        self._rolls = any(getattr(c.model, "rolls", False) for c in contacts)
        self._tangents = [c.tangent for c in contacts]
        self._lower = np.tril(np.ones((nv, nv), dtype=bool))
        self._groups = [
            (joints, rows, Kq_g, Kq_inv_g, C[np.ix_(rows, rows)])
            for joints, rows, Kq_g, Kq_inv_g, _ in _contact_groups(
                mask, [c.size for c in contacts], self.joint_stiffness
            )
        ]
        # One group of everything: fewer, larger factorisations (fewer Python-level calls),
        # which is faster for one grasp and for the structural part (S is only nc×nc).
        self._one_group = [
            (np.arange(nv), np.arange(self.nc), self.joint_stiffness,
             np.linalg.inv(self.joint_stiffness), C)
        ]
        self._plan = _StackPlan.build(self._groups, contacts, mask, self.joint_stiffness, C,
                                      rigid, self._rolls)
        self._data = model.createData()
        self._local = None  # contact placements in their parent joints' frames (from_grasp)
        self._origin = None  # the default object origin (from_grasp), else the centroid

    @classmethod
    def from_grasp(cls, grasp) -> StiffnessEvaluator:
        """An evaluator for ``grasp``'s hand, contacts and joint stiffness.

        Its contacts are also attached to their links as at ``grasp.q``, so evaluations that
        give no points and normals move them with the links (fingertips that stay where they
        touch the object on the finger); the object origin stays ``grasp.object_origin``
        unless an evaluation gives another.
        """
        ev = cls(grasp.hand, grasp.contacts, joint_stiffness=grasp.joint_stiffness)
        model, data = grasp.hand.model, ev._data
        pin.forwardKinematics(model, data, grasp.q)
        local_p, local_R = [], []
        for c, joint in zip(grasp.contacts, ev._parent_joints, strict=True):
            oMi = data.oMi[joint]
            local_p.append(oMi.rotation.T @ (c.point - oMi.translation))
            local_R.append(oMi.rotation.T @ c.rotation)
        ev._local = (np.array(local_p), np.array(local_R))
        ev._origin = np.array(grasp.object_origin)
        return ev

    def __getstate__(self):
        state = dict(self.__dict__)
        del state["_data"]  # Pinocchio data is rebuilt, not pickled
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._data = self.hand.model.createData()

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

        Returns:
            K of shape (6, 6).
        """
        # A lean copy of _evaluate for one grasp: few NumPy calls, no chunking, no analysis
        # (the Python overhead per call, not arithmetic, is what a single evaluation costs).
        k, nv, sel = self.k, self.hand.nv, self._selected
        q = np.asarray(q, dtype=float)
        if q.shape != (self.hand.nq,):
            raise InvalidInputError(
                f"joint configuration q must have shape ({self.hand.nq},), got {q.shape}"
            )
        Jw = pin.computeJointJacobians(self.hand.model, self._data, q)
        if points is None:
            if self._local is None or normals is not None:
                raise InvalidInputError(
                    "points and normals are needed (shape (k, 3)); only an evaluator made by "
                    "StiffnessEvaluator.from_grasp attaches contacts to links"
                )
            P = np.empty((k, 3))
            R = np.empty((k, 3, 3))
            for i, j in enumerate(self._parent_joints):
                oMi = self._data.oMi[j]
                P[i] = oMi.rotation @ self._local[0][i] + oMi.translation
                R[i] = oMi.rotation @ self._local[1][i]
        else:
            P = finite_array("contact points", points, (k, 3))
            R = _frames_from_normals(
                finite_array("contact normals", normals, (k, 3))[None], self._tangents
            )[0]
        if object_origin is not None:
            origin = finite_array("object_origin", object_origin, (3,))
        else:
            origin = P.mean(axis=0) if self._origin is None else self._origin
        r = P - origin
        Jl = (Jw[:3] - skew_stack(P) @ Jw[3:]) * self._mask  # (k, 3, nv)
        Ja = Jw[3:] * self._mask
        RT = np.swapaxes(R, 1, 2)
        J = (RT[:, None] @ np.stack((Jl, Ja), axis=1)).reshape(6 * k, nv)[sel]
        Gfull = np.zeros((k, 6, 6))
        Gfull[:, :3, :3] = R
        Gfull[:, 3:, 3:] = R
        Gfull[:, 3:, :3] = skew_stack(r) @ R
        G = np.swapaxes(Gfull, 0, 1).reshape(6, 6 * k)[:, sel]
        if self._rigid.any() and not self._rolls:
            # the rank test of graspin.stiffness._constraints, on the whole block (one call)
            sv = np.linalg.svd(J[self._rigid], compute_uv=False)
            dependent = (sv > RANK_TOL * max(sv.max(initial=0.0), 1.0)).sum() < sv.size
        else:
            dependent = False
        if self._rolls or dependent or (self._rigid.sum() > nv):
            return self._single(q, P, R, forces, origin, external_wrench, 1e-6).K
        if forces is None:
            K = self._structural(J[None], G.T[None])
            return self._single(q, P, R, None, origin, None, 1e-6).K if K is None else K[0]
        lam = finite_array("contact forces", forces, (self.nc,))
        _check_balance(G[None], lam[None], None if external_wrench is None else
                       finite_array("external_wrench", external_wrench, (6,))[None],
                       r[None], 1e-6)
        _warn_pulling(lam[None], self.contacts)
        full = np.zeros(6 * k)
        full[sel] = lam
        fm = (R[:, None] @ full.reshape(k, 2, 3, 1))[..., 0]  # (k, 2, 3): f, m in base axes
        K = self._loaded(J[None], G.T[None], Jl[None], Ja[None], fm[None, :, 0],
                         fm[None, :, 1], r[None], self._one_group)
        if K is None:
            return self._single(q, P, R, lam, origin, external_wrench, 1e-6).K
        return K[0]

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
        options = dict(analyse=analyse, critical_load=critical_load, balance_tol=balance_tol)
        arrays = (qs, points, normals, forces, origins, wrenches)
        for start, part in self._chunks(arrays, options, chunk_size, n_jobs, progress):
            stop = start + len(part)
            for name in BatchStiffness.__dataclass_fields__:
                getattr(out, name)[start:stop] = getattr(part, name)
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
        """
        arrays = self._check(qs, points, normals, forces, object_origins, external_wrenches)
        options = dict(analyse=analyse, critical_load=critical_load, balance_tol=balance_tol)
        yield from self._chunks(arrays, options, chunk_size, n_jobs, progress)

    # -- input checks -----------------------------------------------------------------------
    def _check(self, qs, points, normals, forces, origins, wrenches):
        nq = self.hand.nq
        qs = _stack("configurations qs", qs, (nq,))
        n = qs.shape[0]
        if (points is None) != (normals is None):
            raise InvalidInputError("give both points and normals, or neither")
        if points is None:
            if self._local is None:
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

    # -- chunking, processes, progress ------------------------------------------------------
    def _chunks(self, arrays, options, chunk_size, n_jobs, progress):
        chunk_size = int(chunk_size)
        if chunk_size < 1:
            raise InvalidInputError(f"chunk_size must be >= 1, got {chunk_size}")
        if n_jobs not in (1, 2) and not (isinstance(n_jobs, int) and n_jobs > 2):
            raise InvalidInputError(f"n_jobs must be a positive integer, got {n_jobs!r}")
        n = arrays[0].shape[0]
        starts = list(range(0, n, chunk_size))
        bar = _ProgressBar(n) if progress else None

        def piece(start):
            return tuple(None if a is None else a[start : start + chunk_size] for a in arrays)

        if n_jobs == 1 or len(starts) < 2:
            for start in starts:
                part = self._evaluate(*piece(start), **options)
                if bar:
                    bar.update(len(part))
                yield start, part
        else:
            import concurrent.futures
            import multiprocessing

            context = multiprocessing.get_context("fork" if os.name == "posix" else "spawn")
            with concurrent.futures.ProcessPoolExecutor(
                max_workers=n_jobs,
                mp_context=context,
                initializer=_worker_init,
                initargs=(self,),
            ) as pool:
                # keep at most 2 chunks per worker in flight: memory stays bounded
                pending, next_index = {}, 0
                for index, start in enumerate(starts):
                    while len(pending) < 2 * n_jobs and next_index < len(starts):
                        s = starts[next_index]
                        pending[next_index] = pool.submit(
                            _worker_evaluate, tuple(
                                None if a is None else np.ascontiguousarray(a)
                                for a in piece(s)
                            ), options
                        )
                        next_index += 1
                    part = pending.pop(index).result()
                    if bar:
                        bar.update(len(part))
                    yield start, part
        if bar:
            bar.close()

    # -- the stacked evaluation -------------------------------------------------------------
    def _evaluate(
        self, qs, points, normals, forces, origins, wrenches, *, analyse, critical_load,
        balance_tol,
    ) -> BatchStiffness:
        n, k, nv = qs.shape[0], self.k, self.hand.nv
        model, data = self.hand.model, self._data

        # Kinematics: one Pinocchio call per grasp (world joint Jacobians, at the world origin).
        Jworld = np.empty((n, 6, nv))
        if points is None:
            local_p, local_R = self._local
            points = np.empty((n, k, 3))
            rotations = np.empty((n, k, 3, 3))
            joints = self._parent_joints
            for g in range(n):
                Jworld[g] = pin.computeJointJacobians(model, data, qs[g])
                for i, j in enumerate(joints):
                    oMi = data.oMi[j]
                    Ri = oMi.rotation
                    points[g, i] = Ri @ local_p[i] + oMi.translation
                    rotations[g, i] = Ri @ local_R[i]
        else:
            for g in range(n):
                Jworld[g] = pin.computeJointJacobians(model, data, qs[g])
            rotations = _frames_from_normals(normals, self._tangents)

        if origins is None:
            origins = points.mean(axis=1) if self._origin is None else np.broadcast_to(
                self._origin, (n, 3)
            )
        arms = points - origins[:, None, :]  # (n, k, 3)

        if self._plan is not None:
            G, K_s, K, slow, loaded = self._stacked(
                Jworld, points, rotations, arms, forces, wrenches, balance_tol
            )
            return self._finish(qs, points, rotations, forces, origins, wrenches, G, K_s, K,
                                slow, loaded, analyse, critical_load, balance_tol)

        # Contact-frame Jacobians, base-aligned axes: shift the joint twists to the points.
        Jv, Jw = Jworld[:, None, :3, :], Jworld[:, None, 3:, :]  # (n, 1, 3, nv)
        Jl = (Jv - skew_stack(points) @ Jw) * self._mask  # (n, k, 3, nv)
        Ja = Jw * self._mask

        # G (n, 6, nc) and J (n, nc, nv): contact blocks, then the transmitted components.
        RT = np.swapaxes(rotations, -1, -2)
        RrT = np.swapaxes(skew_stack(arms) @ rotations, -1, -2)  # ([r]× R)ᵗ
        if self._forces_only:
            # point contacts: only force components, no moment rows or columns to build
            J = (RT @ Jl).reshape(n, 3 * k, nv)
            GT = np.concatenate([RT, RrT], axis=3).reshape(n, 3 * k, 6)
        else:
            Jfull = np.concatenate([RT @ Jl, RT @ Ja], axis=2).reshape(n, 6 * k, nv)
            J = Jfull[:, self._selected]
            GTfull = np.zeros((n, k, 6, 6))  # per contact [[Rᵗ, ([r]×R)ᵗ], [0, Rᵗ]]
            GTfull[:, :, :3, :3] = RT
            GTfull[:, :, :3, 3:] = RrT
            GTfull[:, :, 3:, 3:] = RT
            GT = GTfull.reshape(n, 6 * k, 6)[:, self._selected]
        G = np.swapaxes(GT, 1, 2)

        slow = np.zeros(n, dtype=bool)  # grasps evaluated through Grasp instead
        if self._rolls:
            slow[:] = True
        if self._rigid.any() and not slow.all():
            slow |= self._rigid_rows_dependent(J)

        loaded = None
        if forces is not None:
            _check_balance(G, forces, wrenches, arms, balance_tol)
            _warn_pulling(forces, self.contacts)
            loaded = np.any(forces != 0, axis=1)

        K_s = np.zeros((n, 6, 6))
        K = np.zeros((n, 6, 6))
        fast = np.flatnonzero(~slow)
        if fast.size:
            # Structural: K_s = G S⁻¹ Gᵗ with S = C + J Kq⁻¹ Jᵗ (Kq is the same for all).
            W = self._structural(J[fast], GT[fast], self._groups)
            if W is None:  # S not positive definite: leave these to the exact path
                slow[fast] = True
            else:
                K_s[fast] = W
                K[fast] = W
        if loaded is not None:
            idx = np.flatnonzero(~slow & loaded)
            if idx.size:
                full = np.zeros((idx.size, 6 * k))
                full[:, self._selected] = forces[idx]
                full = full.reshape(idx.size, k, 6, 1)
                f = (rotations[idx] @ full[:, :, :3])[..., 0]  # (m, k, 3) base axes
                mo = (rotations[idx] @ full[:, :, 3:])[..., 0]
                K_l = self._loaded(
                    J[idx], GT[idx], Jl[idx], Ja[idx], f, mo, arms[idx], self._groups
                )
                if K_l is None:  # singular equations: the exact path raises the error
                    slow[idx] = True
                else:
                    K[idx] = K_l
        return self._finish(qs, points, rotations, forces, origins, wrenches, G, K_s, K, slow,
                            loaded, analyse, critical_load, balance_tol)

    def _finish(self, qs, points, rotations, forces, origins, wrenches, G, K_s, K, slow, loaded,
                analyse, critical_load, balance_tol) -> BatchStiffness:
        """The analysis, the critical loads and the exact path for the grasps marked slow."""
        n = qs.shape[0]
        result = BatchStiffness(
            K=K,
            K_structural=K_s,
            eigenvalues=np.full((n, 6), np.nan),
            n_rigid=np.full(n, -1, dtype=int),
            n_free=np.full(n, -1, dtype=int),
            is_stable=np.zeros(n, dtype=bool),
            critical_load=np.full(n, np.nan),
        )
        fast = np.flatnonzero(~slow)
        if analyse and fast.size:
            self._analyse(result, fast, G[fast])
        if critical_load and loaded is not None and fast.size:
            result.critical_load[fast] = np.inf
            # the generalised eigenproblem is per grasp in graspin.stiffness; reuse it exactly
            for g in fast[loaded[fast]]:
                result.critical_load[g] = self._single(
                    qs[g], points[g], rotations[g], forces[g], origins[g],
                    None if wrenches is None else wrenches[g], balance_tol,
                ).critical_load
        elif critical_load and fast.size:
            result.critical_load[fast] = np.inf
        for g in np.flatnonzero(slow):
            single = self._single(
                qs[g], points[g], rotations[g], None if forces is None else forces[g],
                origins[g], None if wrenches is None else wrenches[g], balance_tol,
            )
            self._store(result, g, single, analyse, critical_load)
        return result

    def _stacked(self, Jworld, points, rotations, arms, forces, wrenches, balance_tol):
        """G, K_s, K, slow, loaded for a chunk, every finger a small matrix of one stack.

        The fingers' equations decouple (see :class:`_StackPlan`), so each stage below is one
        NumPy call on n·k small matrices; matmul operands are made contiguous (a transposed
        view sends NumPy's matmul to a loop about 3× slower than BLAS on these sizes).
        """
        pl = self._plan
        n, k = points.shape[:2]
        p, s = pl.cols.shape[1], pl.indices.size
        nk = n * k
        # The fingers' joint columns of the world Jacobian, shifted to the contact points.
        Jg = np.ascontiguousarray(np.moveaxis(Jworld[:, :, pl.cols], 1, 2))  # (n, k, 6, p)
        Ja = Jg[:, :, 3:]
        P = skew_stack(points)  # [p]×  (n, k, 3, 3)
        Jl = Jg[:, :, :3] - P @ Ja
        RT = np.swapaxes(rotations, 2, 3).copy()
        Rr = skew_stack(arms)  # [r]×
        RrT = -(RT @ Rr)  # ([r]× R)ᵗ
        if pl.forces_only:
            Jc = RT @ Jl  # (n, k, 3, p): the transmitted rows of the contact Jacobian
            GT = np.concatenate([RT, RrT], axis=3)  # (n, k, 3, 6)
        else:
            Jc = np.concatenate([RT @ Jl, RT @ Ja], axis=2)[:, :, pl.indices]
            GTfull = np.zeros((n, k, 6, 6))  # per contact [[Rᵗ, ([r]×R)ᵗ], [0, Rᵗ]]
            GTfull[:, :, :3, :3] = RT
            GTfull[:, :, :3, 3:] = RrT
            GTfull[:, :, 3:, 3:] = RT
            GT = GTfull[:, :, pl.indices]
        G = np.swapaxes(GT.reshape(n, k * s, 6), 1, 2).copy()  # contiguous for matmul

        loaded = None
        if forces is not None:
            _check_balance(G, forces, wrenches, arms, balance_tol)
            _warn_pulling(forces, self.contacts)
            loaded = np.any(forces != 0, axis=1)
        K_s = np.zeros((n, 6, 6))
        K = np.zeros((n, 6, 6))

        # Structural: K_s = Σ_fingers G_f S_f⁻¹ G_fᵗ, S_f = C_f + J_f Kq_f⁻¹ J_fᵗ.
        JcT = np.swapaxes(Jc, 2, 3).copy()  # (n, k, p, s)
        S = (pl.C + Jc @ pl.Kq_inv @ JcT).reshape(nk, s, s)
        GTf = GT.reshape(nk, s, 6)
        slow = np.zeros(n, dtype=bool)
        fast = np.arange(n)
        if pl.rigid:
            # Rigid rows must be independent (the rank test of graspin.stiffness). S_f = A
            # Kq_f⁻¹ Aᵗ gives a certificate for free: with the identity in the border,
            # trace(S_f⁻¹) = ‖L⁻¹‖², and σ_min(A)² ≥ λ_min(Kq_f) λ_min(S_f) ≥
            # λ_min(Kq_f) / trace(S_f⁻¹); σ_max(A)² ≤ ‖A‖². Far above the tolerance the rows
            # are independent; the others get the SVD.
            Zt = _cholesky_panel(S, np.concatenate(
                [GTf, np.broadcast_to(np.eye(s), (nk, s, s))], axis=2))
            if Zt is None:  # some S singular: the general test, then the others again
                slow = _rigid_blocks_dependent([Jc], int(self._rigid.sum()))
                fast = np.flatnonzero(~slow)
                Zt = None if fast.size == 0 else _cholesky_panel(
                    S.reshape(n, k, s, s)[fast].reshape(-1, s, s),
                    GT[fast].reshape(-1, s, 6),
                )
            else:
                trace_inv = np.einsum("nij,nij->n", Zt[:, :, 6:], Zt[:, :, 6:]).reshape(n, k)
                lower = (pl.kq_min / trace_inv).min(axis=1)
                upper = np.einsum("nkij,nkij->nk", Jc, Jc).max(axis=1)
                tol = RANK_TOL * np.maximum(np.sqrt(upper), 1.0)
                todo = ~(lower > (1e3 * tol) ** 2)  # a factor 1e3 of margin for rounding
                if todo.any():
                    slow[todo] = _svd_dependent([Jc[todo]], int(self._rigid.sum()))
                    fast = np.flatnonzero(~slow)
                Zt = Zt[:, :, :6].copy()
        else:
            Zt = _cholesky_panel(S, GTf)
        if Zt is None:  # S not positive definite: leave these to the exact path
            slow[fast] = True
            return G, K_s, K, slow, loaded
        W = (np.swapaxes(Zt, 1, 2).copy() @ Zt).reshape(-1, k, 6, 6).sum(axis=1)
        if W.shape[0] != fast.size:  # certified on all, some dependent: drop them
            W = W[fast]
        every = slice(None) if fast.size == n else fast  # a slice is cheaper than an index
        K_s[every] = W
        K[every] = W
        if loaded is None:
            return G, K_s, K, slow, loaded

        # Loaded: the geometric terms of graspin.geometric, per finger.
        target = fast[loaded[fast]]
        m = target.size
        if m == 0:
            return G, K_s, K, slow, loaded
        if m < n:
            Jc, JcT, GT, Jl, Ja, arms, Rr = (
                a[target] for a in (Jc, JcT, GT, Jl, Ja, arms, Rr)
            )
        lam = forces[target].reshape(m, k, s)
        R = rotations[target]
        if pl.forces_only:
            f = (R @ lam[..., None])[..., 0]  # (m, k, 3) base axes
            mo = None
        else:
            full = np.zeros((m, k, 6))
            full[..., pl.indices] = lam
            f = (R @ full[..., :3, None])[..., 0]
            mo = (R @ full[..., 3:, None])[..., 0]
        F = skew_stack(f)
        JaT = np.swapaxes(Ja, 2, 3).copy()  # (m, k, p, 3)
        X = JaT @ (F @ Jl)  # J_aᵗ [f]× J_l  (m, k, p, p)
        # L_qq = ½(T + Tᵗ) + X + Xᵗ with T[a, b] = f·∂J_l[:, a]/∂q_b + m·∂J_a[:, a]/∂q_b
        # from the Lie-bracket Hessians (see _loaded): T = −(X + Y)ᵗ on and below the
        # diagonal, −X above it, Y = J_aᵗ [m]× J_a antisymmetric. Entry by entry this
        # is L_qq = X + ½Y on and below the diagonal, mirrored above.
        # L_qx = L_xqᵗ with L_pq = [f]× J_a, L_θq = ([r]×[f]× + ½[m]×) J_a.
        if mo is None:
            Z = X
            Ft = np.concatenate([-F, F @ Rr], axis=3)  # (m, k, 3, 6)
        else:
            Mo = skew_stack(mo)
            Z = X + 0.5 * (JaT @ (Mo @ Ja))
            Ft = np.concatenate([-F, F @ Rr - 0.5 * Mo], axis=3)
        M = pl.Kq + np.where(pl.lower, Z, np.swapaxes(Z, 2, 3))  # Kq + L_qq, symmetric
        L_qx = JaT @ Ft  # (m, k, p, 6)
        # L_xx: the object side, summed over the contacts
        fr = (f * arms).sum(axis=(1, 2))
        outer = np.swapaxes(f, 1, 2).copy() @ arms  # Σ f rᵗ (m, 3, 3)
        moment = (Rr @ f[..., None]).sum(axis=1)[..., 0]  # Σ r × f
        if mo is not None:
            moment = moment + mo.sum(axis=1)
        L_xx = np.zeros((m, 6, 6))
        L_xx[:, 3:, 3:] = (
            fr[:, None, None] * _EYE3
            - 0.5 * (outer + np.swapaxes(outer, 1, 2))
            + 0.5 * skew_stack(moment)
        )
        # Each finger's bordered KKT matrix [[M, Jᵗ, L_qx], [J, −C, Ax]], Ax = −Gᵗ.
        t = p + s

        def bordered_kkt():
            Q = np.empty((m, k, t, t + 6))
            Q[:, :, :p, :p] = M
            Q[:, :, :p, p:t] = JcT
            Q[:, :, :p, t:] = L_qx
            Q[:, :, p:, :p] = Jc
            Q[:, :, p:, p:t] = -pl.C
            Q[:, :, p:, t:] = -GT
            return Q.reshape(m * k, t, t + 6)

        # the same, laid out with the stack axes last for the elimination; the joints first
        # (q_first) or the contact multipliers first
        def stacked_kkt(q_first):
            V = np.empty((t, t + 6, m, k))
            last = (2, 3), (0, 1)
            q, c = (slice(0, p), slice(p, t)) if q_first else (slice(s, t), slice(0, s))
            V[q, q] = np.moveaxis(M, *last)
            V[q, c] = np.moveaxis(JcT, *last)
            V[q, t:] = np.moveaxis(L_qx, *last)
            V[c, q] = np.moveaxis(Jc, *last)
            V[c, c] = np.moveaxis(-pl.C, (1, 2), (0, 1))[..., None, :]
            V[c, t:] = -np.moveaxis(GT, *last)
            return V.reshape(t, t + 6, m * k)

        sign = np.ones(t)
        sign[p:] = -1.0
        part = _quasidefinite_schur(stacked_kkt(True), sign)
        if part is None and not pl.rigid:
            # Kq + L_qq indefinite (soft servos, large forces) but held by stiff contact
            # springs: eliminating the multipliers first, −C and then M + Jᵗ C⁻¹ J, is
            # quasi-definite again
            part = _quasidefinite_schur(stacked_kkt(False), sign[::-1].copy())
        if part is None:
            # otherwise a pivoted LU of each finger's KKT matrix (they are block diagonal
            # over the fingers), as graspin.stiffness does
            Q = bordered_kkt()
            right = Q[:, :, t:]
            try:
                solved = np.linalg.solve(Q[:, :, :t], right)
            except np.linalg.LinAlgError:  # singular: the exact path raises the error
                slow[target] = True
                return G, K_s, K, slow, loaded
            part = -(np.swapaxes(right, 1, 2).copy() @ solved)  # [L_xq, Axᵗ] = rightᵗ
        K[slice(None) if m == n else target] = L_xx + part.reshape(m, k, 6, 6).sum(axis=1)
        return G, K_s, K, slow, loaded

    def _rigid_rows_dependent(self, J):
        """True per grasp where the rigid rows of J (m, nc, nv) are linearly dependent."""
        blocks = []
        for joints, rows, *_ in self._groups:
            rigid_rows = rows[self._rigid[rows]]
            if rigid_rows.size:
                blocks.append(J[:, rigid_rows][:, :, joints][:, None])
        return _rigid_blocks_dependent(blocks, int(self._rigid.sum()))

    def _loaded(self, J, GT, Jl, Ja, f, mo, arms, groups):
        """K with the geometric terms for m grasps (see the module docstring); None if not PD."""
        m, nv = J.shape[0], self.hand.nv
        k = f.shape[1]
        F = skew_stack(f)  # (m, k, 3, 3)
        Mo = skew_stack(mo)
        # Sums over contacts as one matmul over the stacked rows: Σ_c A_cᵗ B_c = [A]ᵗ [B].
        JaS = Ja.reshape(m, 3 * k, nv)
        JaST = np.swapaxes(JaS, 1, 2)
        X = JaST @ (F @ Jl).reshape(m, 3 * k, nv)  # Σ J_aᵗ [f]× J_l   (m, nv, nv)
        Y = JaST @ (Mo @ Ja).reshape(m, 3 * k, nv)  # Σ J_aᵗ [m]× J_a
        XT, YT = np.swapaxes(X, 1, 2), np.swapaxes(Y, 1, 2)
        # T[a, b] = f·∂J_l[:, a]/∂q_b + m·∂J_a[:, a]/∂q_b from the Lie-bracket Hessians
        T = np.where(self._lower, -(XT + YT), -X)
        L_qq = 0.5 * (T + np.swapaxes(T, 1, 2)) + X + XT
        L_xq = np.empty((m, 6, nv))
        FT = np.swapaxes(F, 2, 3).reshape(m, 3 * k, 3)  # rows of [F_1 … F_k]ᵗ
        L_xq[:, :3] = np.swapaxes(FT, 1, 2) @ JaS  # Σ [f]× J_a
        # Σ ([r]×[f]× + ½[m]×) J_a
        A = skew_stack(arms) @ F + 0.5 * Mo
        L_xq[:, 3:] = np.swapaxes(np.swapaxes(A, 2, 3).reshape(m, 3 * k, 3), 1, 2) @ JaS
        fr = np.einsum("nka,nka->n", f, arms)
        outer = np.swapaxes(f, 1, 2) @ arms  # Σ f rᵗ (m, 3, 3)
        # moment: Σ r × f + m
        moment = (skew_stack(arms) @ f[..., None]).sum(axis=1)[..., 0] + mo.sum(axis=1)
        L_xx = np.zeros((m, 6, 6))
        L_xx[:, 3:, 3:] = (
            fr[:, None, None] * _EYE3
            - 0.5 * (outer + np.swapaxes(outer, 1, 2))
            + 0.5 * skew_stack(moment)
        )
        # Per group of contacts sharing joints (fingers), in two positive-definite stages.
        K = L_xx
        for joints, rows, Kq_g, _, C_g in groups:
            Jg = J[:, rows][:, :, joints]
            # Stage 1: eliminate the joints, M = Kq + L_qq (positive definite for a sane grasp)
            M = Kq_g + L_qq[:, joints][:, :, joints]
            M = 0.5 * (M + np.swapaxes(M, 1, 2))
            border = np.concatenate([np.swapaxes(Jg, 1, 2), np.swapaxes(L_xq[:, :, joints], 1, 2)],
                                    axis=2)
            gram = _bordered_gram(M, border)  # [J; L_xq] M⁻¹ [Jᵗ L_qx]   (m, r+6, r+6)
            if gram is None:
                return self._loaded_lu(J, GT, L_qq, L_xq, L_xx)
            # Stage 2: eliminate the contact multipliers, S = C + J M⁻¹ Jᵗ, B = J M⁻¹ L_qx + Gᵗ
            r = rows.size
            BSB = _bordered_gram(C_g + gram[:, :r, :r], gram[:, :r, r:] + GT[:, rows])
            if BSB is None:
                return self._loaded_lu(J, GT, L_qq, L_xq, L_xx)
            K = K - gram[:, r:, r:] + BSB
        return K

    def _loaded_lu(self, J, GT, L_qq, L_xq, L_xx):
        """K by stacked pivoted LU of the whole KKT matrix, as graspin.stiffness._schur does.

        For finger-side terms that make Kq + L_qq indefinite (soft servos, large forces):
        K is still defined as long as the KKT matrix is not singular. None if it is.
        """
        m, nv, nc = J.shape[0], self.hand.nv, self.nc
        KKT = np.empty((m, nv + nc, nv + nc))
        KKT[:, :nv, :nv] = self.joint_stiffness + L_qq
        KKT[:, :nv, nv:] = np.swapaxes(J, 1, 2)
        KKT[:, nv:, :nv] = J
        KKT[:, nv:, nv:] = -self._C
        right = np.concatenate([np.swapaxes(L_xq, 1, 2), -GT], axis=1)
        try:
            solved = np.linalg.solve(KKT, right)
        except np.linalg.LinAlgError:
            return None
        left = np.concatenate([L_xq, -np.swapaxes(GT, 1, 2)], axis=2)
        return L_xx - left @ solved

    def _structural(self, J, GT, groups=None):
        """K_s = G (C + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ, J (m, nc, nv), Gᵗ (m, nc, 6); None if singular.

        S = C + J Kq⁻¹ Jᵗ is block-diagonal over the groups (fingers), so K_s sums the groups'
        G_g S_g⁻¹ G_gᵗ (``groups`` None: one group of everything, fewer calls for one grasp).
        """
        K = None
        for joints, rows, _, Kq_inv_g, C_g in self._one_group if groups is None else groups:
            Jg = J[:, rows][:, :, joints]
            W = _bordered_gram(C_g + Jg @ Kq_inv_g @ np.swapaxes(Jg, 1, 2), GT[:, rows])
            if W is None:
                return None
            K = W if K is None else K + W
        return K

    def _analyse(self, result, idx, G):
        """Free motions, eigenvalues on the rest, stability, as grasp_stiffness finds them.

        The fast path has no rigidly blocked motions (those grasps take the exact path).
        """
        K, K_s = result.K[idx], result.K_structural[idx]
        sym = 0.5 * (K + np.swapaxes(K, 1, 2))
        # Free motions: null space of Gᵗ, ranks as in stiffness._null_space.
        s = np.linalg.svd(np.swapaxes(G, 1, 2), compute_uv=False)
        tol = RANK_TOL * np.maximum(s.max(axis=1, initial=0.0), 1.0)
        rank = (s > tol[:, None]).sum(axis=1)
        eig = np.full((idx.size, 6), np.nan)
        full = rank == 6
        if full.any():
            eig[full] = np.linalg.eigvalsh(sym[full])
        for r in np.unique(rank[~full]):
            sel = np.flatnonzero(rank == r)
            _, _, Vt = np.linalg.svd(np.swapaxes(G[sel], 1, 2))
            basis = Vt[:, :r, :]  # orthonormal complement of the free motions (rows)
            eig[sel, :r] = np.linalg.eigvalsh(basis @ sym[sel] @ np.swapaxes(basis, 1, 2))
        scale = np.maximum(np.abs(np.linalg.eigvalsh(K_s)).max(axis=1), 1e-300)
        first = eig[:, 0]
        result.eigenvalues[idx] = eig
        result.n_rigid[idx] = 0
        result.n_free[idx] = 6 - rank
        result.is_stable[idx] = (rank == 0) | (first > RANK_TOL * scale)

    def _single(self, q, points, rotations, forces, origin, wrench, balance_tol):
        """The exact single-grasp path (graspin.grasp.Grasp) for one grasp."""
        from graspin.grasp import Grasp

        contacts = [
            Contact(c.link, p, R[:, 2], c.model, tangent=R[:, 0])
            for c, p, R in zip(self.contacts, points, rotations, strict=True)
        ]
        with warnings.catch_warnings():
            # geometry and pulling warnings were raised (or not) for the batch already
            warnings.simplefilter("ignore", GraspinWarning)
            grasp = Grasp(
                self.hand, q, contacts, joint_stiffness=self.joint_stiffness,
                object_origin=origin,
            )
            return grasp.stiffness(forces, external_wrench=wrench, balance_tol=balance_tol)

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
    (N, 6). CSV: one configuration per row; a first row of joint names (any order, all of
    the hand's joints) names the columns, otherwise the columns are q in the hand's order.

    Returns:
        The arrays by name (those present).

    Raises:
        InvalidInputError: unknown suffix, unknown keys or columns, or wrong shapes.
    """
    path = Path(path)
    known = ("q", "points", "normals", "forces", "object_origins", "external_wrenches")
    if path.suffix == ".npz":
        with np.load(path) as data:
            unknown = sorted(set(data.files) - set(known))
            if unknown or "q" not in data.files:
                raise InvalidInputError(
                    f"{path}: expected arrays {list(known)} (q required), got {data.files}"
                )
            return {name: np.asarray(data[name], dtype=float) for name in data.files}
    if path.suffix != ".csv":
        raise InvalidInputError(f"{path}: configurations must be a .npz or .csv file")
    with path.open() as stream:
        first = stream.readline().strip().split(",")
    try:
        [float(x) for x in first]
        header = None
    except ValueError:
        header = [name.strip() for name in first]
    q = np.loadtxt(path, delimiter=",", skiprows=0 if header is None else 1, ndmin=2)
    if header is not None:
        if sorted(header) != sorted(hand.joint_names):
            raise InvalidInputError(
                f"{path}: the header must name each joint of the hand once; expected "
                f"{list(hand.joint_names)}, got {header}"
            )
        order = [header.index(name) for name in hand.joint_names]
        q = q[:, order]
    return {"q": q}


def run_batch_file(
    grasp_file,
    configs_path,
    out_path,
    *,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    n_jobs: int = 1,
    progress: bool = False,
) -> int:
    """Stiffness of many configurations of the grasp of a grasp file, written to ``.npz``.

    The grasp file gives the hand, the contacts (links, models, tangents) and Kq. Each row of
    the configurations file (:func:`read_configurations`) gives q and, optionally, contact
    points and normals (otherwise the contacts move with their links as at the file's q),
    forces (otherwise the structural stiffness is computed) and origins.

    The output holds ``K``, ``K_structural`` (N, 6, 6), ``eigenvalues`` (N, 6, NaN-padded),
    ``n_rigid``, ``n_free``, ``is_stable`` (N,) and ``q``. Results are computed chunk by chunk
    into memory-mapped files beside the output, so memory stays bounded for 10⁶ grasps.

    Returns:
        The number of grasps evaluated.
    """
    import tempfile

    from graspin.grasp_file import load_grasp_file

    spec = load_grasp_file(grasp_file)
    evaluator = StiffnessEvaluator.from_grasp(spec.grasp)
    configs = read_configurations(configs_path, spec.grasp.hand)
    q = configs.pop("q")
    n = q.shape[0]
    out_path = Path(out_path)
    shapes = {
        "K": ((n, 6, 6), float),
        "K_structural": ((n, 6, 6), float),
        "eigenvalues": ((n, 6), float),
        "n_rigid": ((n,), int),
        "n_free": ((n,), int),
        "is_stable": ((n,), bool),
    }
    with tempfile.TemporaryDirectory(dir=out_path.parent or None) as tmp:
        arrays = {
            name: np.lib.format.open_memmap(
                Path(tmp) / f"{name}.npy", mode="w+", dtype=dtype, shape=shape
            )
            for name, (shape, dtype) in shapes.items()
        }
        for start, part in evaluator.iter_batch(
            q,
            configs.get("points"),
            configs.get("normals"),
            configs.get("forces"),
            object_origins=configs.get("object_origins"),
            external_wrenches=configs.get("external_wrenches"),
            chunk_size=chunk_size,
            n_jobs=n_jobs,
            progress=progress,
        ):
            stop = start + len(part)
            for name, array in arrays.items():
                array[start:stop] = getattr(part, name)
        for array in arrays.values():
            array.flush()
        np.savez(out_path, q=q, **arrays)  # streams the memory-mapped arrays into the zip
    return n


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


def _frames_from_normals(normals: np.ndarray, tangents) -> np.ndarray:
    """Contact frames [l m n] (n, k, 3, 3) as graspin.spatial.frame_from_normal builds them."""
    n = normals / np.sqrt(np.einsum("nki,nki->nk", normals, normals))[..., None]
    t = _EYE3[np.argmin(np.abs(n), axis=-1)]
    for i, tangent in enumerate(tangents):
        if tangent is not None:
            t[:, i] = tangent
    l_axis = t - np.einsum("nki,nki->nk", t, n)[..., None] * n
    l_axis /= np.sqrt(np.einsum("nki,nki->nk", l_axis, l_axis))[..., None]
    R = np.empty(n.shape + (3,))
    R[..., 0] = l_axis
    R[..., 1] = np.cross(n, l_axis)  # m = n × l
    R[..., 2] = n
    return R


def _cholesky_panel(A: np.ndarray, B: np.ndarray) -> np.ndarray | None:
    """Zᵗ = L⁻¹ B (n, p, r) for A = L Lᵗ (n, p, p), by column steps; None if A is not PD.

    Row j of the work array is column j of the panel [A; Bᵗ] of the bordered factorisation
    (see :func:`_bordered_gram`). The stack axis is moved last, so that every step is a few
    NumPy operations on rows of n contiguous numbers (with the stack first, each operation
    would loop over n short rows: 1.5–2× slower here).
    """
    p = A.shape[1]
    V = np.empty((p, p + B.shape[2], A.shape[0]))
    V[:, :p] = np.moveaxis(A, 0, -1)
    V[:, p:] = np.moveaxis(B, 0, -1)
    for j in range(p):
        if j:
            V[j, j:] -= np.einsum("in,ijn->jn", V[:j, j], V[:j, j:])
        pivot = V[j, j]
        if not (pivot > 0).all():  # also catches NaN
            return None
        V[j, j:] /= np.sqrt(pivot)
    return np.ascontiguousarray(np.moveaxis(V[:, p:], -1, 0))


def _quasidefinite_schur(V: np.ndarray, sign: np.ndarray) -> np.ndarray | None:
    """−Bᵗ Q⁻¹ B (n, r, r) for [Q B] = V (t, t + r, n), Q symmetric quasi-definite.

    Q is a KKT matrix [[M, Jᵗ], [J, −C]] (or its multipliers first), ``sign`` (t,) the signs
    its pivots must have: +1 for the joints, −1 for the contact multipliers. None where a
    pivot has the wrong sign. The stack axis is last (see :func:`_cholesky_panel`); V is
    overwritten. A Cholesky factorisation with signs, Q = L Σ Lᵗ, Σ = diag(sign), by column
    steps as in :func:`_cholesky_panel` (no pivoting: the signs are known). With the joints
    first, its pivots are those of the Cholesky factors of M and then of S = C + J M⁻¹ Jᵗ,
    so this is the two positive-definite Schur stages (joints, then contact multipliers) in
    one pass; the wanted block is −Zᵗ Σ Z for Z the border's rows of L Σ.
    """
    t = V.shape[0]
    for j in range(t):
        if j:
            V[j, j:] -= np.einsum("in,ijn->jn", V[:j, j] * sign[:j, None], V[:j, j:])
        pivot = V[j, j] * sign[j]
        if not (pivot > 0).all():  # also catches NaN
            return None
        V[j, j:] /= np.sqrt(pivot)
    Zt = V[:, t:]  # (t, r, n)
    return np.einsum("ian,ibn->nab", Zt * -sign[:, None, None], Zt)


def _bordered_gram(A: np.ndarray, B: np.ndarray) -> np.ndarray | None:
    """Bᵗ A⁻¹ B for stacks of positive-definite A (n, p, p) and B (n, p, r); None if not PD.

    With A = L Lᵗ (Cholesky), Bᵗ A⁻¹ B = Z Zᵗ for Z = Bᵗ L⁻ᵗ, the lower-left block of the
    Cholesky factor of the bordered matrix [[A, B], [Bᵗ, D]]: entry (i, j) of a Cholesky
    factor depends only on columns ≤ j, so D never enters Z. NumPy has no stacked triangular
    solve, so Z comes from one of two equivalent factorisations:

    - small p (a finger's joints or contact rows): the first p columns of that factor,
      computed column by column for the whole stack at once (p ≤ 6 steps, each a few array
      operations), 2–3× faster than LAPACK here, whose cost per small matrix dominates. The
      choice depends on p only, so a grasp's result does not depend on its chunk;
    - otherwise one stacked LAPACK ``potrf`` of the bordered matrix with a huge D, which
      only has to keep the bordered matrix positive definite.
    """
    n, p, r = B.shape
    if p <= _COLUMN_STEPS_MAX:
        Zt = _cholesky_panel(A, B)
        if Zt is None:
            return None
        # contiguous operands: NumPy's matmul on a transposed view is ~3× slower here
        return np.swapaxes(Zt, 1, 2).copy() @ Zt
    P = np.empty((n, p + r, p + r))
    P[:, :p, :p] = A
    P[:, :p, p:] = B
    P[:, p:, :p] = np.swapaxes(B, 1, 2)
    P[:, p:, p:] = 0.0
    P[:, p + np.arange(r), p + np.arange(r)] = _BORDER
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        return None
    Z = L[:, p:, :p].copy()
    return Z @ np.swapaxes(Z, 1, 2).copy()


def _rigid_blocks_dependent(blocks, n_rigid: int) -> np.ndarray:
    """True per grasp where the rigid rows of the grasp's Jacobian are linearly dependent.

    The rank test of graspin.stiffness._constraints: singular values above RANK_TOL times
    the largest (at least 1). ``blocks`` are the rigid rows of the groups (fingers), arrays
    (m, b, r, p) of b groups of equal shape each; they act on disjoint joints, so the
    singular values of the whole are those of the blocks A. A cheap certificate settles most
    grasps, σ_min(A)² ≥ 1/trace((AAᵗ)⁻¹) and σ_max(A)² ≤ trace(AAᵗ): far above the
    tolerance they are independent; the rest get the SVD.
    """
    m = blocks[0].shape[0]
    lower, upper = np.full(m, np.inf), np.zeros(m)
    certified = True
    for A in blocks:
        b, r, p = A.shape[1:]
        if r > p:
            certified = False
            break
        flat = A.reshape(m * b, r, p)
        gram = flat @ np.swapaxes(flat, 1, 2).copy()  # contiguous operands: BLAS matmul
        inverse = _bordered_gram(gram, np.broadcast_to(np.eye(r), (m * b, r, r)))
        if inverse is None:
            certified = False
            break
        lower = np.minimum(lower, (1.0 / np.trace(inverse, axis1=1, axis2=2)).reshape(m, b)
                           .min(axis=1))
        upper = np.maximum(upper, np.trace(gram, axis1=1, axis2=2).reshape(m, b).max(axis=1))
    todo = np.ones(m, dtype=bool)
    if certified:
        tol = RANK_TOL * np.maximum(np.sqrt(upper), 1.0)
        todo = ~(lower > (1e3 * tol) ** 2)  # a factor 1e3 of margin for rounding
    dependent = np.zeros(m, dtype=bool)
    if todo.any():
        dependent[todo] = _svd_dependent([A[todo] for A in blocks], n_rigid)
    return dependent


def _svd_dependent(blocks, n_rigid: int) -> np.ndarray:
    """The rank test of graspin.stiffness._constraints on blocks (m, b, r, p) of rigid rows."""
    m = blocks[0].shape[0]
    s = np.concatenate(
        [np.linalg.svd(A, compute_uv=False).reshape(m, -1) for A in blocks], axis=1
    )
    tol = RANK_TOL * np.maximum(s.max(axis=1, initial=0.0), 1.0)
    return (s > tol[:, None]).sum(axis=1) < n_rigid


def _check_balance(G, forces, wrenches, arms, balance_tol):
    """The balance check of Grasp.contact_forces, on the stack."""
    w_ext = np.zeros((forces.shape[0], 6)) if wrenches is None else wrenches
    residual = (G @ forces[:, :, None])[..., 0] + w_ext
    # plain NumPy reductions: np.linalg.norm's wrapper costs more than the arithmetic here
    size = np.maximum(np.sqrt(np.einsum("nki,nki->nk", arms, arms).max(axis=1)), 1e-3)
    scale_f = np.abs(forces).sum(axis=1) + np.abs(w_ext[:, :3]).sum(axis=1)
    scale_m = scale_f * size + np.abs(w_ext[:, 3:]).sum(axis=1)
    square = (residual * residual).reshape(-1, 2, 3).sum(axis=2)  # |force|², |moment|²
    bad = (np.sqrt(square[:, 0]) > balance_tol * np.maximum(scale_f, 1e-300)) | (
        np.sqrt(square[:, 1]) > balance_tol * np.maximum(scale_m, 1e-300)
    )
    if bad.any():
        g = int(np.flatnonzero(bad)[0])
        raise UnbalancedForcesError(
            f"contact forces of grasp {g} (and {int(bad.sum()) - 1} more) do not balance the "
            f"object: net wrench G f + W_ext = {np.array2string(residual[g], precision=4)} "
            f"[N; N·m], expected zero within {balance_tol:g} relative",
            residual[g],
        )


def _warn_pulling(forces, contacts):
    normal = _normal_columns(contacts)
    pulling = (forces[:, normal] > 0).any(axis=1)  # f_n = −f·n < 0: pulling
    if pulling.any():
        warnings.warn(
            f"{int(pulling.sum())} of {forces.shape[0]} grasps have a contact pulling the object "
            f"(first: grasp {int(np.flatnonzero(pulling)[0])}); they are treated as bilateral",
            GraspinWarning,
            stacklevel=4,
        )


def _contact_groups(mask, sizes, Kq):
    """Contacts grouped by shared joints: [(joints, rows, Kq_g, Kq_g⁻¹, C rows)] per group.

    Two contacts whose links share a moving joint belong to one group; the linearised grasp
    equations decouple over the groups when Kq does not couple their joints, so each group's
    equations are factorised alone (much smaller matrices). Otherwise one group holds all.
    """
    k, nv = mask.shape[0], mask.shape[-1]
    chains = mask.reshape(k, nv) > 0
    group_of = list(range(k))

    def root(i):
        while group_of[i] != i:
            i = group_of[i]
        return i

    for i in range(k):
        for j in range(i):
            if (chains[i] & chains[j]).any():
                group_of[root(i)] = root(j)
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    members: dict[int, list[int]] = {}
    for i in range(k):
        members.setdefault(root(i), []).append(i)
    groups = []
    for contacts in members.values():
        joints = np.flatnonzero(chains[contacts].any(axis=0))
        rows = np.concatenate([np.arange(offsets[i], offsets[i + 1]) for i in contacts])
        groups.append((joints, rows))
    used = np.zeros(nv, dtype=bool)
    coupled = False
    for joints, _ in groups:
        used[joints] = True
        others = np.setdiff1d(np.arange(nv), joints)
        coupled |= bool(np.any(Kq[np.ix_(joints, others)] != 0))
    if coupled:
        groups = [(np.arange(nv), np.arange(offsets[-1]))]
    out = []
    for joints, rows in groups:
        Kq_g = Kq[np.ix_(joints, joints)]
        out.append((joints, rows, Kq_g, np.linalg.inv(Kq_g), None))
    return out


def _normal_columns(contacts) -> np.ndarray:
    """Mask of the f_n components among the transmitted ones (nc,)."""
    return np.concatenate([np.array(c.model.indices) == 2 for c in contacts])


_WORKER: StiffnessEvaluator | None = None


def _worker_init(evaluator):
    global _WORKER
    _WORKER = evaluator


def _worker_evaluate(arrays, options):
    return _WORKER._evaluate(*arrays, **options)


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
        else:
            sys.stderr.write("\n")
            sys.stderr.flush()


__all__ = [
    "DEFAULT_CHUNK_SIZE",
    "BatchStiffness",
    "StiffnessEvaluator",
    "batch_stiffness",
    "read_configurations",
    "run_batch_file",
    "serial_chain_hessians",
]
