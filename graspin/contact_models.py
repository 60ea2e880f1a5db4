"""Contact models: which components of force and moment a contact transmits, friction, stiffness.

Components are taken in the contact frame (l, m, n), n the object's outward normal, in the order
``[f_l, f_m, f_n, m_l, m_m, m_n]``. A model's selection matrix [M] is rows of the 6×6 identity;
its ``stiffness`` [Kc] acts on the transmitted components (None: rigid).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from graspin.validation import nonnegative, readonly, spd_matrix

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
    mu: float
    stiffness: object = None
    _stiffness_matrix: np.ndarray | None = field(init=False, repr=False, compare=False)

    def __post_init__(self):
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


@dataclass(frozen=True)
class PointContact(ContactModel):
    """Point contact with friction (the seed's pointed fingertip): transmits f_l, f_m, f_n."""

    indices: ClassVar[tuple[int, ...]] = (0, 1, 2)


@dataclass(frozen=True)
class SoftFinger(ContactModel):
    """Soft-finger contact: a point contact that also transmits the moment m_n about the normal.

    Attributes:
        torsion_mu: torsional friction coefficient [m]: |m_n| ≤ torsion_mu · f_n.
    """

    indices: ClassVar[tuple[int, ...]] = (0, 1, 2, 5)
    torsion_mu: float = 0.0
    stiffness: object = None

    def __init__(self, mu: float, torsion_mu: float, stiffness=None):
        object.__setattr__(self, "mu", mu)
        object.__setattr__(self, "torsion_mu", nonnegative("SoftFinger torsion_mu", torsion_mu))
        object.__setattr__(self, "stiffness", stiffness)
        self.__post_init__()


@dataclass(frozen=True)
class PlanarContact(ContactModel):
    """Planar (flat or glued) contact: transmits all six components."""

    indices: ClassVar[tuple[int, ...]] = (0, 1, 2, 3, 4, 5)
