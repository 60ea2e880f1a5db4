"""Cutkosky & Wright's very soft fingertip pad (Section 4.3): stiffness from material and geometry.

A thin rectangular pad of rubber, width w (along the contact frame's l axis), height h (along m)
and thickness t (along n), bonded to a rigid finger and conforming to a flat object face, acts as
six uncoupled springs (equations 4.11 to 4.15), in contact-frame order [l, m, n, θl, θm, θn]:

    shear         Kc_ll = Kc_mm = G A / t                       [N/m]
    compression   Kc_nn = E A / t                               [N/m]
    bending       Kc_θl = E I_l / t,   Kc_θm = E I_m / t        [N·m/rad]
    torsion       Kc_θn = ⅔ B k_p = E A² / (18 t)  (default)    [N·m/rad]

with A = w h, I_l = w h³/12 and I_m = h w³/12 the second moments of the pad area about the l and
m axes, I_p = I_l + I_m its polar moment, k_p = E A / t the compression stiffness and B = A/12
(Cutkosky & Wright's Section 5.3 and Figure C-3). They bound the torsion by equation 4.15,
G A⁴/(4π² I_p t) < Kc_θn < G I_p / t; for a square pad with ν = 1/2 the default equals the upper
bound. Shear and bending couple once t exceeds w or h (beam theory), where this model no longer
holds.

The pad stays flat on the object only while the contact pressure stays compressive and the
interface holds: it starts to roll (lift off an edge) at a bending moment f_n·h/6 about l
(f_n·w/6 about m), slips in shear at τ_slip·A, and in torsion starts to slip at the periphery at
τ_slip·I_p/r_o (equation 4.9, r_o = min(w, h)/2) and slips completely at 4/3 of that
(equation 4.10), with τ_slip the interface shear strength, or μ f_n / A from a friction
coefficient.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from graspin.contacts.models import PlanarContact
from graspin.exceptions import GraspinWarning, InvalidInputError
from graspin.validation import finite_array, positive, readonly, spd_matrix

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

#: Torsion stiffness choices, see :attr:`SoftPad.torsion`.
TORSION_MODELS = ("cutkosky_wright", "polar", "elliptic")


@dataclass(frozen=True, kw_only=True)
class SoftPad:
    """A very soft rectangular fingertip pad (Cutkosky & Wright, Section 4.3), SI units throughout.

    Give the Young's modulus with Poisson's ratio or with the shear modulus (neither: ν = 1/2,
    rubber), and at most one of a friction coefficient and an interface shear strength.

    Args:
        young_modulus: E [Pa] (Cutkosky & Wright's rubber: 250 N/cm² = 2.5e6 Pa).
        thickness: t [m], along the contact normal n.
        width: w [m], along the contact frame's l axis.
        height: h [m], along m; default: ``width`` (a square pad).
        poisson_ratio: ν in (−1, 1/2]; default from ``shear_modulus``, or 1/2.
        shear_modulus: G [Pa]; default E / (2 (1 + ν)). Given with ν, it must agree.
        mu: Coulomb friction coefficient of the pad on the object (τ_slip = μ f_n / A).
        shear_strength: interface shear strength τ_slip [Pa] (Cutkosky & Wright's β·τ_yield),
            instead of ``mu``.
        torsion: the torsion stiffness Kc_θn: ``"cutkosky_wright"`` (default) ⅔·B·k_p =
            E A²/(18 t), the value of Cutkosky & Wright's Figure C-3; ``"polar"`` G I_p / t, the
            upper bound of equation 4.15 (exact for a round pad); ``"elliptic"``
            G A⁴/(4π² I_p t), its lower bound (exact for an elliptical pad).

    Raises:
        InvalidInputError: a non-positive dimension or modulus, ν outside (−1, 1/2], E, ν and G
            that disagree, both ``mu`` and ``shear_strength``, or an unknown ``torsion``.

    Warns:
        GraspinWarning: the pad is thicker than it is wide or high (t > min(w, h)): shear and
            bending couple and the diagonal model no longer holds (Section 4.3).
    """

    young_modulus: float
    thickness: float
    width: float
    height: float | None = None
    poisson_ratio: float | None = None
    shear_modulus: float | None = None
    mu: float | None = None
    shear_strength: float | None = None
    torsion: str = "cutkosky_wright"

    def __post_init__(self) -> None:
        E = positive("SoftPad young_modulus [Pa]", self.young_modulus)
        t = positive("SoftPad thickness [m]", self.thickness)
        w = positive("SoftPad width [m]", self.width)
        h = w if self.height is None else positive("SoftPad height [m]", self.height)
        nu, G = self.poisson_ratio, self.shear_modulus
        if G is not None:
            G = positive("SoftPad shear_modulus [Pa]", G)
        if nu is None:
            nu = 0.5 if G is None else E / (2.0 * G) - 1.0
        else:
            nu = float(finite_array("SoftPad poisson_ratio", nu, ()))
        if not -1.0 < nu <= 0.5 + 1e-12:
            hint = "" if G is None else f" (from E = {E:.6g} Pa and G = {G:.6g} Pa: G >= E/3)"
            raise InvalidInputError(
                f"SoftPad Poisson's ratio must lie in (-1, 0.5], got {nu:.6g}{hint}"
            )
        nu = min(nu, 0.5)
        if G is None:
            G = E / (2.0 * (1.0 + nu))
        elif self.poisson_ratio is not None and not np.isclose(
            G, E / (2.0 * (1.0 + nu)), rtol=1e-9
        ):
            raise InvalidInputError(
                f"SoftPad shear_modulus {G:.6g} Pa disagrees with E = {E:.6g} Pa and "
                f"nu = {nu:.6g}: expected G = E / (2 (1 + nu)) = {E / (2 * (1 + nu)):.6g} Pa; "
                "give only two of them"
            )
        if self.mu is not None and self.shear_strength is not None:
            raise InvalidInputError(
                f"SoftPad takes a friction coefficient or an interface shear strength, not both "
                f"(got mu = {self.mu!r} and shear_strength = {self.shear_strength!r} Pa)"
            )
        mu = None if self.mu is None else float(finite_array("SoftPad mu", self.mu, ()))
        if mu is not None and mu < 0:
            raise InvalidInputError(f"SoftPad mu must be >= 0, got {mu}")
        tau = None
        if self.shear_strength is not None:
            tau = positive("SoftPad shear_strength [Pa]", self.shear_strength)
        if self.torsion not in TORSION_MODELS:
            raise InvalidInputError(
                f"SoftPad torsion must be one of {TORSION_MODELS}, got {self.torsion!r}"
            )
        for name, value in (
            ("young_modulus", E), ("thickness", t), ("width", w), ("height", h),
            ("poisson_ratio", nu), ("shear_modulus", G), ("mu", mu), ("shear_strength", tau),
        ):  # fmt: skip
            object.__setattr__(self, name, value)
        if t > min(w, h):
            warnings.warn(
                f"SoftPad thickness {t:.6g} m exceeds its width or height ({w:.6g} m x "
                f"{h:.6g} m): shear and bending couple and the model of Section 4.3 no longer "
                "holds",
                GraspinWarning,
                stacklevel=3,
            )

    # -- geometry -----------------------------------------------------------------------------
    @property
    def area(self) -> float:
        """A = w h [m²]."""
        return self.width * self.height

    @property
    def second_moments(self) -> np.ndarray:
        """[I_l, I_m] = [w h³/12, h w³/12] [m⁴]: area moments about the l and m axes, (2,)."""
        w, h = self.width, self.height
        return readonly(np.array([w * h**3 / 12.0, h * w**3 / 12.0]))

    @property
    def polar_moment(self) -> float:
        """I_p = I_l + I_m = A (w² + h²)/12 [m⁴]."""
        return float(self.second_moments.sum())

    # -- stiffness ----------------------------------------------------------------------------
    @property
    def compression_stiffness(self) -> float:
        """k_p = E A / t [N/m] (equation 4.12)."""
        return self.young_modulus * self.area / self.thickness

    @property
    def torsion_stiffness(self) -> float:
        """Kc_θn [N·m/rad] of the chosen :attr:`torsion` model (equation 4.15)."""
        A, t, G = self.area, self.thickness, self.shear_modulus
        if self.torsion == "cutkosky_wright":
            return 2.0 / 3.0 * (A / 12.0) * self.compression_stiffness  # ⅔ B k_p, B = A/12
        if self.torsion == "polar":
            return G * self.polar_moment / t
        return G * A**4 / (4.0 * np.pi**2 * self.polar_moment) / t

    def stiffness_vector(self) -> np.ndarray:
        """The diagonal of [Kc], shape (6,), order [l, m, n, θl, θm, θn] [N/m, N·m/rad]."""
        E, G, A, t = self.young_modulus, self.shear_modulus, self.area, self.thickness
        I_l, I_m = self.second_moments
        diagonal = [
            G * A / t,  # l: shear (4.11)
            G * A / t,  # m: shear (4.11)
            E * A / t,  # n: compression (4.12)
            E * I_l / t,  # θl: bending (4.13)
            E * I_m / t,  # θm: bending (4.14)
            self.torsion_stiffness,  # θn: torsion (4.15)
        ]
        return readonly(np.array(diagonal))

    def stiffness_matrix(self) -> np.ndarray:
        """The fingertip stiffness [Kc] (6, 6), diagonal, contact-frame order [l m n θl θm θn].

        Units: N/m on the translations, N·m/rad on the rotations (equations 4.11 to 4.15).
        """
        return readonly(np.diag(self.stiffness_vector()))

    def compliance(self) -> np.ndarray:
        """[Kc]⁻¹ (6, 6) [m/N, rad/(N·m)]."""
        return readonly(np.diag(1.0 / self.stiffness_vector()))

    def contact_model(self, *, normal_force: float | None = None) -> PlanarContact:
        """A :class:`graspin.PlanarContact` with this pad's friction and stiffness [Kc] (6×6).

        Args:
            normal_force: f_n [N]; needed only for a pad given by ``shear_strength``, whose
                equivalent friction coefficient is τ_slip A / f_n.

        Raises:
            InvalidInputError: the pad has neither ``mu`` nor ``shear_strength``, or a
                ``shear_strength`` pad gets no positive ``normal_force``.
        """
        if self.mu is not None:
            mu = self.mu
        elif self.shear_strength is not None:
            if normal_force is None:
                raise InvalidInputError(
                    "a SoftPad given by shear_strength needs normal_force [N] for its "
                    "contact model's friction coefficient mu = shear_strength * area / f_n"
                )
            mu = self.shear_strength * self.area / positive("normal_force [N]", normal_force)
        else:
            raise InvalidInputError(
                "SoftPad has no friction: give mu or shear_strength to build a contact model"
            )
        return PlanarContact(mu, stiffness=self.stiffness_matrix())

    # -- limits -------------------------------------------------------------------------------
    def slip_stress(self, normal_force: float) -> float:
        """τ_slip [Pa]: the interface shear strength, or μ f_n / A.

        Raises:
            InvalidInputError: the pad has neither ``mu`` nor ``shear_strength``.
        """
        f_n = _normal_force(normal_force)
        if self.shear_strength is not None:
            return self.shear_strength
        if self.mu is None:
            raise InvalidInputError(
                "SoftPad has no friction: give mu or shear_strength to compute slip limits"
            )
        return self.mu * f_n / self.area

    def shear_slip_force(self, normal_force: float) -> float:
        """Tangential force [N] at which the pad slips: τ_slip A (= μ f_n with ``mu``)."""
        return self.slip_stress(normal_force) * self.area

    def rolling_moments(self, normal_force: float) -> np.ndarray:
        """Bending moments [N·m] about l and m at which the pad starts to roll, shape (2,).

        Uniform pressure f_n/A plus the linear pressure of a moment M about l, M·y/I_l, reaches
        zero at the edge y = h/2 when M = f_n h/6 (the kern of the rectangle); about m it is
        f_n w/6. Beyond it the pad lifts off an edge unless it adheres.
        """
        f_n = _normal_force(normal_force)
        return readonly(np.array([f_n * self.height / 6.0, f_n * self.width / 6.0]))

    def torsion_slip_onset(self, normal_force: float) -> float:
        """Torque [N·m] about n at which slip starts at the periphery (equation 4.9).

        τ_slip I_p / r_o with the round-bar stress τ = r m_n / I_p (equation 4.8) reaching
        τ_slip at r_o = min(w, h)/2, the radius of the inscribed circle; Cutkosky & Wright's
        Table 4-1 evaluates its square pads this way.
        """
        r_o = 0.5 * min(self.width, self.height)
        return self.slip_stress(normal_force) * self.polar_moment / r_o

    def torsion_slip_limit(self, normal_force: float) -> float:
        """Torque [N·m] about n of complete slip: 4/3 of :meth:`torsion_slip_onset` (eq. 4.10).

        Integrating equation 4.10 gives ⅔π τ_slip (r_o³ − r_slip³/4), which tends to 4/3 of the
        onset torque as the rotation grows and the sticking radius r_slip shrinks to zero.
        """
        return 4.0 / 3.0 * self.torsion_slip_onset(normal_force)


def series_compliance(
    finger_jacobian: ArrayLike, joint_stiffness: ArrayLike, pad_stiffness: ArrayLike
) -> np.ndarray:
    """Compliance of a finger and its pad in series: Cf = Jfq Kq⁻¹ Jfqᵗ + Kc⁻¹ (Section 4.3).

    The contact force Δg_fp = Cf⁻¹ d_bp then follows from the object's motion at the contact.

    Args:
        finger_jacobian: Jfq of shape (k, nq): joint motions to the fingertip's motion in the
            contact frame, the k components [Kc] acts on (6 for [l m n θl θm θn]).
        joint_stiffness: Kq: a scalar, a vector (nq,) or a matrix (nq, nq) [N·m/rad, N/m].
        pad_stiffness: Kc: a scalar, a vector (k,) or a matrix (k, k) [N/m, N·m/rad], e.g.
            :meth:`SoftPad.stiffness_matrix`.

    Returns:
        Cf of shape (k, k) [m/N, rad/(N·m)].
    """
    Jfq = finite_array("finger_jacobian", finger_jacobian)
    if Jfq.ndim != 2:
        raise InvalidInputError(f"finger_jacobian must be a (k, nq) matrix, got shape {Jfq.shape}")
    k, nq = Jfq.shape
    Kq = spd_matrix("joint_stiffness", joint_stiffness, nq, "N·m/rad, N/m")
    Kc = spd_matrix("pad_stiffness", pad_stiffness, k, "N/m, N·m/rad")
    return Jfq @ np.linalg.solve(Kq, Jfq.T) + np.linalg.inv(Kc)


def _normal_force(value) -> float:
    f_n = float(finite_array("normal_force [N]", value, ()))
    if f_n < 0:
        raise InvalidInputError(f"normal_force must be >= 0 (a pressing force) [N], got {f_n}")
    return f_n
