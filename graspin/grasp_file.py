"""Grasp files: a hand, its configuration, contacts, servo stiffness and forces, in TOML.

A grasp file names everything :class:`graspin.Grasp` needs (README, "Grasp files")::

    hand = "allegro_right"            # an example hand, or a URDF path (relative to this file)
    tips = ["link_3.0_tip", ...]      # optional fingertip links (default: every leaf link)
    joint_stiffness = 3.0             # [N·m/rad, N/m]: number, nv numbers or table by joint
    object_origin = [0.09, 0.0, 0.02] # optional [m]; default: the centroid of the contacts

    [q]                               # or q = [...] (nq numbers, Pinocchio order)
    "joint_1.0" = 0.8                 # joints not named stay at the neutral configuration

    [[contacts]]
    link = "link_3.0_tip"
    point = [0.1, 0.02, 0.06]         # [m], hand base frame
    normal = [0.0, 0.3, 0.95]         # object's outward normal (the finger presses along -normal)
    model = { type = "point", mu = 0.5 }   # or "soft_finger" (torsion_mu [m]) or "planar"

    [forces]                          # optional
    values = [...]                    # nc numbers [N, N·m], in the column order of grasp.G
    external_wrench = [0, 0, -1, 0, 0, 0]  # optional [N; N·m about O], applied by the world

Every mistake raises a graspin error whose message starts with the file and the key
(``grasp.toml: contacts[1].model.mu: ...``); unknown keys are errors that list the known ones.

The parser is one small function per section, each declaring its keys in a :class:`_Table`; a new
key or section is one entry in that section's ``KEYS`` and a line that reads it.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graspin.catalog import EXAMPLE_HANDS, example_hands
from graspin.contact import Contact
from graspin.contact_models import ContactModel, PlanarContact, PointContact, SoftFinger
from graspin.exceptions import GraspinError, InvalidInputError, UnknownNameError
from graspin.grasp import Grasp
from graspin.hand import Hand
from graspin.validation import readonly, spd_matrix

__all__ = ["GraspSpec", "grasp_from_dict", "load_grasp_file"]


@dataclass(frozen=True)
class GraspSpec:
    """What a grasp file describes: the grasp and the loads on it.

    Attributes:
        grasp: the :class:`graspin.Grasp`.
        forces: contact forces [N, N·m] of shape (nc,) in the column order of ``grasp.G``,
            checked to balance ``external_wrench``; None when the file gives none.
        external_wrench: wrench the world applies to the object [N; N·m about O] (6,), or None.
        path: the file read, or None for a dict.
    """

    grasp: Grasp
    forces: np.ndarray | None
    external_wrench: np.ndarray | None
    path: Path | None

    def stiffness(self):
        """``grasp.stiffness(forces, external_wrench=...)``: a :class:`graspin.GraspStiffness`."""
        return self.grasp.stiffness(self.forces, external_wrench=self.external_wrench)


def load_grasp_file(path: str | Path) -> GraspSpec:
    """Read a grasp file (TOML, format in the module docstring and the README).

    Args:
        path: the file; a relative URDF path in it is taken relative to the file's folder.

    Raises:
        OSError: the file cannot be read.
        InvalidInputError: the file is not TOML, or a key is unknown, missing or has a bad value;
            the message names the file, the key and what was expected.
        UnknownNameError: a link, joint or example hand that does not exist (the known ones
            are listed).
        URDFError: the URDF named by ``hand`` is missing or does not parse.
        UnbalancedForcesError: the forces do not balance the external wrench.
    """
    path = Path(path)
    with path.open("rb") as stream:
        try:
            data = tomllib.load(stream)
        except tomllib.TOMLDecodeError as exc:
            raise InvalidInputError(f"{path}: not a valid TOML file: {exc}") from exc
        except UnicodeDecodeError as exc:
            raise InvalidInputError(f"{path}: not a UTF-8 text file: {exc}") from exc
    return grasp_from_dict(data, source=str(path), base_dir=path.parent, path=path)


def grasp_from_dict(
    data: Mapping[str, Any],
    *,
    source: str = "<grasp>",
    base_dir: str | Path | None = None,
    path: Path | None = None,
) -> GraspSpec:
    """Build a :class:`GraspSpec` from an already parsed grasp file (a dict of TOML values).

    Args:
        data: the parsed file.
        source: name used in error messages (the file name).
        base_dir: folder against which a relative URDF path is resolved (default: the
            current directory).
        path: recorded as :attr:`GraspSpec.path`.

    Raises:
        The errors of :func:`load_grasp_file`.
    """
    top = _Table(data, source, "", TOP_LEVEL_KEYS)
    hand = top.take("hand", lambda v, at: _hand(v, at, base_dir, top.get("tips")))
    q = top.take("q", lambda v, at: _configuration(v, at, hand), default=None)
    if q is None:
        q = hand.neutral()
    joint_stiffness = top.take("joint_stiffness", lambda v, at: _joint_stiffness(v, at, hand))
    contacts = top.take("contacts", lambda v, at: _contacts(v, at, hand))
    origin = top.take("object_origin", lambda v, at: _vector(v, at, 3), default=None)
    with _context(source, ""):
        grasp = Grasp(hand, q, contacts, joint_stiffness=joint_stiffness, object_origin=origin)
    forces, wrench = None, None
    if "forces" in data:
        forces, wrench = _forces(_Table(data["forces"], source, "forces", FORCES_KEYS), grasp)
    return GraspSpec(grasp=grasp, forces=forces, external_wrench=wrench, path=path)


# -- the sections -------------------------------------------------------------------------------

#: Top-level keys and what each holds (shown when a key is unknown or missing).
TOP_LEVEL_KEYS = {
    "hand": "a bundled example hand name or a URDF path",
    "tips": "fingertip links: a list of link names or a table finger -> link",
    "q": "the joint configuration: nq numbers, or a table joint name -> value [rad, m]",
    "joint_stiffness": "servo stiffness [N·m/rad, N/m]: a number, nv numbers or a table by joint",
    "object_origin": "origin O of the object frame [m], 3 numbers",
    "contacts": "an array of tables [[contacts]] with link, point, normal, model",
    "forces": "a table [forces] with values and optional external_wrench",
}

CONTACT_KEYS = {
    "link": "the name of the link that touches the object",
    "point": "the contact point [m] in the hand's base frame, 3 numbers",
    "normal": "the object's outward normal at the point, 3 numbers",
    "tangent": "optional direction of the contact frame's first axis l, 3 numbers",
    "model": 'a table { type = "point" | "soft_finger" | "planar", mu = ..., ... }',
}


@dataclass(frozen=True)
class ModelType:
    """A contact model a grasp file can name: its class and its parameters (keyword arguments).

    Every parameter is a number except ``stiffness`` (a number, a list or a matrix).
    """

    cls: type[ContactModel]
    required: tuple[str, ...]
    optional: tuple[str, ...] = ("stiffness",)

    @property
    def parameters(self) -> tuple[str, ...]:
        """All the parameters, required first."""
        return self.required + self.optional


#: The ``type`` values of a contact's ``model`` table; a new model is one entry here (and its
#: parameters' descriptions in MODEL_KEYS).
MODEL_TYPES: dict[str, ModelType] = {
    "point": ModelType(PointContact, ("mu",)),
    "soft_finger": ModelType(SoftFinger, ("mu", "torsion_mu")),
    "planar": ModelType(PlanarContact, ("mu",)),
}

MODEL_KEYS = {
    "type": "the contact model: " + ", ".join(map(repr, MODEL_TYPES)),
    "mu": "the Coulomb friction coefficient, a number >= 0",
    "torsion_mu": "the torsional friction coefficient [m] (soft_finger only)",
    "stiffness": "fingertip stiffness on the transmitted components: a number, a list "
    "(diagonal) or a matrix [N/m, N·m/rad]",
}

FORCES_KEYS = {
    "values": "the contact forces [N, N·m], nc numbers in the column order of grasp.G",
    "external_wrench": "the wrench the world applies to the object [N; N·m about O], 6 numbers",
}


def _hand(value, at: str, base_dir, tips) -> Hand:
    name = _string(value, at, TOP_LEVEL_KEYS["hand"])
    source = _source(at)
    tips_value = None if tips is None else _tips(tips, f"{source}: tips")
    if name in EXAMPLE_HANDS:
        return _load_hand(Hand.from_example, name, tips_value, source)
    urdf = Path(name)
    if not urdf.is_absolute() and base_dir is not None:
        urdf = Path(base_dir) / urdf
    if not urdf.is_file():
        raise InvalidInputError(
            f"{at}: expected a bundled example hand ({', '.join(example_hands())}) or the path "
            f"of a URDF file, got {name!r} (no file {str(urdf)!r})"
        )
    return _load_hand(Hand.from_urdf, urdf, tips_value, source)


def _load_hand(loader, name, tips, source: str) -> Hand:
    try:
        return loader(name, tips=tips)
    except UnknownNameError as exc:  # the only names looked up here are the tips
        _prefix(exc, source, "tips")
        raise
    except GraspinError as exc:
        _prefix(exc, source, "hand")
        raise


def _tips(value, at: str):
    if isinstance(value, list):
        return [_string(v, f"{at}[{i}]", "a link name") for i, v in enumerate(value)]
    if isinstance(value, dict):
        return {str(k): _string(v, f"{at}.{k}", "a link name") for k, v in value.items()}
    raise InvalidInputError(
        f"{at}: expected a list of link names or a table finger -> link, got {value!r}"
    )


def _configuration(value, at: str, hand: Hand) -> np.ndarray:
    if isinstance(value, dict):
        return hand.configuration(_by_joint(value, at, hand, required=False))
    return _vector(value, at, hand.nq, what=f"{hand.nq} numbers (Pinocchio order) or a table")


def _joint_stiffness(value, at: str, hand: Hand) -> np.ndarray:
    if isinstance(value, dict):
        values = _by_joint(value, at, hand, required=True)
        stiffness = np.array([values[name] for name in hand.joint_names])
    elif isinstance(value, list):
        stiffness = _vector(value, at, hand.nv, what=f"{hand.nv} numbers (velocity order)")
    else:
        stiffness = _number(value, at, "a number, a list of nv numbers or a table by joint name")
    with _context(*_split(at)):
        return spd_matrix("joint_stiffness", stiffness, hand.nv, "N·m/rad, N/m")


def _by_joint(value: dict, at: str, hand: Hand, *, required: bool) -> dict[str, float]:
    joints = {}
    for name, v in value.items():
        if name not in hand.joint_names:
            raise InvalidInputError(
                f"{at}: unknown joint {name!r}; expected one of: {', '.join(hand.joint_names)}"
            )
        joints[name] = _number(v, f"{at}.{name}", "a number")
    missing = [name for name in hand.joint_names if name not in joints]
    if required and missing:
        raise InvalidInputError(f"{at}: expected a value for every joint, missing {missing}")
    return joints


def _contacts(value, at: str, hand: Hand) -> list[Contact]:
    if not isinstance(value, list) or not value:
        raise InvalidInputError(
            f"{at}: expected at least one [[contacts]] table (link, point, normal, model), "
            f"got {value!r}"
        )
    source, key = _split(at)
    return [_contact(item, source, f"{key}[{i}]", hand) for i, item in enumerate(value)]


def _contact(item, source: str, key: str, hand: Hand) -> Contact:
    table = _Table(item, source, key, CONTACT_KEYS)
    link = table.take("link", lambda v, at: _link(v, at, hand))
    point = table.take("point", lambda v, at: _vector(v, at, 3))
    normal = table.take("normal", lambda v, at: _vector(v, at, 3))
    tangent = table.take("tangent", lambda v, at: _vector(v, at, 3), default=None)
    model = table.take("model", lambda v, at: _model(v, at))
    with _context(source, key):
        return Contact(link, point, normal, model, tangent=tangent)


def _link(value, at: str, hand: Hand) -> str:
    link = _string(value, at, "a link name")
    with _context(*_split(at)):
        hand.link_frame_id(link)  # UnknownNameError listing the links
    return link


def _model(value, at: str) -> ContactModel:
    source, key = _split(at)
    table = _Table(value, source, key, MODEL_KEYS)
    kind = table.take("type", lambda v, a: _string(v, a, MODEL_KEYS["type"]))
    if kind not in MODEL_TYPES:
        raise InvalidInputError(
            f"{at}.type: expected one of {', '.join(map(repr, MODEL_TYPES))}, got {kind!r}"
        )
    model = MODEL_TYPES[kind]
    for name in table.present():
        if name not in model.parameters and name != "type":
            raise InvalidInputError(
                f"{at}.{name}: not a parameter of a {kind!r} contact; expected: "
                f"{', '.join(model.parameters)}"
            )
    kwargs = {}
    for name in model.parameters:
        parse = _stiffness_value if name == "stiffness" else _number_of(MODEL_KEYS[name])
        value = table.take(name, parse, default=_Table.REQUIRED if name in model.required else None)
        if value is not None:
            kwargs[name] = value
    with _context(source, key):
        return model.cls(**kwargs)


def _number_of(what: str):
    return lambda value, at: _number(value, at, what)


def _stiffness_value(value, at: str):
    if isinstance(value, list):
        if value and all(isinstance(row, list) for row in value):
            return np.array([_vector(row, f"{at}[{i}]", len(row)) for i, row in enumerate(value)])
        return _vector(value, at, len(value))
    return _number(value, at, MODEL_KEYS["stiffness"])


def _forces(table: _Table, grasp: Grasp):
    values = table.take("values", lambda v, at: _vector(v, at, grasp.nc, what=_forces_shape(grasp)))
    wrench = table.take("external_wrench", lambda v, at: _vector(v, at, 6), default=None)
    with _context(table.source, "forces"):
        forces = grasp.contact_forces(values, external_wrench=wrench)
    return forces, None if wrench is None else readonly(wrench)


def _forces_shape(grasp: Grasp) -> str:
    return f"{grasp.nc} numbers, one per column of grasp.G ({', '.join(grasp.component_labels())})"


# -- values -------------------------------------------------------------------------------------


def _number(value, at: str, what: str) -> float:
    # TOML booleans are Python ints: a number must not be true/false.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InvalidInputError(f"{at}: expected {what}, got {value!r}")
    if not math.isfinite(value):
        raise InvalidInputError(f"{at}: expected a finite number (no nan or inf), got {value!r}")
    return float(value)


def _vector(value, at: str, n: int, *, what: str | None = None) -> np.ndarray:
    what = what or f"{n} numbers"
    if not isinstance(value, list) or len(value) != n:
        raise InvalidInputError(f"{at}: expected a list of {what}, got {_short(value)}")
    return np.array([_number(v, f"{at}[{i}]", "a number") for i, v in enumerate(value)])


def _string(value, at: str, what: str) -> str:
    if not isinstance(value, str):
        raise InvalidInputError(f"{at}: expected {what} (a string), got {value!r}")
    return value


def _short(value, limit: int = 100) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


# -- tables and error context -------------------------------------------------------------------


class _Table:
    """A TOML table being read: rejects unknown keys, parses the known ones on demand.

    ``keys`` maps every key the table may hold to a description, so that errors for unknown
    and missing keys say what is expected.
    """

    def __init__(self, data, source: str, key: str, keys: Mapping[str, str]):
        if not isinstance(data, dict):
            where = key or "the file"
            raise InvalidInputError(
                f"{source}: {where}: expected a table with keys {', '.join(keys)}, got "
                f"{_short(data)}"
            )
        self.data, self.source, self.key, self.keys = data, source, key, keys
        unknown = [k for k in data if k not in keys]
        if unknown:
            raise InvalidInputError(
                f"{source}: {_join(key, unknown[0])}: unknown key; expected one of: "
                f"{', '.join(keys)}"
            )

    def at(self, name: str) -> str:
        """The error-message prefix of key ``name``: 'file: table.name'."""
        return f"{self.source}: {_join(self.key, name)}"

    def get(self, name: str):
        """The raw value of ``name`` (None when absent), without taking it."""
        return self.data.get(name)

    def present(self) -> list[str]:
        """The keys the table holds."""
        return list(self.data)

    #: ``take``'s default meaning "the key must be there".
    REQUIRED = object()

    def take(self, name: str, parse: Callable[[Any, str], Any], default=REQUIRED):
        """Parse key ``name`` with ``parse(value, at)``; absent: ``default`` or an error."""
        if name not in self.data:
            if default is _Table.REQUIRED:
                raise InvalidInputError(f"{self.at(name)}: missing; expected {self.keys[name]}")
            return default
        return parse(self.data[name], self.at(name))


def _join(table: str, key: str) -> str:
    return f"{table}.{key}" if table else key


def _split(at: str) -> tuple[str, str]:
    source, _, key = at.rpartition(": ")
    return source, key


def _source(at: str) -> str:
    return _split(at)[0]


def _prefix(exc: GraspinError, source: str, key: str) -> None:
    """Start the message of ``exc`` with 'file: key: ' unless it already names the file."""
    prefix = f"{source}: {key}: " if key else f"{source}: "
    if exc.args and isinstance(exc.args[0], str) and not exc.args[0].startswith(f"{source}:"):
        exc.args = (prefix + exc.args[0], *exc.args[1:])


class _context:  # noqa: N801 (used as a statement: `with _context(...)`)
    """Prefix the message of a graspin error raised inside with 'file: key: '.

    The error keeps its class (and data such as an UnknownNameError's list of names).
    """

    def __init__(self, source: str, key: str):
        self.source, self.key = source, key

    def __enter__(self):
        return self

    def __exit__(self, kind, exc, traceback):
        if isinstance(exc, GraspinError):
            _prefix(exc, self.source, self.key)
        return False
