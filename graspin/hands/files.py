"""Hand files read with care: URDF and MJCF text, their checks, and Pinocchio's parser quirks.

:class:`graspin.Hand` loads through these functions. A hand file is read only if it is a
regular UTF-8 file of at most :data:`MAX_HAND_FILE_BYTES`, without DTD or entities, nested at
most :data:`MAX_XML_DEPTH` levels; URDF primitives and MJCF numbers are checked before
Pinocchio reads them (it took malformed values as zeros or left them uninitialised), and MJCF
files are prepared for Pinocchio's parser (includes expanded, every body under ``<worldbody>``
kept where MuJoCo puts it, free base joints dropped, slide ranges in metres). Pinocchio's XML
archives (``saveToXML``) may keep their bare ``<!DOCTYPE boost_serialization>``; their counts and
indices are checked before Pinocchio reads them, since it trusts them.
"""

from __future__ import annotations

import contextlib
import functools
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


# -- MJCF ---------------------------------------------------------------------------------------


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


# -- Pinocchio archives -------------------------------------------------------------------------

#: Root element of the boost XML archives that Pinocchio's ``saveToXML`` writes.
ARCHIVE_ROOT = "boost_serialization"

#: The longest sequence graspin lets Pinocchio read from an archive: hands have dozens of
#: joints and frames; a corrupt count made Pinocchio allocate it whole (MemoryError).
MAX_ARCHIVE_ITEMS = 10**6

#: What the first element inside the archive's object tells: a model starts with nq, a
#: geometry model with ngeoms.
_ARCHIVE_KINDS = {"nq": "model", "ngeoms": "geometry"}

#: Sequences of a model archive with one entry per joint.
_PER_JOINT = (
    "nqs",
    "idx_qs",
    "nvs",
    "idx_vs",
    "parents",
    "children",
    "names",
    "supports",
    "subtrees",
    "inertias",
    "jointPlacements",
    "joints",
)
#: Vectors of a model archive with one entry per configuration coordinate or velocity.
_PER_COORDINATE = {
    "nq": ("lowerPositionLimit", "upperPositionLimit"),
    "nv": ("lowerEffortLimit", "upperEffortLimit", "lowerVelocityLimit", "upperVelocityLimit"),
}


def archive_kind(root: ElementTree.Element) -> tuple[str, str] | None:
    """("model" or "geometry", the archive's name tag) of a Pinocchio archive, else None.

    The name tag is the one given to ``saveToXML(path, name)``: the tag of the root's first
    child, read from the file rather than assumed.
    """
    if root.tag != ARCHIVE_ROOT or len(root) == 0:
        return None
    content = root[0]
    first = content[0].tag if len(content) else None
    return _ARCHIVE_KINDS.get(first, "unknown"), content.tag


def _integer(element: ElementTree.Element | None, path: Path, what: str, name: str) -> int:
    text = "" if element is None or element.text is None else element.text.strip()
    if not re.fullmatch(r"\d{1,12}", text):
        raise URDFError(
            f"{what} {str(path)!r} is corrupt: <{name}> is {text!r}, expected a count "
            "(a non-negative integer)"
        )
    return int(text)


