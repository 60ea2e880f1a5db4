"""A multi-finger hand loaded from URDF: its Pinocchio model and its finger chains."""

from __future__ import annotations

import io
import logging
import warnings
import xml.etree.ElementTree as ElementTree
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import yourdfpy

from graspin.catalog import example_hand_path
from graspin.exceptions import GraspinWarning, UnknownNameError, URDFError

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Finger:
    """One finger: the chain of joints from the hand's root to a tip link.

    Attributes:
        name: the finger's name (by default its tip link's name).
        tip: name of the tip link.
        joints: names of the moving joints from root to tip.
        velocity_indices: positions of those joints in the velocity vector (length nv).
    """

    name: str
    tip: str
    joints: tuple[str, ...]
    velocity_indices: tuple[int, ...]


class Hand:
    """A hand: a fixed-base Pinocchio model (no meshes) and its fingers.

    Build it with :meth:`from_urdf` or :meth:`from_example`.

    Attributes:
        model: the Pinocchio model; graspin copies it before adding contact frames.
        urdf: the parsed URDF (yourdfpy), kept for link geometry.
        fingers: the finger chains, a tuple of :class:`Finger`.
        links: names of every link.
        joint_names: names of the moving joints, in velocity order (one velocity each).
        path: the URDF file.
    """

    def __init__(
        self, model: pin.Model, urdf: yourdfpy.URDF, fingers: Sequence[Finger], path: Path
    ):
        self.model = model
        self.urdf = urdf
        self.fingers = tuple(fingers)
        self.path = path
        self.links = tuple(urdf.link_map)
        self.joint_names = tuple(model.names[j] for j in range(1, model.njoints))

    @classmethod
    def from_urdf(
        cls, path: str | Path, *, tips: Sequence[str] | Mapping[str, str] | None = None
    ) -> Hand:
        """Load a hand from a URDF file, without meshes.

        Args:
            path: the URDF file.
            tips: the fingertip links; a sequence of link names (each finger is named after its
                tip) or a mapping finger name -> tip link. By default every leaf link (a link
                with no child) reached through at least one moving joint is a fingertip.

        Raises:
            URDFError: the file is missing or does not parse, or has joints graspin cannot use.
            UnknownNameError: a tip is not a link of the URDF (the error lists the links).
        """
        path = Path(path)
        if not path.is_file():
            raise URDFError(f"URDF file {str(path)!r} does not exist")
        return cls.from_xml(path.read_text(), tips=tips, path=path)

    @classmethod
    def from_xml(
        cls,
        xml: str,
        *,
        tips: Sequence[str] | Mapping[str, str] | None = None,
        path: Path | None = None,
    ) -> Hand:
        """Load a hand from URDF text (see :meth:`from_urdf`); ``path`` only names it."""
        path = Path(path) if path is not None else Path("<urdf string>")
        try:
            # A syntax error first, with its line and column: yourdfpy only logs it and then
            # fails on a fallback parse with an unrelated message.
            ElementTree.fromstring(xml.encode())
            urdf = yourdfpy.URDF.load(
                io.BytesIO(xml.encode()),  # lxml reads bytes (StringIO gave a TypeError)
                build_scene_graph=False,
                build_collision_scene_graph=False,
                load_meshes=False,
                load_collision_meshes=False,
            )
            model = pin.buildModelFromXML(xml)
        except Exception as exc:  # both parsers raise assorted exception types
            raise URDFError(f"URDF {str(path)!r} does not parse: {exc}") from exc
        _check_joints(model, urdf, path)
        fingers = _find_fingers(model, urdf, tips)
        logger.debug("loaded %s: nq=%d nv=%d fingers=%s", path, model.nq, model.nv, fingers)
        return cls(model, urdf, fingers, path)

    @classmethod
    def from_example(
        cls, name: str, *, tips: Sequence[str] | Mapping[str, str] | None = None
    ) -> Hand:
        """Load a hand by name: see :func:`graspin.example_hands` for the names."""
        return cls.from_urdf(example_hand_path(name), tips=tips)

    @classmethod
    def load(cls, name_or_path: str | Path, **kwargs) -> Hand:
        """Load an example hand by name, or else a URDF by path."""
        from graspin.catalog import EXAMPLE_HANDS

        if isinstance(name_or_path, str) and name_or_path in EXAMPLE_HANDS:
            return cls.from_example(name_or_path, **kwargs)
        return cls.from_urdf(name_or_path, **kwargs)

    @property
    def nq(self) -> int:
        """Size of the configuration vector."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Size of the velocity vector (one per moving joint)."""
        return self.model.nv

    def neutral(self) -> np.ndarray:
        """The neutral configuration (all joints at zero), of shape (nq,)."""
        return pin.neutral(self.model)

    def configuration(self, joints: Mapping[str, float], base: np.ndarray | None = None):
        """A configuration vector from joint values by name [rad or m]; others from ``base``."""
        q = self.neutral() if base is None else np.array(base, dtype=float)
        for name, value in joints.items():
            joint = self.model.joints[self.joint_id(name)]
            if joint.nq != 1:
                raise URDFError(f"joint {name!r} has {joint.nq} coordinates; give the full q")
            q[joint.idx_q] = float(value)
        return q

    def joint_id(self, name: str) -> int:
        """Pinocchio joint index of the moving joint ``name``."""
        if name not in self.joint_names:
            raise UnknownNameError("joint", name, self.joint_names)
        return self.model.getJointId(name)

    def link_frame_id(self, link: str) -> int:
        """Pinocchio frame index of the link ``name`` (an error lists the links)."""
        if not self.model.existBodyName(link):
            raise UnknownNameError("link", link, self.links)
        return self.model.getBodyId(link)

    def finger_of(self, link: str) -> Finger | None:
        """The finger whose chain carries ``link`` (None for links on the palm)."""
        joint = self.model.frames[self.link_frame_id(link)].parentJoint
        for finger in self.fingers:
            tip_joint = self.model.frames[self.link_frame_id(finger.tip)].parentJoint
            if joint in self.model.supports[tip_joint] and joint != 0:
                return finger
        return None

    def geometry_distance(self, link: str, point_in_link: np.ndarray) -> float:
        """Distance [m] from a point in the link's frame to the link's geometry chain.

        The chain is the link's collision (or visual) primitives, its origin and the segments
        from its origin to its child joints; meshes count by their origin only. Used to warn
        about contact points placed on the wrong link.
        """
        centres, radii = [np.zeros(3)], [0.0]
        element = self.urdf.link_map[link]
        for shape in list(element.collisions) + list(element.visuals):
            origin = np.eye(4) if shape.origin is None else shape.origin
            centres.append(origin[:3, 3])
            radii.append(_bounding_radius(shape.geometry))
        distances = [
            max(0.0, np.linalg.norm(point_in_link - c) - r) for c, r in zip(centres, radii)
        ]
        for joint in self.urdf.joint_map.values():
            if joint.parent == link and joint.origin is not None:
                end = joint.origin[:3, 3]
                t = np.clip(point_in_link @ end / max(end @ end, 1e-300), 0.0, 1.0)
                distances.append(float(np.linalg.norm(point_in_link - t * end)))
        return float(min(distances))

    def __repr__(self) -> str:
        return (
            f"Hand({self.path.name!r}, nq={self.nq}, nv={self.nv}, "
            f"fingers={[f.name for f in self.fingers]})"
        )


