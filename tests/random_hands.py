"""Random hands for property tests: kinematics nobody picked, written as URDF and as MJCF text.

A :class:`HandSpec` is a palm with 2–5 serial fingers of 2–7 one-degree-of-freedom joints each
(revolute or prismatic, random unit axes, random joint offsets of 2–8 cm, random mounting on the
palm), and a sphere (collision) fingertip at the end of each finger. :func:`urdf_text` and
:func:`mjcf_text` write the same kinematics in both formats (URDF: the joint frame is the child
link frame, the axis in it; MJCF: the body frame, the joint at its origin, the axis in it).

:func:`random_case` draws a configuration inside the joint limits and makes the fingertip
contacts consistent with it: each contact point lies on its tip sphere, on the side facing the
object's centre (the centroid of the tip centres), and its normal is the object's outward
normal there, pointing from the object's centre toward the tip centre, so a finger pressing
along −n pushes its sphere into the object (Cutkosky & Wright, Section 2: the contact frame's
n is the object's outward normal). Everything is seeded (numpy Generators from fixed seeds).

Run ``python tests/random_hands.py [N]`` for a survey of N hands: how many grasps each check
meets and which graspin errors the others raise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from graspin import (
    Contact,
    Grasp,
    Hand,
    PlanarContact,
    PointContact,
    RollingContact,
    SoftCurvedContact,
    SoftFinger,
    Sphere,
)
from graspin.contacts.friction import friction_used

#: Ranges of the generator (inclusive).
FINGERS = (2, 5)
JOINTS = (2, 7)
LINK_LENGTH = (0.02, 0.08)  # [m]
TIP_RADIUS = (0.006, 0.015)  # [m]
PRISMATIC_FRACTION = 0.3
REVOLUTE_LIMIT = 3.0  # [rad], |q| <= limit
PRISMATIC_LIMIT = 0.05  # [m]
#: Configurations are drawn in this fraction of the joint ranges.
Q_FRACTION = (0.4, 0.4)  # (revolute, prismatic)


@dataclass(frozen=True)
class JointSpec:
    """One joint: its kind, its frame relative to the parent link, its axis and limits."""

    name: str
    child: str
    kind: str  # "revolute" or "prismatic"
    xyz: tuple[float, float, float]  # [m], child frame origin in the parent frame
    rpy: tuple[float, float, float]  # [rad], URDF convention Rz(y) Ry(p) Rx(r)
    axis: tuple[float, float, float]  # unit, in the child frame
    lower: float
    upper: float
    effort: float  # [N·m or N]


@dataclass(frozen=True)
class FingerSpec:
    """One finger: its joints from the palm outward, and its tip sphere."""

    joints: tuple[JointSpec, ...]
    tip: str
    tip_xyz: tuple[float, float, float]  # [m], tip centre in the last moving link's frame
    tip_radius: float  # [m]


@dataclass(frozen=True)
class HandSpec:
    """A random hand: its seed and its fingers."""

    seed: int
    fingers: tuple[FingerSpec, ...]

    @property
    def name(self) -> str:
        """A name that says what the hand is, e.g. ``random3_f4x5``."""
        return f"random{self.seed}_f{len(self.fingers)}x{len(self.fingers[0].joints)}"

    @property
    def joints(self) -> tuple[JointSpec, ...]:
        """Every joint, finger after finger."""
        return tuple(j for f in self.fingers for j in f.joints)

    @property
    def tips(self) -> tuple[str, ...]:
        """The tip links, one per finger."""
        return tuple(f.tip for f in self.fingers)

    def tip_radius(self, tip: str) -> float:
        """The radius of the sphere on tip link ``tip`` [m]."""
        return next(f.tip_radius for f in self.fingers if f.tip == tip)


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _floats(v) -> tuple[float, ...]:
    return tuple(float(x) for x in v)


def random_hand_spec(
    seed: int, *, n_fingers: int | None = None, joints_per_finger: int | None = None
) -> HandSpec:
    """A random hand from ``seed``; the counts are drawn from :data:`FINGERS`, :data:`JOINTS`."""
    rng = np.random.default_rng([11, seed])
    n_f = int(rng.integers(FINGERS[0], FINGERS[1] + 1)) if n_fingers is None else n_fingers
    n_j = joints_per_finger
    if n_j is None:
        n_j = int(rng.integers(JOINTS[0], JOINTS[1] + 1))
    fingers = []
    for i in range(n_f):
        # fingers around the palm's rim, each turned at random
        angle = 2 * np.pi * i / n_f + rng.uniform(-0.3, 0.3)
        xyz = 0.04 * np.array([np.cos(angle), np.sin(angle), 0.0]) + rng.uniform(-0.01, 0.01, 3)
        rpy = rng.uniform(-np.pi, np.pi, 3)
        joints = []
        for j in range(n_j):
            prismatic = rng.uniform() < PRISMATIC_FRACTION
            limit = PRISMATIC_LIMIT if prismatic else REVOLUTE_LIMIT
            effort = rng.uniform(20.0, 80.0) if prismatic else rng.uniform(1.0, 5.0)
            joints.append(
                JointSpec(
                    name=f"f{i}_j{j}",
                    child=f"f{i}_l{j}",
                    kind="prismatic" if prismatic else "revolute",
                    xyz=_floats(xyz),
                    rpy=_floats(rpy),
                    axis=_floats(_unit(rng)),
                    lower=-limit,
                    upper=limit,
                    effort=float(effort),
                )
            )
            # the next joint sits one link length away, in a random direction
            xyz = rng.uniform(*LINK_LENGTH) * _unit(rng)
            rpy = rng.uniform(-0.5, 0.5, 3)
        fingers.append(
            FingerSpec(
                joints=tuple(joints),
                tip=f"f{i}_tip",
                tip_xyz=_floats(rng.uniform(*LINK_LENGTH) * _unit(rng)),
                tip_radius=float(rng.uniform(*TIP_RADIUS)),
            )
        )
    return HandSpec(seed=seed, fingers=tuple(fingers))


def _xyz(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def urdf_text(spec: HandSpec) -> str:
    """The hand as URDF: links ``palm``, ``f<i>_l<j>``, tips ``f<i>_tip`` (fixed, with a sphere)."""
    body = ['<?xml version="1.0"?>', f'<robot name="{spec.name}">', '  <link name="palm"/>']
    for finger in spec.fingers:
        parent = "palm"
        for j in finger.joints:
            body += [
                f'  <joint name="{j.name}" type="{j.kind}">',
                f'    <parent link="{parent}"/><child link="{j.child}"/>',
                f'    <origin xyz="{_xyz(j.xyz)}" rpy="{_xyz(j.rpy)}"/>',
                f'    <axis xyz="{_xyz(j.axis)}"/>',
                f'    <limit lower="{j.lower!r}" upper="{j.upper!r}" effort="{j.effort!r}" '
                'velocity="1"/>',
                "  </joint>",
                f'  <link name="{j.child}"/>',
            ]
            parent = j.child
        body += [
            f'  <joint name="{finger.tip}_joint" type="fixed">',
            f'    <parent link="{parent}"/><child link="{finger.tip}"/>',
            f'    <origin xyz="{_xyz(finger.tip_xyz)}"/>',
            "  </joint>",
            f'  <link name="{finger.tip}">',
            f'    <collision><geometry><sphere radius="{finger.tip_radius!r}"/></geometry>'
            "</collision>",
            "  </link>",
        ]
    body.append("</robot>")
    return "\n".join(body) + "\n"


def _quaternion_wxyz(rpy) -> tuple[float, ...]:
    q = pin.Quaternion(pin.rpy.rpyToMatrix(np.array(rpy, dtype=float)))
    return (q.w, q.x, q.y, q.z)


def mjcf_text(spec: HandSpec) -> str:
    """The same hand as MJCF (angles in radians): nested bodies, hinge and slide joints.

    Bodies keep the URDF's link names and joints its joint names; each tip is a body without a
    joint holding a sphere geom. Effort limits are the joints' ``actuatorfrcrange``.
    """
    inertial = '<inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>'
    lines = [
        f'<mujoco model="{spec.name}">',
        '  <compiler angle="radian"/>',
        "  <worldbody>",
        '    <body name="palm">',
    ]
    for finger in spec.fingers:
        depth = 3
        for j in finger.joints:
            pad = "  " * depth
            kind = "hinge" if j.kind == "revolute" else "slide"
            lines += [
                f'{pad}<body name="{j.child}" pos="{_xyz(j.xyz)}" '
                f'quat="{_xyz(_quaternion_wxyz(j.rpy))}">',
                f"{pad}  {inertial}",
                f'{pad}  <joint name="{j.name}" type="{kind}" axis="{_xyz(j.axis)}" '
                f'range="{j.lower!r} {j.upper!r}" limited="true" '
                f'actuatorfrcrange="{-j.effort!r} {j.effort!r}"/>',
            ]
            depth += 1
        pad = "  " * depth
        lines += [
            f'{pad}<body name="{finger.tip}" pos="{_xyz(finger.tip_xyz)}">',
            f'{pad}  <geom type="sphere" size="{finger.tip_radius!r}"/>',
            f"{pad}</body>",
        ]
        for level in range(depth - 1, 2, -1):
            lines.append("  " * level + "</body>")
    lines += ["    </body>", "  </worldbody>", "</mujoco>"]
    return "\n".join(lines) + "\n"


# -- grasps ---------------------------------------------------------------------------------------

#: Contact models, by name: (model builder from the tip radius and the object radius, rigid?).
MODEL_NAMES = (
    "point rigid",
    "point compliant",
    "soft-finger rigid",
    "soft-finger compliant",
    "planar compliant",
    "rolling",
    "rolling compliant",
)
#: Models drawn only when asked for by name (outside the cycle that RNG seeds walk).
EXTRA_MODEL_NAMES = ("soft curved", "point zero-length")


def contact_model(name: str, rng: np.random.Generator, tip_radius: float, object_radius: float):
    """A contact model of kind ``name`` (one of :data:`MODEL_NAMES`) with random parameters."""
    mu = float(rng.uniform(0.3, 1.0))
    k_t, k_n = rng.uniform(300.0, 1000.0, 2)  # [N/m]
    k_torsion = float(rng.uniform(0.02, 0.1))  # [N·m/rad]
    if name == "point rigid":
        return PointContact(mu)
    if name == "point compliant":
        return PointContact(mu, stiffness=[k_t, k_t, k_n])
    if name == "point zero-length":  # anisotropic: the spring's own terms differ from a pad's
        return PointContact(mu, stiffness=[k_t, k_t, k_n], spring="zero_length")
    if name == "soft-finger rigid":
        return SoftFinger(mu, 0.01)
    if name == "soft-finger compliant":
        return SoftFinger(mu, 0.01, stiffness=[k_t, k_t, k_n, k_torsion])
    if name == "planar compliant":
        return PlanarContact(mu, stiffness=[k_t, k_t, k_n, k_torsion, k_torsion, k_torsion])
    if name == "rolling":
        return RollingContact(mu, tip_radius, object_radius)
    if name == "rolling compliant":
        return RollingContact(mu, tip_radius, object_radius, stiffness=[k_t, k_t, k_n])
    if name == "soft curved":  # a pad on a curved tip: rolling plus six pad springs
        pad = [k_t, k_t, k_n, k_torsion, k_torsion, k_torsion]
        return SoftCurvedContact(mu, tip_radius, pad, object_radius, torsion_mu=0.01)
    raise ValueError(f"unknown model {name!r}")


@dataclass(repr=False)
class Case:
    """A random hand holding a random object at a random configuration.

    Attributes:
        spec: the hand's description; hand: the hand loaded from ``spec``'s URDF.
        q: the configuration (nq,); joints: the same by joint name.
        model_name: the contact model's name (:data:`MODEL_NAMES`).
        contacts: one fingertip contact per finger.
        centre: the object's centre [m] (the centroid of the tip centres).
        joint_stiffness: Kq's diagonal (nv,) [N·m/rad, N/m].
        grasp: the :class:`graspin.Grasp` (None when building it raised; see ``error``).
        forces, external_wrench: pressing forces (nc,) and the wrench they balance (None:
            internal forces, the squeeze).
        error: the exception Grasp(...) raised, or None.
        object_radius: the radius of the sphere centred on ``centre`` that every tip
            touches (:func:`random_case` with ``touching=True``), or None.
    """

    spec: HandSpec
    hand: Hand
    q: np.ndarray
    joints: dict[str, float]
    model_name: str
    contacts: list[Contact]
    centre: np.ndarray
    joint_stiffness: np.ndarray
    rng: np.random.Generator = field(repr=False)
    grasp: Grasp | None = None
    forces: np.ndarray | None = None
    external_wrench: np.ndarray | None = None
    error: Exception | None = None
    object_radius: float | None = None

    @property
    def object(self):
        """The sphere every tip touches (:class:`graspin.Sphere`), or None."""
        if self.object_radius is None:
            return None
        return Sphere(self.object_radius, pose=self.centre)

    def __repr__(self) -> str:
        return f"Case({self.spec.name}, {self.model_name!r}, error={self.error!r})"


def random_configuration(spec: HandSpec, rng: np.random.Generator) -> dict[str, float]:
    """Joint values by name, inside :data:`Q_FRACTION` of each joint's range."""
    out = {}
    for j in spec.joints:
        fraction = Q_FRACTION[0] if j.kind == "revolute" else Q_FRACTION[1]
        out[j.name] = float(rng.uniform(fraction * j.lower, fraction * j.upper))
    return out


