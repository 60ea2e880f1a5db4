"""The one-off path: ``Grasp(...).stiffness(f)`` on the compiled kernels, where they agree.

:meth:`graspin.Grasp.stiffness` first asks :func:`stiffness` here. It evaluates the grasp with
the compiled kernel of :mod:`graspin.fast.kernels` through a :class:`StiffnessEvaluator` kept
per hand, contact layout and joint stiffness (:func:`evaluator_for`), and returns the
:class:`graspin.GraspStiffness` that the reference code of :mod:`graspin.mechanics.stiffness`
would, or None: the caller then takes the reference code. None is the answer

- until the kernels are ready (:func:`graspin.fast.compiled.use_kernels`; the
  :data:`START_AFTER`-th one-off call starts their compile in the background, the first
  evaluator at once), or when they failed to load;
- for grasps the evaluator refuses or the kernel does not build: joint couplings, compliant
  synergies, rolling contacts, zero-length springs, forces to project;
- for every grasp on which the reference would raise or warn: the kernel's status reports
  unbalanced, pulling or slipping forces, inward normals, a bad frame or equations it cannot
  take exactly (singular or nearly so, dependent rigid rows); and a finger of rigid contacts
  whose Jacobian block is within a factor 10 of the ill-conditioning threshold
  (:func:`graspin.mechanics.stiffness.finger_conditioning`) is left to the reference, which
  decides whether to warn.

So the fast path never has a warning to issue. K and K_structural are the kernel's (equal to
the reference's to rounding, tests/test_one_off_fast_path.py); the kernel only takes grasps
without rigidly blocked motions; the free motions are the reference's: none where G is
certified of rank 6 with a margin (:func:`_full_rank`), else the null space of the grasp's own
G. The lazy analyses that need the reference's finger-side terms (finger stability, critical
load) run the reference assembly at first access.

What depends only on the hand, Kq, the Contact objects (immutable) and O is kept in a small
record per such combination (:func:`_record`): the layout's evaluator, the kernel's inputs and
the free motions, so that a grasp re-evaluated at another configuration with the same contacts
pays only for what changes with q.

Set :data:`enabled` to False to make every ``Grasp.stiffness`` take the reference code (the test
suite does, so that its comparisons of the fast paths against ``Grasp.stiffness`` compare
against the reference).
"""

from __future__ import annotations

import operator
from collections import OrderedDict
from typing import TYPE_CHECKING

import numpy as np

from graspin.exceptions import GraspinError, InvalidInputError
from graspin.fast import compiled
from graspin.fast.compiled import kernels
from graspin.fork_safe import ForkSafeLock
from graspin.mechanics.stiffness import GraspStiffness, _Analysis, _assemble
from graspin.spatial import skew_stack
from graspin.tolerances import ILL_CONDITIONED, RANK_TOL, TINY
from graspin.validation import finite_array, readonly

if TYPE_CHECKING:
    from graspin.fast.evaluator import StiffnessEvaluator
    from graspin.grasp import Grasp

__all__ = ["enabled", "evaluator_for", "stiffness"]

#: False: ``Grasp.stiffness`` always takes the reference code.
enabled = True

#: The one-off evaluations, taken by the reference while the kernels are not ready, after
#: which their compile is started in the background: a script evaluating grasps in a loop
#: gets the kernels, while a command that evaluates one or two (``graspin stiffness``) never
#: loads numba (an evaluator starts the compile at once, as before).
START_AFTER = 3
_waiting = 0

#: Layouts (hand, contact links, models and tangents, Kq) whose evaluator is kept.
CACHE_SIZE = 32
#: A finger whose σ_min/σ_max is at most this goes to the reference, which decides whether it
#: warns (a factor 10 above the warning's threshold: rounding never decides the path's warning).
_CONDITIONING_MARGIN = 10 * ILL_CONDITIONED
_INF = float("inf")

try:  # np.linalg.eigvalsh's own LAPACK call without its checks (half its cost on a 6×6)
    from numpy.linalg import _umath_linalg

    def _eigvalsh(a: np.ndarray) -> np.ndarray:
        """np.linalg.eigvalsh of float64 symmetric matrices (..., n, n), ascending."""
        return _umath_linalg.eigvalsh_lo(a, signature="d->d")

