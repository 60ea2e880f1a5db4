"""A multi-finger hand: its Pinocchio model, its collision geometry and its finger chains.

A hand comes from a URDF (:meth:`Hand.from_urdf`, :meth:`Hand.from_xml`), an MJCF file of
MuJoCo (:meth:`Hand.from_mjcf`) or a Pinocchio model built in code (:meth:`Hand.from_model`),
possibly saved as Pinocchio's XML archives (:meth:`Hand.save`, :meth:`Hand.from_model_file`).
Every source gives the same three things: a fixed-base ``pin.Model`` whose joints have one
velocity each, a ``pin.GeometryModel`` of collision primitives (coal shapes; meshes are left
out) and the fingers, the joint chains from the base to the fingertip links. Links are the
model's body frames. Contacts found from geometry (:func:`graspin.find_contacts`) and the check
that a contact point lies on its link (:meth:`Hand.geometry_distance`) both read the geometry
model, whatever the source. Rigid couplings of the joints that a file declares (URDF
``<mimic>``, MJCF joint and fixed-tendon equalities, :mod:`graspin.hands.coupling_files`) become
:attr:`Hand.coupling`; configurations the hand makes or checks honour them.
"""

from __future__ import annotations

import io
import logging
import math
import os
import warnings
import xml.etree.ElementTree as ElementTree
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import coal
import numpy as np
import pinocchio as pin

from graspin.exceptions import GraspinWarning, InvalidInputError, UnknownNameError, URDFError
from graspin.hands.archive import (
    ARCHIVE_ROOT,
    check_geometry_fits,
    load_archive,
)
from graspin.hands.catalog import EXAMPLE_HANDS, example_hand_path, example_hands
from graspin.hands.coupling import CouplingConstraint, JointCoupling
from graspin.hands.coupling_files import (
    archive_couplings,
    coupling_element,
    mjcf_couplings,
    urdf_mimic_couplings,
)
from graspin.hands.files import (
    _check_depth,
    _check_urdf_geometry,
    _decode,
    _fd2_captured,
    _one_line,
    _parse_xml,
    _urdf_geometry,
    _urdfdom_errors,
    _wrong_root_message,
    read_hand_file,
)
from graspin.hands.mjcf import (
    _angles_in_degrees,
    _check_mjcf_numbers,
    _drop_free_joints,
    _expand_includes,
    _mjcf_file,
    _pinocchio_scales_slide_ranges,
    _unscale_slide_limits,
    _wrap_root_bodies,
)
from graspin.validation import finite_array

if TYPE_CHECKING:
    import yourdfpy
    from numpy.typing import ArrayLike

    from graspin.contacts.shapes import Shape

logger = logging.getLogger(__name__)