def tip_centres(hand: Hand, q, tips) -> np.ndarray:
    """The tip links' origins (the sphere centres) at ``q`` [m], shape (k, 3)."""
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    return np.array([data.oMf[hand.link_frame_id(t)].translation for t in tips])


def _well_spread(spec: HandSpec, centres: np.ndarray) -> bool:
    """Tips apart from each other (no two spheres overlap) and from the object's centre."""
    radii = np.array([f.tip_radius for f in spec.fingers])
    centre = centres.mean(axis=0)
    if np.min(np.linalg.norm(centres - centre, axis=1) - radii) < 0.01:
        return False
    for a in range(len(centres)):
        for b in range(a):
            if np.linalg.norm(centres[a] - centres[b]) < radii[a] + radii[b] + 0.005:
                return False
    return True


#: The ways a hand reaches graspin: URDF text, MJCF text, a Pinocchio model built in code.
FORMATS = ("urdf", "mjcf", "model")


def load_hand(spec: HandSpec, fmt: str = "urdf") -> Hand:
    """The hand of ``spec`` from URDF text, MJCF text or a Pinocchio model.

    Through :meth:`Hand.from_xml`, :meth:`Hand.from_mjcf` or :meth:`Hand.from_model` (a model
    and collision geometry that Pinocchio builds from the URDF).
    """
    if fmt == "urdf":
        return Hand.from_xml(urdf_text(spec))
    if fmt == "mjcf":
        return Hand.from_mjcf(mjcf_text(spec))
    if fmt == "model":
        text = urdf_text(spec)
        model = pin.buildModelFromXML(text)
        geometry = pin.buildGeomFromUrdfString(model, text, pin.COLLISION)
        return Hand.from_model(model, geometry, name=f"{spec.name} (pinocchio model)")
    raise ValueError(f"unknown format {fmt!r}, expected one of {FORMATS}")