def check_archive(root: ElementTree.Element, path: Path, kind: str) -> str:
    """Check a Pinocchio archive's sizes before Pinocchio reads it; its name tag.

    Pinocchio trusts the counts of an archive: a model whose <njoints> disagreed with its
    joints crashed the process (SIGSEGV) while loading, a huge <count> made it allocate that
    many entries. Every sequence must hold as many items as it declares, every vector as many
    rows, and a model's sizes (njoints, nframes, nq, nv) must match its sequences.

    Args:
        root: the parsed archive.
        path: the file, for messages.
        kind: "model" or "geometry", what the caller expects.

    Raises:
        URDFError: not a Pinocchio archive, an archive of the other kind, or corrupt sizes.
    """
    what = f"Pinocchio {kind} archive"
    found = archive_kind(root)
    if found is None:
        raise URDFError(
            f"{what} {str(path)!r} does not parse: the root element is <{root.tag}>"
            + (" with no content" if root.tag == ARCHIVE_ROOT else "")
            + f", expected <{ARCHIVE_ROOT}> holding a model (pinocchio.Model.saveToXML)"
        )
    found_kind, tag = found
    if found_kind != kind:
        other = {"model": "a model", "geometry": "a geometry model"}.get(found_kind)
        hint = (
            f"it holds {other}, not a {kind}"
            + (" (give it as the geometry)" if found_kind == "geometry" else "")
            if other
            else f"its <{tag}> holds neither a model (<nq> first) nor a geometry model "
            "(<ngeoms> first)"
        )
        raise URDFError(f"{what} {str(path)!r}: {hint}")
    for element in root.iter():
        count = element.find("count")
        if count is not None:
            n = _integer(count, path, what, f"{element.tag}/count")
            items = sum(1 for child in element if child.tag == "item")
            if n > MAX_ARCHIVE_ITEMS or n != items:
                raise URDFError(
                    f"{what} {str(path)!r} is corrupt: <{element.tag}> declares {n} items "
                    f"and holds {items}"
                )
        rows, data = element.find("rows"), element.find("data")
        if rows is not None and data is not None:
            n = _integer(rows, path, what, f"{element.tag}/rows")
            cols = element.find("cols")
            n *= 1 if cols is None else _integer(cols, path, what, f"{element.tag}/cols")
            items = sum(1 for child in data if child.tag == "item")
            if n > MAX_ARCHIVE_ITEMS or n != items:
                raise URDFError(
                    f"{what} {str(path)!r} is corrupt: <{element.tag}> declares {n} entries "
                    f"and holds {items}"
                )
    content = root[0]

    def declared(name: str) -> int:
        return _integer(content.find(name), path, what, name)

    def length(name: str) -> int | None:
        element = content.find(name)
        if element is None:
            return None
        if element.find("count") is not None:
            return int(element.find("count").text)
        return int(element.find("rows").text) if element.find("rows") is not None else None

    if kind == "geometry":
        sizes = {"ngeoms": ("geometryObjects",)}
    else:
        sizes = {"njoints": _PER_JOINT, "nframes": ("frames",)}
        sizes.update(_PER_COORDINATE)
    for size, sequences in sizes.items():
        n = declared(size)
        for name in sequences:
            if length(name) != n:
                raise URDFError(
                    f"{what} {str(path)!r} is corrupt: <{size}> is {n} but <{name}> has "
                    f"{'none' if length(name) is None else length(name)}"
                )
    if kind == "model":
        _check_model_indices(content, path, what)
    return tag


def _check_model_indices(content: ElementTree.Element, path: Path, what: str) -> None:
    """A model archive's joint tree and offsets, as Pinocchio rebuilds them while loading.

    Pinocchio's loader indexes with them (an idx_v of 10**9 or -1 crashed it, SIGSEGV or a
    corrupted heap), so they are checked in the XML before it runs.
    """

    def fail(detail: str):
        raise URDFError(f"{what} {str(path)!r} is corrupt: {detail}")

    def ints(element: ElementTree.Element, name: str) -> list[int]:
        values = []
        for item in element.findall("item"):
            text = (item.text or "").strip()
            if not re.fullmatch(r"-?\d{1,20}", text):
                fail(f"<{name}> holds {text!r}, expected integers")
            values.append(int(text))
        return values

    def sequence(name: str) -> list[int]:
        return ints(content.find(name), name)

    def nested(name: str) -> list[list[int]]:
        return [ints(item, name) for item in content.find(name).findall("item")]

    n = int(content.find("njoints").text)
    sizes = {name: int(content.find(name).text) for name in ("nq", "nv", "nvExtended")}
    parents = sequence("parents")
    if n < 1 or parents[0] != 0 or any(not 0 <= parents[j] < j for j in range(1, n)):
        fail(f"<parents> is {parents}, expected each joint's parent before it")
    supports, children, subtrees = [[0]], [[] for _ in range(n)], [[j] for j in range(n)]
    for j in range(1, n):
        supports.append([*supports[parents[j]], j])
        children[parents[j]].append(j)
    for j in range(n - 1, 0, -1):
        subtrees[parents[j]] += subtrees[j]
    subtrees[0] = subtrees[0][1:]  # the universe's subtree leaves the universe out
    trees = {"supports": supports, "children": children, "subtrees": subtrees}
    for name, expected in trees.items():
        if [sorted(x) for x in nested(name)] != [sorted(x) for x in expected]:
            fail(f"<{name}> does not match the joints' <parents>")
    if sequence("mimicking_joints") or sequence("mimicked_joints"):
        fail("it has mimic joints; graspin reads models without them")
    if any(not 0 <= i < n for row in nested("mimic_joint_supports") for i in row):
        fail("<mimic_joint_supports> names joints the model does not have")
    joints = content.find("joints").findall("item")
    triples = (("nqs", "idx_qs", "nq"), ("nvs", "idx_vs", "nv"))
    for count, index, size in (*triples, ("nvExtendeds", "idx_vExtendeds", "nvExtended")):
        counts, offsets, total = sequence(count), sequence(index), 0
        for j in range(1, n):
            if offsets[j] != total or not 0 <= counts[j] <= 7:
                fail(f"joint {j}: <{index}> {offsets[j]} and <{count}> {counts[j]} do not add up")
            total += counts[j]
        if total != sizes[size]:
            fail(f"the joints have {size} = {total}, <{size}> is {sizes[size]}")
    expected_offsets = {
        "i_id": list(range(n)),
        "i_q": sequence("idx_qs"),
        "i_v": sequence("idx_vs"),
        "i_vExtended": sequence("idx_vExtendeds"),
    }
    for j, item in enumerate(joints[1:], start=1):
        for name, expected in expected_offsets.items():
            for element in item.iter(name):  # the joint's and its variant's copy
                if (element.text or "").strip() != str(expected[j]):
                    fail(f"joint {j}: <{name}> is {element.text!r}, expected {expected[j]}")
    nframes = int(content.find("nframes").text)
    for item in content.find("frames").findall("item"):
        for name, bound in (("parent", n), ("parentFrame", nframes)):
            text = (item.findtext(name) or "").strip()
            if not (text.isdigit() and int(text) < bound):
                frame = item.findtext("name")
                fail(f"frame {frame!r}: <{name}> is {text!r}, expected 0 to {bound - 1}")