except ImportError:  # pragma: no cover - another NumPy layout
    _eigvalsh = np.linalg.eigvalsh

_lock = ForkSafeLock()

_cache: OrderedDict[tuple, _Entry | None] = OrderedDict()


class _Entry:
    """An evaluator and what the path needs of its layout, for one cache key."""

    __slots__ = (
        "maybe_full_rank",
        "evaluator",
        "hand",
        "models",
        "chains",
        "components",
        "fingers",
        "no_rigid_fingers",
    )

    def __init__(self, evaluator: StiffnessEvaluator, grasp: Grasp) -> None:
        self.evaluator = evaluator
        # held, so that the ids in the key stay theirs while the entry lives
        self.hand = grasp.hand
        self.models = tuple(c.model for c in grasp.contacts)
        # G has rank 6 only with six components, and never with one or two point contacts
        # (rotations about the line through them move no contact)
        forces_only = all(max(c.model.indices) < 3 for c in grasp.contacts)
        self.maybe_full_rank = evaluator.nc >= 6 and not (forces_only and evaluator.k <= 2)
        # G's columns: (contact, component) pairs
        self.components = tuple(
            np.array(a, dtype=int)
            for a in zip(*[(i, j) for i, c in enumerate(grasp.contacts) for j in c.model.indices])
        )
        # per contact, a mask (nv,) of the joints that carry its link
        self.chains = np.zeros((len(grasp.contacts), grasp.hand.nv))
        for i, columns in enumerate(evaluator._layout["chains"]):
            self.chains[i, columns] = 1.0
        # per finger with rigid contacts: (contact indices, their component indices, the
        # finger's velocity indices), the block finger_conditioning takes the SVD of
        hand, found = grasp.hand, {}
        for i, c in enumerate(grasp.contacts):
            finger = hand.finger_of(c.link)
            if finger is not None and c.model.is_rigid:
                rows = found.setdefault(finger.name, ([], [], list(finger.velocity_indices)))
                for j in c.model.indices:
                    rows[0].append(i)
                    rows[1].append(j)
        # fingers with blocks of one shape go to one stacked SVD
        alike: dict[tuple[int, int], list] = {}
        for contacts, components, joints in found.values():
            alike.setdefault((len(contacts), len(joints)), []).append(
                (contacts, components, joints)
            )
        # (contacts (F, r), components (F, r), joints (F, c), point contacts' rows): in the
        # last case each finger's rows are the three forces of one contact, whose frame
        # (orthogonal) changes no singular value, so the block is that of the point's velocity
        self.fingers = []
        for blocks in alike.values():
            contacts, components, joints = (
                np.array([block[a] for block in blocks], dtype=int) for a in range(3)
            )
            points = all(
                len(set(rows)) == 1 and sorted(comps) == [0, 1, 2]
                for rows, comps in zip(contacts.tolist(), components.tolist(), strict=True)
            )
            self.fingers.append((contacts, components, joints, points))
        self.no_rigid_fingers = not self.fingers


def _key(grasp: Grasp) -> tuple:
    hand = grasp.hand
    contacts = tuple(
        (c.link, id(c.model), None if c.tangent is None else c.tangent.tobytes())
        for c in grasp.contacts
    )
    return (
        id(hand),
        hand.model.nframes,
        hand.model.njoints,
        contacts,
        grasp.joint_stiffness.tobytes(),
    )


def evaluator_for(grasp: Grasp) -> StiffnessEvaluator | None:
    """The kept evaluator of ``grasp``'s hand, contact layout and Kq; None if it is refused.

    Built at the first grasp of a layout (which starts the kernels' compile) and kept for the
    last :data:`CACHE_SIZE` layouts. A grasp whose hand, contact links, contact models (the
    same objects), tangent hints or Kq differ gets another. Thread-safe; an evaluator keeps
    its Pinocchio data per thread.
    """
    entry = _entry(grasp)
    return None if entry is None else entry.evaluator


