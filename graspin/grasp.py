"""A grasp: a hand at a configuration, its contacts with the object, and its joint servos.

Conventions (README, "Conventions"): SI units; twists and wrenches [linear; angular]; W is the
wrench the hand applies to the object, [force; moment about O], world (base) axes; the object
frame O has base-aligned axes.
"""

from __future__ import annotations

import logging
import math
import threading
import warnings
from collections import OrderedDict
from collections.abc import Mapping, Sequence
from functools import cached_property

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from graspin.contacts.contact import Contact
from graspin.contacts.finder import checked_tip_shapes
from graspin.contacts.friction import friction_used
from graspin.contacts.shapes import Shape
from graspin.exceptions import GraspinWarning, InvalidInputError, UnbalancedForcesError
from graspin.fork_safe import ForkSafeLock
from graspin.hands.hand import Hand
from graspin.mechanics.actuation import actuation, joint_stiffness_matrix
from graspin.mechanics.stiffness import grasp_stiffness
from graspin.spatial import frame_kinematic_hessian, skew, wrench_transform
from graspin.tolerances import (
    DEFAULT_BALANCE_TOL,
    FRICTION_TOL,
    MIN_LINK_SIZE,
    NORMAL_TOLERANCE,
    TINY,
    balance_residual,
    forces_balance,
    pulling_threshold,
)
from graspin.validation import caller_stacklevel, finite_array, positive, readonly

logger = logging.getLogger(__name__)

#: A contact point farther than this from its link's geometry chain draws a warning [m].
GEOMETRY_TOLERANCE = 0.02
#: Two contacts on the same link closer than this are the same contact [m].
DUPLICATE_TOLERANCE = 1e-9


