"""Friction limits of the contact models, exact and linearised (inscribed pyramids).

Components are a contact's transmitted ones, contact-frame order ``[f_l, f_m, f_n, m_l, m_m,
m_n]`` restricted to the model's indices, for the force the finger applies to the object. n is
the object's OUTWARD normal, so a pressing contact has a negative n component and the pressing
force is f_n = −λ_n ≥ 0. The limits, with t = (f_l, f_m):

- point contact (and the force part of the others): Coulomb, ‖t‖ ≤ μ f_n. Linearised by the
  pyramid inscribed in that cone with ``facets`` faces: facet k has outward normal
  d_k = (cos 2πk/N, sin 2πk/N) in the tangent plane and reads d_k·t ≤ μ cos(π/N) f_n, so its
  edges lie on the cone (the apothem of the inscribed N-gon is μ f_n cos(π/N)); facet 0 faces
  +l, so for N divisible by 4 a force purely along l or m is limited to μ cos(π/N) f_n.
- soft finger: also |m_n| ≤ torsion_mu · f_n, decoupled from the tangential limit. The real
  limit surface couples them (a contact using all its tangential friction has no torsional
  friction left), so the decoupled box is not conservative when both are large.
- planar contact: the force part as above. m_n is bounded by ``torsion_mu`` and m_l, m_m by
  the rule that the centre of pressure stays in a rectangular patch of half-sizes (a along l,
  b along m): |m_m| ≤ a f_n, |m_l| ≤ b f_n, both only when given (:class:`PlanarLimits`);
  otherwise those moments are unbounded (a glued or large flat contact).

A cone is given by a matrix Φ with Φ λ ≤ 0 inside (homogeneous), rows labelled.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from graspin.contacts.models import ContactModel, PlanarContact, SoftFinger
from graspin.exceptions import InvalidInputError
from graspin.validation import nonnegative, readonly

#: Position of f_l, f_m, f_n, m_l, m_m, m_n among the full six components.
_FL, _FM, _FN, _ML, _MM, _MN = range(6)


@dataclass(frozen=True)
class PlanarLimits:
    """Moment limits of planar contacts (which have no friction data beyond μ).

    Attributes:
        torsion_mu: ``|m_n| ≤ torsion_mu · f_n`` [m]; None: unbounded.
        half_sizes: (a, b) [m], half-sizes of a rectangular contact patch along l and m; the
            centre of pressure stays in it: ``|m_m| ≤ a f_n``, ``|m_l| ≤ b f_n``. None:
            unbounded.
    """

    torsion_mu: float | None = None
    half_sizes: tuple[float, float] | None = None

    def __post_init__(self):
        if self.torsion_mu is not None:
            object.__setattr__(
                self, "torsion_mu", nonnegative("PlanarLimits torsion_mu", self.torsion_mu)
            )
        if self.half_sizes is not None:
            a, b = (nonnegative("PlanarLimits half_sizes", v) for v in self.half_sizes)
            object.__setattr__(self, "half_sizes", (a, b))


@dataclass(frozen=True)
class FrictionCone:
    """A linearised friction cone of one contact: Φ λ ≤ 0 inside.

    Attributes:
        matrix: Φ of shape (rows, size) on the contact's transmitted components.
        labels: one label per row, e.g. "facet 3", "torsion +", "tilt m_l -".
        normal_row: the row (size,) with normal_row @ λ = f_n, the pressing force [N].
    """

    matrix: np.ndarray
    labels: tuple[str, ...]
    normal_row: np.ndarray


def normal_force(model: ContactModel, components: ArrayLike) -> float:
    """The pressing normal force f_n = −λ_n [N] of a contact's components (size,)."""
    return -float(np.asarray(components)[model.indices.index(_FN)])