class _Record:
    """What one grasp's hand, Kq, Contact objects and O give the path, kept (see _record)."""

    __slots__ = (
        "hand",
        "Kq",
        "contacts",
        "entry",
        "points",
        "normals",
        "origin",
        "maps",
        "motions",
        "result_origin",
    )

    def __init__(self, grasp: Grasp, entry: _Entry | None) -> None:
        self.hand, self.Kq, self.contacts, self.entry = (
            grasp.hand,
            grasp.joint_stiffness,
            grasp.contacts,
            entry,
        )
        # the kernel's inputs (1, k, 3), (1, k, 3), (1, 3): read, never written, by it
        self.points = np.array([[c.point for c in grasp.contacts]])
        self.normals = np.array([[c.normal for c in grasp.contacts]])
        self.origin = np.array(grasp.object_origin, ndmin=2)
        self.result_origin = readonly(np.array(grasp.object_origin))
        self.maps = _velocity_maps(self.points[0])
        self.motions: tuple[np.ndarray, np.ndarray] | None = None  # at the first K


_RECORDS_KEPT = 64
_records: OrderedDict[tuple, _Record] = OrderedDict()


def _record(grasp: Grasp) -> _Record:
    """The kept record of ``grasp``'s hand, Kq, Contact objects (immutable) and O.

    Found by their ids, the objects held and compared by identity, O by value: a grasp
    re-evaluated at another q with the same contacts reuses the layout's entry, the kernel's
    inputs and the free motions (G depends on the contacts and O alone).
    """
    quick = (
        id(grasp.hand),
        id(grasp.joint_stiffness),
        tuple(map(id, grasp.contacts)),
        grasp.object_origin.tobytes(),
    )
    with _lock:
        hit = _records.get(quick)
    if (
        hit is not None
        and hit.hand is grasp.hand
        and hit.Kq is grasp.joint_stiffness
        and all(map(operator.is_, hit.contacts, grasp.contacts))  # as many: the key has them
    ):
        return hit
    record = _Record(grasp, _layout_entry(grasp))
    with _lock:
        _records[quick] = record
        while len(_records) > _RECORDS_KEPT:
            _records.popitem(last=False)
    return record


def _entry(grasp: Grasp) -> _Entry | None:
    """The entry of ``grasp``'s layout (None: refused)."""
    return _record(grasp).entry


def _layout_entry(grasp: Grasp) -> _Entry | None:
    key = _key(grasp)
    with _lock:
        if key in _cache:
            _cache.move_to_end(key)
            entry = _cache[key]
            if entry is None or (
                entry.hand is grasp.hand
                and all(a is c.model for a, c in zip(entry.models, grasp.contacts, strict=True))
            ):
                return entry
    from graspin.fast.evaluator import StiffnessEvaluator  # imports graspin.grasp

    try:
        entry = _Entry(
            StiffnessEvaluator(grasp.hand, grasp.contacts, joint_stiffness=grasp.joint_stiffness),
            grasp,
        )
    except GraspinError:  # a layout the evaluator refuses: the reference, from now on
        entry = None
    with _lock:
        _cache[key] = entry
        _cache.move_to_end(key)
        while len(_cache) > CACHE_SIZE:
            _cache.popitem(last=False)
    return entry