def random_case(
    seed: int, model_name: str | None = None, *, fmt: str = "urdf", touching: bool = False
) -> Case:
    """Hand ``seed`` at a random configuration with fingertip contacts and pressing forces.

    The hand is loaded from ``fmt`` (:data:`FORMATS`); the draws do not depend on it, so the
    three formats give the same grasp. The model cycles through :data:`MODEL_NAMES` with the
    seed unless given. The forces press every tip with 5 N ± 10 % toward the object; their net
    wrench is removed (an internal squeeze) when every tip still presses with at least 2.5 N
    after that, else the forces are kept and balance an external wrench
    ``external_wrench = −G f``.

    With ``touching`` (other draws) every finger is then moved, by Newton steps on its own
    joints, until its tip sphere touches one sphere object centred at the tips' centroid (of
    the mean radius that reaches them): the contacts are where the spheres touch, and
    :attr:`Case.object` is the object.
    """
    spec = random_hand_spec(seed)
    hand = load_hand(spec, fmt)
    rng = np.random.default_rng([29 if touching else 23, seed])
    model_name = MODEL_NAMES[seed % len(MODEL_NAMES)] if model_name is None else model_name
    object_radius = None
    for _ in range(200 if touching else 50):
        joints = random_configuration(spec, rng)
        q = hand.configuration(joints)
        centres = tip_centres(hand, q, spec.tips)
        if not _well_spread(spec, centres):
            continue
        if not touching:
            break
        centre = centres.mean(axis=0)
        radii = np.array([f.tip_radius for f in spec.fingers])
        object_radius = float(np.mean(np.linalg.norm(centres - centre, axis=1) - radii))
        q = _touch(hand, spec, q, centre, object_radius)
        if q is not None:
            joints = {j.name: float(q[hand.model.joints[hand.joint_id(j.name)].idx_q])
                      for j in spec.joints}  # fmt: skip
            centres = tip_centres(hand, q, spec.tips)
            if _well_spread(spec, centres):
                break
    else:
        raise RuntimeError(f"seed {seed}: no configuration found (touching={touching})")
    if not touching:
        centre = centres.mean(axis=0)
    contacts = []
    for tip, c in zip(spec.tips, centres, strict=True):
        r = spec.tip_radius(tip)
        n = (c - centre) / np.linalg.norm(c - centre)  # object's outward normal at the contact
        point = c - r * n  # on the tip sphere, facing the object
        radius = float(np.linalg.norm(point - centre))  # = object_radius when touching
        # touching an object, every contact has the same model (as a grasp file's [object]),
        # up to the radii of the rolling models
        model_rng = np.random.default_rng([31, seed]) if touching else rng
        model = contact_model(model_name, model_rng, r, radius)
        contacts.append(Contact(tip, point, n, model))
    stiffness = np.array(
        [
            rng.uniform(0.5, 3.0) if j.kind == "revolute" else rng.uniform(200.0, 1000.0)
            for j in spec.joints
        ]
    )
    # Kq in hand.joint_names order (Pinocchio's), from the spec's by-name values
    by_name = dict(zip((j.name for j in spec.joints), stiffness, strict=True))
    stiffness = np.array([by_name[name] for name in hand.joint_names])
    case = Case(spec, hand, q, joints, model_name, contacts, centre, stiffness, rng)
    case.object_radius = object_radius
    try:
        case.grasp = Grasp(hand, q, contacts, joint_stiffness=stiffness, object_origin=centre)
    except Exception as exc:  # noqa: BLE001 - the caller decides what is acceptable
        case.error = exc
        return case
    case.forces, case.external_wrench = pressing_forces(case.grasp, 5.0, rng)
    return case


