"""The matrices of one grasp's internal-force QP: all of the problem but the external wrench's part.

The QP of :mod:`graspin.forces.selection`,

    minimise ½ fᵗHf   subject to   A f = b,   l ≤ C f ≤ u,

depends on the grasp through G (A: G's independent rows), J (the torque rows of C) and the grasp
size L (H's weights of moment components), and on the external wrench W_ext only through
b = −U_rᵗ W_ext, with U_r the r principal directions of G's range. :func:`internal_force_qp_data`
computes the grasp's part once per grasp and layout (:mod:`graspin.forces.layout`) and keeps it
while the grasp lives, so that selecting forces again for the same grasp (another load, a warm
start) costs no singular value decomposition; :meth:`InternalForceQPData.rhs` gives b for a
wrench. A batched caller can stack these matrices for many grasps.
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from graspin.forces.active_set import ActiveSetModel, stacked
from graspin.forces.layout import ForceLayout, force_layout
from graspin.forces.limits import ConstraintFamily, ForceLimits
from graspin.forces.solution import frozen_instance
from graspin.tolerances import EQUILIBRATED_RANK_TOL, TINY
from graspin.validation import readonly

if TYPE_CHECKING:
    from graspin.grasp import Grasp


@dataclass(frozen=True, eq=False)
class InternalForceQPData:
    """One grasp's internal-force QP without its right-hand side b (see the module text).

    Attributes:
        layout: the grasp's :class:`graspin.forces.layout.ForceLayout` under the limits.
        G: the grasp matrix (6, nc) (the grasp's own, read-only); J: the hand Jacobian
            (nc, nv).
        link_size: the grasp size L [m] (:attr:`graspin.Grasp.link_size`); None where the
            layout has no moment components (then only a wrench's check needs it).
        weights: the diagonal of Q (nc,): 1 on forces, 1/L² on moments.
        H: diag(weights) (nc, nc), the Hessian of ``"min_squeeze"``.
        A: the independent equilibrium rows (r, nc), the rows of G along its r principal
            directions.
        range_basis: U_r (6, r), orthonormal: b = −U_rᵗ W_ext.
        null_basis: U₀ (6, 6 − r), orthonormal: the wrenches that no contact force balances.
        C, l, u, l_relaxed: the inequalities (m, nc), (m,), (m,), (m,), bounds clipped to
            ±:data:`graspin.forces.solution.INFINITY`; the tags of the rows are the layout's
            (``layout.rows``).
        families: the constraint families of C's rows, in diagnosis order.
        rows, sense: DAQP's constraint matrix [A; C] and its row flags
            (:func:`graspin.forces.active_set.stacked`).
        readout: [G; C; −C; Jᵗ; the f_l, f_m, f_n rows of the identity]
            (6 + 2m + nv + 3k, nc): what the checks and the result read from the forces, in
            one product (the selection's checks make a dozen small numpy calls fewer with it).
        bounds: [u; −l] (2m,): ``readout[6 : 6 + 2m] @ f − bounds`` is every bound's
            violation (positive where broken).

    :meth:`active_set_model` keeps, per thread, a DAQP workspace of the ``"min_squeeze"`` QP
    for a grasp whose forces are selected again (another load, a planner's second visit).
    """

    layout: ForceLayout
    G: np.ndarray
    J: np.ndarray
    link_size: float | None
    weights: np.ndarray
    H: np.ndarray
    A: np.ndarray
    range_basis: np.ndarray
    null_basis: np.ndarray
    C: np.ndarray
    l: np.ndarray  # noqa: E741
    u: np.ndarray
    l_relaxed: np.ndarray
    families: tuple[ConstraintFamily, ...]
    rows: np.ndarray
    sense: np.ndarray
    readout: np.ndarray
    bounds: np.ndarray
    _models: dict = field(compare=False, repr=False)  # thread → its ActiveSetModel, or 1

    def active_set_model(self) -> ActiveSetModel | None:
        """This thread's DAQP workspace of the ``"min_squeeze"`` QP, made at its second solve.

        None at the first solve in a thread: a one-off selection is cheaper by
        :func:`graspin.forces.active_set.solve_stacked` than by setting a workspace up.
        """
        thread = threading.get_ident()
        kept = self._models.get(thread)
        if kept is None:
            self._models[thread] = 1
            return None
        if kept == 1:
            no_wrench = np.zeros(self.A.shape[0])
            kept = ActiveSetModel(self.H, self.layout.zeros, self.rows, self.sense, no_wrench,
                                  self.l, self.u)  # fmt: skip
            self._models[thread] = kept
        return kept

    def rhs(self, external_wrench: np.ndarray) -> np.ndarray:
        """The right-hand side b = −U_rᵗ W_ext (r,) of a checked wrench W_ext (6,) [N; N·m]."""
        return -(self.range_basis.T @ external_wrench)


#: The most limits whose data one grasp keeps (each a few kB).
MAX_LIMITS_PER_GRASP = 8

_DATA: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


def internal_force_qp_data(grasp: Grasp, limits: ForceLimits) -> InternalForceQPData:
    """The :class:`InternalForceQPData` of ``grasp`` under ``limits``, kept while the grasp lives.

    Raises:
        InvalidInputError: the torque limits do not fit the hand.
    """
    kept = _DATA.get(grasp)
    data = None if kept is None else kept.get(limits)
    # a grasp whose G or J was replaced is computed again
    if data is None or data.G is not grasp.G or data.J is not grasp.J:
        data = _build(grasp, force_layout(grasp, limits))
        with _LOCK:
            kept = _DATA.setdefault(grasp, {})
            if len(kept) >= MAX_LIMITS_PER_GRASP:  # many limits tried on one grasp: oldest out
                kept.pop(next(iter(kept)))
            kept[limits] = data
    return data


def _build(grasp: Grasp, layout: ForceLayout) -> InternalForceQPData:
    G, J = grasp.G, grasp.J
    if layout.moments.any():
        L = grasp.link_size
        weights = readonly(np.where(layout.moments, 1.0 / L**2, 1.0))  # N·m weigh as N at arm L
        H = readonly(np.diag(weights))
    else:  # forces only: Q = I, and L is needed only with an external wrench
        L, weights, H = None, layout.ones, layout.identity
    U, sv, Vt = np.linalg.svd(G)  # sv in descending order
    rank = int((sv > EQUILIBRATED_RANK_TOL * max(sv[0] if sv.size else 0.0, TINY)).sum())
    torque = layout.torque_family(grasp)
    families = (layout.cones, layout.normal) + (() if torque is None else (torque,))
    rows = layout.rows
    C = rows.C if torque is None else np.vstack([rows.C, torque.Jt[layout.torque_joints]])
    readout = np.vstack([G, C, -C, np.asarray(J).T, layout.component_picks])
    A = readonly(sv[:rank, None] * Vt[:rank])
    stacked_rows, sense = stacked(A, C)
    return frozen_instance(
        InternalForceQPData,
        dict(
            layout=layout,
            G=G,
            J=J,
            link_size=L,
            weights=readonly(weights),
            H=readonly(H),
            A=A,
            range_basis=readonly(np.ascontiguousarray(U[:, :rank])),
            null_basis=readonly(np.ascontiguousarray(U[:, rank:])),
            C=readonly(C),
            l=rows.l,
            u=rows.u,
            l_relaxed=rows.l_relaxed,
            families=families,
            rows=readonly(stacked_rows),
            sense=readonly(sense),
            readout=readonly(readout),
            bounds=readonly(np.concatenate([rows.u, -rows.l])),
            _models={},
        ),
    )
