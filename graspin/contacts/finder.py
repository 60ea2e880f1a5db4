"""Contacts found from geometry: where each fingertip's collision shape touches the object.

For a hand at a configuration q and an object shape (:mod:`graspin.contacts.shapes`) placed in the
hand's base frame, :func:`find_contacts` takes each chosen fingertip link's collision
primitives (the hand's geometry model, whatever its source), computes their signed distance to
the object with coal, and returns, for each fingertip that touches, the contact point on the
object's surface, the object's outward normal and the curvatures of both surfaces there, so
that contact points need not be computed by hand.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin

from graspin.contacts.contact import Contact
from graspin.contacts.models import ContactModel
from graspin.contacts.shapes import Box, Capsule, Cylinder, Shape, Sphere
from graspin.exceptions import (
    ContactGapError,
    GraspinWarning,
    InvalidInputError,
    UnknownNameError,
)
from graspin.hands.hand import Hand
from graspin.validation import finite_array, positive, readonly

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class FoundContact:
    """A fingertip's contact with the object, found from geometry.

    Attributes:
        contact: the :class:`graspin.Contact` (link, point on the object's surface [m], the
            object's outward normal, the contact model), ready for a :class:`graspin.Grasp`.
        gap: signed distance [m] between the fingertip and the object (negative: penetration),
            within the tolerance.
        object_curvature: curvature matrix (2, 2) [1/m] of the object's surface in the contact
            frame's (l, m) axes, convex positive (a sphere of radius r: I/r); None on an edge
            or a corner, where the surface has no tangent plane.
        finger_curvature: the same for the fingertip's surface at its nearest point.
        finger_point: the fingertip surface's nearest point [m] (3,), base frame.
    """

    contact: Contact
    gap: float
    object_curvature: np.ndarray | None
    finger_curvature: np.ndarray | None
    finger_point: np.ndarray

    @property
    def link(self) -> str:
        """The fingertip link."""
        return self.contact.link


def find_contacts(
    hand: Hand,
    q: ArrayLike,
    obj: Shape,
    *,
    model: ContactModel | Mapping[str, ContactModel],
    tips: Sequence[str] | None = None,
    tolerance: float = 1e-3,
    tip_shapes: Mapping[str, Shape] | None = None,
) -> list[FoundContact]:
    """Find where the fingertips touch the object at configuration ``q``.

    Each fingertip link's collision primitives (spheres, boxes, cylinders, capsules of the hand's
    geometry model, from URDF or MJCF; meshes are not supported) are placed by forward
    kinematics; coal gives the signed distance of each to
    ``obj`` and the nearest points. The link's nearest primitive makes the contact: its point is
    the nearest point on the object's surface, its normal the object's outward normal there.

    Args:
        hand: the hand.
        q: joint configuration (nq,).
        obj: the object's shape, posed in the hand's base frame.
        model: the contact model of every contact, or a mapping fingertip link -> model.
        tips: the fingertip links that must touch the object; by default every finger's tip,
            of which those farther than ``tolerance`` from the object are left out (logged).
        tolerance: largest gap or penetration [m] still counted as touching.
        tip_shapes: optional fingertip shapes, link -> :class:`graspin.contacts.shapes.Shape` posed
        in
            the link's frame, used instead of the link's collision geometry (for links
            with meshes or none, e.g. ``Sphere(0.01)`` at the link origin).

    Returns:
        One :class:`FoundContact` per touching fingertip, in the order of ``tips`` (or of
        ``hand.fingers``).

    Raises:
        ContactGapError: a fingertip named in ``tips`` does not touch (gap beyond
            ``tolerance``), any fingertip penetrates the object deeper than ``tolerance``, or no
            fingertip touches the object at all; it names each fingertip and its gap [m].
        UnknownNameError: a tip is not a link of the hand.
        InvalidInputError: a bad ``q``, tolerance or model, or a tip without primitive
            collision geometry.

    Warns:
        GraspinWarning: a contact on an edge or corner of the object, whose normal is then taken
            along the line between the nearest points.
    """
    if not isinstance(hand, Hand):
        raise InvalidInputError(f"hand must be a graspin.Hand, got {hand!r}")
    if not isinstance(obj, Shape):
        raise InvalidInputError(
            f"obj must be a graspin object shape (Sphere, Box, Cylinder, Capsule), got {obj!r}"
        )
    q = finite_array("joint configuration q", q, (hand.nq,))
    tolerance = positive("tolerance [m]", tolerance)
    required = tips is not None
    links = [f.tip for f in hand.fingers] if tips is None else list(tips)
    if not links:
        raise InvalidInputError("tips must name at least one fingertip link, got none")
    for link in links:
        if link not in hand.links:
            raise UnknownNameError("link", link, hand.links)
    models = _models(model, links)
    tip_shapes = checked_tip_shapes(hand, tip_shapes)

    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    obj_geometry, obj_transform = obj.coal_geometry(), obj.coal_transform()

    found, gaps = [], {}
    for link in links:
        oMl = data.oMf[hand.link_frame_id(link)].homogeneous
        gap, finger_point, object_point, direction, finger_shape = min(
            (
                _signed_distance(shape, obj_geometry, obj_transform) + (shape,)
                for shape in (
                    [tip_shapes[link].moved(oMl)]
                    if link in tip_shapes
                    else _link_shapes(hand, link, oMl)
                )
            ),
            key=lambda result: result[0],
        )
        gaps[link] = gap
        if abs(gap) > tolerance:
            continue
        normal, S_object = obj.surface(object_point)
        if normal is None:
            warnings.warn(
                f"fingertip {link!r} touches an edge or corner of the object at "
                f"{object_point.tolist()} [m]; its normal is taken along the line between the "
                "nearest points and its curvature is undefined",
                GraspinWarning,
                stacklevel=2,
            )
            normal = direction
        contact = Contact(link, object_point, normal, models[link])
        _, S_finger = finger_shape.surface(finger_point)
        found.append(
            FoundContact(
                contact=contact,
                gap=gap,
                object_curvature=_in_contact_frame(S_object, contact.rotation),
                finger_curvature=_in_contact_frame(S_finger, contact.rotation),
                finger_point=readonly(finger_point),
            )
        )

    listing = ", ".join(f"{link!r}: {gap:.6g} m" for link, gap in gaps.items())
    bad = {
        link: gap
        for link, gap in gaps.items()
        if gap < -tolerance or (required and gap > tolerance)
    }
    if bad:
        what = ", ".join(
            f"{link!r} {'penetrates' if gap < 0 else 'misses'} it by {abs(gap):.6g} m"
            for link, gap in bad.items()
        )
        raise ContactGapError(
            f"fingertips do not touch the object within {tolerance:g} m: {what} "
            f"(signed gaps, negative for penetration: {listing})",
            bad,
            tolerance,
        )
    if not found:
        raise ContactGapError(
            f"no fingertip touches the object within {tolerance:g} m (signed gaps, negative "
            f"for penetration: {listing}); move the object or the fingers",
            gaps,
            tolerance,
        )
    skipped = [link for link in links if link not in {f.link for f in found}]
    if skipped:
        logger.info("fingertips not touching the object: %s", skipped)
    return found


def checked_tip_shapes(hand: Hand, tip_shapes: Mapping[str, Shape] | None) -> dict[str, Shape]:
    """``tip_shapes`` checked: a mapping link of ``hand`` -> graspin shape; None gives {}."""
    if tip_shapes is None:
        return {}
    if not isinstance(tip_shapes, Mapping):
        raise InvalidInputError(
            f"tip_shapes must be a mapping link -> shape (e.g. {{'tip': Sphere(0.01)}}), "
            f"got {tip_shapes!r}"
        )
    for link, shape in tip_shapes.items():
        if link not in hand.links:
            raise UnknownNameError("link", link, hand.links)
        if not isinstance(shape, Shape):
            raise InvalidInputError(
                f"tip_shapes[{link!r}] must be a graspin object shape, got {shape!r}"
            )
    return dict(tip_shapes)


def _models(model, links) -> dict[str, ContactModel]:
    if isinstance(model, ContactModel):
        return dict.fromkeys(links, model)
    if isinstance(model, Mapping):
        missing = [link for link in links if link not in model]
        if missing:
            raise InvalidInputError(f"model has no contact model for fingertips {missing}")
        for link in links:
            if not isinstance(model[link], ContactModel):
                raise InvalidInputError(
                    f"model for {link!r} must be a graspin contact model, got {model[link]!r}"
                )
        return {link: model[link] for link in links}
    raise InvalidInputError(
        f"model must be a graspin contact model (e.g. PointContact(mu)) or a mapping "
        f"fingertip link -> model, got {model!r}"
    )


def _link_shapes(hand: Hand, link: str, oMl: np.ndarray) -> list[Shape]:
    geometry = hand.link_geometry(link)
    if not geometry:
        raise InvalidInputError(
            f"fingertip link {link!r} has no collision geometry in {hand.path.name} (meshes "
            "are not read); give its shape in tip_shapes, e.g. {link: Sphere(radius)}"
        )
    return [shape_from_coal(name, g, pose, link).moved(oMl) for name, g, pose in geometry]


def shape_from_coal(
    name: str, geometry: coal.CollisionGeometry, pose: np.ndarray, link: str = "?"
) -> Shape:
    """The :class:`graspin.contacts.shapes.Shape` of a coal primitive placed at ``pose`` (4×4).

    Raises:
        InvalidInputError: not a sphere, box, cylinder or capsule (e.g. a mesh).
    """
    # coal keeps half sizes; graspin's shapes (like URDF) take full lengths
    if isinstance(geometry, coal.Sphere):
        return Sphere(float(geometry.radius), pose=pose)
    if isinstance(geometry, coal.Box):
        return Box(tuple(2.0 * np.asarray(geometry.halfSide, dtype=float)), pose=pose)
    if isinstance(geometry, coal.Cylinder):
        return Cylinder(float(geometry.radius), 2.0 * float(geometry.halfLength), pose=pose)
    if isinstance(geometry, coal.Capsule):
        return Capsule(float(geometry.radius), 2.0 * float(geometry.halfLength), pose=pose)
    raise InvalidInputError(
        f"fingertip link {link!r}: collision geometry {name!r} is a {type(geometry).__name__}; "
        "graspin finds contacts on spheres, boxes, cylinders and capsules only; give its "
        "shape in tip_shapes instead"
    )


def _signed_distance(shape: Shape, obj_geometry, obj_transform):
    """Signed distance [m], nearest points on shape and object, unit normal object → shape."""
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    gap = coal.distance(
        shape.coal_geometry(), shape.coal_transform(), obj_geometry, obj_transform, request, result
    )
    # coal's normal points from the first shape (the fingertip) to the second (the object);
    # the object's outward normal toward the fingertip is its negative.
    direction = -np.array(result.normal, dtype=float)
    return (
        float(gap),
        np.array(result.getNearestPoint1(), dtype=float),
        np.array(result.getNearestPoint2(), dtype=float),
        direction / np.linalg.norm(direction),
    )


def _in_contact_frame(S: np.ndarray | None, rotation: np.ndarray) -> np.ndarray | None:
    """The (l, m) block of a shape operator (3, 3) in base axes, in the contact frame."""
    if S is None:
        return None
    tangents = rotation[:, :2]
    block = tangents.T @ S @ tangents
    return readonly(0.5 * (block + block.T))
