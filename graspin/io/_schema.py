"""The engine under the grasp-file reader: tables of declared keys, typed values, error text.

A file section is read through a :class:`Table`, which knows every key the section may hold
and a description of each, so that an unknown or a missing key is an error listing what is
expected. Values are parsed by small functions ``parse(value, at) -> parsed``, where ``at`` is
the error-message prefix of the key (``"grasp.toml: contacts[1].model.mu"``); each raises an
:class:`graspin.InvalidInputError` that starts with ``at``, names the bad value and says what
was expected. :class:`context` gives the same prefix to a graspin error raised by the library
while a key is being turned into an object.

Nothing here knows grasps: :mod:`graspin.io.grasp_file` declares the sections and their keys.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from types import TracebackType
from typing import Any

import numpy as np

from graspin.exceptions import GraspinError, InvalidInputError

#: A value parser: ``parse(value, at)`` with ``at`` the key's error-message prefix.
Parser = Callable[[Any, str], Any]


# -- values -------------------------------------------------------------------------------------


def number(value: Any, at: str, what: str) -> float:
    """A finite number; ``what`` describes it in the error message."""
    # TOML booleans are Python ints: a number must not be true/false.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidInputError(f"{at}: expected {what}, got {value!r}")
    if not math.isfinite(value):
        raise InvalidInputError(f"{at}: expected a finite number (no nan or inf), got {value!r}")
    return float(value)


def vector(value: Any, at: str, n: int, *, what: str | None = None) -> np.ndarray:
    """A list of ``n`` finite numbers, as an array of shape (n,)."""
    what = what or f"{n} numbers"
    if not isinstance(value, list) or len(value) != n:
        raise InvalidInputError(f"{at}: expected a list of {what}, got {short(value)}")
    return np.array([number(v, f"{at}[{i}]", "a number") for i, v in enumerate(value)])


def string(value: Any, at: str, what: str) -> str:
    """A string; ``what`` describes it in the error message."""
    if not isinstance(value, str):
        raise InvalidInputError(f"{at}: expected {what} (a string), got {value!r}")
    return value


def short(value: Any, limit: int = 100) -> str:
    """The repr of ``value``, cut to ``limit`` characters for an error message."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def number_of(what: str, *, infinite: bool = False) -> Parser:
    """A parser of a finite number (or of +inf too, with ``infinite``)."""
    if infinite:
        return lambda value, at: (
            math.inf if isinstance(value, float) and value == math.inf else number(value, at, what)
        )
    return lambda value, at: number(value, at, what)


def nonnegative_of(what: str) -> Parser:
    """A parser of a finite number >= 0."""

    def parse(value: Any, at: str) -> float:
        x = number(value, at, what)
        if x < 0:
            raise InvalidInputError(f"{at}: expected {what}, got {value!r}")
        return x

    return parse


def positive_of(what: str) -> Parser:
    """A parser of a finite number > 0."""

    def parse(value: Any, at: str) -> float:
        x = number(value, at, what)
        if not x > 0:
            raise InvalidInputError(f"{at}: expected {what}, got {value!r}")
        return x

    return parse


def boolean_of(what: str) -> Parser:
    """A parser of true or false."""

    def parse(value: Any, at: str) -> bool:
        if not isinstance(value, bool):
            raise InvalidInputError(f"{at}: expected {what} (true or false), got {value!r}")
        return value

    return parse


# -- tables and error context -------------------------------------------------------------------


class Table:
    """A TOML table being read: rejects unknown keys, parses the known ones on demand.

    ``keys`` maps every key the table may hold to a description, so that errors for unknown
    and missing keys say what is expected.

    Attributes:
        data: the table's raw values.
        source: the file's name in error messages.
        key: the table's own key (``"contacts[1]"``), "" for the file's top level.
        keys: every key the table may hold -> its description.
    """

    def __init__(self, data: Any, source: str, key: str, keys: Mapping[str, str]):
        if not isinstance(data, dict):
            where = key or "the file"
            raise InvalidInputError(
                f"{source}: {where}: expected a table with keys {', '.join(keys)}, got "
                f"{short(data)}"
            )
        self.data, self.source, self.key, self.keys = data, source, key, keys
        unknown = [k for k in data if k not in keys]
        if unknown:
            raise InvalidInputError(
                f"{source}: {join(key, unknown[0])}: unknown key; expected one of: "
                f"{', '.join(keys)}"
            )

    def at(self, name: str) -> str:
        """The error-message prefix of key ``name``: 'file: table.name'."""
        return f"{self.source}: {join(self.key, name)}"

    def get(self, name: str) -> Any:
        """The raw value of ``name`` (None when absent), without taking it."""
        return self.data.get(name)

    def present(self) -> list[str]:
        """The keys the table holds."""
        return list(self.data)

    #: ``take``'s default meaning "the key must be there".
    REQUIRED = object()

    def take(self, name: str, parse: Parser, default: Any = REQUIRED) -> Any:
        """Parse key ``name`` with ``parse(value, at)``; absent: ``default`` or an error."""
        if name not in self.data:
            if default is Table.REQUIRED:
                raise InvalidInputError(f"{self.at(name)}: missing; expected {self.keys[name]}")
            return default
        return parse(self.data[name], self.at(name))


def join(table: str, key: str) -> str:
    """The dotted key of ``key`` in ``table`` ("" for the top level)."""
    return f"{table}.{key}" if table else key


def split(at: str) -> tuple[str, str]:
    """An error-message prefix 'file: key' as (file, key)."""
    source, _, key = at.rpartition(": ")
    return source, key


def source_of(at: str) -> str:
    """The file of an error-message prefix 'file: key'."""
    return split(at)[0]


def prefix(exc: GraspinError, source: str, key: str) -> None:
    """Start the message of ``exc`` with 'file: key: ' unless it already names the file."""
    start = f"{source}: {key}: " if key else f"{source}: "
    if exc.args and isinstance(exc.args[0], str) and not exc.args[0].startswith(f"{source}:"):
        exc.args = (start + exc.args[0], *exc.args[1:])


class context:  # noqa: N801 (used as a statement: `with context(...)`)
    """Prefix the message of a graspin error raised inside with 'file: key: '.

    The error keeps its class (and data such as an UnknownNameError's list of names).
    """

    def __init__(self, source: str, key: str):
        self.source, self.key = source, key

    def __enter__(self) -> context:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> bool:
        if isinstance(exc, GraspinError):
            prefix(exc, self.source, self.key)
        return False
