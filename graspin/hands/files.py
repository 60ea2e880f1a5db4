"""Hand files read with care: the text of any hand file, and URDF's checks and geometry.

:class:`graspin.Hand` loads through these functions. A hand file is read only if it is a
regular UTF-8 file of at most :data:`MAX_HAND_FILE_BYTES`, without DTD or entities, nested at
most :data:`MAX_XML_DEPTH` levels; URDF primitives are checked before Pinocchio reads them (it
took malformed values as zeros or left them uninitialised). MJCF files are prepared for
Pinocchio's parser in :mod:`graspin.hands.mjcf`, Pinocchio's XML model archives are checked in
:mod:`graspin.hands.archive`.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import re
import stat
import sys
import tempfile
import xml.etree.ElementTree as ElementTree
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pinocchio as pin

from graspin.exceptions import URDFError

logger = logging.getLogger(__name__)

#: The largest hand file graspin reads [bytes]: real hand descriptions are kilobytes; a cap keeps
#: a wrong path (a disk image, /dev/zero) from being read whole.
MAX_HAND_FILE_BYTES = 50 * 2**20

#: The deepest element nesting graspin passes to Pinocchio's parsers: real hands nest a few
#: dozen levels; Pinocchio's MJCF parser recurses per level and crashed (SIGSEGV) at 100,000.
MAX_XML_DEPTH = 256

#: Root elements of the hand file formats.
_ROOTS = {"robot": "URDF", "mujoco": "MJCF"}

# -- reading hand files -----------------------------------------------------------------------


def read_hand_file(path: str | Path, what: str = "hand") -> str:
    """The text of a hand file, read safely: at most :data:`MAX_HAND_FILE_BYTES`, UTF-8.

    Args:
        path: the file.
        what: the format named in messages ("URDF", "MJCF" or "hand").

    Raises:
        URDFError: the path does not exist, is a directory or not a regular file (a FIFO, a
            device: refused without opening it, so nothing blocks), cannot be read, is larger
            than the cap, or is not UTF-8 text.
    """
    path = Path(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise URDFError(f"{what} file {str(path)!r} does not exist") from None
    except OSError as exc:
        raise URDFError(f"{what} file {str(path)!r} cannot be read: {exc.strerror}") from exc
    if stat.S_ISDIR(info.st_mode):
        raise URDFError(f"{what} file {str(path)!r} is a directory; expected a {what} file")
    if not stat.S_ISREG(info.st_mode):
        raise URDFError(
            f"{what} file {str(path)!r} is not a regular file (a pipe, device or socket); "
            f"expected a {what} file"
        )
    too_big = (
        f"{what} file {str(path)!r} is larger than {MAX_HAND_FILE_BYTES // 2**20} MB; "
        "graspin reads hand files up to that size (is it the right file?)"
    )
    if info.st_size > MAX_HAND_FILE_BYTES:
        raise URDFError(too_big)
    try:
        with open(path, "rb") as stream:
            data = stream.read(MAX_HAND_FILE_BYTES + 1)
    except OSError as exc:
        raise URDFError(f"{what} file {str(path)!r} cannot be read: {exc.strerror}") from exc
    if len(data) > MAX_HAND_FILE_BYTES:
        raise URDFError(too_big)
    return _decode(data, path, what)


def hand_file_format(path: str | Path) -> str:
    """The format of a hand file, "urdf" or "mjcf", by its root element.

    Raises:
        URDFError: as :func:`read_hand_file`, or the root element is neither <robot> nor
            <mujoco>.
    """
    path = Path(path)
    root = _parse_xml(read_hand_file(path), path, "hand")
    if root.tag not in _ROOTS:
        raise URDFError(_wrong_root_message(root.tag, path, "hand"))
    return _ROOTS[root.tag].lower()


def _decode(data: bytes, path: Path, what: str) -> str:
    if b"\x00" in data[:65536]:
        raise URDFError(f"{what} file {str(path)!r} is binary, not XML text")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise URDFError(
            f"{what} file {str(path)!r} is not UTF-8 text (byte {data[exc.start]:#04x} at "
            f"offset {exc.start}); save it as UTF-8"
        ) from None
    return text.removeprefix("\ufeff")


_DTD = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)

#: The one DTD a hand file may have: the bare declaration that opens every boost XML archive
#: (Pinocchio's ``saveToXML``), without internal subset or entities.
_BOOST_DOCTYPE = re.compile(
    r"\A\s*(<\?xml[^<>]*\?>\s*)?(?P<dtd><!DOCTYPE boost_serialization>)"
    r"(?=\s*<boost_serialization[\s>])"
)


def _parse_xml(text: str, path: Path, what: str) -> ElementTree.Element:
    boost = _BOOST_DOCTYPE.match(text)
    if boost:  # the archive's own declaration, checked again below for any other
        start, end = boost.span("dtd")
        text = text[:start] + " " * (end - start) + text[end:]
    if _DTD.search(text):
        # yourdfpy (lxml) expands internal entities and Pinocchio does not: the two parsers
        # would see different link names. Hand files need no DTD.
        raise URDFError(
            f"{what} {str(path)!r} declares a DTD or an entity (<!DOCTYPE> or <!ENTITY>); "
            "graspin reads hand files without them"
        )
    try:
        # A syntax error first, with its line and column, before Pinocchio's parsers
        root = ElementTree.fromstring(text.encode())
    except ElementTree.ParseError as exc:
        raise URDFError(f"{what} {str(path)!r} does not parse: {exc}") from exc
    _check_depth(root, path, what)
    return root


def _check_depth(root: ElementTree.Element, path: Path, what: str) -> None:
    stack = [(root, 1)]  # depth first without recursion: the depth is what is checked
    while stack:
        element, depth = stack.pop()
        if depth > MAX_XML_DEPTH:
            raise URDFError(
                f"{what} {str(path)!r} nests elements deeper than {MAX_XML_DEPTH} levels; "
                "graspin reads hand files up to that depth"
            )
        stack.extend((child, depth + 1) for child in element)


@contextlib.contextmanager
def _fd2_captured(captured: dict) -> Iterator[None]:
    """Capture what C++ code writes to file descriptor 2 into ``captured["text"]``.

    urdfdom (through console_bridge) prints its parse errors there, where the CLI's one-line
    error would drown among them; they go into the error message instead.
    """
    try:
        saved = os.dup(2)
    except OSError:  # no stderr at all: nothing to capture
        yield
        return
    with tempfile.TemporaryFile() as buffer:
        with contextlib.suppress(Exception):
            sys.stderr.flush()
        os.dup2(buffer.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            buffer.seek(0)
            captured["text"] = buffer.read(65536).decode("utf-8", errors="replace")
            if captured["text"].strip():
                logger.debug("urdfdom: %s", captured["text"].strip())


def _urdfdom_errors(text: str) -> str:
    """The "Error: ..." lines of urdfdom's output, joined on one line (innermost first)."""
    errors = [line.strip()[len("Error:") :].strip() for line in text.splitlines()]
    errors = [e for e, line in zip(errors, text.splitlines()) if line.strip().startswith("Error:")]
    return "; ".join(errors)