class Grasp:
    """A hand holding an object through contacts, with joint servos of stiffness Kq.

    A Grasp is state: the hand at q, its contact frames, G, J and the compliances, each
    computed once, when first used (construction runs the checks, which raise or warn there).
    Analyses take it as their argument (:func:`graspin.select_internal_forces`,
    :func:`graspin.passive_response`, ...); :meth:`stiffness` is the one analysis it offers
    itself, a delegate of :func:`graspin.mechanics.stiffness.grasp_stiffness` (on the compiled
    kernel where it gives the same result, :mod:`graspin.fast.one_off`).

    Args:
        hand: the hand.
        q: joint configuration, shape (nq,).
        contacts: the contacts, in order; their components fill the columns of :attr:`G`.
        joint_stiffness: servo stiffness Kq: a scalar, a per-joint vector (nv) or an nv×nv
            symmetric positive-definite matrix [N·m/rad for revolute, N/m for prismatic joints].
        object_origin: origin O of the object frame [m], shape (3,); default: the centroid of
            the contact points.
        tip_shapes: fingertip shapes, link -> :class:`graspin.contacts.shapes.Shape` posed in the
            link's frame, as given to :func:`graspin.find_contacts`: the check that each contact
            lies on its link's geometry uses them instead of the link's collision geometry.
        synergies: postural synergy matrix S of shape (nv, nz): the joint references move as
            q_r = q_ref + S z with the synergy inputs z (see
            :mod:`graspin.mechanics.actuation`); full column rank on the joints the hand's
            couplings leave free. "hand": S = T, one synergy per independent joint of the
            hand's couplings (its own inputs, e.g. tendon actuators, compliant through Kz).
            None: every joint reference is its own input.
        synergy_stiffness: stiffness Kz of the synergy actuators, Kz (z_r − z) = Sᵗ τ: a
            scalar, a vector (nz) or an nz×nz symmetric positive-definite matrix [N·m/rad per
            unit synergy for a dimensionless S]. None: rigid actuators (z = z_r), which change
            no stiffness, only what the inputs move.

    Attributes:
        G: grasp matrix of shape (6, nc): W = G @ f for contact forces f (finger on object,
            contact-frame components, contact after contact, forces before moments).
        J: hand Jacobian of shape (nc, nv): the transmitted contact-frame velocity components of
            the fingers, J = [M] @ J_contact_frame(LOCAL), from Pinocchio frame Jacobians.
        joint_stiffness: Kq of shape (nv, nv). On a hand with couplings it may be singular on
            the joints that follow others; Tᵗ Kq_eff T must be positive definite.
        synergies: S of shape (nv, nz); the identity (nz = nv) when none were given.
        synergy_stiffness: Kz of shape (nz, nz), or None (rigid synergy actuators).
        coupling_basis: T of shape (nv, nr), nr = nv − m: the joint motions the hand's m
            couplings allow at q, δq = T δζ (``hand.coupling.basis(q)``); the identity when
            the hand has no couplings.
        effective_joint_stiffness: Kq_eff = Kq − Kq S (Sᵗ Kq S + Kz)⁻¹ Sᵗ Kq of shape (nv, nv)
            [N·m/rad, N/m]: the joints' stiffness through servos and compliant synergies
            (Kq itself with rigid synergy actuators).
        actuation: all of the above, reduced (:class:`graspin.mechanics.actuation.Actuation`).
    """

    def __init__(
        self,
        hand: Hand,
        q: ArrayLike,
        contacts: Sequence[Contact],
        *,
        joint_stiffness: ArrayLike,
        object_origin: ArrayLike | None = None,
        tip_shapes: Mapping[str, Shape] | None = None,
        synergies: ArrayLike | str | None = None,
        synergy_stiffness: ArrayLike | None = None,
    ) -> None:
        if not isinstance(hand, Hand):
            raise InvalidInputError(f"hand must be a graspin.Hand, got {hand!r}")
        self.hand = hand
        # size, finite, continuous joints on the unit circle; warns outside the joint limits
        self.q = readonly(hand.check_configuration(q, stacklevel=3))
        self.tip_shapes = checked_tip_shapes(hand, tip_shapes)
        try:
            contacts = tuple(contacts)
        except TypeError as exc:
            raise InvalidInputError(
                f"contacts must be a sequence of graspin.Contact objects, got {contacts!r}"
            ) from exc
        if not contacts:
            raise InvalidInputError("a grasp needs at least one contact, got no contacts")
        for c in contacts:
            if not isinstance(c, Contact):
                raise InvalidInputError(f"contacts must be graspin.Contact objects, got {c!r}")
        _check_duplicates(contacts)
        self.contacts = contacts
        coupling = hand.coupling  # q honours it: check_configuration checked
        plain = coupling is None and synergies is None and synergy_stiffness is None
        cached = _plain_actuation(hand, joint_stiffness) if plain else None
        if cached is not None:
            self.joint_stiffness, self.actuation = cached
        else:
            self.joint_stiffness = readonly(
                joint_stiffness_matrix(joint_stiffness, hand.nv, coupled=coupling is not None)
            )
            self.actuation = actuation(
                hand.joint_names,
                self.joint_stiffness,
                None if coupling is None else coupling.basis(self.q),
                synergies,
                synergy_stiffness,
            )
            if plain:
                _keep_plain_actuation(hand, joint_stiffness, self.joint_stiffness, self.actuation)
        self.synergies = self.actuation.synergies
        self.synergy_stiffness = self.actuation.synergy_stiffness
        self.coupling_basis = self.actuation.coupling_basis
        self.effective_joint_stiffness = self.actuation.effective_joint_stiffness
        if object_origin is None:
            object_origin = np.mean([c.point for c in contacts], axis=0)
        self.object_origin = readonly(finite_array("object_origin", object_origin, (3,)))

        slices, start = [], 0
        for c in contacts:
            size = int(c.size)
            slices.append(slice(start, start + size))
            start += size
        self.slices = tuple(slices)
        self.nc = start

        # Only what raises or warns is computed here: the kinematics for the geometry check,
        # then the checks. The Jacobians, G and J are computed at first use (cached
        # properties): a one-off stiffness on the compiled path needs none of them.
        data = _kinematics_data(hand.model)
        # the world joint Jacobian (6, nv), Pinocchio's own copy: the compiled path's input
        self._joint_jacobians = pin.computeJointJacobians(hand.model, data, self.q)
        pin.updateFramePlacements(hand.model, data)
        self._check_geometry(data)
        _check_normals(contacts)

    # -- construction -----------------------------------------------------------------------
    def _check_geometry(self, data: pin.Data) -> None:
        """Warn about contact points far from their link's geometry.

        ``data`` holds the hand's frame placements at q. A point within the tolerance of its
        link's origin is near (the first part of the chain :meth:`graspin.Hand.near_geometry`
        tries, tried here first).
        """
        # a few contacts: Python floats cost less than NumPy calls
        hand, far = self.hand, []
        for i, c in enumerate(self.contacts):
            local = data.oMf[hand.link_frame_id(c.link)].actInv(c.point)  # Rᵀ(p − t)
            x, y, z = local.tolist()
            if x * x + y * y + z * z > GEOMETRY_TOLERANCE**2:
                far.append((i, local))
        for i, point_in_link in far:
            c = self.contacts[i]
            tip_shape = self.tip_shapes.get(c.link)
            if self.hand.near_geometry(
                c.link, point_in_link, GEOMETRY_TOLERANCE, tip_shape=tip_shape
            ):
                continue
            distance = self.hand.geometry_distance(c.link, point_in_link, tip_shape=tip_shape)
            warnings.warn(
                f"contact {i} at {c.point.tolist()} is {distance:.3g} m from the geometry "
                f"of link {c.link!r} at this configuration (expected within "
                f"{GEOMETRY_TOLERANCE} m); is it on the right link?",
                GraspinWarning,
                stacklevel=4,
            )

    @cached_property
    def frame_jacobians(self) -> np.ndarray:
        """Frame Jacobians (k, 6, nv) at the contact points, base-aligned axes."""
        data = _kinematics_data(self.hand.model)  # this thread's, shared: recomputed
        pin.computeJointJacobians(self.hand.model, data, self.q)
        pin.updateFramePlacements(self.hand.model, data)
        return readonly(np.stack(self._contact_jacobians(data)))

    @cached_property
    def _link_placements(self) -> tuple[pin.SE3, ...]:
        """Each contact's placement in its link's frame, at q."""
        self.frame_jacobians  # noqa: B018 - computes them with the placements
        return self.__dict__["_link_placements"]

    @cached_property
    def G(self) -> np.ndarray:  # noqa: N802 - the grasp matrix's name in the field
        """Grasp matrix (6, nc) (see the class's attributes)."""
        return readonly(self._grasp_matrix())

    @cached_property
    def J(self) -> np.ndarray:  # noqa: N802 - the hand Jacobian's name in the field
        """Hand Jacobian (nc, nv) (see the class's attributes)."""
        return readonly(self._hand_jacobian())

    def _contact_jacobians(self, data: pin.Data) -> list[np.ndarray]:
        """Each contact's frame Jacobian (6, nv), LOCAL_WORLD_ALIGNED, from its link's.

        ``data`` holds the hand's joint Jacobians and frame placements at q. A point p on the
        link moves with v_p = v_l + ω × (p − p_l), the link frame's origin p_l and angular
        velocity ω: Pinocchio's frame Jacobian of a frame added at p, to rounding. Also
        keeps each contact's placement in its link's frame (for :attr:`model`).
        """
        model, jacobians, placements = self.hand.model, [], []
        for c in self.contacts:
            link_id = self.hand.link_frame_id(c.link)
            oMl = data.oMf[link_id]
            oMc = pin.SE3(np.asarray(c.rotation), np.asarray(c.point))
            placements.append(oMl.actInv(oMc))
            # reshaped: for nv == 1 Pinocchio hands back a vector of shape (6,)
            J = np.reshape(
                pin.getFrameJacobian(model, data, link_id, pin.LOCAL_WORLD_ALIGNED), (6, model.nv)
            )
            J[:3] -= skew(c.point - oMl.translation) @ J[3:]  # ω × r = −[r]× ω
            jacobians.append(J)
        self.__dict__["_link_placements"] = tuple(placements)
        return jacobians

    @cached_property
    def _contact_frames(self) -> tuple[pin.Model, tuple[int, ...]]:
        """A copy of the hand's model with an OP_FRAME ``graspin_contact_<i>`` per contact."""
        model = pin.Model(self.hand.model)
        frame_ids = []
        for i, (c, lMc) in enumerate(zip(self.contacts, self._link_placements, strict=True)):
            link_id = self.hand.link_frame_id(c.link)
            link = model.frames[link_id]
            frame = pin.Frame(
                f"graspin_contact_{i}",
                link.parentJoint,
                link_id,
                link.placement * lMc,
                pin.FrameType.OP_FRAME,
            )
            frame_ids.append(model.addFrame(frame, False))
        return model, tuple(frame_ids)

    @property
    def model(self) -> pin.Model:
        """The hand's Pinocchio model with a frame per contact (:attr:`frame_ids`), a copy."""
        return self._contact_frames[0]

    @property
    def frame_ids(self) -> tuple[int, ...]:
        """The frame ids of the contacts in :attr:`model`, in order."""
        return self._contact_frames[1]

    @cached_property
    def data(self) -> pin.Data:
        """Data of :attr:`model` at q: joint Jacobians and frame placements computed."""
        data = self.model.createData()
        pin.computeJointJacobians(self.model, data, self.q)
        pin.updateFramePlacements(self.model, data)
        return data

    def _grasp_matrix(self) -> np.ndarray:
        blocks = [
            wrench_transform(c.rotation, c.point - self.object_origin) @ c.model.selection.T
            for c in self.contacts
        ]
        return np.hstack(blocks)

    def _hand_jacobian(self) -> np.ndarray:
        rows = []
        for c, Jf in zip(self.contacts, self.frame_jacobians):
            R = c.rotation
            local = np.vstack([R.T @ Jf[:3], R.T @ Jf[3:]])
            rows.append(c.model.selection @ local)
        return np.vstack(rows)

    # -- derived data -----------------------------------------------------------------------
    @property
    def contact_blocks(self) -> tuple[tuple[Contact, slice], ...]:
        """Each contact with its slice of the columns of :attr:`G` (rows of :attr:`J`)."""
        return tuple(zip(self.contacts, self.slices))

    @cached_property
    def compliance(self) -> np.ndarray:
        """Block-diagonal contact compliance [Kc]⁻¹ of shape (nc, nc); zero blocks are rigid."""
        C = np.zeros((self.nc, self.nc))
        for c, s in self.contact_blocks:
            C[s, s] = c.model.compliance()
        return readonly(C)

    @cached_property
    def rigid_components(self) -> np.ndarray:
        """Boolean mask of shape (nc,): the components of rigid contacts."""
        mask = np.zeros(self.nc, dtype=bool)
        for c, s in self.contact_blocks:
            mask[s] = c.model.is_rigid
        return readonly(mask)

    @cached_property
    def kinematic_hessians(self) -> np.ndarray:
        """Frame kinematic Hessians of the contact frames, shape (k, 6, nv, nv).

        H[i, :, a, b] = ∂J_i[:, a]/∂q_b, base-aligned axes (LOCAL_WORLD_ALIGNED). From the
        Hessians of the contacts' links (Pinocchio's, on the hand's model): the contact point
        p sits at r = p − p_l on link l, so J_p = [J_l + ω × r; ω] per column and
        ∂(ω_a × r)/∂q_b = (∂ω_a/∂q_b) × r + ω_a × (ω_b × r) (r turns with the link); equal to
        Pinocchio's Hessians of frames added at the points (tests/test_grasp_kinematics.py).
        """
        model = self.hand.model
        data = _kinematics_data(model)  # this thread's, shared with other grasps: recomputed
        pin.computeJointJacobians(model, data, self.q)
        pin.updateFramePlacements(model, data)
        pin.computeJointKinematicHessians(model, data, self.q)
        links = [self.hand.link_frame_id(c.link) for c in self.contacts]
        # (k, 6, nv, nv), C-ordered (pin 4.1 returns Fortran-ordered arrays here)
        H = np.stack([frame_kinematic_hessian(model, data, link) for link in links])
        r = np.array(
            [c.point - data.oMf[link].translation for c, link in zip(self.contacts, links)]
        )
        r = r[:, :, None]  # (k, 3, 1): each contact's arm from its link's origin
        w = self.frame_jacobians[:, 3:]  # ω_a (k, 3, nv)
        dw = H[:, 3:]  # ∂ω_a/∂q_b (k, 3, nv, nv)
        # ω_b × r (k, 3, nv), then both terms, component by component, all contacts at once
        # (each NumPy call costs more than this arithmetic)
        u = np.stack(
            [
                w[:, 1] * r[:, 2] - w[:, 2] * r[:, 1],
                w[:, 2] * r[:, 0] - w[:, 0] * r[:, 2],
                w[:, 0] * r[:, 1] - w[:, 1] * r[:, 0],
            ],
            axis=1,
        )[:, :, None, :]
        wa, rr = w[:, :, :, None], r[:, :, :, None]
        H[:, 0] += (
            dw[:, 1] * rr[:, 2] - dw[:, 2] * rr[:, 1] + wa[:, 1] * u[:, 2] - wa[:, 2] * u[:, 1]
        )
        H[:, 1] += (
            dw[:, 2] * rr[:, 0] - dw[:, 0] * rr[:, 2] + wa[:, 2] * u[:, 0] - wa[:, 0] * u[:, 2]
        )
        H[:, 2] += (
            dw[:, 0] * rr[:, 1] - dw[:, 1] * rr[:, 0] + wa[:, 0] * u[:, 1] - wa[:, 1] * u[:, 0]
        )
        return readonly(H)

    @property
    def arms(self) -> np.ndarray:
        """Vectors from O to each contact point [m], shape (k, 3)."""
        return np.array([c.point - self.object_origin for c in self.contacts])

    @property
    def link_size(self) -> float:
        """A length scale of the grasp [m]: the largest distance from O to a contact (≥ 1 mm)."""
        return max(float(np.max(np.linalg.norm(self.arms, axis=1))), MIN_LINK_SIZE)

    # -- forces -----------------------------------------------------------------------------
    def contact_forces(
        self,
        forces: ArrayLike,
        *,
        external_wrench: ArrayLike | None = None,
        balance_tol: float = DEFAULT_BALANCE_TOL,
        project: bool = False,
    ) -> np.ndarray:
        """Check contact forces (shape (nc,)) against the grasp: length, balance and pressing.

        The forces with ``external_wrench`` (applied to the object by the world, [N; N·m] about
        O) must sum to zero: ‖G f + W_ext‖ ≤ balance_tol · scale, with scale the sum of the
        force magnitudes (times the grasp size for moments). Forces rounded by hand (points and
        normals typed to a few digits) may miss that by more than the default 1e-6: raise
        ``balance_tol``, or pass ``project=True`` to replace f by the nearest balanced forces,
        f − G⁺(G f + W_ext) (the least-norm change, in the mixed units of f), which draws a
        GraspinWarning giving the size of the change.

        The n component of a pressing force is negative (n is the object's outward normal;
        f_n = −f·n ≥ 0). A contact pulling instead of pressing (f_n < 0) draws a GraspinWarning:
        the linearisation treats it as bilateral. Forces outside a contact's friction cone
        (used friction α > 1, Cutkosky & Wright, Section 2.1) draw a GraspinWarning naming the
        contacts and their α: such a contact slips, while the stiffness assumes it sticks.

        Args:
            forces: the contact forces (nc,) [N, N·m], columns of :attr:`G`.
            external_wrench: the wrench the world applies to the object [N; N·m about O].
            balance_tol: relative tolerance of the balance check, finite and > 0.
            project: project the forces onto the balanced set first.

        Returns:
            The forces (projected with ``project``) as a read-only array of shape (nc,).

        Raises:
            InvalidInputError: wrong length, NaN, or a bad ``balance_tol``.
            UnbalancedForcesError: the net wrench is not zero; it gives the residual. With
                ``project`` only when no change of the forces balances the wrench.
        """
        balance_tol = positive("balance_tol", balance_tol)
        if not isinstance(project, (bool, np.bool_)):
            raise InvalidInputError(f"project must be True or False, got {project!r}")
        f = finite_array("contact forces", forces)
        if f.shape != (self.nc,):
            raise InvalidInputError(
                f"contact forces must have {self.nc} components (the columns of grasp.G: "
                f"{self.component_labels()}), got shape {f.shape}"
            )
        w_ext = (
            np.zeros(6)
            if external_wrench is None
            else finite_array("external_wrench", external_wrench, (6,))
        )
        if project:
            f = self._project_balanced(f, w_ext)
        residual, scale_f, scale_m = balance_residual(self.G, f, w_ext, self.link_size)
        if not forces_balance(residual, scale_f, scale_m, balance_tol):
            hint = (
                "no change of the contact forces removes it (the grasp cannot resist it)"
                if project
                else "raise balance_tol or project the forces onto the balanced set"
            )
            raise UnbalancedForcesError(
                "contact forces do not balance the object: net wrench G f + W_ext = "
                f"{np.array2string(residual, precision=4)} [N; N·m], expected zero within "
                f"{balance_tol:g} relative; {hint}",
                residual,
            )
        outside = []
        for i, (c, s) in enumerate(self.contact_blocks):
            normal_force = -f[s][2]  # f_n = −f·n: the frame's n is the object's outward normal
            if normal_force < pulling_threshold(scale_f, balance_tol):
                warnings.warn(
                    f"contact {i} on {c.link!r} pulls the object (f_n = {normal_force:.6g} N "
                    "< 0); it is treated as a bilateral contact (is its normal the object's "
                    "outward normal?)",
                    GraspinWarning,
                    stacklevel=caller_stacklevel(),
                )
                continue
            alpha = friction_used(c.model, f[s])
            if alpha > 1 + FRICTION_TOL:
                outside.append(f"contact {i} on {c.link!r} (alpha = {alpha:.4g})")
        if outside:
            warnings.warn(
                "contact forces lie outside the friction cone (used friction alpha > 1) at "
                f"{', '.join(outside)}: those contacts would slip, while the stiffness and "
                "is_stable assume that they stick",
                GraspinWarning,
                stacklevel=caller_stacklevel(),
            )
        return readonly(f)

    def _project_balanced(self, f: np.ndarray, w_ext: np.ndarray) -> np.ndarray:
        """F − G⁺(G f + W_ext): the balanced forces nearest f; warns with the change [N, N·m]."""
        change = -np.linalg.lstsq(self.G, self.G @ f + w_ext, rcond=None)[0]
        size = float(np.linalg.norm(change))
        if size > 1e-12 * max(float(np.linalg.norm(f)), float(np.linalg.norm(w_ext)), TINY):
            j = int(np.argmax(np.abs(change)))
            warnings.warn(
                f"contact forces projected onto the balanced set: changed by {size:.3g} "
                f"(norm of the change [N, N·m]; largest {change[j]:+.3g} at "
                f"{self.component_labels()[j]})",
                GraspinWarning,
                stacklevel=caller_stacklevel(),
            )
        return f + change

    def wrench(self, forces: ArrayLike) -> np.ndarray:
        """W = G f [N; N·m], the wrench the contact forces apply to the object about O."""
        return self.G @ finite_array("contact forces", forces, (self.nc,))

    def joint_torques(self, forces: ArrayLike) -> np.ndarray:
        """τ = Jᵗ f [N·m or N], the joint torques that hold the contact forces f, shape (nv,)."""
        return self.J.T @ finite_array("contact forces", forces, (self.nc,))

    def component_labels(self) -> list[str]:
        """A label per column of G, e.g. 'c0.f_n'."""
        return [
            f"c{i}.{name}" for i, c in enumerate(self.contacts) for name in c.model.component_names
        ]

    # -- stiffness ---------------------------------------------------------------------------
    # The one analysis a Grasp offers itself (grasp.stiffness(forces, ...)); the others take
    # the grasp as their argument. As a class attribute the function is the method, so its
    # warnings point at the caller's line either way.
    stiffness = grasp_stiffness

    def __repr__(self) -> str:
        links = [c.link for c in self.contacts]
        return f"Grasp({self.hand!r}, contacts={links}, nc={self.nc})"


