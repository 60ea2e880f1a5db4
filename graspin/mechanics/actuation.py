"""The actuation of a grasp: joint servos, postural synergies and the hand's rigid couplings.

The model (Malvezzi & Prattichizzo, ICRA 2014, SynGrasp's compliant synergies, with the hand's
rigid couplings added):

- the joints move only as the hand's couplings allow
  (:class:`graspin.hands.coupling.JointCoupling`): q = q₀ ⊕ T (ζ − ζ₀), with T = T(q₀)
  (nv × nr, nr = nv − m) the basis of the allowed joint motions. A nonlinear coupling is
  linearised at q₀, so this parametrisation is linear by construction and adds no
  curvature term to the stiffness;
- the joint servos are springs Kq (nv × nv) between q and their references q_r: τ = Kq (q_r ⊖ q),
  the torques the servos apply to the joints;
- the references follow the synergy inputs z (nz): q_r = q_ref ⊕ S z, S (nv × nz);
- the synergy actuators are springs Kz (nz × nz) between z and their references z_r, and they
  balance the servos' reaction: Kz (z_r − z) = Sᵗ τ. Kz = None means rigid actuators (z = z_r).

The energy is U(q, z) = ½ (q ⊖ q_r(z))ᵗ Kq (q ⊖ q_r(z)) + ½ (z − z_r)ᵗ Kz (z − z_r). At a fixed q
its minimum over z is reached at z = z_r + (SᵗKqS + Kz)⁻¹ SᵗKq (q ⊖ q_r(z_r)), which leaves the
joints the effective stiffness (Schur complement, then the Woodbury identity)

    Kq_eff = Kq − Kq S (Sᵗ Kq S + Kz)⁻¹ Sᵗ Kq = (Kq⁻¹ + S Kz⁻¹ Sᵗ)⁻¹,

and the independent coordinates ζ the stiffness Tᵗ Kq_eff T (nr × nr). With rigid synergy
actuators Kq_eff = Kq: the synergies change no stiffness, only what the inputs move. The grasp
stiffness follows from the joint-space equations with J → J T, L_qq → Tᵗ L_qq T, L_xq → L_xq T,
L_qx → Tᵗ L_qx and Kq → Tᵗ Kq_eff T; at zero contact force it is SynGrasp's
G (Kc⁻¹ + J T (Tᵗ Kq_eff T)⁻¹ Tᵗ Jᵗ)⁻¹ Gᵗ, which without couplings is
G (Kc⁻¹ + J Kq⁻¹ Jᵗ + J S Kz⁻¹ Sᵗ Jᵗ)⁻¹ Gᵗ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from graspin.exceptions import InvalidInputError
from graspin.tolerances import RANK_TOL, TINY
from graspin.validation import finite_array, readonly, spd_matrix

#: Units of the joint stiffness, for messages.
JOINT_UNITS = "N·m/rad, N/m"
#: Units of the synergy stiffness, for messages: z carries the units S gives it.
SYNERGY_UNITS = "N·m/rad per unit synergy, for a dimensionless S and z in rad"


@dataclass(frozen=True)
class Actuation:
    """The joint servos, synergies and couplings of a grasp, reduced to the stiffness they give.

    Attributes:
        joint_stiffness: Kq (nv, nv) as given [N·m/rad, N/m].
        synergies: S (nv, nz); the identity when none were given (every joint reference is its
            own input).
        synergy_stiffness: Kz (nz, nz), or None for rigid synergy actuators.
        coupling_basis: T (nv, nr), the joint motions the couplings allow; the identity
            without couplings.
        effective_joint_stiffness: Kq_eff (nv, nv) = Kq − Kq S (SᵗKqS + Kz)⁻¹ SᵗKq; Kq itself
            with rigid synergy actuators.
        reduced_joint_stiffness: Tᵗ Kq_eff T (nr, nr), symmetric positive definite.
        coupled: whether T is not the identity (the hand has couplings).
    """

    joint_stiffness: np.ndarray
    synergies: np.ndarray
    synergy_stiffness: np.ndarray | None
    coupling_basis: np.ndarray
    effective_joint_stiffness: np.ndarray
    reduced_joint_stiffness: np.ndarray
    coupled: bool

    @property
    def stiffness(self) -> np.ndarray:
        """The joint-space stiffness the mechanics uses: Tᵗ Kq_eff T, or Kq itself.

        Kq itself where the reduced space is the plain one (no couplings, rigid synergy
        actuators).
        """
        if self.coupled or self.synergy_stiffness is not None:
            return self.reduced_joint_stiffness
        return self.joint_stiffness

    def jacobian(self, J: np.ndarray) -> np.ndarray:
        """J T (rows, nr) for joint-space rows J (rows, nv)."""
        return J @ self.coupling_basis if self.coupled else J

    def terms(
        self, terms: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(Tᵗ L_qq T, L_xq T, Tᵗ L_qx, L_xx) of the geometric terms (L_qq, L_xq, L_qx, L_xx)."""
        if not self.coupled:
            return terms
        T = self.coupling_basis
        Gqq, Gxq, Gqx, Gxx = terms
        return T.T @ Gqq @ T, Gxq @ T, T.T @ Gqx, Gxx

    def no_terms(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The geometric terms without a load: zero blocks of :meth:`terms`' shapes."""
        nr = self.coupling_basis.shape[1]
        return np.zeros((nr, nr)), np.zeros((6, nr)), np.zeros((nr, 6)), np.zeros((6, 6))


def joint_stiffness_matrix(value: ArrayLike, nv: int, *, coupled: bool) -> np.ndarray:
    """Kq (nv, nv) from a scalar, a vector (nv) or a matrix.

    Without couplings it must be symmetric positive definite. With couplings it may be
    singular on joints that follow others (a follower may have no servo of its own): symmetric
    positive semi-definite; :func:`actuation` then checks the reduced stiffness.
    """
    if not coupled:
        return spd_matrix("joint_stiffness", value, nv, JOINT_UNITS)
    array = finite_array("joint_stiffness", value)
    if array.ndim == 0:
        array = float(array) * np.eye(nv)
    elif array.shape == (nv,):
        array = np.diag(array)
    elif array.shape != (nv, nv):
        raise InvalidInputError(
            f"joint_stiffness must be a scalar, a vector of {nv} or a {nv}x{nv} matrix "
            f"[{JOINT_UNITS}], got shape {array.shape}"
        )
    scale = max(float(np.abs(array).max()), TINY)
    if not np.allclose(array, array.T, rtol=1e-10, atol=1e-12 * scale):
        raise InvalidInputError(f"joint_stiffness must be symmetric, got {array.tolist()}")
    array = 0.5 * (array + array.T)
    smallest = float(np.linalg.eigvalsh(array)[0])
    if smallest < -RANK_TOL * scale:
        raise InvalidInputError(
            f"joint_stiffness must be positive semi-definite on a coupled hand [{JOINT_UNITS}], "
            f"its smallest eigenvalue is {smallest:.6g}"
        )
    return array


def actuation(
    joint_names: tuple[str, ...],
    joint_stiffness: np.ndarray,
    coupling_basis: np.ndarray | None,
    synergies: ArrayLike | str | None,
    synergy_stiffness: ArrayLike | None,
) -> Actuation:
    """Check S and Kz against Kq and T, and reduce them to the joints' stiffness.

    Args:
        joint_names: the hand's joint names, in velocity order (for messages).
        joint_stiffness: Kq (nv, nv), already checked by :func:`joint_stiffness_matrix`.
        coupling_basis: T (nv, nr) from the hand's couplings, or None without couplings.
        synergies: S (nv, nz); "hand": S = T, one synergy per independent joint of the
            hand's couplings (an underactuated hand's own inputs, e.g. its tendon actuators,
            compliant through Kz); or None (then Kz must be None).
        synergy_stiffness: Kz: a scalar, a vector (nz) or an nz×nz symmetric positive-definite
            matrix; None for rigid synergy actuators.

    Raises:
        InvalidInputError: S of the wrong shape or not finite, S whose synergies do not act
            independently on the joints the couplings leave free (rank of Tᵗ Kq S below nz),
            a bad Kz, Kz without S, or a reduced joint stiffness Tᵗ Kq_eff T that is not
            positive definite (it names the joints of the motion no servo resists).
    """
    Kq = joint_stiffness
    nv = Kq.shape[0]
    coupled = coupling_basis is not None
    T = np.eye(nv) if coupling_basis is None else np.asarray(coupling_basis, dtype=float)
    Kz = None
    if synergies is None:
        if synergy_stiffness is not None:
            raise InvalidInputError(
                "synergy_stiffness was given without synergies: give the synergy matrix S "
                f"(nv x nz = {nv} x nz) as synergies"
            )
        S = np.eye(nv)
    else:
        if isinstance(synergies, str):
            if synergies != "hand":
                raise InvalidInputError(
                    f"synergies must be a matrix S of shape (nv, nz) = ({nv}, nz) or 'hand' (one "
                    f"synergy per independent joint of the hand's couplings), got {synergies!r}"
                )
            if not coupled:
                raise InvalidInputError(
                    "synergies='hand' reads one synergy per independent joint from the hand's "
                    "couplings (S = T), but the hand has no couplings: give the matrix S"
                )
            synergies = T
        S = finite_array("synergies", synergies)
        if S.ndim == 1 and S.shape == (nv,):
            S = S[:, None]
        if S.ndim != 2 or S.shape[0] != nv or S.shape[1] == 0:
            raise InvalidInputError(
                f"synergies must be a matrix S of shape (nv, nz) = ({nv}, nz) with nz >= 1 "
                f"(one column per synergy, one row per joint), got shape {S.shape}"
            )
        nz = S.shape[1]
        # the generalised forces each synergy exerts on the joints the couplings leave free
        acting = T.T @ Kq @ S
        s = np.linalg.svd(acting, compute_uv=False)
        rank = int(np.sum(s > RANK_TOL * max(float(s.max(initial=0.0)), TINY)))
        if rank < nz:
            raise InvalidInputError(
                f"synergies must have full column rank {nz} after the hand's couplings (rank "
                f"of Tᵗ Kq S, the generalised forces of the synergies on the independent "
                f"joints), got rank {rank}: some combination of the {nz} synergies moves no "
                "servo the couplings leave free; drop or combine columns of S"
            )
        if synergy_stiffness is not None:
            Kz = spd_matrix("synergy_stiffness", synergy_stiffness, nz, SYNERGY_UNITS)
    if Kz is None:
        Kq_eff = Kq
    else:
        KqS = Kq @ S
        Kq_eff = Kq - KqS @ np.linalg.solve(S.T @ KqS + Kz, KqS.T)
        Kq_eff = 0.5 * (Kq_eff + Kq_eff.T)
    reduced = T.T @ Kq_eff @ T if coupled else Kq_eff
    reduced = 0.5 * (reduced + reduced.T)
    if coupled or Kz is not None:
        eigenvalues, vectors = np.linalg.eigh(reduced)
        scale = max(float(np.abs(Kq).max()), TINY)
        if not eigenvalues[0] > RANK_TOL * scale:
            motion = T @ vectors[:, 0]
            motion = motion / np.abs(motion).max()
            joints = [
                f"{name} ({w:+.3g})"
                for name, w in zip(joint_names, motion, strict=True)
                if abs(w) > 1e-6
            ]
            raise InvalidInputError(
                "the joint servos, synergies and couplings leave a joint motion that no "
                f"stiffness resists (Tᵗ Kq_eff T has eigenvalue {eigenvalues[0]:.3g}, expected "
                f"> {RANK_TOL * scale:.3g} [{JOINT_UNITS}]): the motion of the joints "
                f"{', '.join(joints)}; give those joints servo stiffness"
            )
    return Actuation(
        joint_stiffness=readonly(Kq),
        synergies=readonly(np.array(S)),
        synergy_stiffness=None if Kz is None else readonly(Kz),
        coupling_basis=readonly(np.array(T)),
        effective_joint_stiffness=readonly(np.array(Kq_eff)),
        reduced_joint_stiffness=readonly(np.array(reduced)),
        coupled=coupled,
    )