def continuous_urdf_text(spec: HandSpec) -> str:
    """:func:`urdf_text` with every revolute joint continuous (no limits; q holds cos, sin)."""
    return urdf_text(spec).replace('type="revolute"', 'type="continuous"')


def continuous_configuration(hand: Hand, joints: dict[str, float]) -> np.ndarray:
    """The configuration of a hand with continuous joints, from joint values by name [rad, m].

    A continuous joint takes two coordinates, (cos θ, sin θ) (Pinocchio's unbounded revolute).
    """
    q = hand.neutral()
    for name, value in joints.items():
        joint = hand.model.joints[hand.joint_id(name)]
        if joint.nq == 2:
            q[joint.idx_q : joint.idx_q + 2] = np.cos(value), np.sin(value)
        else:
            q[joint.idx_q] = value
    return q


def with_link_contacts(case: Case) -> Case:
    """``case`` with a second contact on every finger of 3 or more joints: two per finger.

    ``case`` itself where a tip's normal would point toward the centroid of all the contacts.

    The extra contact sits on the finger's middle link, halfway along the segment from the
    link's origin to the next joint (the link's geometry chain, where a real link's phalanx
    would touch), with the outward normal pointing away from the centroid of all contact
    points; its model is the case's. The forces are drawn again (:func:`pressing_forces`).
    """
    data = case.hand.model.createData()
    pin.framesForwardKinematics(case.hand.model, data, case.q)
    extra = []
    for finger in case.spec.fingers:
        if len(finger.joints) < 3:
            continue
        k = len(finger.joints) // 2
        link, next_joint = finger.joints[k].child, finger.joints[k + 1]
        placement = data.oMf[case.hand.link_frame_id(link)]
        extra.append((link, placement.act(0.5 * np.array(next_joint.xyz))))
    if not extra:
        return case
    points = np.array([c.point for c in case.contacts] + [p for _, p in extra])
    centroid = points.mean(axis=0)
    rng = np.random.default_rng([37, case.spec.seed])
    contacts = list(case.contacts)
    for link, point in extra:
        n = (point - centroid) / np.linalg.norm(point - centroid)
        model = contact_model(case.model_name, rng, 0.01, 0.05)  # radii: a 1 cm phalanx
        contacts.append(Contact(link, point, n, model))
    # The tips' normals point away from the tips' centroid; with the phalanges the centroid
    # moves, and a tip normal may turn toward it (no convex object has that): keep one contact
    # per finger then (by a margin, so that rounding decides nothing).
    if any(c.normal @ (c.point - centroid) < 1e-3 for c in contacts):
        return case
    out = Case(
        case.spec, case.hand, case.q, case.joints, case.model_name, contacts, case.centre,
        case.joint_stiffness, rng,
    )  # fmt: skip
    try:
        out.grasp = Grasp(
            case.hand, case.q, contacts, joint_stiffness=case.joint_stiffness,
            object_origin=centroid,
        )  # fmt: skip
    except Exception as exc:  # noqa: BLE001 - the caller decides what is acceptable
        out.error = exc
        return out
    out.forces, out.external_wrench = pressing_forces(out.grasp, 5.0, rng)
    return out