def _bounding_radius(geometry) -> float:
    if geometry.sphere is not None:
        return float(geometry.sphere.radius)
    if geometry.box is not None:
        return 0.5 * float(np.linalg.norm(geometry.box.size))
    if geometry.cylinder is not None:
        return float(np.hypot(geometry.cylinder.radius, 0.5 * geometry.cylinder.length))
    return 0.0


def _check_joints(model: pin.Model, urdf: yourdfpy.URDF, path: Path) -> None:
    for j in range(1, model.njoints):
        if model.joints[j].nv != 1:
            raise URDFError(
                f"{path.name}: joint {model.names[j]!r} has {model.joints[j].nv} degrees of "
                "freedom; graspin expects revolute, continuous or prismatic joints"
            )
    mimic = [j.name for j in urdf.joint_map.values() if j.mimic is not None]
    if mimic:
        warnings.warn(
            f"{path.name}: mimic joints {mimic} are treated as independent joints",
            GraspinWarning,
            stacklevel=3,
        )


def _find_fingers(model: pin.Model, urdf: yourdfpy.URDF, tips) -> list[Finger]:
    links = tuple(urdf.link_map)
    if tips is None:
        parents = {joint.parent for joint in urdf.joint_map.values()}
        named = {link: link for link in links if link not in parents}
    elif isinstance(tips, Mapping):
        named = dict(tips)
    else:
        named = {link: link for link in tips}
    fingers = []
    for name, tip in named.items():
        if tip not in links:
            raise UnknownNameError("link", tip, links)
        joint = model.frames[model.getBodyId(tip)].parentJoint
        chain = [j for j in model.supports[joint] if j != 0]
        if not chain:
            if tips is None:
                continue  # a leaf on the palm is no finger
            raise URDFError(f"tip link {tip!r} is not moved by any joint; it cannot be a fingertip")
        fingers.append(
            Finger(
                name=name,
                tip=tip,
                joints=tuple(model.names[j] for j in chain),
                velocity_indices=tuple(model.joints[j].idx_v for j in chain),
            )
        )
    if not fingers:
        raise URDFError("the URDF has no link moved by a joint: no finger found")
    return fingers