def linearized_cone(
    model: ContactModel,
    *,
    facets: int = 8,
    planar: PlanarLimits | None = None,
    friction_scale: float = 1.0,
) -> FrictionCone:
    """The inscribed friction pyramid (and moment limits) of ``model``; see the module text.

    Args:
        model: the contact model.
        facets: number N ≥ 3 of faces of the pyramid.
        planar: moment limits used for :class:`PlanarContact` models.
        friction_scale: factor s in (0, 1] on μ and torsion_mu (not on the patch sizes): the
            cone of s·μ leaves a friction margin of at least 1 − s.
    """
    friction_scale = check_friction_scale(friction_scale)
    facets = check_facets(facets)
    pos = {c: i for i, c in enumerate(model.indices)}
    size = model.size
    rows, labels = [], []

    def row(entries):
        r = np.zeros(size)
        for comp, value in entries.items():
            r[pos[comp]] = value
        return r

    # d_k·t ≤ μ cos(π/N) f_n  with f_n = −λ_n  ⇔  d_k·t + μ cos(π/N) λ_n ≤ 0
    apothem = friction_scale * model.mu * np.cos(np.pi / facets)
    for k in range(facets):
        angle = 2 * np.pi * k / facets
        rows.append(row({_FL: np.cos(angle), _FM: np.sin(angle), _FN: apothem}))
        labels.append(f"facet {k}")
    torsion = None
    if isinstance(model, SoftFinger):
        torsion = model.torsion_mu
    elif isinstance(model, PlanarContact) and planar is not None:
        torsion = planar.torsion_mu
    if torsion is not None:
        torsion *= friction_scale
        for sign, name in ((1.0, "+"), (-1.0, "-")):
            rows.append(row({_MN: sign, _FN: torsion}))  # ±m_n ≤ μ_t f_n
            labels.append(f"torsion {name}")
    if isinstance(model, PlanarContact) and planar is not None and planar.half_sizes is not None:
        a, b = planar.half_sizes
        for comp, limit, name in ((_ML, b, "m_l"), (_MM, a, "m_m")):
            for sign, s in ((1.0, "+"), (-1.0, "-")):
                rows.append(row({comp: sign, _FN: limit}))  # ±m ≤ limit · f_n
                labels.append(f"tilt {name} {s}")
    normal = row({_FN: -1.0})
    return FrictionCone(readonly(np.array(rows)), tuple(labels), readonly(normal))


def check_facets(facets: int) -> int:
    """``facets`` as the number of faces of a friction pyramid: an integer ≥ 3.

    Raises:
        InvalidInputError: ``facets`` is a bool, a string, a float (even a whole one) or < 3.
    """
    # an integer, not a bool, a string or a float that happens to be whole
    if not isinstance(facets, (int, np.integer)) or isinstance(facets, bool) or facets < 3:
        raise InvalidInputError(f"facets must be an integer >= 3, got {facets!r}")
    return int(facets)


def check_friction_scale(friction_scale: float) -> float:
    """``friction_scale`` checked to be a real number s with 0 < s ≤ 1, returned unchanged.

    Raises:
        InvalidInputError: ``friction_scale`` is not a real number in (0, 1].
    """
    if not (_is_real(friction_scale) and 0 < friction_scale <= 1):
        raise InvalidInputError(f"friction_scale must be in (0, 1], got {friction_scale!r}")
    return friction_scale


def _is_real(x) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_)) and x == x


def friction_used(
    model: ContactModel, components: ArrayLike, *, planar: PlanarLimits | None = None
) -> float:
    """The used fraction of friction α of one contact, with the exact (circular) cone.

    ``α = max(‖t‖/(μ f_n), |m_n|/(torsion_mu f_n), ...)`` over the limits that the model has
    (Cutkosky & Wright's α_i of Section 2.1 for the tangential part); α ≤ 1 inside the limits,
    α = 1 at the onset of slip. α is inf for a contact that does not press (f_n ≤ 0) while
    carrying a tangential load, and 0 for a contact carrying nothing.

    Args:
        model: the contact model.
        components: the contact's transmitted components (size,) [N, N·m].
        planar: moment limits used for :class:`PlanarContact` models.
    """
    lam = np.asarray(components, dtype=float)
    full = np.zeros(6)
    full[list(model.indices)] = lam
    fn = -full[_FN]
    demands = [(float(np.hypot(full[_FL], full[_FM])), model.mu)]
    torsion = model.torsion_mu if isinstance(model, SoftFinger) else None
    if isinstance(model, PlanarContact) and planar is not None:
        torsion = planar.torsion_mu
        if planar.half_sizes is not None:
            a, b = planar.half_sizes
            demands += [(abs(full[_ML]), b), (abs(full[_MM]), a)]
    if torsion is not None:
        demands.append((abs(full[_MN]), torsion))
    alpha = 0.0
    for load, coefficient in demands:
        capacity = coefficient * fn
        if load == 0.0:
            continue
        alpha = max(alpha, load / capacity if capacity > 0 else np.inf)
    if fn < 0:
        return np.inf  # a pulling contact is past every limit
    return float(alpha)