def _touch(hand: Hand, spec: HandSpec, q, centre, radius: float):
    """The configuration where every tip touches the sphere (centre, radius), or None.

    Per finger, the gap φ(q) = |c(q) − centre| − (radius + r) is driven to zero by
    minimum-norm Newton steps on the finger's joints, which must stay within their limits.
    """
    model, data = hand.model, hand.model.createData()
    q = np.array(q, dtype=float)
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    for finger in hand.fingers:
        fid = hand.link_frame_id(finger.tip)
        columns = list(finger.velocity_indices)
        r = spec.tip_radius(finger.tip)
        for _ in range(30):
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            c = data.oMf[fid].translation
            gap = np.linalg.norm(c - centre) - (radius + r)
            if abs(gap) < 1e-13:
                break
            n = (c - centre) / np.linalg.norm(c - centre)
            J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3, columns]
            grad = n @ J
            if grad @ grad < 1e-12:
                return None
            q[columns] -= gap * grad / (grad @ grad)  # 1-dof joints: q and v indices agree
        else:
            return None
        if np.any(q < lower) or np.any(q > upper):
            return None
    return q


def pressing_forces(grasp: Grasp, magnitude: float, rng: np.random.Generator):
    """(forces, external_wrench): see :func:`random_case`.

    Each contact presses with ``magnitude`` [N] ± 10 %, a tangential force of at most 0.3 of
    its friction limit and, where it transmits moments, at most 0.3 of the torsion limit (or
    0.3 mN·m): well inside every friction cone. The squeeze (the net wrench removed) is used
    when it stays inside the cones (α ≤ 0.9) and pressing with at least half ``magnitude``.
    """
    f = np.zeros(grasp.nc)
    normal = []
    for c, s in zip(grasp.contacts, grasp.slices):
        full = np.zeros(6)
        f_n = magnitude * rng.uniform(0.9, 1.1)
        full[2] = -f_n
        angle = rng.uniform(0, 2 * np.pi)
        full[:2] = 0.3 * c.model.mu * f_n * rng.uniform() * np.array([np.cos(angle), np.sin(angle)])
        torsion = getattr(c.model, "torsion_mu", 0.0) * f_n or 1e-3
        full[3:] = 0.3 * torsion * rng.uniform(-1, 1, 3)
        f[s] = full[list(c.model.indices)]
        normal.append(s.start + c.model.indices.index(2))
    squeeze = f - np.linalg.pinv(grasp.G) @ (grasp.G @ f)
    alpha = [friction_used(c.model, squeeze[s]) for c, s in zip(grasp.contacts, grasp.slices)]
    if np.all(-squeeze[normal] > 0.5 * magnitude) and max(alpha) <= 0.9:
        return squeeze, None
    return f, -grasp.G @ f