#: URDF geometry primitives: their numeric attributes and how many positive numbers each has.
_URDF_PRIMITIVES = {
    "sphere": {"radius": 1},
    "box": {"size": 3},
    "cylinder": {"radius": 1, "length": 1},
    "capsule": {"radius": 1, "length": 1},
}


def _check_urdf_geometry(root: ElementTree.Element, path: Path) -> None:
    """Refuse geometry primitives with bad sizes.

    Pinocchio dropped radius="big" and size="0.01 0.01" without a word and took a negative
    radius.
    """
    for link in root.iter("link"):
        for kind in ("collision", "visual"):
            for element in link.findall(kind):
                geometry = element.find("geometry")
                for shape in [] if geometry is None else list(geometry):
                    for name, count in _URDF_PRIMITIVES.get(shape.tag, {}).items():
                        text = shape.get(name, "")
                        try:
                            values = [float(x) for x in text.split()]
                        except ValueError:
                            values = []
                        if len(values) != count or not all(
                            math.isfinite(v) and v > 0 for v in values
                        ):
                            raise URDFError(
                                f"URDF {str(path)!r}: link {link.get('name')!r}: {kind} "
                                f"{shape.tag} {name}={text!r}: expected {count} positive "
                                "number" + ("s" if count > 1 else "") + " [m]"
                            )


def _one_line(exc: Exception) -> str:
    """An exception's message on one line; for Pinocchio's, the part after "message:"."""
    text = str(exc)
    if "message:" in text:  # Pinocchio: "From file: ...\nin function: ...\nmessage:\n..."
        text = text.rsplit("message:", 1)[1]
    return " ".join(text.split())


def _wrong_root_message(tag: str, path: Path, what: str) -> str:
    if what == "URDF" and tag == "mujoco":
        return (
            f"{str(path)!r} is MJCF (root element <mujoco>), not URDF: load it with "
            "Hand.from_mjcf or Hand.from_file (grasp files and the CLI tell them apart)"
        )
    if what == "MJCF" and tag == "robot":
        return (
            f"{str(path)!r} is URDF (root element <robot>), not MJCF: load it with "
            "Hand.from_urdf or Hand.from_file"
        )
    expected = {"URDF": "<robot>", "MJCF": "<mujoco>"}.get(
        what, "<robot> (URDF) or <mujoco> (MJCF)"
    )
    return f"{what} {str(path)!r} does not parse: the root element is <{tag}>, expected {expected}"


# -- URDF geometry ------------------------------------------------------------------------------


def _urdf_geometry(model: pin.Model, root: ElementTree.Element, path: Path):
    """The URDF's collision primitives as a GeometryModel, and the origins of its meshes.

    Meshes are left out (graspin needs no mesh file); their origins, in their link's frame,
    are kept for the contact-to-geometry check.
    """
    mesh_origins: dict[str, list[np.ndarray]] = {}
    for link in root.iter("link"):
        for collision in link.findall("collision"):
            geometry = collision.find("geometry")
            if geometry is not None and geometry.find("mesh") is not None:
                origin = collision.find("origin")
                xyz = [0.0, 0.0, 0.0] if origin is None else origin.get("xyz", "0 0 0").split()
                with contextlib.suppress(ValueError):
                    mesh_origins.setdefault(link.get("name"), []).append(
                        np.array([float(x) for x in xyz])
                    )
                link.remove(collision)
    captured: dict[str, str] = {}
    try:
        with _fd2_captured(captured):
            geometry = pin.buildGeomFromUrdfString(
                model, ElementTree.tostring(root, encoding="unicode"), pin.GeometryType.COLLISION
            )
    except Exception as exc:  # Pinocchio raises assorted exception types
        detail = _urdfdom_errors(captured.get("text", "")) or _one_line(exc)
        raise URDFError(
            f"URDF {str(path)!r}: its collision geometry does not parse: {detail}"
        ) from exc
    return geometry, mesh_origins
