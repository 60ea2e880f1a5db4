"""Small spatial-algebra helpers: skew matrices, contact frames from normals, wrench transforms.

Twists and wrenches are ordered [linear; angular] throughout graspin.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def skew(v: np.ndarray) -> np.ndarray:
    """Return the 3×3 matrix [v]× such that [v]× @ u = v × u."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def skew_stack(v: np.ndarray) -> np.ndarray:
    """Return [v]× for a stack of vectors of shape (..., 3), as an array of shape (..., 3, 3)."""
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def frame_from_normal(normal: np.ndarray, tangent: np.ndarray | None = None) -> np.ndarray:
    """Rotation [l m n] (columns) of a contact frame whose third axis is the unit ``normal``.

    Args:
        normal: unit vector n, of shape (3,).
        tangent: optional direction for l; its component along n is removed. By default l is
            built from the world axis least aligned with n, so the frame is deterministic.

    Returns:
        Rotation matrix of shape (3, 3) with columns l, m = n × l, n.
    """
    n = normal
    if tangent is None:
        tangent = np.eye(3)[int(np.argmin(np.abs(n)))]
    l_axis = tangent - (tangent @ n) * n
    l_axis = l_axis / np.linalg.norm(l_axis)
    return np.column_stack([l_axis, np.cross(n, l_axis), n])


def wrench_transform(rotation: np.ndarray, arm: np.ndarray) -> np.ndarray:
    """6×6 map from a wrench in a frame (rotation R, origin at ``arm`` from O) to W about O.

    W_O = [[R, 0], [[arm]× R, R]] @ w_c; its transpose maps a twist of O to the frame's twist
    components, which is why G and the object part of the hand Jacobian are transposes.
    """
    X = np.zeros((6, 6))
    X[:3, :3] = rotation
    X[3:, 3:] = rotation
    X[3:, :3] = skew(arm) @ rotation
    return X


def frame_kinematic_hessian(model: pin.Model, data: pin.Data, frame_id: int) -> np.ndarray:
    """H[:, a, b] = ∂J[:, a]/∂q_b of a frame (6, nv, nv), base-aligned axes.

    Needs ``pin.computeJointKinematicHessians(model, data, q)`` first (and the frame
    placements updated). pin 4.1 hands back Eigen's column-major buffer under a C-ordered
    header, so the array is reread in Fortran order; checked against finite differences in
    tests/test_grasp.py.
    """
    H = pin.getFrameKinematicHessian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)
    return H.reshape(-1).reshape(H.shape, order="F")


def so3_exp(theta: np.ndarray) -> np.ndarray:
    """Rotation matrix exp([θ]×) of a rotation vector θ [rad], of shape (3,)."""
    angle = float(np.linalg.norm(theta))
    K = skew(theta)
    if angle < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(angle) / angle * K + (1.0 - np.cos(angle)) / angle**2 * K @ K