_local = threading.local()
_DATA_PER_THREAD = 8  # models whose Data a thread keeps (a Data costs more than the kinematics)


def _kinematics_data(model: pin.Model) -> pin.Data:
    """A Data of ``model`` for this thread's Grasp constructions, reused (not shared by threads).

    Kept for the last few models; made anew when the model's size changed (frames added).
    """
    cache = getattr(_local, "data", None)
    if cache is None:
        cache = _local.data = OrderedDict()
    key = id(model)
    entry = cache.get(key)
    if entry is None or entry[0] is not model or entry[2] != (model.nframes, model.njoints):
        entry = (model, model.createData(), (model.nframes, model.njoints))
        cache[key] = entry
        if len(cache) > _DATA_PER_THREAD:
            cache.popitem(last=False)
    cache.move_to_end(key)
    return entry[1]


_ACTUATIONS_KEPT = 16  # Kq of hands without couplings and synergies whose checks are kept
_actuations: OrderedDict[tuple, tuple] = OrderedDict()
_actuations_lock = ForkSafeLock()


def _actuation_key(hand: Hand, joint_stiffness: ArrayLike) -> tuple | None:
    """Kq's value as given (shape and bytes) with the hand; None unless a plain number or array.

    Only a float, an int or a numeric array is kept: a string or a bool (which NumPy would
    read as a number) must meet the checks, which refuse it, every time.
    """
    if type(joint_stiffness) in (float, int):
        array = np.asarray(joint_stiffness, dtype=float)
    elif type(joint_stiffness) is np.ndarray and joint_stiffness.dtype.kind in "fiu":
        array = joint_stiffness.astype(float)
    else:
        return None  # lists and the rest: checked each time
    return (id(hand), array.shape, array.tobytes())


