"""Checks of user input that turn bad values into :class:`~graspin.exceptions.InvalidInputError`.

Validate at construction; never ``assert`` on user input (it vanishes under ``python -O``).
"""

from __future__ import annotations

import math
import numbers
import sys
from pathlib import Path

import numpy as np

from graspin.exceptions import InvalidInputError

_PACKAGE = str(Path(__file__).resolve().parent)


def caller_stacklevel() -> int:
    """The ``stacklevel`` for ``warnings.warn`` that names the first caller outside graspin.

    Call it in the argument list of ``warnings.warn``: a method that users call directly and
    that graspin also calls from its own analyses then points its warnings at the user's line
    either way (a fixed stacklevel is right for one call depth only).
    """
    frame, level = sys._getframe(1), 1
    while frame.f_back is not None and str(Path(frame.f_code.co_filename).resolve()).startswith(
        _PACKAGE
    ):
        frame, level = frame.f_back, level + 1
    return level

#: The smallest eigenvalue a stiffness matrix may have [N/m, N·m/rad]: 1/1e-150 and its
#: products with Jacobians stay far from overflow.
SMALLEST_STIFFNESS = 1e-150


def readonly(array: np.ndarray) -> np.ndarray:
    """Return ``array`` marked read-only (results handed out must not be mutated)."""
    array.setflags(write=False)
    return array


def finite_array(
    name: str, value: object, shape: tuple[int, ...] | None = None, *, posinf: bool = False
) -> np.ndarray:
    """``value`` as a float array, checked finite (or +inf, with ``posinf``) and of ``shape``.

    Strings and booleans are not numbers: ``"0.5"`` or ``True`` is refused rather than read as
    0.5 or 1 (a quoted number in a file is a typo that would otherwise pass unseen).
    """
    if not posinf and type(value) is np.ndarray and value.dtype == np.float64:
        # a float array is numeric: only its shape and values to check (else the full path
        # below names what is wrong)
        array = np.array(value)
        # a finite sum has finite terms (NaN and ±inf carry through a sum; an overflow only
        # sends finite values to the full check); for a few floats Python's sum is cheapest
        if (shape is None or array.shape == shape) and (
            math.isfinite(sum(array.ravel().tolist()))
            if array.size <= 64
            else np.isfinite(array).all()
        ):
            return array
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nesting
        raise InvalidInputError(
            f"{name} must be numeric (a number or a regular array of numbers), got "
            f"{_short(value)}"
        ) from exc
    if isinstance(value, (list, tuple)) and _holds_non_number(value):
        # NumPy reads [True, 1] as integers and ["1", 2] as strings: look at the items
        raise InvalidInputError(f"{name} must be numeric, got {_short(value)}")
    if raw.dtype.kind == "O":
        # objects such as Fraction or Decimal are numbers; None, str or bool inside are not
        if not all(_is_number(x) for x in raw.reshape(-1)):
            raise InvalidInputError(f"{name} must be numeric, got {_short(value)}")
    elif raw.dtype.kind not in "fiu":
        kind = {"b": "booleans", "U": "strings", "S": "bytes", "c": "complex numbers"}
        raise InvalidInputError(
            f"{name} must be numeric, got {kind.get(raw.dtype.kind, raw.dtype.name)}: "
            f"{_short(value)}"
        )
    try:
        array = np.array(raw, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidInputError(f"{name} must be numeric, got {_short(value)}") from exc
    if shape is not None and array.shape != shape:
        raise InvalidInputError(
            f"{name} must have shape {shape}, got shape {array.shape}: {_short(value)}"
        )
    if posinf and not np.all(np.isfinite(array) | np.isposinf(array)):
        raise InvalidInputError(f"{name} must be finite or +inf (no NaN), got {_short(value)}")
    if not posinf and not np.isfinite(array).all():
        raise InvalidInputError(f"{name} must be finite (no NaN or inf), got {_short(value)}")
    return array


def real_number(name: str, value: object, *, infinite: bool = False) -> float:
    """``value`` as a float: a real number, not a string or a boolean; ±inf only if allowed."""
    if not _is_number(value) and not (
        isinstance(value, np.ndarray) and value.shape == () and _is_number(value.item())
    ):
        raise InvalidInputError(f"{name} must be a number, got {_short(value)}")
    x = float(value)
    if np.isnan(x) or (np.isinf(x) and not infinite):
        expected = "a number or inf" if infinite else "a finite number"
        raise InvalidInputError(f"{name} must be {expected}, got {x}")
    return x


def unit_vector(name: str, value: object) -> np.ndarray:
    """``value`` as a unit 3-vector; zero length is an error."""
    v = finite_array(name, value, (3,))
    norm = float(np.linalg.norm(v))
    if norm < 1e-12:
        raise InvalidInputError(f"{name} must be a non-zero 3-vector, got {v.tolist()}")
    return v / norm


def nonnegative(name: str, value: object) -> float:
    """``value`` as a finite float ≥ 0."""
    x = finite_array(name, value, ())
    if x < 0:
        raise InvalidInputError(f"{name} must be >= 0, got {float(x)}")
    return float(x)


def positive(name: str, value: object) -> float:
    """``value`` as a finite float > 0."""
    x = finite_array(name, value, ())
    if not x > 0:
        raise InvalidInputError(f"{name} must be > 0, got {float(x)}")
    return float(x)


def spd_matrix(name: str, value: object, n: int, unit: str) -> np.ndarray:
    """A symmetric positive-definite n×n matrix from a scalar, a length-n vector or a matrix.

    A scalar k gives k·I, a vector its diagonal matrix.
    """
    array = finite_array(name, value)
    if array.ndim == 0:
        diagonal = np.full(n, float(array))
        array = float(array) * np.eye(n)
    elif array.shape == (n,):
        diagonal, array = np.sort(array), np.diag(array)
    elif array.shape != (n, n):
        raise InvalidInputError(
            f"{name} must be a scalar, a vector of {n} or a {n}x{n} matrix [{unit}], "
            f"got shape {array.shape}"
        )
    else:  # a diagonal matrix given in full is one too
        off_diagonal = array - np.diag(np.diagonal(array))
        diagonal = None if off_diagonal.any() else np.sort(np.diagonal(array))
    if diagonal is not None:  # a diagonal matrix: symmetric, its eigenvalues its entries
        eigenvalues = diagonal
    else:
        if not np.allclose(array, array.T, rtol=1e-10, atol=1e-12 * np.abs(array).max()):
            raise InvalidInputError(f"{name} must be symmetric, got {_short(array.tolist())}")
        array = 0.5 * (array + array.T)
        eigenvalues = np.linalg.eigvalsh(array)
    if eigenvalues[0] <= 0:
        raise InvalidInputError(
            f"{name} must be positive definite [{unit}], its smallest eigenvalue is "
            f"{eigenvalues[0]:.6g}"
        )
    if eigenvalues[0] < SMALLEST_STIFFNESS:
        # its inverse (a compliance) would overflow or lose every digit
        raise InvalidInputError(
            f"{name} must have eigenvalues >= {SMALLEST_STIFFNESS:g} [{unit}], its smallest is "
            f"{eigenvalues[0]:.6g} (a subnormal or underflowed number?)"
        )
    return array


def _is_number(x: object) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_))


def _holds_non_number(items: list | tuple) -> bool:
    for x in items:
        if isinstance(x, (list, tuple)):
            if _holds_non_number(x):
                return True
        elif isinstance(x, (bool, np.bool_, str, bytes)):
            return True
    return False


def _short(value: object, limit: int = 120) -> str:
    text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