# -- grasp files --------------------------------------------------------------------------------


def _toml_float(x: float) -> str:
    x = float(x)
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(x)


def _toml_list(v) -> str:
    return "[" + ", ".join(_toml_float(x) for x in np.ravel(v)) + "]"


def _toml_model(model, *, radii: bool = True) -> str:
    items = [f"mu = {_toml_float(model.mu)}"]
    if isinstance(model, SoftCurvedContact):
        kind = "soft_curved"
        items += [
            f"finger_radius = {_toml_float(model.finger_radius)}",
            f"object_radius = {_toml_float(model.object_radius)}",
            f"torsion_mu = {_toml_float(model.torsion_mu)}",
        ]
    elif isinstance(model, RollingContact):
        kind = "rolling"
        if radii:  # else [object] takes the curvatures found at each contact
            items += [
                f"finger_radius = {_toml_float(model.finger_radius)}",
                f"object_radius = {_toml_float(model.object_radius)}",
            ]
    elif isinstance(model, SoftFinger):
        kind = "soft_finger"
        items.append(f"torsion_mu = {_toml_float(model.torsion_mu)}")
    elif isinstance(model, PlanarContact):
        kind = "planar"
    else:
        kind = "point"
    if model.stiffness_matrix is not None:
        items.append(f"stiffness = {_toml_list(np.diag(model.stiffness_matrix))}")
    return "{ " + ", ".join([f'type = "{kind}"'] + items) + " }"


