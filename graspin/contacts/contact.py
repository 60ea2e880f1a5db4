"""A contact between a finger link and the object, given at the grasp configuration."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from graspin.contacts.models import ContactModel
from graspin.exceptions import InvalidInputError
from graspin.spatial import frame_from_normal
from graspin.validation import finite_array, readonly, unit_vector


@dataclass(frozen=True)
class Contact:
    """A contact on ``link`` at ``point`` with the object's outward ``normal``.

    Args:
        link: name of the finger link that touches the object.
        point: contact point [m] in the hand's base frame at the grasp configuration, shape (3,).
        normal: outward normal of the object surface at the point (base frame), shape (3,);
            the finger presses along -normal. Normalised here.
        model: the contact model (:class:`PointContact`, :class:`SoftFinger`, ...).
        tangent: optional direction of the frame's first axis l; by default a deterministic
            choice (see :func:`graspin.spatial.frame_from_normal`).

    Attributes:
        rotation: the contact frame [l m n] (columns) in base axes, of shape (3, 3).
    """

    link: str
    point: np.ndarray
    normal: np.ndarray
    model: ContactModel
    tangent: np.ndarray | None = None
    rotation: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.link, str):
            raise InvalidInputError(f"contact link must be a link name, got {self.link!r}")
        if not isinstance(self.model, ContactModel):
            raise InvalidInputError(
                f"contact model must be a graspin contact model (PointContact, SoftFinger, "
                f"PlanarContact, ...), got {self.model!r}"
            )
        point = readonly(finite_array(f"contact point on {self.link!r}", self.point, (3,)))
        normal = readonly(unit_vector(f"contact normal on {self.link!r}", self.normal))
        tangent = None
        if self.tangent is not None:
            tangent = finite_array(f"contact tangent on {self.link!r}", self.tangent, (3,))
            if np.linalg.norm(np.cross(tangent, normal)) < 1e-9 * max(np.linalg.norm(tangent), 1):
                raise InvalidInputError(
                    f"contact tangent on {self.link!r} must not be parallel to the normal, "
                    f"got {tangent.tolist()}"
                )
        object.__setattr__(self, "point", point)
        object.__setattr__(self, "normal", normal)
        object.__setattr__(self, "tangent", tangent)
        object.__setattr__(self, "rotation", readonly(frame_from_normal(normal, tangent)))

    @property
    def size(self) -> int:
        """Number of components this contact transmits."""
        return self.model.size
