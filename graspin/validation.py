"""Checks of user input that turn bad values into :class:`~graspin.exceptions.InvalidInputError`.

Validate at construction; never ``assert`` on user input (it vanishes under ``python -O``).
"""

from __future__ import annotations

import numpy as np

from graspin.exceptions import InvalidInputError


def readonly(array: np.ndarray) -> np.ndarray:
    """Return ``array`` marked read-only (results handed out must not be mutated)."""
    array.setflags(write=False)
    return array


def finite_array(name: str, value, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``value`` as a float array, checked finite and (optionally) of ``shape``."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be numeric, got {value!r}") from exc
    if shape is not None and array.shape != shape:
        raise InvalidInputError(
            f"{name} must have shape {shape}, got shape {array.shape}: {_short(value)}"
        )
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(f"{name} must be finite (no NaN or inf), got {_short(value)}")
    return array


def unit_vector(name: str, value) -> np.ndarray:
    """``value`` as a unit 3-vector; zero length is an error."""
    v = finite_array(name, value, (3,))
    norm = float(np.linalg.norm(v))
    if norm < 1e-12:
        raise InvalidInputError(f"{name} must be a non-zero 3-vector, got {v.tolist()}")
    return v / norm


def nonnegative(name: str, value) -> float:
    """``value`` as a finite float ≥ 0."""
    x = finite_array(name, value, ())
    if x < 0:
        raise InvalidInputError(f"{name} must be >= 0, got {float(x)}")
    return float(x)


def positive(name: str, value) -> float:
    """``value`` as a finite float > 0."""
    x = finite_array(name, value, ())
    if not x > 0:
        raise InvalidInputError(f"{name} must be > 0, got {float(x)}")
    return float(x)


def spd_matrix(name: str, value, n: int, unit: str) -> np.ndarray:
    """A symmetric positive-definite n×n matrix from a scalar, a length-n vector or a matrix.

    A scalar k gives k·I, a vector its diagonal matrix.
    """
    array = finite_array(name, value)
    if array.ndim == 0:
        array = float(array) * np.eye(n)
    elif array.shape == (n,):
        array = np.diag(array)
    elif array.shape != (n, n):
        raise InvalidInputError(
            f"{name} must be a scalar, a vector of {n} or a {n}x{n} matrix [{unit}], "
            f"got shape {array.shape}"
        )
    if not np.allclose(array, array.T, rtol=1e-10, atol=1e-12 * np.abs(array).max()):
        raise InvalidInputError(f"{name} must be symmetric, got {_short(array.tolist())}")
    array = 0.5 * (array + array.T)
    eigenvalues = np.linalg.eigvalsh(array)
    if eigenvalues[0] <= 0:
        raise InvalidInputError(
            f"{name} must be positive definite [{unit}], its smallest eigenvalue is "
            f"{eigenvalues[0]:.6g}"
        )
    return array


def _short(value, limit: int = 120) -> str:
    text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