def _plain_actuation(hand: Hand, joint_stiffness: ArrayLike) -> tuple | None:
    """(Kq, actuation) of an earlier grasp on ``hand`` given the same Kq, or None.

    Only checks that passed are kept: both depend on the hand and Kq's value alone (no
    couplings, no synergies), and both are read-only, so grasps share them. A Kq that fails
    the checks is checked, and refused, each time.
    """
    key = _actuation_key(hand, joint_stiffness)
    if key is None:
        return None
    with _actuations_lock:
        entry = _actuations.get(key)
        if entry is None or entry[0] is not hand:
            return None
        _actuations.move_to_end(key)
        return entry[1:]


def _keep_plain_actuation(hand: Hand, joint_stiffness: ArrayLike, Kq, act) -> None:
    key = _actuation_key(hand, joint_stiffness)
    if key is None:
        return
    with _actuations_lock:
        _actuations[key] = (hand, Kq, act)  # the hand held: its id stays its own
        while len(_actuations) > _ACTUATIONS_KEPT:
            _actuations.popitem(last=False)


def _check_duplicates(contacts: Sequence[Contact]) -> None:
    """Refuse two contacts on the same link at the same point: their springs would add up."""
    for j, b in enumerate(contacts):
        for i, a in enumerate(contacts[:j]):
            if a.link == b.link and np.linalg.norm(a.point - b.point) <= DUPLICATE_TOLERANCE:
                raise InvalidInputError(
                    f"contacts {i} and {j} are both on link {a.link!r} at {a.point.tolist()} "
                    "[m]: a duplicate contact (its stiffness would count twice); give each "
                    "contact once"
                )