def grasp_toml(
    case: Case,
    hand_file: str,
    *,
    forces: str = "qp",
    found: bool = False,
    min_normal=1.0,
    q=None,
) -> str:
    """A grasp file for ``case``, its contacts listed or found on its object.

    Args:
        case: the case.
        hand_file: the ``hand`` value (a path relative to the grasp file).
        forces: "qp" (``method = "qp"``, ``min_normal`` [N], the hand's effort limits, the
            object's weight of 50 g), "values" (the case's forces) or "none".
        found: write the object (a case made with ``touching=True``) as ``[object]``, whose
            contacts graspin finds from the geometry, instead of ``[[contacts]]``; the object
            origin is then the sphere's centre by default.
        min_normal: the smallest pressing force of the QP [N].
        q: the configuration as nq numbers (``q = [...]``, e.g. for continuous joints), or
            None for the ``[q]`` table of the case's joint values by name.
    """
    lines = [
        f"# {case.spec.name}: {case.model_name} fingertip contacts (tests/random_hands.py)",
        f'hand = "{hand_file}"',
        f"joint_stiffness = {_toml_list(case.joint_stiffness)}",
    ]
    if not found:
        lines.append(f"object_origin = {_toml_list(case.centre)}")
    if q is None:
        lines += ["", "[q]"]
        lines += [f'"{name}" = {_toml_float(v)}' for name, v in case.joints.items()]
    else:
        lines.append(f"q = {_toml_list(q)}")
    if found:
        tips = ", ".join(f'"{t}"' for t in case.spec.tips)
        lines += [
            "",
            "[object]",
            'shape = "sphere"',
            f"radius = {_toml_float(case.object_radius)}",
            f"position = {_toml_list(case.centre)}",
            f"model = {_toml_model(case.contacts[0].model, radii=False)}",
            f"tips = [{tips}]",
        ]
    for c in [] if found else case.contacts:
        lines += [
            "",
            "[[contacts]]",
            f'link = "{c.link}"',
            f"point = {_toml_list(c.point)}",
            f"normal = {_toml_list(c.normal)}",
            f"model = {_toml_model(c.model)}",
        ]
    if forces == "qp":
        lines += [
            "",
            "[forces]",
            'method = "qp"',
            f"min_normal = {_toml_float(min_normal)}",
            'torque_limits = "urdf"',
            "external_wrench = [0.0, 0.0, -0.4905, 0.0, 0.0, 0.0]",
        ]
    elif forces == "values":
        lines += ["", "[forces]", f"values = {_toml_list(case.forces)}"]
        if case.external_wrench is not None:
            lines.append(f"external_wrench = {_toml_list(case.external_wrench)}")
    return "\n".join(lines) + "\n"