def check_loaded_model(model: pin.Model, path: Path) -> None:
    """Check the indices of a model read from an archive before any algorithm uses them.

    Pinocchio's algorithms index with a model's parents, supports and joint offsets without
    checks; an archive edited by hand can hold any numbers there. Reads vector lengths and
    integers only (nothing here can crash on a bad model).

    Raises:
        URDFError: an index or size that does not fit the model's tree.
    """
    what = f"Pinocchio model archive {str(path)!r} is corrupt"
    n = model.njoints
    parents = list(model.parents)
    lengths = {
        "joints": len(model.joints),
        "names": len(model.names),
        "parents": len(parents),
        "jointPlacements": len(model.jointPlacements),
        "inertias": len(model.inertias),
        "supports": len(model.supports),
        "subtrees": len(model.subtrees),
        "children": len(model.children),
        "nqs": len(model.nqs),
        "idx_qs": len(model.idx_qs),
        "nvs": len(model.nvs),
        "idx_vs": len(model.idx_vs),
    }
    for name, size in lengths.items():
        if size != n:
            raise URDFError(f"{what}: {name} has {size} entries for {n} joints")
    if n < 1 or len(model.frames) != model.nframes:
        raise URDFError(f"{what}: {n} joints, {model.nframes} frames ({len(model.frames)} stored)")
    children: list[list[int]] = [[] for _ in range(n)]
    supports: list[list[int]] = [[0]]
    iq = iv = 0
    for j in range(1, n):
        joint = model.joints[j]
        if not 0 <= parents[j] < j:
            raise URDFError(f"{what}: joint {j} has parent {parents[j]}, expected 0 to {j - 1}")
        children[parents[j]].append(j)
        supports.append([*supports[parents[j]], j])
        offsets = (joint.id, joint.idx_q, joint.nq, joint.idx_v, joint.nv)
        expected = (j, iq, model.nqs[j], iv, model.nvs[j])
        if offsets != expected or (model.idx_qs[j], model.idx_vs[j]) != (iq, iv):
            raise URDFError(
                f"{what}: joint {j} ({model.names[j]!r}) has id, q index, nq, v index, nv "
                f"{offsets}, expected {expected}"
            )
        iq, iv = iq + joint.nq, iv + joint.nv
    if (iq, iv) != (model.nq, model.nv):
        raise URDFError(
            f"{what}: the joints have nq={iq}, nv={iv}, the model nq={model.nq}, nv={model.nv}"
        )
    subtrees: list[list[int]] = [[j] for j in range(n)]
    for j in range(n - 1, 0, -1):  # children come after their parents
        subtrees[parents[j]][1:1] = subtrees[j]
    subtrees[0] = subtrees[0][1:]  # the universe's subtree leaves the universe out
    for j in range(n):
        if [list(model.supports[j]), sorted(model.subtrees[j]), sorted(model.children[j])] != [
            supports[j],
            sorted(subtrees[j]),
            children[j],
        ]:
            raise URDFError(
                f"{what}: the supports, subtree or children of joint {j} do not match its parents"
            )
    vectors = {
        "nq": ("lowerPositionLimit", "upperPositionLimit"),
        "nv": ("effortLimit", "velocityLimit", "armature", "damping", "friction"),
    }
    for size, names in vectors.items():
        for name in names:
            if hasattr(model, name) and len(getattr(model, name)) != getattr(model, size):
                raise URDFError(f"{what}: {name} has {len(getattr(model, name))} entries")
    for j, placement in enumerate(model.jointPlacements):
        if not np.all(np.isfinite(placement.homogeneous)):
            raise URDFError(f"{what}: joint {j} ({model.names[j]!r}) has a non-finite placement")
    for frame in model.frames:
        if not np.all(np.isfinite(frame.placement.homogeneous)):
            raise URDFError(f"{what}: frame {frame.name!r} has a non-finite placement")
        if int(frame.type) not in pin.FrameType.values:
            raise URDFError(f"{what}: frame {frame.name!r} has type {int(frame.type)}")
        if not (0 <= frame.parentJoint < n and 0 <= frame.parentFrame < model.nframes):
            raise URDFError(
                f"{what}: frame {frame.name!r} is on joint {frame.parentJoint} and frame "
                f"{frame.parentFrame}, which the model does not have"
            )


