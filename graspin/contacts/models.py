"""Contact models: which components of force and moment a contact transmits, friction, stiffness.

Components are taken in the contact frame (l, m, n), n the object's outward normal, in the order
``[f_l, f_m, f_n, m_l, m_m, m_n]``. A model's selection matrix [M] is rows of the 6×6 identity;
its ``stiffness`` [Kc] acts on the transmitted components (None: rigid).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar, Self

import numpy as np

from graspin.exceptions import InvalidInputError
from graspin.validation import finite_array, nonnegative, readonly, real_number, spd_matrix

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

COMPONENTS = ("f_l", "f_m", "f_n", "m_l", "m_m", "m_n")


@dataclass(frozen=True)
class ContactModel:
    """Base class of the contact models.

    Attributes:
        mu: Coulomb friction coefficient (tangential force ≤ mu · normal force).
        stiffness: fingertip stiffness [Kc] on the transmitted components, contact-frame order:
            a scalar (k·I), a vector (diagonal) or a matrix; units N/m for forces, N·m/rad for
            moments (N/rad across). None: rigid.
    """

    indices: ClassVar[tuple[int, ...]] = ()
    #: True for models whose contact point moves on the surfaces as the finger rolls.
    rolls: ClassVar[bool] = False
    #: True for models whose moment about the normal holds the relative spin at the velocity
    #: level, n · (ω_finger − ω_object) = 0 with n turning with the object: not integrable, so
    #: a torsion preload makes K non-symmetric (docs/contact_models.md).
    spins: ClassVar[bool] = False
    #: True for a compliant contact modelled as a stretched zero-length spring between the
    #: finger's and the object's material points (``PointContact(..., spring="zero_length")``).
    zero_length: ClassVar[bool] = False
    mu: float
    stiffness: ArrayLike | None = None
    _stiffness_matrix: np.ndarray | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "mu", nonnegative(f"{type(self).__name__} mu", self.mu))
        matrix = None
        if self.stiffness is not None:
            matrix = readonly(
                spd_matrix(f"{type(self).__name__} stiffness", self.stiffness, self.size, "N/m")
            )
        object.__setattr__(self, "_stiffness_matrix", matrix)

    @property
    def size(self) -> int:
        """Number of transmitted components."""
        return len(self.indices)

    @property
    def selection(self) -> np.ndarray:
        """Selection matrix [M] of shape (size, 6): rows of the identity."""
        return np.eye(6)[list(self.indices)]

    @property
    def is_rigid(self) -> bool:
        """True when the fingertip is rigid (no stiffness given)."""
        return self._stiffness_matrix is None

    @property
    def stiffness_matrix(self) -> np.ndarray | None:
        """[Kc] of shape (size, size), or None for a rigid fingertip."""
        return self._stiffness_matrix

    def compliance(self) -> np.ndarray:
        """[Kc]⁻¹ of shape (size, size); zero for a rigid fingertip."""
        if self._stiffness_matrix is None:
            return np.zeros((self.size, self.size))
        return np.linalg.inv(self._stiffness_matrix)  # Kc is positive definite

    @property
    def component_names(self) -> tuple[str, ...]:
        """Names of the transmitted components, e.g. ('f_l', 'f_m', 'f_n')."""
        return tuple(COMPONENTS[i] for i in self.indices)


#: The physical springs a compliant :class:`PointContact` can be (docs/contact_models.md).
SPRINGS = ("finger", "zero_length")


@dataclass(frozen=True)
class PointContact(ContactModel):
    """Point contact with friction (Cutkosky & Wright's pointed tip): transmits f_l, f_m, f_n.

    Attributes:
        spring: which physical spring a compliant contact is; it changes K only under load.
            ``"finger"`` (default): a pad on the fingertip, its force in the axes of the finger
            link, acting on the object's material point at the contact. ``"zero_length"``: a
            stretched zero-length spring between a material point of the finger and one of the
            object (a physics engine's soft pin), its force along the stretch, its stiffness
            axes those of the contact frame at the grasp configuration. Needs ``stiffness``.
    """

    indices: ClassVar[tuple[int, ...]] = (0, 1, 2)
    spring: str = "finger"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.spring not in SPRINGS:
            raise InvalidInputError(
                f"PointContact spring must be one of {SPRINGS}, got {self.spring!r}"
            )
        if self.spring == "zero_length" and self.stiffness is None:
            raise InvalidInputError(
                "PointContact spring='zero_length' needs the spring's stiffness (3 components); "
                "a rigid contact has no spring"
            )

    @property
    def zero_length(self) -> bool:  # type: ignore[override]
        """True for the zero-length-spring model."""
        return self.spring == "zero_length"


@dataclass(frozen=True)
class SoftFinger(ContactModel):
    """Soft-finger contact: a point contact that also transmits the moment m_n about the normal.

    The torsion m_n acts about the object's normal n (the contact patch lies on the object's
    face, so n turns with the object) and forbids relative spin about it at the velocity level,
    n · (ω_finger − ω_object) = 0 (Murray, Li & Sastry; Mason & Salisbury). That constraint is
    not integrable: under a torsion preload K gets an antisymmetric part, as for rolling.

    Attributes:
        torsion_mu: torsional friction coefficient [m]: ``|m_n| ≤ torsion_mu · f_n``.
    """

    indices: ClassVar[tuple[int, ...]] = (0, 1, 2, 5)
    spins: ClassVar[bool] = True
    torsion_mu: float = 0.0
    stiffness: ArrayLike | None = None

    def __init__(self, mu: float, torsion_mu: float, stiffness: ArrayLike | None = None) -> None:
        object.__setattr__(self, "mu", mu)
        object.__setattr__(self, "torsion_mu", nonnegative("SoftFinger torsion_mu", torsion_mu))
        object.__setattr__(self, "stiffness", stiffness)
        self.__post_init__()


@dataclass(frozen=True)
class PlanarContact(ContactModel):
    """Planar (flat or glued) contact: transmits all six components."""

    indices: ClassVar[tuple[int, ...]] = (0, 1, 2, 3, 4, 5)


class RollingContact(ContactModel):
    """Hard curved tip rolling without slipping on the object (Cutkosky & Wright, Section 4.2).

    Transmits f_l, f_m, f_n; the contact point moves on both surfaces as the finger rolls
    (Montana's contact equations), which adds the rolling terms to the stiffness. The
    fingertip's centre of curvature lies at ``point + finger_radius·normal``, a convex object's
    at ``point − object_radius·normal``.

    Args:
        mu: Coulomb friction coefficient.
        finger_radius: fingertip radius of curvature r_f [m], > 0.
        object_radius: object radius of curvature r_o [m] at the contact, > 0; inf for a flat
            face. A concave object has a negative radius, with ``|r_o| > r_f``.
        stiffness: as for :class:`ContactModel`; a compliant rolling contact keeps the axes of
            the contact frame at the grasp configuration for its force components.

    Attributes:
        finger_curvature: curvature matrix of the fingertip surface (2, 2) [1/m] in the
            contact frame's (l, m) axes; convex toward the object is positive.
        object_curvature: the same for the object surface (convex is positive).
    """

    indices: ClassVar[tuple[int, ...]] = (0, 1, 2)
    rolls: ClassVar[bool] = True

    def __init__(
        self,
        mu: float,
        finger_radius: float,
        object_radius: float = np.inf,
        stiffness: ArrayLike | None = None,
    ) -> None:
        r_f = finite_array("RollingContact finger_radius", finger_radius, ())
        if not r_f > 0:
            raise InvalidInputError(
                f"RollingContact finger_radius must be > 0 [m], got {float(r_f)}; use "
                "PointContact for a pointed fingertip"
            )
        r_o = real_number("RollingContact object_radius", object_radius, infinite=True)
        if r_o == 0 or r_o == -np.inf:
            raise InvalidInputError(
                f"RollingContact object_radius must be non-zero (inf for a flat face) [m], "
                f"got {object_radius}"
            )
        k_o = 0.0 if np.isinf(r_o) else 1.0 / r_o
        self._init(mu, np.eye(2) / float(r_f), k_o * np.eye(2), stiffness)
        object.__setattr__(self, "finger_radius", float(r_f))
        object.__setattr__(self, "object_radius", r_o)

    @classmethod
    def from_curvatures(
        cls,
        mu: float,
        finger_curvature: ArrayLike,
        object_curvature: ArrayLike,
        stiffness: ArrayLike | None = None,
    ) -> Self:
        """A rolling contact from the surfaces' curvature matrices (2, 2) [1/m] in (l, m) axes.

        Scalars give isotropic curvatures. Their sum must be positive definite (else the
        contact point is not unique: flat on flat, or an object more concave than the tip).
        """
        self = cls.__new__(cls)
        self._init(
            mu,
            _curvature("finger_curvature", finger_curvature),
            _curvature("object_curvature", object_curvature),
            stiffness,
        )
        object.__setattr__(self, "finger_radius", None)
        object.__setattr__(self, "object_radius", None)
        return self

    def _init(
        self,
        mu: float,
        finger_curvature: np.ndarray,
        object_curvature: np.ndarray,
        stiffness: ArrayLike | None,
    ) -> None:
        object.__setattr__(self, "mu", mu)
        object.__setattr__(self, "stiffness", stiffness)
        self.__post_init__()
        total = finger_curvature + object_curvature
        if np.linalg.eigvalsh(total)[0] <= 0:
            raise InvalidInputError(
                "RollingContact: finger plus object curvature must be positive definite, got "
                f"{total.tolist()} [1/m]: flat on flat or an object more concave than the "
                "fingertip has no unique contact point"
            )
        object.__setattr__(self, "finger_curvature", readonly(finger_curvature))
        object.__setattr__(self, "object_curvature", readonly(object_curvature))

    def __repr__(self) -> str:
        if self.finger_radius is not None:
            return (
                f"{type(self).__name__}(mu={self.mu}, finger_radius={self.finger_radius}, "
                f"object_radius={self.object_radius}, stiffness={self.stiffness!r})"
            )
        return (
            f"RollingContact.from_curvatures(mu={self.mu}, finger_curvature="
            f"{self.finger_curvature.tolist()}, object_curvature="
            f"{self.object_curvature.tolist()}, stiffness={self.stiffness!r})"
        )

    def __eq__(self, other) -> bool:
        return (
            type(other) is type(self)
            and self.mu == other.mu
            and np.array_equal(self.finger_curvature, other.finger_curvature)
            and np.array_equal(self.object_curvature, other.object_curvature)
            and np.array_equal(
                np.asarray(self.stiffness_matrix, dtype=float),
                np.asarray(other.stiffness_matrix, dtype=float),
            )
        )

    __hash__ = None


def _curvature(name: str, value) -> np.ndarray:
    array = finite_array(f"RollingContact {name}", value)
    if array.ndim == 0:
        return float(array) * np.eye(2)
    if array.shape != (2, 2) or not np.allclose(array, array.T):
        raise InvalidInputError(
            f"RollingContact {name} must be a scalar or a symmetric 2x2 matrix [1/m] in the "
            f"contact frame's (l, m) axes, got {array.tolist()}"
        )
    return 0.5 * (array + array.T)


class SoftCurvedContact(RollingContact):
    """Soft curved fingertip (Cutkosky & Wright, Section 4.4): rolling plus the compliance of a pad.

    The forces are transmitted as by :class:`RollingContact`, the contact point moving as the
    finger rolls; the pad also resists the relative rotation of finger and object with its
    bending and torsional stiffness, so all six components are transmitted. Small fingertips
    with small pads tend to the pointed contact; large radii with large pads to the planar one
    (Figure 6-1).

    Args:
        mu: Coulomb friction coefficient.
        finger_radius: fingertip radius of curvature r_f [m].
        stiffness: the pad's stiffness [Kc], 6 components (e.g.
            :meth:`graspin.contacts.soft_pad.SoftPad.stiffness_matrix`); required.
        object_radius: object radius of curvature [m]; inf for a flat face.
        torsion_mu: torsional friction coefficient [m] for the friction cones.
    """

    indices: ClassVar[tuple[int, ...]] = (0, 1, 2, 3, 4, 5)

    def __init__(
        self,
        mu: float,
        finger_radius: float,
        stiffness: ArrayLike,
        object_radius: float = np.inf,
        torsion_mu: float = 0.0,
    ) -> None:
        if stiffness is None:
            raise InvalidInputError(
                "SoftCurvedContact needs the pad's stiffness (6 components); use "
                "RollingContact for a hard curved fingertip"
            )
        object.__setattr__(
            self, "torsion_mu", nonnegative("SoftCurvedContact torsion_mu", torsion_mu)
        )
        super().__init__(mu, finger_radius, object_radius, stiffness)