def survey(seeds) -> dict[str, int]:
    """Counts of what the grasps of ``seeds`` meet: errors, rigid and free motions, QP, LPs."""
    from collections import Counter

    from graspin import ForceLimits, GraspinError, active_slip, select_internal_forces

    weight = np.array([0.0, 0.0, -0.4905, 0.0, 0.0, 0.0])
    directions = np.vstack([np.eye(6)[:3], -np.eye(6)[:3], np.eye(6)[3:]])
    counts = Counter()
    for seed in seeds:
        case = random_case(seed, fmt=FORMATS[seed % len(FORMATS)])
        counts["grasps"] += 1
        if case.error is not None:
            counts[f"grasp refused: {type(case.error).__name__}"] += 1
            continue
        counts["squeeze" if case.external_wrench is None else "external wrench"] += 1
        try:
            st = case.grasp.stiffness(case.forces, external_wrench=case.external_wrench)
            counts["K"] += 1
            counts["with rigid directions"] += st.rigid.shape[1] > 0
            counts["every motion rigid"] += st.rigid.shape[1] == 6
            counts["with free directions"] += st.free.shape[1] > 0
            counts["stable"] += st.is_stable
        except GraspinError as exc:
            counts[f"K refused: {type(exc).__name__}"] += 1
        for min_normal in (1.0, 30.0):
            options = ForceLimits(min_normal=min_normal, torque_limits="urdf")
            try:
                select_internal_forces(case.grasp, weight, limits=options)
                counts[f"QP {min_normal:g} N: solved"] += 1
            except GraspinError as exc:
                counts[f"QP {min_normal:g} N: {type(exc).__name__}"] += 1
        for d in directions:
            try:
                limits = ForceLimits(min_normal=1.0, torque_limits="urdf")
                r = active_slip(case.grasp, d, external_wrench=weight, limits=limits)
                counts["slip LP: " + ("unbounded" if np.isinf(r.load) else "finite")] += 1
            except GraspinError as exc:
                counts[f"slip LP: {type(exc).__name__}"] += 1
    return dict(sorted(counts.items()))


if __name__ == "__main__":  # pragma: no cover - the survey of the closing note
    import sys
    import warnings

    warnings.simplefilter("error")  # as in the test suite: a warning is a finding
    start, stop = (int(x) for x in (sys.argv[1] if len(sys.argv) > 1 else "0:30").split(":"))
    for key, value in survey(range(start, stop)).items():
        print(f"{key:40} {value}")
