"""MJCF files prepared for Pinocchio's parser, and their numbers checked before it reads them.

Pinocchio's MJCF parser needs help that MuJoCo does not: ``<include>`` elements expanded, every
body kept under ``<worldbody>`` where MuJoCo puts it, free base joints dropped (a hand is fixed to
the world), and slide ranges given in metres (some Pinocchio versions scaled them). Malformed
numbers are refused here: Pinocchio took them as zeros or left them uninitialised.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import tempfile
import xml.etree.ElementTree as ElementTree
from collections.abc import Iterator
from pathlib import Path

import pinocchio as pin

from graspin.exceptions import URDFError
from graspin.hands.files import _parse_xml, _wrong_root_message, read_hand_file


def _drop_free_joints(root: ElementTree.Element) -> list[str]:
    """Remove the free joints of the bodies under <worldbody>; their names (or types)."""
    dropped = []
    for worldbody in root.iter("worldbody"):
        for body in worldbody.findall("body"):
            for element in list(body):
                free = element.tag == "freejoint" or (
                    element.tag == "joint" and element.get("type") == "free"
                )
                if free:
                    dropped.append(element.get("name", element.tag))
                    body.remove(element)
    return dropped


#: Numeric attributes of MJCF bodies, joints, geoms and sites, and how many numbers each takes.
_MJCF_NUMBERS = {
    "pos": (3,),
    "quat": (4,),
    "euler": (3,),
    "axisangle": (4,),
    "xyaxes": (6,),
    "zaxis": (3,),
    "axis": (3,),
    "range": (2,),
    "actuatorfrcrange": (2,),
    "fromto": (6,),
    "size": (1, 2, 3),
}
_MJCF_ELEMENTS = ("body", "joint", "geom", "site", "inertial")


def _check_mjcf_numbers(root: ElementTree.Element, path: Path) -> None:
    """Refuse malformed numbers in bodies, joints, geoms and sites.

    Pinocchio's MJCF parser took pos="a b c" as zeros and gave range="1" an uninitialised
    upper limit (6.95e-310).
    """
    for element in root.iter():
        if element.tag not in _MJCF_ELEMENTS:
            continue
        for name, counts in _MJCF_NUMBERS.items():
            text = element.get(name)
            if text is None:
                continue
            try:
                values = [float(x) for x in text.split()]
            except ValueError:
                values = None
            if values is None or len(values) not in counts or not all(map(math.isfinite, values)):
                what = " or ".join(map(str, counts))
                label = f"<{element.tag} name={element.get('name')!r}>"
                raise URDFError(
                    f"MJCF {str(path)!r}: {label} {name}={text!r}: expected {what} finite numbers"
                )
            if name == "quat" and not any(values):
                label = f"<{element.tag} name={element.get('name')!r}>"
                raise URDFError(
                    f"MJCF {str(path)!r}: {label} quat={text!r}: expected a non-zero quaternion"
                )


#: The most <include> elements graspin expands in one MJCF file (a file including itself ends
#: there).
MAX_MJCF_INCLUDES = 64


def _expand_includes(root: ElementTree.Element, directory: Path, path: Path) -> bool:
    """Replace each <include file="..."/> by the children of that file's root; whether any.

    MuJoCo's semantics (file names relative to the main file's folder); Pinocchio's parser
    does not expand them (an included hand was "no body found"). Each file is read with the
    checks of :func:`read_hand_file`.
    """
    count = 0
    while True:
        found = next(
            (
                (parent, child)
                for parent in root.iter()
                for child in parent
                if child.tag == "include"
            ),
            None,
        )
        if found is None:
            return count > 0
        count += 1
        if count > MAX_MJCF_INCLUDES:
            raise URDFError(
                f"MJCF {str(path)!r} has more than {MAX_MJCF_INCLUDES} <include> elements "
                "(does a file include itself?)"
            )
        parent, include = found
        name = include.get("file")
        if not name:
            raise URDFError(f"MJCF {str(path)!r}: an <include> without a file attribute")
        file = Path(name) if Path(name).is_absolute() else directory / name
        included = _parse_xml(read_hand_file(file, "MJCF include"), file, "MJCF include")
        if included.tag != "mujoco":
            raise URDFError(_wrong_root_message(included.tag, file, "MJCF"))
        index = list(parent).index(include)
        parent.remove(include)
        for offset, child in enumerate(list(included)):
            parent.insert(index + offset, child)


_POSE_ATTRIBUTES = ("pos", "quat", "euler", "axisangle", "xyaxes", "zaxis")


def _wrap_root_bodies(root: ElementTree.Element) -> bool:
    """Put the bodies under <worldbody> into one body at the world origin; whether it did.

    Pinocchio's MJCF parser builds the model from the first body under <worldbody> only and
    puts that body at the origin whatever its pose: a wrapper keeps every body where MuJoCo
    puts it. Files with one body at the origin are left as they are.
    """
    changed = False
    for worldbody in root.iter("worldbody"):
        bodies = worldbody.findall("body")
        if not bodies or (
            len(bodies) == 1 and not any(a in bodies[0].attrib for a in _POSE_ATTRIBUTES)
        ):
            continue
        names = {body.get("name") for body in root.iter("body")}
        wrapper = ElementTree.Element(
            "body", name="world" if "world" not in names else "graspin_world"
        )
        worldbody.insert(list(worldbody).index(bodies[0]), wrapper)
        for body in bodies:
            worldbody.remove(body)
            wrapper.append(body)
        changed = True
    return changed


@contextlib.contextmanager
def _mjcf_file(text: str, directory: Path, given: Path | None) -> Iterator[Path]:
    """A file holding ``text`` for Pinocchio's MJCF parser, which reads files only.

    The given file when unchanged; otherwise a temporary file in ``directory`` (so that
    relative includes and mesh paths still resolve) or, if that is not writable, in the
    system's temporary folder.
    """
    if given is not None:
        yield given
        return
    for folder in (directory, None):
        try:
            handle = tempfile.NamedTemporaryFile(
                "w", suffix=".xml", prefix=".graspin_", dir=folder, delete=False, encoding="utf-8"
            )
        except OSError:
            continue
        try:
            with handle:
                handle.write(text)
            yield Path(handle.name)
        finally:
            with contextlib.suppress(OSError):
                os.unlink(handle.name)
        return
    raise URDFError("cannot write a temporary file for the MJCF parser")  # pragma: no cover


def _angles_in_degrees(root: ElementTree.Element) -> bool:
    angle = "degree"  # MuJoCo's default
    for compiler in root.iter("compiler"):
        angle = compiler.get("angle", angle)
    return angle == "degree"


@functools.cache
def _pinocchio_scales_slide_ranges() -> bool:
    """Whether Pinocchio's MJCF parser converts slide-joint ranges [m] as if degrees.

    pin 4.1 does (a range of ±1 m becomes ±π/180 m under MuJoCo's default angle="degree");
    checked on a one-joint file so that a fixed Pinocchio needs no change here.
    """
    text = (
        '<mujoco><worldbody><body name="b"><joint name="s" type="slide" axis="1 0 0" '
        'range="-1 1"/><geom type="sphere" size="0.1"/></body></worldbody></mujoco>'
    )
    with _mjcf_file(text, Path(tempfile.gettempdir()), None) as file:
        model = pin.buildModelFromMJCF(str(file))
    return abs(float(model.upperPositionLimit[0]) - math.pi / 180) < 1e-12


def _unscale_slide_limits(model: pin.Model) -> None:
    lower, upper = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    for j in range(1, model.njoints):
        joint = model.joints[j]
        if joint.shortname().startswith("JointModelP") and joint.nq == 1:
            lower[joint.idx_q] *= 180 / math.pi
            upper[joint.idx_q] *= 180 / math.pi
    model.lowerPositionLimit, model.upperPositionLimit = lower, upper
