"""The passive response of a grasp: how finger, forces and object move under a wrench change.

The hand keeps its servo set points; the contact forces change by the grasp's stiffness. The
linearised equations in the finger motion δq, the contact-force change δλ and the object twist
δx (those of :mod:`graspin.mechanics.equations`, with the external wrench on the right) are

    [L_qq   Jᵗ   L_qx] [δq]   [0   ]
    [J     −C   −Gᵗ  ] [δλ] = [0   ]        (C = [Kc]⁻¹, zero for rigid contacts)
    [L_xq  −G    L_xx] [δx]   [δW_ext]

whose solution for δW_ext = d gives δx = K⁻¹ d on the resisted motions and the force change
per unit load. At zero force (``geometric=False``, Cutkosky & Wright's first-order model,
Section 2.4) it is δλ = −(C + J Kq⁻¹ Jᵗ)⁻¹ Gᵗ δx. Where rigid contacts make the internal forces
indeterminate (an over-constrained finger), the system is singular and δλ is its least-squares
(minimum-norm) solution; a load along a motion that no contact resists (e.g. a rotation about
the line through two point contacts) cannot be carried passively and is reported. With
``geometric=True`` (default) the terms of the preload enter, and with ``frame="object"``
(default) the forces are taken in the object's contact frames (the friction cone lies on the
object's surface, as for Cutkosky & Wright's pointed fingers); the object turning relative to
the finger then tilts the force by δf_obj = δλ_f + ρ × f, ρ = R_cᵗ(ω_finger − δθ), and the
moment by δm_obj = δλ_m + ½ ρ × m (the moment is Jlogᵗλ_m, see
:mod:`graspin.mechanics.quasistatic`). ``frame="finger"`` gives the multipliers λ themselves, as
:class:`graspin.mechanics.quasistatic.QuasiStaticSolver` reports them. Rolling contacts are not
covered by the frame correction (their force axes follow the rolling point).

The external wrench is fixed in world axes and acts at O (it moves with the object).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from graspin.exceptions import InvalidInputError, SingularGraspError
from graspin.mechanics.equations import bordered_matrix, indeterminate_forces, solve_bordered
from graspin.mechanics.geometric import geometric_terms, hand_jacobian
from graspin.spatial import skew_stack
from graspin.tolerances import DEFAULT_BALANCE_TOL, TINY, UNRESISTED_TOL
from graspin.validation import finite_array, readonly

if TYPE_CHECKING:
    from graspin.grasp import Grasp


@dataclass(frozen=True)
class PassiveResponse:
    """Linear response of a passive grasp to external wrenches (columns of ``wrenches``).

    Attributes:
        wrenches: the external wrench changes δW_ext (6, k) [N; N·m about O].
        forces: contact-force changes δλ (nc, k) [N, N·m] (frame as asked).
        displacement: object twists δx (6, k) [m; rad].
        joints: finger motions δq (nv, k) [rad or m].
        unresisted: orthonormal basis (6, u) of the wrenches no deformation resists; the
            columns above are meaningless for the components of a wrench along it.
    """

    wrenches: np.ndarray
    forces: np.ndarray
    displacement: np.ndarray
    joints: np.ndarray
    unresisted: np.ndarray

    def unresisted_component(
        self, wrench: np.ndarray, tol: float = UNRESISTED_TOL
    ) -> np.ndarray | None:
        """The component of ``wrench`` (6,) along :attr:`unresisted`, or None if negligible."""
        w = np.asarray(wrench, dtype=float)
        if self.unresisted.shape[1] == 0:
            return None
        part = self.unresisted @ (self.unresisted.T @ w)
        return part if np.linalg.norm(part) > tol * max(np.linalg.norm(w), TINY) else None


def passive_response(
    grasp: Grasp,
    forces: np.ndarray | None = None,
    wrenches: np.ndarray | None = None,
    *,
    external_wrench: np.ndarray | None = None,
    geometric: bool = True,
    frame: str = "object",
    allow_unresisted: bool = False,
    balance_tol: float = DEFAULT_BALANCE_TOL,
) -> PassiveResponse:
    """Solve the linearised grasp equations for external-wrench changes (see the module text).

    Args:
        grasp: the grasp.
        forces: contact forces λ₀ (nc,) (balancing ``external_wrench``), or None for zero.
        wrenches: δW_ext (6,) or (6, k); default the identity (k = 6).
        external_wrench: W₀ that ``forces`` balance (for the balance check).
        geometric: include the terms of the preload (False: the structural response).
        frame: "object" (forces in the object's contact frames) or "finger" (in the finger's,
            as :class:`graspin.mechanics.quasistatic.QuasiStaticSolver` reports them; for a
            zero-length spring, in its fixed axes).
        allow_unresisted: return even if a wrench has an unresisted component (the
            :attr:`PassiveResponse.unresisted` basis says which).
        balance_tol: relative tolerance of the balance check of ``forces`` (see
            :meth:`graspin.Grasp.contact_forces`).

    Raises:
        SingularGraspError: a wrench pushes along a motion that the grasp does not resist.
    """
    if frame not in ("object", "finger"):
        raise InvalidInputError(f"frame must be 'object' or 'finger', got {frame!r}")
    nc = grasp.nc
    W = np.eye(6) if wrenches is None else finite_array("wrenches", wrenches)
    single = W.ndim == 1
    W = W.reshape(6, -1) if not single else W[:, None]
    if W.shape[0] != 6:
        raise InvalidInputError(f"wrenches must have shape (6,) or (6, k), got {W.shape}")
    lam0 = np.zeros(nc)
    if forces is not None:
        lam0 = np.array(
            grasp.contact_forces(forces, external_wrench=external_wrench, balance_tol=balance_tol)
        )
    dq, dlam, dx, unresisted = solve_response(grasp, lam0, W, geometric=geometric, frame=frame)
    if not allow_unresisted:
        for k in range(W.shape[1]):
            check_resisted(unresisted, W[:, k])
    return PassiveResponse(
        wrenches=readonly(W),
        forces=readonly(dlam),
        displacement=readonly(dx),
        joints=readonly(dq),
        unresisted=readonly(unresisted),
    )


def check_resisted(unresisted: np.ndarray, wrench: np.ndarray) -> None:
    """Raise SingularGraspError if ``wrench`` (6,) has a component along ``unresisted`` (6, u)."""
    if unresisted.shape[1] == 0:
        return
    part = unresisted @ (unresisted.T @ wrench)
    if np.linalg.norm(part) > UNRESISTED_TOL * max(np.linalg.norm(wrench), TINY):
        raise SingularGraspError(
            f"the grasp does not resist the external wrench {wrench.tolist()}: its "
            f"component {np.array2string(part, precision=4)} pushes along a motion "
            "no contact deforms against"
        )


def solve_response(
    grasp: Grasp, lam0: np.ndarray, W: np.ndarray, *, geometric: bool, frame: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(δq, δλ, δx, unresisted) for wrench changes W (6, k) at checked forces λ₀ (nc,).

    The solution of :func:`passive_response` without its checks: linear in W, so the columns
    for W = I (k = 6) give the response to any wrench d as their product with d.
    """
    nc = grasp.nc
    act = grasp.actuation
    # the actuation's joint space (graspin.mechanics.actuation): δq = T δζ
    Kq = np.asarray(act.stiffness)
    nr = Kq.shape[0]
    if geometric and np.any(lam0 != 0):
        Gqq, Gxq, Gqx, Gxx = act.terms(geometric_terms(grasp, lam0))
    else:
        Gqq, Gxq, Gqx, Gxx = act.no_terms()
    # a zero-length spring's finger point moves with the preload (graspin.mechanics.geometric)
    J = np.asarray(act.jacobian(hand_jacobian(grasp, lam0) if geometric else grasp.J))
    G, C = np.asarray(grasp.G), np.asarray(grasp.compliance)
    z, unresisted = solve_bordered(bordered_matrix(Kq + Gqq, Gqx, Gxq, Gxx, J, C, G), W)
    dq, dlam, dx = z[:nr], z[nr : nr + nc], z[nr + nc :]
    if act.coupled:
        dq = act.coupling_basis @ dq
    # indeterminate internal forces (Jᵗδλ = 0, Gδλ = 0 on rigid components): minimum norm
    null = indeterminate_forces(J, G, grasp.rigid_components)
    if null.shape[1]:
        dlam = dlam - null @ (null.T @ dlam)
    if frame == "object" and geometric and np.any(lam0 != 0):
        dlam = dlam + _frame_tilt(grasp, lam0, dq, dx)
    return dq, dlam, dx, unresisted