def stiffness(
    grasp: Grasp,
    forces: object,
    external_wrench: object,
    balance_tol: object,
    project: object,
) -> GraspStiffness | None:
    """``grasp.stiffness(forces, ...)`` on the compiled path, or None for the reference.

    The arguments are those of :func:`graspin.mechanics.stiffness.grasp_stiffness`, unchecked:
    anything the reference would refuse gets None, and the reference raises.
    """
    if not enabled or project is not False:
        return None
    if type(balance_tol) is not float or not 0.0 < balance_tol < _INF:
        return None
    act = grasp.actuation
    if act.coupled or act.synergy_stiffness is not None:
        return None
    for name in ("G", "J"):  # computed ones are read-only; one assigned is the reference's
        given = grasp.__dict__.get(name)
        if given is not None and (type(given) is not np.ndarray or given.flags.writeable):
            return None
    try:
        if not compiled.use_kernels():
            global _waiting
            _waiting += 1
            if _waiting >= START_AFTER:
                compiled.start()  # in the background; meanwhile the reference is the path
            return None
    except Exception:  # noqa: BLE001 - the kernels failed to load: the reference is the path
        return None
    record = _record(grasp)
    entry = record.entry
    if entry is None or entry.evaluator._exact_only:  # rolling contacts, zero-length springs
        return None
    ev = entry.evaluator
    try:  # the reference's checks of the values (its own copies); refused: it raises
        if forces is None:
            if external_wrench is not None:
                return None
            lam, f = ev._no_forces, None
        else:
            f = finite_array("contact forces", forces, (ev.nc,))
            lam = f[None]
        if external_wrench is None:
            wext = ev._no_wrench
        else:
            wext = finite_array("external_wrench", external_wrench, (6,))[None]
    except InvalidInputError:
        return None
    points, normals, origin = record.points, record.normals, record.origin
    out = ev._thread_state()[1]
    K, K_s = np.empty((1, 6, 6)), np.empty((1, 6, 6))  # the result's own, written by the kernel
    Jw = grasp._joint_jacobians[None]  # computed at q by the grasp's construction
    kernels.evaluate(
        Jw,
        kernels.POINTS_AND_NORMALS,
        points,
        normals,
        ev._no_placements,
        origin,
        False,
        lam,
        wext,
        balance_tol,
        False,
        *ev._packed,
        K,
        K_s,
        *out[2:],
    )
    if out[5][0]:  # anything the reference raises or warns about, or cannot be taken exactly
        return None
    if not entry.no_rigid_fingers and not _well_conditioned(entry, Jw[0], record.maps, out[8][0]):
        return None
    if "G" in grasp.__dict__:  # computed or assigned: the reference reads that one
        free, modes_basis = _reference_motions(grasp)
    else:
        if record.motions is None:
            record.motions = _motions(grasp, entry, out[7][0], out[8][0], origin[0])
        free, modes_basis = record.motions
    return _result(grasp, K[0], K_s[0], f, free, modes_basis, record.result_origin)


def _reference_motions(grasp: Grasp) -> tuple[np.ndarray, np.ndarray]:
    """The reference's free motions null(Gᵗ) (6, k) and their complement (6, 6 − k)."""
    from graspin.mechanics.equations import complement, null_space

    free = readonly(null_space(grasp.G.T))
    return free, readonly(complement(free))