#: A continuous joint's (cos θ, sin θ) must have a norm within this of 1: Pinocchio uses the
#: pair as given, so (3, 4) would scale the child link by 5.
UNIT_CIRCLE_TOLERANCE = 1e-6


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
    """A hand: a fixed-base Pinocchio model, its collision geometry and its fingers.

    Build it with :meth:`from_urdf`, :meth:`from_mjcf`, :meth:`from_model`,
    :meth:`from_model_file`, :meth:`from_file` (URDF, MJCF or a Pinocchio model archive by the
    file's root element), :meth:`from_example` or :meth:`load`; :meth:`save` writes a model
    archive.

    Attributes:
        model: the Pinocchio model; graspin copies it before adding contact frames.
        geometry_model: the collision geometry (``pin.GeometryModel`` of coal primitives),
            empty when the source has none.
        urdf: the parsed URDF (yourdfpy, parsed on first use) when loaded from URDF, else None;
            graspin itself does not read it.
        fingers: the finger chains, a tuple of :class:`Finger`.
        links: names of every link (the model's body frames).
        joint_names: names of the moving joints, in velocity order (one velocity each).
        path: the hand file, or a placeholder such as ``<urdf string>``.
        format: "urdf", "mjcf" or "model".
        coupling: the rigid couplings of its joints (:class:`graspin.hands.coupling.JointCoupling`:
            mimic joints, joint equalities, fixed tendons), or None.
    """

    def __init__(
        self,
        model: pin.Model,
        fingers: Sequence[Finger],
        path: Path,
        *,
        geometry_model: pin.GeometryModel | None = None,
        urdf: yourdfpy.URDF | None = None,
        urdf_text: str | None = None,
        format: str = "model",  # noqa: A002 (the attribute's name)
        mesh_origins: Mapping[str, Sequence[np.ndarray]] | None = None,
        link_order: Sequence[str] | None = None,
        coupling: JointCoupling | None = None,
    ) -> None:
        self.model = model
        self.geometry_model = pin.GeometryModel() if geometry_model is None else geometry_model
        self._urdf, self._urdf_text = urdf, urdf_text
        self.fingers = tuple(fingers)
        self.path = path
        self.format = format
        self.links = _ordered(
            [f.name for f in model.frames if f.type == pin.FrameType.BODY], link_order
        )
        self.joint_names = tuple(model.names[j] for j in range(1, model.njoints))
        # origins (link frame) of collision meshes left out of the geometry model: the contact
        # check still counts them as points of the link
        self._mesh_origins = {k: tuple(v) for k, v in (mesh_origins or {}).items()}
        self._link_geometry = _geometry_by_link(model, self.geometry_model)
        self.coupling = coupling if coupling is not None and coupling.m else None

    # -- construction -------------------------------------------------------------------------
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
            URDFError: the file is missing, not a regular file, larger than 50 MB
                (:data:`graspin.hands.files.MAX_HAND_FILE_BYTES`), not UTF-8, declares a DTD,
                does not parse, is MJCF (load it with :meth:`from_mjcf` or
                :meth:`from_file`), or has joints graspin
                cannot use (several degrees of freedom, a zero axis, a lower limit above the
                upper one), or a ``<mimic>`` graspin cannot read (naming an unknown, fixed or
                continuous joint, itself, or a cycle of mimics; see
                :mod:`graspin.hands.coupling_files`).
            UnknownNameError: a tip is not a link of the URDF (the error lists the links).

        Mimic joints become :attr:`coupling` (q_f = offset + multiplier·q_leader); Pinocchio's
        model keeps them as ordinary joints.
        """
        path = Path(path)
        return cls.from_xml(read_hand_file(path, "URDF"), tips=tips, path=path)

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
        if isinstance(xml, bytes):
            xml = _decode(xml, path, "URDF")
        if not isinstance(xml, str):
            raise InvalidInputError(
                f"xml must be URDF text (str or bytes), got {type(xml).__name__}; load a file "
                "with Hand.from_urdf or Hand.from_file"
            )
        root = _parse_xml(xml, path, "URDF")
        if root.tag != "robot":
            raise URDFError(_wrong_root_message(root.tag, path, "URDF"))
        _check_urdf_geometry(root, path)
        captured: dict[str, str] = {}
        try:
            with _fd2_captured(captured):
                model = pin.buildModelFromXML(xml)
        except Exception as exc:  # Pinocchio raises assorted exception types
            # urdfdom writes the reason to the C stderr and raises a generic message
            detail = _urdfdom_errors(captured.get("text", "")) or _one_line(exc)
            raise URDFError(f"URDF {str(path)!r} does not parse: {detail}") from exc
        _check_model(model, path)
        # Pinocchio's model keeps mimic joints as joints (mimic=False): graspin couples them
        coupling = _resolved_coupling(model, urdf_mimic_couplings(root, path), path)
        # links and default fingers in the file's order (Pinocchio's depth-first order differs)
        order = [link.get("name") for link in root.iter("link")]
        geometry, mesh_origins = _urdf_geometry(model, root, path)
        fingers = _find_fingers(model, tips, order)
        logger.debug("loaded %s: nq=%d nv=%d fingers=%s", path, model.nq, model.nv, fingers)
        return cls(
            model,
            fingers,
            path,
            geometry_model=geometry,
            urdf_text=xml,
            format="urdf",
            mesh_origins=mesh_origins,
            link_order=order,
            coupling=coupling,
        )

    @classmethod
    def from_mjcf(
        cls,
        path_or_text: str | Path,
        *,
        tips: Sequence[str] | Mapping[str, str] | None = None,
    ) -> Hand:
        """Load a hand from a MuJoCo MJCF file (or MJCF text), through Pinocchio's MJCF parser.

        Bodies are the links, hinge joints revolute and slide joints prismatic; the collision
        primitives (sphere, box, capsule, cylinder geoms) become the geometry model. The hand's
        base frame is MuJoCo's world frame: several bodies under ``<worldbody>``, or one with
        a pose, are held by one body named "world" (Pinocchio's parser reads only the first
        body and ignores its pose). A free joint of a body directly under ``<worldbody>`` (a
        floating base) is dropped with a warning: graspin holds a hand's base fixed where the
        file places it. Fingers are found as for URDF (leaf bodies moved by a joint, or
        ``tips``). Pinocchio's parser converts MuJoCo's default ``angle="degree"`` ranges,
        and in pin 4.1 slide ranges too; graspin undoes the latter (checked once on a tiny
        file, so that a fixed Pinocchio is left alone).

        Joint equalities and equalities of fixed tendons become :attr:`coupling` (MuJoCo's
        polynomial about the reference positions ``qpos0``; see
        :mod:`graspin.hands.coupling_files` for the follower rule); inactive equalities are
        skipped (logged at INFO), other kinds refused.

        Args:
            path_or_text: the MJCF file, or its text (a string that starts with ``<``); files
                it includes or meshes it names are then looked up from the current directory.
            tips: the fingertip bodies, as in :meth:`from_urdf`.

        Raises:
            URDFError: as :meth:`from_urdf` (the file is not MJCF, does not parse, has ball or
                free joints below the base, a zero axis or a lower limit above the upper one);
                an equality graspin cannot read (connect, weld and other kinds, unknown joints
                or tendons, a spatial tendon, a ``polycoef`` of other than five numbers).
            UnknownNameError: a tip is not a body of the file.
        """
        if not isinstance(path_or_text, (str, os.PathLike)):
            raise InvalidInputError(
                f"path_or_text must be an MJCF file's path or its text, got {path_or_text!r}"
            )
        if isinstance(path_or_text, str) and path_or_text.lstrip().startswith("<"):
            text, path, directory = path_or_text, Path("<mjcf string>"), Path.cwd()
        else:
            path = Path(path_or_text)
            text, directory = read_hand_file(path, "MJCF"), path.parent
        root = _parse_xml(text, path, "MJCF")
        if root.tag != "mujoco":
            raise URDFError(_wrong_root_message(root.tag, path, "MJCF"))
        included = _expand_includes(root, directory, path)
        if included:
            _check_depth(root, path, "MJCF")
        _check_mjcf_numbers(root, path)
        dropped = _drop_free_joints(root)
        if dropped:
            warnings.warn(
                f"{path.name}: free joints {dropped} of the base dropped: graspin holds the "
                "hand's base fixed where the file places it",
                GraspinWarning,
                stacklevel=2,
            )
        changed = _wrap_root_bodies(root) or bool(dropped) or included
        if changed:
            text = ElementTree.tostring(root, encoding="unicode")
        given = None if changed or not path.is_file() else path
        with _mjcf_file(text, directory, given) as file:
            try:
                model = pin.buildModelFromMJCF(str(file))
            except Exception as exc:  # Pinocchio raises assorted exception types
                raise URDFError(f"MJCF {str(path)!r} does not parse: {_one_line(exc)}") from exc
            try:
                geometry = pin.buildGeomFromMJCF(model, str(file), pin.GeometryType.COLLISION)
            except Exception as exc:  # e.g. a mesh file that is missing
                warnings.warn(
                    f"{path.name}: collision geometry not loaded ({_one_line(exc)}); contacts "
                    "cannot be found from geometry and contact points are checked against the "
                    "links' joints only",
                    GraspinWarning,
                    stacklevel=2,
                )
                geometry = pin.GeometryModel()
        if _angles_in_degrees(root) and _pinocchio_scales_slide_ranges():
            _unscale_slide_limits(model)
        _check_model(model, path)
        coupling = _resolved_coupling(model, mjcf_couplings(root, model, path), path)
        fingers = _find_fingers(model, tips)
        logger.debug("loaded %s: nq=%d nv=%d fingers=%s", path, model.nq, model.nv, fingers)
        return cls(model, fingers, path, geometry_model=geometry, format="mjcf", coupling=coupling)

    @classmethod
    def from_model(
        cls,
        model: pin.Model,
        geometry_model: pin.GeometryModel | None = None,
        *,
        tips: Sequence[str] | Mapping[str, str] | None = None,
        name: str = "<pinocchio model>",
        coupling: Sequence[CouplingConstraint] | JointCoupling | None = None,
    ) -> Hand:
        """A hand from a Pinocchio model built or modified in code (both are copied).

        The model must have a fixed base (no root joint), joints of one velocity each
        (revolute, continuous, prismatic, their unaligned variants) and a body frame per
        link (``model.addBodyFrame``): links, fingers and contacts are named after them.

        Args:
            model: the kinematic model.
            geometry_model: its collision geometry (coal primitives on the model's joints and
                body frames), or None for none (contacts cannot then be found from geometry).
            tips: the fingertip bodies, as in :meth:`from_urdf`.
            name: what :attr:`path` shows.
            coupling: rigid couplings of its joints
                (:class:`graspin.hands.coupling.CouplingConstraint`, or a
                :class:`graspin.hands.coupling.JointCoupling` whose constraints are taken),
                resolved against the copied model; None for none.

        Raises:
            InvalidInputError: ``model`` or ``geometry_model`` has the wrong type; a coupling
                that :class:`graspin.hands.coupling.JointCoupling` refuses.
            URDFError: a joint graspin cannot use, or no finger.
            UnknownNameError: a tip is not a body frame of the model, or a coupling names a
                joint it does not have.
        """
        if not isinstance(model, pin.Model):
            raise InvalidInputError(f"model must be a pinocchio.Model, got {model!r}")
        if geometry_model is not None and not isinstance(geometry_model, pin.GeometryModel):
            raise InvalidInputError(
                f"geometry_model must be a pinocchio.GeometryModel or None, got {geometry_model!r}"
            )
        path = Path(name)
        model = pin.Model(model)
        geometry = pin.GeometryModel() if geometry_model is None else geometry_model.copy()
        for obj in geometry.geometryObjects:
            if not 0 <= obj.parentJoint < model.njoints:
                raise InvalidInputError(
                    f"geometry object {obj.name!r} is on joint {obj.parentJoint}, which the "
                    f"model (njoints = {model.njoints}) does not have"
                )
        _check_model(model, path)
        fingers = _find_fingers(model, tips)
        if isinstance(coupling, JointCoupling):
            coupling = coupling.constraints
        joint_coupling = JointCoupling(model, coupling) if coupling else None
        return cls(
            model, fingers, path, geometry_model=geometry, format="model", coupling=joint_coupling
        )

    @classmethod
    def from_model_file(
        cls,
        path: str | Path,
        geometry_path: str | Path | None = None,
        *,
        tips: Sequence[str] | Mapping[str, str] | None = None,
    ) -> Hand:
        """Load a hand saved by :meth:`save` (Pinocchio's ``saveToXML`` archives).

        The model archive holds a ``pin.Model`` (``model.saveToXML(path, "model")``), the
        geometry archive its ``pin.GeometryModel`` (``geometry_model.saveToXML(path,
        "geometry")``); whatever name tag they were saved with is read from the file. The hand
        is then built as by :meth:`from_model`. Archives are read with the checks of URDF and
        MJCF files (size, UTF-8, no DTD but the archive's own ``<!DOCTYPE
        boost_serialization>``), and their counts and indices are checked before Pinocchio
        uses them (it trusts them, and crashed on a corrupt joint count).

        Args:
            path: the model archive.
            geometry_path: the geometry archive, or None for a hand without geometry (contacts
                can then be found from geometry only with ``tip_shapes``).
            tips: the fingertip bodies, as in :meth:`from_urdf`.

        Raises:
            URDFError: a file that is missing, not such an archive (or one of the other kind),
                truncated or corrupt; geometry objects on joints or frames the model does not
                have; the joints of :meth:`from_model`.
            UnknownNameError: a tip is not a body frame of the model.
        """
        path = Path(path)
        text = read_hand_file(path, "Pinocchio model archive")
        model = load_archive(path, text, "model")
        constraints = archive_couplings(_parse_xml(text, path, "Pinocchio model archive"), path)
        geometry = None
        if geometry_path is not None:
            geometry_path = Path(geometry_path)
            text = read_hand_file(geometry_path, "Pinocchio geometry archive")
            geometry = load_archive(geometry_path, text, "geometry")
            check_geometry_fits(geometry, model, geometry_path)
        try:
            return cls.from_model(
                model, geometry, tips=tips, name=str(path), coupling=constraints or None
            )
        except (InvalidInputError, UnknownNameError) as exc:  # e.g. an edited coupling
            raise URDFError(f"{str(path)!r}: {exc}") from exc

    def save(self, path: str | Path, *, geometry_path: str | Path | None = None) -> None:
        """Write the hand's model (and geometry) as Pinocchio XML archives for the CLI.

        A hand built in code goes to the command line in two lines::

            hand.save("my_hand.xml", geometry_path="my_hand_geometry.xml")
            # grasp file: hand = "my_hand.xml" and geometry = "my_hand_geometry.xml"

        :meth:`from_file` and :meth:`from_model_file` read them back; the archives are
        Pinocchio's own (``saveToXML`` with the name tags "model" and "geometry"), exact to
        the last bit. The joint couplings (:attr:`coupling`) follow the model in the same file,
        as a ``<graspin_coupling>`` element that Pinocchio does not read. Fingers named by
        ``tips`` are not stored: give the same ``tips`` when loading.

        Args:
            path: the model archive to write.
            geometry_path: where to write the geometry model, or None to leave it out.
        """
        self.model.saveToXML(str(path), "model")
        if self.coupling is not None:
            text = Path(path).read_text(encoding="utf-8")
            end = text.rindex("</boost_serialization>")
            element = ElementTree.tostring(
                coupling_element(self.coupling.constraints), encoding="unicode"
            )
            Path(path).write_text(text[:end] + element + "\n" + text[end:], encoding="utf-8")
        if geometry_path is not None:
            self.geometry_model.saveToXML(str(geometry_path), "geometry")

    @classmethod
    def from_file(
        cls,
        path: str | Path,
        *,
        tips: Sequence[str] | Mapping[str, str] | None = None,
        geometry: str | Path | None = None,
    ) -> Hand:
        """Load a URDF, an MJCF file or a Pinocchio model archive, told apart by its root.

        The root element is <robot> (URDF), <mujoco> (MJCF) or <boost_serialization> (a
        model saved by :meth:`save` or ``pin.Model.saveToXML``, see :meth:`from_model_file`).

        Args:
            path: the hand file.
            tips: the fingertip links, as in :meth:`from_urdf`.
            geometry: a Pinocchio geometry archive, for a model archive only (URDF and MJCF
                files hold their own geometry).

        Raises:
            URDFError: as the loader of the file's format; a geometry given for a URDF or MJCF
                file.
        """
        path = Path(path)
        what = "URDF" if path.suffix.lower() == ".urdf" else "hand"  # for messages only
        text = read_hand_file(path, what)
        root = _parse_xml(text, path, what)
        if root.tag == ARCHIVE_ROOT:
            return cls.from_model_file(path, geometry, tips=tips)
        if geometry is not None:
            raise URDFError(
                f"hand {str(path)!r} is {'MJCF' if root.tag == 'mujoco' else 'URDF'}, which "
                f"holds its own geometry: the geometry {str(geometry)!r} is for Pinocchio "
                "model archives only"
            )
        if root.tag == "mujoco":
            return cls.from_mjcf(path, tips=tips)
        if root.tag != "robot":
            raise URDFError(_wrong_root_message(root.tag, path, "hand"))
        return cls.from_xml(text, tips=tips, path=path)

    @classmethod
    def from_example(
        cls, name: str, *, tips: Sequence[str] | Mapping[str, str] | None = None
    ) -> Hand:
        """Load a hand by name: see :func:`graspin.example_hands` for the names."""
        return cls.from_file(example_hand_path(name), tips=tips)

    @classmethod
    def load(cls, name_or_path: str | Path, **kwargs: Any) -> Hand:
        """Load an example hand by name, or else a hand file by path (see :meth:`from_file`).

        Raises:
            UnknownNameError: a name that is neither an example hand nor a file (the error
                lists the example hands).
        """
        if isinstance(name_or_path, str) and name_or_path in EXAMPLE_HANDS:
            if kwargs.get("geometry") is not None:
                raise URDFError(
                    f"example hand {name_or_path!r} has its own geometry: a geometry archive "
                    "is for Pinocchio model archives only"
                )
            kwargs.pop("geometry", None)
            return cls.from_example(name_or_path, **kwargs)
        path = Path(name_or_path)
        if not os.path.lexists(path) and len(path.parts) == 1 and not path.suffix:
            # a bare name that is no file: most likely a misspelt example hand
            raise UnknownNameError("example hand", str(name_or_path), example_hands())
        return cls.from_file(path, **kwargs)

    @property
    def urdf(self) -> yourdfpy.URDF | None:
        """The parsed URDF (a ``yourdfpy.URDF``, without meshes), or None if not from URDF.

        Parsed on first use: graspin itself needs only the Pinocchio models, and importing
        yourdfpy (with trimesh) costs about a second.
        """
        if self._urdf is None and self._urdf_text is not None:
            import yourdfpy

            self._urdf = yourdfpy.URDF.load(
                io.BytesIO(self._urdf_text.encode()),  # lxml reads bytes (StringIO: TypeError)
                build_scene_graph=False,
                build_collision_scene_graph=False,
                load_meshes=False,
                load_collision_meshes=False,
            )
        return self._urdf

    # -- sizes and names ----------------------------------------------------------------------
    @property
    def nq(self) -> int:
        """Size of the configuration vector."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Size of the velocity vector (one per moving joint)."""
        return self.model.nv

    @property
    def effort_limits(self) -> np.ndarray:
        """Joint effort limits [N·m or N] (nv,) of the file (``model.effortLimit``), inf if none.

        ``torque_limits = "urdf"`` in force selection uses them.
        """
        return np.array(self.model.effortLimit, dtype=float)

    def neutral(self) -> np.ndarray:
        """The neutral configuration, of shape (nq,): every joint at zero but the followers.

        Followers of joint couplings (:attr:`coupling`) take the values their couplings give
        (e.g. a mimic joint's offset), so that the neutral configuration honours them.
        """
        q = pin.neutral(self.model)
        return q if self.coupling is None else self.coupling.complete(q)

    def configuration(
        self, joints: Mapping[str, float], base: ArrayLike | None = None
    ) -> np.ndarray:
        """A configuration vector from joint values by name [rad or m]; others from ``base``.

        On a hand with joint couplings (:attr:`coupling`), the followers that ``joints`` does
        not name are set from the other joints (:meth:`coupled_configuration`); a follower
        it names keeps its value (and :meth:`check_configuration` checks it).
        """
        if base is not None:
            q = np.array(base, dtype=float)
        else:  # the followers are set below: no need to solve them for the neutral one first
            q = pin.neutral(self.model) if self.coupling is not None else self.neutral()
        for name, value in joints.items():
            joint = self.model.joints[self.joint_id(name)]
            if joint.nq != 1:
                raise URDFError(f"joint {name!r} has {joint.nq} coordinates; give the full q")
            q[joint.idx_q] = float(value)
        if self.coupling is not None:
            keep = [name for name in self.coupling.follower_names if name in joints]
            q = self.coupling.complete(q, keep=keep)
        return q

    def coupled_configuration(self, q: ArrayLike) -> np.ndarray:
        """``q`` with the followers of the joint couplings set from the other joints.

        See :meth:`graspin.hands.coupling.JointCoupling.complete` (linear couplings in one
        step, polynomial ones by Newton's method from the followers' values in ``q``); ``q``
        itself on a hand without couplings.

        Args:
            q: the configuration (nq,), or the independent joints' values
                (``coupling.independent_names``) on a hand whose joints have one coordinate.

        Returns:
            A new configuration (nq,) [rad or m].

        Raises:
            InvalidInputError: a wrong size, values that are not finite, or couplings that
                cannot be solved near ``q``.
        """
        if self.coupling is None:
            return finite_array("joint configuration q", q, (self.nq,)).copy()
        return self.coupling.complete(q)

    def check_configuration(self, q: ArrayLike, *, stacklevel: int = 2) -> np.ndarray:
        """Check a configuration and return it as a float array of shape (nq,).

        Raises for a wrong size, non-finite values, a continuous joint whose (cos θ, sin θ)
        is off the unit circle by more than :data:`UNIT_CIRCLE_TOLERANCE` (Pinocchio would
        scale its link by the pair's norm), or a configuration that breaks a joint coupling
        (:attr:`coupling`) by more than
        :data:`graspin.hands.coupling.COUPLING_TOLERANCE`. Warns when a joint is outside its
        limits.

        Args:
            q: the configuration (nq,), Pinocchio order.
            stacklevel: of the warning, as in :func:`warnings.warn` (2: the caller's line).

        Raises:
            InvalidInputError: wrong size, NaN or inf, a continuous joint off the unit circle,
                or a broken coupling (the message names each, with its residual; set the
                followers with :meth:`coupled_configuration`).

        Warns:
            GraspinWarning: joints outside their limits, each named with its value and limits.
        """
        q = finite_array("joint configuration q", q, (self.nq,))
        if self._configuration_within_limits(q):  # the usual case, without the loop below
            if self.coupling is not None:
                self.coupling.check(q)
            return q
        outside = []
        for j in range(1, self.model.njoints):
            joint, name = self.model.joints[j], self.model.names[j]
            i = joint.idx_q
            if joint.nq == 2 and joint.nv == 1:
                norm = math.hypot(q[i], q[i + 1])
                if abs(norm - 1.0) > UNIT_CIRCLE_TOLERANCE:
                    raise InvalidInputError(
                        f"continuous joint {name!r}: q[{i}:{i + 2}] = ({q[i]:.6g}, "
                        f"{q[i + 1]:.6g}) must be (cos θ, sin θ), on the unit circle; its norm "
                        f"is {norm:.6g}"
                    )
            elif joint.nq == 1:
                lower = float(self.model.lowerPositionLimit[i])
                upper = float(self.model.upperPositionLimit[i])
                slack = 1e-9 * max(1.0, abs(lower) if math.isfinite(lower) else 1.0)
                if q[i] < lower - slack or q[i] > upper + slack:
                    outside.append(f"{name!r} = {q[i]:.6g} (limits [{lower:.6g}, {upper:.6g}])")
        if self.coupling is not None:
            self.coupling.check(q)
        if outside:
            warnings.warn(
                f"joints outside their limits [rad or m]: {', '.join(outside)}",
                GraspinWarning,
                stacklevel=stacklevel,
            )
        return q

    def _configuration_within_limits(self, q: np.ndarray) -> bool:
        """Whether check_configuration's loop would neither raise nor warn for ``q``.

        The joints' indices are read once per model size; the limits each time (a model's
        limits may be changed in place).
        """
        key = (self.model.njoints, self.model.nq)
        if getattr(self, "_joint_indices", (None,))[0] != key:
            single, circle = [], []
            for j in range(1, self.model.njoints):
                joint = self.model.joints[j]
                if joint.nq == 2 and joint.nv == 1:
                    circle.append(joint.idx_q)
                elif joint.nq == 1:
                    single.append(joint.idx_q)
            self._joint_indices = (key, np.array(single, dtype=int), np.array(circle, dtype=int))
        _, single, circle = self._joint_indices
        if circle.size and np.any(
            np.abs(np.hypot(q[circle], q[circle + 1]) - 1.0) > UNIT_CIRCLE_TOLERANCE
        ):
            return False
        lower, upper = self.model.lowerPositionLimit, self.model.upperPositionLimit
        limits = (key, lower.tobytes(), upper.tobytes())
        bounds = self.__dict__.get("_limit_bounds")
        if bounds is None or bounds[0] != limits:
            lower, upper = lower[single], upper[single]
            slack = 1e-9 * np.where(np.isfinite(lower), np.maximum(1.0, np.abs(lower)), 1.0)
            bounds = (limits, (lower - slack).tolist(), (upper + slack).tolist())
            self.__dict__["_limit_bounds"] = bounds
        # a few joints: Python floats cost less than NumPy calls (q is finite here)
        return all(
            lo <= x <= hi
            for x, lo, hi in zip(q[single].tolist(), bounds[1], bounds[2], strict=True)
        )

    def joint_id(self, name: str) -> int:
        """Pinocchio joint index of the moving joint ``name``."""
        if name not in self.joint_names:
            raise UnknownNameError("joint", name, self.joint_names)
        return self.model.getJointId(name)

    def joint_type(self, name: str) -> str:
        """The kind of the moving joint ``name``: "revolute", "continuous" or "prismatic"."""
        joint = self.model.joints[self.joint_id(name)]
        kind = joint.shortname()
        if kind.startswith("JointModelP"):
            return "prismatic"
        return "continuous" if joint.nq == 2 else "revolute"

    def joint_axis(self, name: str) -> np.ndarray:
        """Unit axis (3,) of the moving joint ``name`` in its own frame (URDF's ``axis``)."""
        j = self.joint_id(name)
        data = self.model.createData()
        J = np.reshape(pin.computeJointJacobian(self.model, data, self.neutral(), j), (6, self.nv))
        column = J[:, self.model.joints[j].idx_v]
        return column[:3] if self.joint_type(name) == "prismatic" else column[3:]

    def link_frame_id(self, link: str) -> int:
        """Pinocchio frame index of the link ``name`` (an error lists the links)."""
        # kept per model size: frames are only ever appended, so an index stays valid
        key = (link, self.model.nframes)
        found = self.__dict__.setdefault("_link_frame_ids", {}).get(key)
        if found is not None:
            return found
        if not self.model.existBodyName(link):
            raise UnknownNameError("link", link, self.links)
        found = self._link_frame_ids[key] = self.model.getBodyId(link)
        return found

    def finger_of(self, link: str) -> Finger | None:
        """The finger whose chain carries ``link`` (None for links on the palm)."""
        joint = self.model.frames[self.link_frame_id(link)].parentJoint
        for finger in self.fingers:
            tip_joint = self.model.frames[self.link_frame_id(finger.tip)].parentJoint
            if joint in self.model.supports[tip_joint] and joint != 0:
                return finger
        return None

    # -- geometry -----------------------------------------------------------------------------
    def link_geometry(self, link: str) -> list[tuple[str, object, np.ndarray]]:
        """The collision geometry of ``link``: (name, coal geometry, 4×4 pose in the link frame).

        Raises:
            UnknownNameError: ``link`` is not a link of the hand.
        """
        self.link_frame_id(link)
        return list(self._link_geometry.get(link, ()))

    def geometry_distance(
        self, link: str, point_in_link: ArrayLike, *, tip_shape: Shape | None = None
    ) -> float:
        """Distance [m] from a point in the link's frame to the link's geometry chain.

        The chain is the link's collision primitives (exact distances by coal), its origin,
        the origins of collision meshes left out and the segments from its origin to its child
        joints. Used to warn about contact points placed on the wrong link.

        Args:
            link: the link.
            point_in_link: the point (3,) [m] in the link's frame.
            tip_shape: a :class:`graspin.contacts.shapes.Shape` posed in the link's frame that
                replaces the link's collision geometry (a fingertip shape given as
                ``tip_shapes``).
        """
        frame_id = self.link_frame_id(link)
        point = np.asarray(point_in_link, dtype=float)
        distances = [float(np.linalg.norm(point))]
        distances += [float(np.linalg.norm(point - o)) for o in self._mesh_origins.get(link, ())]
        if tip_shape is not None:
            shapes = [(tip_shape.coal_geometry(), np.asarray(tip_shape.pose))]
        else:
            shapes = [(geometry, pose) for _, geometry, pose in self._link_geometry.get(link, ())]
        for geometry, pose in shapes:
            distances.append(max(0.0, _point_distance(geometry, pose, point)))
        for end in self._child_ends(frame_id):
            t = np.clip(point @ end / max(end @ end, 1e-300), 0.0, 1.0)
            distances.append(float(np.linalg.norm(point - t * end)))
        return float(min(distances))

    def near_geometry(
        self,
        link: str,
        point_in_link: ArrayLike,
        tolerance: float,
        *,
        tip_shape: Shape | None = None,
    ) -> bool:
        """Whether :meth:`geometry_distance` is at most ``tolerance`` [m]: the same verdict.

        The distance is a minimum, so any part of the chain within ``tolerance`` decides it:
        the link's origin, mesh origins and joint segments (a vector norm each) are tried
        before the collision primitives (a coal query each), which only a point far from all
        of them pays for.
        """
        frame_id = self.link_frame_id(link)
        point = np.asarray(point_in_link, dtype=float)
        if math.sqrt(float(point @ point)) <= tolerance:  # np.linalg.norm's formula
            return True
        for o in self._mesh_origins.get(link, ()):
            d = point - o
            if math.sqrt(float(d @ d)) <= tolerance:
                return True
        for end in self._child_ends(frame_id):
            t = np.clip(point @ end / max(end @ end, 1e-300), 0.0, 1.0)
            d = point - t * end
            if math.sqrt(float(d @ d)) <= tolerance:
                return True
        return self.geometry_distance(link, point, tip_shape=tip_shape) <= tolerance

    def _child_ends(self, frame_id: int) -> list[np.ndarray]:
        """``_child_joint_origins`` of a link, kept per model size (a loop over all frames)."""
        key = (frame_id, self.model.nframes, self.model.njoints)
        cache = self.__dict__.setdefault("_child_ends_cache", {})
        if key not in cache:
            cache[key] = _child_joint_origins(self.model, frame_id)
        return cache[key]

    def __repr__(self) -> str:
        return (
            f"Hand({self.path.name!r}, nq={self.nq}, nv={self.nv}, "
            f"fingers={[f.name for f in self.fingers]})"
        )


# -- checks and fingers -------------------------------------------------------------------------


def _check_model(model: pin.Model, path: Path) -> None:
    """Joints of one velocity, with a unit axis and ordered limits."""
    data = model.createData()
    q0 = pin.neutral(model)
    for j in range(1, model.njoints):
        joint, name = model.joints[j], model.names[j]
        if joint.nv != 1:
            floating = " (a floating base: a hand's base must be fixed)" if j == 1 else ""
            if joint.shortname() == "JointModelComposite":
                # MJCF: Pinocchio merges the joints of one body into a composite joint
                floating = " (a body with several joints: give each joint its own body)"
            raise URDFError(
                f"{path.name}: joint {name!r} has {joint.nv} degrees of freedom{floating}; "
                "graspin expects revolute, continuous or prismatic joints"
            )
        # reshaped: for nv == 1 Pinocchio hands back a vector of shape (6,)
        J = np.reshape(pin.computeJointJacobian(model, data, q0, j), (6, model.nv))
        column = J[:, joint.idx_v]
        length = float(np.linalg.norm(column))
        if not abs(length - 1.0) < 1e-9:
            raise URDFError(
                f"{path.name}: joint {name!r} has an axis of length {length:.6g} (axis "
                '"0 0 0"?); expected a non-zero axis'
            )
        if joint.nq == 1:
            lower = float(model.lowerPositionLimit[joint.idx_q])
            upper = float(model.upperPositionLimit[joint.idx_q])
            if lower > upper:
                raise URDFError(
                    f"{path.name}: joint {name!r} has its lower limit {lower:.6g} above its "
                    f"upper limit {upper:.6g}"
                )


def _resolved_coupling(
    model: pin.Model, constraints: Sequence[CouplingConstraint], path: Path
) -> JointCoupling | None:
    """The couplings a hand file declares, resolved against its model (None for none).

    Linear couplings are checked once here: their followers must be determined by the other
    joints (e.g. no two equalities that make two joints follow each other).
    """
    if not constraints:
        return None
    try:
        coupling = JointCoupling(model, constraints)
        if coupling.is_linear:
            coupling.basis(pin.neutral(model))
    except (InvalidInputError, UnknownNameError) as exc:
        raise URDFError(f"{path.name}: {exc}") from exc
    logger.info("%s: %d joint couplings: %s", path.name, coupling.m, coupling)
    return coupling


def _parent_body(model: pin.Model, frame_id: int) -> int | None:
    """The body frame above ``frame_id`` (through joint frames), or None at the root."""
    seen = set()
    fid = model.frames[frame_id].parentFrame
    while fid not in seen and 0 < fid < model.nframes:
        if model.frames[fid].type == pin.FrameType.BODY:
            return fid
        seen.add(fid)
        fid = model.frames[fid].parentFrame
    return None


def _ordered(names: Sequence[str], order: Sequence[str] | None) -> tuple[str, ...]:
    """``names`` sorted by their position in ``order`` (names not in it last, as they come)."""
    if order is None:
        return tuple(names)
    rank = {name: i for i, name in reversed(list(enumerate(order)))}
    return tuple(sorted(names, key=lambda name: rank.get(name, len(rank))))


def _find_fingers(model: pin.Model, tips, order: Sequence[str] | None = None) -> list[Finger]:
    bodies = [i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY]
    rank = {
        name: i for i, name in enumerate(_ordered([model.frames[b].name for b in bodies], order))
    }
    bodies.sort(key=lambda b: rank[model.frames[b].name])
    links = tuple(model.frames[i].name for i in bodies)
    if not bodies:
        raise URDFError(
            "the model has no body frames (links); add one per link with model.addBodyFrame"
        )
    if tips is None:
        parents = {_parent_body(model, b) for b in bodies}
        named = {model.frames[b].name: model.frames[b].name for b in bodies if b not in parents}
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
        raise URDFError("the hand has no link moved by a joint: no finger found")
    return fingers


def _geometry_by_link(model: pin.Model, geometry: pin.GeometryModel):
    """Link name -> [(object name, coal geometry, pose (4, 4) in the link frame)]."""
    by_link: dict[str, list] = {}
    for obj in geometry.geometryObjects:
        frame = obj.parentFrame
        valid = (
            0 <= frame < model.nframes
            and model.frames[frame].type == pin.FrameType.BODY
            and model.frames[frame].parentJoint == obj.parentJoint
        )
        if not valid:  # e.g. a geometry model built in code: the joint's first body
            frame = next(
                (
                    i
                    for i, f in enumerate(model.frames)
                    if f.type == pin.FrameType.BODY and f.parentJoint == obj.parentJoint
                ),
                None,
            )
            if frame is None:
                continue
        # obj.placement is relative to its joint, as is the body frame's placement
        lMg = model.frames[frame].placement.actInv(obj.placement)
        by_link.setdefault(model.frames[frame].name, []).append(
            (obj.name, obj.geometry, np.array(lMg.homogeneous))
        )
    return by_link


def _child_joint_origins(model: pin.Model, frame_id: int) -> list[np.ndarray]:
    """Origins (link frame) of the joints and fixed frames attached below link ``frame_id``."""
    link = model.frames[frame_id]
    ends = []
    for f in model.frames:
        if f.parentFrame != frame_id or f.type not in (
            pin.FrameType.JOINT,
            pin.FrameType.FIXED_JOINT,
        ):
            continue
        if f.type == pin.FrameType.JOINT:
            placement = model.jointPlacements[f.parentJoint]  # in the parent joint's frame
        else:
            placement = f.placement
        ends.append(np.array(link.placement.actInv(placement).translation))
    return ends


def _point_distance(geometry, pose: np.ndarray, point: np.ndarray) -> float:
    """Signed distance [m] from ``point`` to ``geometry`` placed at ``pose`` (same frame)."""
    result = coal.DistanceResult()
    return float(
        coal.distance(
            coal.Sphere(0.0),
            coal.Transform3s(np.eye(3), np.asarray(point, dtype=float)),
            geometry,
            coal.Transform3s(np.array(pose[:3, :3]), np.array(pose[:3, 3])),
            coal.DistanceRequest(),
            result,
        )
    )