def _check_normals(contacts: Sequence[Contact]) -> None:
    """Warn about normals that point into the object rather than out of it.

    The centroid c of the contact points lies in the convex hull of the object's surface, so
    on a convex object every outward normal satisfies n·(p − c) ≥ 0. A normal with
    n·(p − c) < 0 points toward the other contacts, into the object: most likely flipped (the
    finger would pull where it should press). A concave contact site can also do that, hence a
    warning rather than an error.
    """
    if len(contacts) < 2:
        return
    # a few contacts: Python floats cost less than NumPy calls
    pts = [c.point.tolist() for c in contacts]
    k = len(pts)
    cx = cy = cz = 0.0
    for x, y, z in pts:
        cx, cy, cz = cx + x, cy + y, cz + z
    cx, cy, cz = cx / k, cy / k, cz / k
    arms = [(x - cx, y - cy, z - cz) for x, y, z in pts]
    size = max(math.sqrt(max(a[0] * a[0] + a[1] * a[1] + a[2] * a[2] for a in arms)), TINY)
    reach = [  # n·(p − c)
        n[0] * a[0] + n[1] * a[1] + n[2] * a[2]
        for n, a in zip((c.normal.tolist() for c in contacts), arms, strict=True)
    ]
    limit = -NORMAL_TOLERANCE * size
    if min(reach) >= limit:
        return
    inward = [
        f"contact {i} on {c.link!r} (n·(p − c) = {reach[i]:.3g} m)"
        for i, c in enumerate(contacts)
        if reach[i] < limit
    ]
    if inward:
        warnings.warn(
            f"contact normals point toward the centroid c of the contact points at "
            f"{', '.join(inward)}: expected the object's outward normals (the finger presses "
            "along -normal); flipped normals make pressing forces pull. Ignore this only for "
            "a concave contact site",
            GraspinWarning,
            stacklevel=3,
        )
