"""Errors and warnings raised by graspin.

Every error derives from :class:`GraspinError`; each carries the offending value and says what was
expected, so that the CLI can print it as one line.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from os import PathLike
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np


class GraspinError(Exception):
    """Base class of every error raised by graspin."""


class InvalidInputError(GraspinError, ValueError):
    """A user-supplied value has the wrong shape, sign or content."""


class ContactGapError(InvalidInputError):
    """Fingertips that should touch the object are too far from it or penetrate it.

    Attributes:
        gaps: signed distance [m] of each offending fingertip link to the object (negative:
            penetration), a dict link -> gap.
        tolerance: the tolerance [m] the gaps exceed.
    """

    def __init__(self, message: str, gaps: Mapping[str, float], tolerance: float):
        self.gaps = dict(gaps)
        self.tolerance = tolerance
        super().__init__(message)

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.args[0], self.gaps, self.tolerance))


class GraspFileError(GraspinError, OSError):
    """A grasp file cannot be read: missing, a folder, a pipe or device, too large, unreadable.

    Also an :class:`OSError`, so ``except OSError`` still catches a missing file.

    Attributes:
        path: the file, as given.
    """

    def __init__(self, message: str, path: str | PathLike[str] | None = None):
        # OSError's own constructor reads two arguments as (errno, strerror): pass one
        super().__init__(message)
        self.path = path

    def __str__(self) -> str:
        return self.args[0]

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.args[0], self.path))


class URDFError(GraspinError):
    """A URDF file does not exist, does not parse, or describes a hand graspin cannot use."""


class UnknownNameError(GraspinError, KeyError):
    """A link, joint, finger or example hand name that does not exist.

    Attributes:
        kind: what was looked up ("link", "joint", "example hand", ...).
        name: the name given.
        known: the names that exist.
    """

    def __init__(self, kind: str, name: str, known: Iterable[str]):
        self.kind = kind
        self.name = name
        self.known = tuple(known)
        super().__init__(f"unknown {kind} {name!r}; expected one of: {', '.join(self.known)}")

    def __str__(self) -> str:
        # KeyError would print the repr of the message; keep it readable.
        return self.args[0]

    def __reduce__(self) -> tuple[Any, ...]:
        # errors cross process boundaries (batch workers): rebuild from the data, not the text
        return (type(self), (self.kind, self.name, self.known))


class SingularGraspError(GraspinError):
    """The linearised grasp equations are singular (e.g. a finger at a singular configuration)."""


class UnbalancedForcesError(GraspinError):
    """Contact forces and external wrench do not balance.

    Attributes:
        residual: the net wrench [N; N·m] left over, of shape (6,).
    """

    def __init__(self, message: str, residual: np.ndarray):
        self.residual = residual
        super().__init__(message)

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.args[0], self.residual))


class ConvergenceError(GraspinError):
    """An iterative solver (quasi-static Newton, QP) did not converge."""


class InfeasibleError(GraspinError):
    """An optimisation problem (e.g. internal-force selection) has no solution."""


class GraspinWarning(UserWarning):
    """A soft problem with the input: results are computed but may not mean what you expect."""