#: The parent frame of a GeometryObject made without one (Pinocchio's ``size_t(-1)``).
_NO_FRAME = 2**64 - 1


def check_geometry_fits(geometry: pin.GeometryModel, model: pin.Model, path: Path) -> None:
    """Refuse geometry objects whose parent joint or frame the model does not have.

    Raises:
        URDFError: naming the object, its joint and frame, and the archive.
    """
    for obj in geometry.geometryObjects:
        # a GeometryObject built in code without a frame has none (Hand.from_model puts it on
        # its joint's first body): only frames that are given must exist
        frame_ok = 0 <= obj.parentFrame < model.nframes or obj.parentFrame == _NO_FRAME
        if not (0 <= obj.parentJoint < model.njoints and frame_ok):
            raise URDFError(
                f"Pinocchio geometry archive {str(path)!r}: geometry object {obj.name!r} is on "
                f"joint {obj.parentJoint} and frame {obj.parentFrame}, which the model "
                f"(njoints = {model.njoints}, nframes = {model.nframes}) does not have: is it "
                "the geometry of this model?"
            )
        # as for URDF primitives: sizes must be positive, poses finite (an edited archive)
        sizes = {
            a: np.asarray(getattr(obj.geometry, a), dtype=float)
            for a in ("radius", "halfLength", "halfSide")
            if hasattr(obj.geometry, a)
        }
        bad = {a: v for a, v in sizes.items() if not np.all(np.isfinite(v) & (v > 0))}
        if bad or not np.all(np.isfinite(obj.placement.homogeneous)):
            detail = (
                ", ".join(f"{a} = {np.round(v, 6).tolist()}" for a, v in bad.items())
                or "a placement that is not finite"
            )
            raise URDFError(
                f"Pinocchio geometry archive {str(path)!r}: geometry object {obj.name!r} "
                f"({type(obj.geometry).__name__}) has {detail}; expected positive sizes [m] "
                "and a finite placement"
            )
    for pair in geometry.collisionPairs:
        if not (pair.first < geometry.ngeoms and pair.second < geometry.ngeoms):
            raise URDFError(
                f"Pinocchio geometry archive {str(path)!r} is corrupt: the collision pair "
                f"({pair.first}, {pair.second}) names objects it does not have ({geometry.ngeoms})"
            )


def load_archive(path: Path, text: str, kind: str) -> pin.Model | pin.GeometryModel:
    """A ``pin.Model`` or ``pin.GeometryModel`` read from a Pinocchio XML archive.

    Args:
        path: the archive, for messages.
        text: its text, as read by :func:`read_hand_file`; this is what Pinocchio reads.
        kind: "model" or "geometry".

    Raises:
        URDFError: as :func:`check_archive`, or Pinocchio cannot read it (truncated, numbers
            that are not numbers, an unknown shape class).
    """
    root = _parse_xml(text, path, f"Pinocchio {kind} archive")
    tag = check_archive(root, path, kind)
    loaded = pin.Model() if kind == "model" else pin.GeometryModel()
    try:
        # Pinocchio reads files only: it reads the text checked above, not the file again (which
        # could have changed since)
        with tempfile.TemporaryDirectory(prefix="graspin_") as folder:
            copy = Path(folder) / "archive.xml"
            copy.write_text(text, encoding="utf-8")
            loaded.loadFromXML(str(copy), tag)
    except (RuntimeError, MemoryError, ValueError, TypeError) as exc:  # "input stream error"
        detail = _one_line(exc) or type(exc).__name__
        raise URDFError(f"Pinocchio {kind} archive {str(path)!r} does not load: {detail}") from exc
    except OSError as exc:  # pragma: no cover (no writable temporary folder)
        raise URDFError(f"cannot write a temporary copy of {str(path)!r}: {exc}") from exc
    if kind == "model":
        check_loaded_model(loaded, path)
    return loaded