def _motions(
    grasp: Grasp, entry: _Entry, P: np.ndarray, R: np.ndarray, origin: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The reference's free motions and their complement, cheaply where G has rank 6.

    G certified of rank 6 (:func:`_full_rank`) has none: the reference's own empty basis and
    identity complement. Else they are the reference's own, from the grasp's G.
    """
    if entry.maybe_full_rank and _full_rank(entry, P, R, origin):
        return readonly(np.zeros((6, 0))), readonly(np.eye(6))
    return _reference_motions(grasp)


_ROWS3 = np.arange(3)[None, :, None]


def _velocity_maps(P: np.ndarray) -> np.ndarray:
    """[I, −[p_i]×] (k, 3, 6) for the points P (k, 3): v_p = v₀ + ω × p from a twist [v₀; ω]."""
    A = np.zeros((P.shape[0], 3, 6))
    A[:, :, :3] = np.eye(3)
    A[:, :, 3:] = -skew_stack(P)
    return A


def _well_conditioned(entry: _Entry, Jw: np.ndarray, maps: np.ndarray, R: np.ndarray) -> bool:
    """Whether every finger's rigid block of J is far from ill-conditioned (see the module).

    J's rows from the world joint Jacobian Jw (6, nv): contact i's point moves with
    v = v₀ + ω × p_i = [I, −[p_i]×] Jw (``maps``, :func:`_velocity_maps`) on the joints that
    carry its link, components in its frame R_i (3, 3).
    """
    velocity = (maps @ Jw) * entry.chains[:, None, :]  # (k, 3, nv), base axes
    local = None
    for contacts, components, joints, points in entry.fingers:  # alike blocks
        if points:
            blocks = velocity[contacts[:, :1, None], _ROWS3, joints[:, None, :]]  # (F, 3, c)
        else:
            if local is None:  # all six components in each contact's frame (k, 6, nv)
                Rt = R.transpose(0, 2, 1)
                angular = Jw[3:] * entry.chains[:, None, :]
                local = np.concatenate([Rt @ velocity, Rt @ angular], axis=1)
            blocks = local[contacts[:, :, None], components[:, :, None], joints[:, None, :]]
        # σ² are the eigenvalues of the smaller Gram matrix; their rounding (~1e-16 of
        # σ_max²) is far below the margin's 1e-10 of σ_max²
        wide = blocks.shape[1] <= blocks.shape[2]
        Bt = blocks.transpose(0, 2, 1)
        s2 = _eigvalsh(blocks @ Bt if wide else Bt @ blocks)  # ascending
        if not np.all(s2[:, 0] > _CONDITIONING_MARGIN**2 * s2[:, -1]):
            return False
    return True


def _full_rank(entry: _Entry, P: np.ndarray, R: np.ndarray, origin: np.ndarray) -> bool:
    """Whether G (6, nc) has rank 6 by a margin of 1e3 over the reference's rank test.

    G's columns from the contact points P (k, 3) and frames R (k, 3, 3): a force along a
    frame axis a gives [a; r × a], a moment [0; a], r = p − O. σ² are the eigenvalues of
    G Gᵗ (rounding ~1e-16 of σ_max², far below the margin's 1e-12). Then the reference finds
    no free motion (:func:`graspin.mechanics.equations.null_space` at RANK_TOL).
    """
    r = (P - origin)[:, :, None]  # (k, 3, 1)
    moments = np.stack(  # r × each axis (k, 3, 3), axes in columns
        [
            r[:, 1] * R[:, 2] - r[:, 2] * R[:, 1],
            r[:, 2] * R[:, 0] - r[:, 0] * R[:, 2],
            r[:, 0] * R[:, 1] - r[:, 1] * R[:, 0],
        ],
        axis=1,
    )
    W = np.zeros((P.shape[0], 6, 6))  # each contact's wrench transform
    W[:, :3, :3] = R
    W[:, 3:, :3] = moments
    W[:, 3:, 3:] = R
    contact, component = entry.components
    G = W[contact, :, component].T
    s2 = _eigvalsh(G @ G.T)
    return bool(s2[0] > (1e3 * RANK_TOL) ** 2 * max(s2[-1], 1.0))


_NO_RIGID = readonly(np.zeros((6, 0)))  # the kernel takes no grasp with rigidly blocked motions


def _result(
    grasp: Grasp,
    K: np.ndarray,
    K_s: np.ndarray,
    f: np.ndarray | None,
    free: np.ndarray,
    modes_basis: np.ndarray,
    origin: np.ndarray,
) -> GraspStiffness:
    """The :class:`GraspStiffness` of the reference, from the kernel's K and K_structural.

    ``free``, ``modes_basis`` and ``origin`` are read-only and may be shared by results;
    ``f`` is this call's own copy of the forces.
    """
    eigenvalues = _eigvalsh(K_s)  # ascending: the largest |λ| is at an end
    scale = max(-float(eigenvalues[0]), float(eigenvalues[-1]), TINY)
    if f is not None:
        readonly(f)
    if f is not None and np.count_nonzero(f):
        reference = []  # the reference assembly, run once at the first analysis needing it

        def analysis() -> _Analysis:
            if not reference:
                reference.append(_assemble(grasp, f)._analysis)
            return reference[0]

        lazy = _Analysis(
            modes_basis,
            RANK_TOL * scale,
            fingers_stable=lambda: analysis().fingers_stable(),
            critical_load=lambda: analysis().critical_load(),
        )
    else:
        lazy = _Analysis.unloaded(modes_basis, RANK_TOL * scale)
    return GraspStiffness(
        K=readonly(K),
        K_structural=readonly(K_s),
        K_geometric=readonly(K - K_s),
        rigid=_NO_RIGID,
        free=free,
        origin=origin,
        forces=f,
        _analysis=lazy,
    )