def _frame_tilt(grasp: Grasp, lam0: np.ndarray, dq: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """δλ_obj − δλ_finger: components of λ₀ turned by ρ = R_cᵗ(ω_finger − δθ) (nc, k)."""
    contacts = grasp.contacts
    owner = np.concatenate([np.full(s.stop - s.start, i) for i, s in enumerate(grasp.slices)])
    component = np.concatenate([c.model.indices for c in contacts])
    full = np.zeros((len(contacts), 6))
    full[owner, component] = lam0
    R = np.stack([np.asarray(c.rotation) for c in contacts])  # (k, 3, 3)
    omega = grasp.frame_jacobians[:, 3:] @ dq  # (k, 3, m)
    # a zero-length spring's force keeps fixed axes: only the object's frame turns
    omega[[c.model.zero_length for c in contacts]] = 0.0
    rho = R.transpose(0, 2, 1) @ (omega - dx[3:])  # (k, 3, m), contact axes
    # force: R_Oᵗ R_F f ≈ f + ρ × f. Moment: the physical moment is Jlog(R_rel)ᵗ λ_m
    # (the multiplier of the log-map constraint), Jlogᵗ ≈ I − ½[ρ]×, so in the object
    # frame it changes by ρ × m − ½ ρ × m = ½ ρ × m beyond δλ_m.
    # ρ × v = −[v]× ρ for every column of ρ (one product per contact, all contacts at once)
    tilt = np.concatenate(
        [-(skew_stack(full[:, :3]) @ rho), -0.5 * (skew_stack(full[:, 3:]) @ rho)], axis=1
    )  # (k, 6, m)
    out = tilt[owner, component]  # (nc, m): each contact's own components
    rolling = np.array([getattr(c.model, "rolls", False) for c in contacts])
    if rolling.any():
        out[rolling[owner]] = 0.0  # not covered (module text)
    return out
