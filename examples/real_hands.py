"""Cutkosky & Wright's conclusions on real hands: Allegro and TriFinger holding a ball and a box.

Cutkosky & Wright's examples are planar and idealised; this script asks the same questions of
two real hands from URDF (example-robot-data): the Allegro right hand (four fingers, fingertip
spheres of radius 12 mm) and ``trifinger_edu`` (three ``finger_edu`` fingers at 120°, whose tips
have no collision primitive: they are taken as spheres of radius 10 mm at the tip link's origin).
Each holds a sphere and a box, found with ``graspin.find_contacts`` at a configuration chosen so
that every tip touches:

- Allegro, ball: the bundled default grasp's joints (``examples/make_default_grasp.py``), the ball
  through the four tip spheres; box: the same joints, its top face on the plane of the three
  finger tips, its bottom face on the thumb tip, sides covering the contacts;
- TriFinger: every finger at q = (0, 0.5, −1.0) rad (tips 40 mm from the axis, 120° apart), a
  ball of radius 30 mm on the axis; box: one face on finger 0's tip, the opposite face on the
  other two.

For each, with pointed (``PointContact``), rolling (``RollingContact.from_curvatures`` with the
found curvatures: the tip sphere against the ball or the flat face) and soft
(``SoftCurvedContact`` with a ``SoftPad`` of the paper's rubber, 8 mm square, 3 mm thick)
fingertips, it prints and plots

1. K and its compliance ellipsoids at a moderate squeeze (``GraspStiffness.compliance``: the
   motion of the object's centre under a unit force and its rotation under a unit moment, as
   ellipses in the principal planes of the pointed grasp's ellipsoid);
2. the stability margin (``graspin.stability_margin``, the smallest stiffness
   over the resisted motions [N/m]) and the critical squeeze against the squeeze, the squeeze
   being a multiple of the gentlest internal forces with f_n ≥ 1 N
   (``select_internal_forces``);
3. slip margins of the pointed grasp holding the object against gravity (Allegro 100 g,
   TriFinger 50 g) with QP-selected
   forces (``select_internal_forces`` with 60 % of the friction): the largest extra load along a
   few directions before a contact slips, with the servos passive (``passive_slip``) and with a
   hand that re-optimises its forces within the hands' torque limits (``active_slip``; Allegro
   0.7 N·m, TriFinger 0.36 N·m, the URDFs' efforts being placeholders).

What it should be close to: graspin's K equals the solver's central differences (pointed tips,
printed); the paper's conclusion holds if, on every grasp, the critical squeeze of rolling tips
exceeds the pointed one and the soft tips' exceeds both, and squeezing harder lowers the pointed
grasp's margin. Each claim is printed with whether it holds.

Run: python examples/real_hands.py [--hand allegro_right|trifinger_edu] [--out DIR]
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from _common import Claims, parse_args, pyplot, save
from make_default_grasp import JOINTS, TIPS, circumsphere

from graspin import (
    Box,
    Contact,
    ForceLimits,
    Grasp,
    Hand,
    PointContact,
    QuasiStaticSolver,
    RollingContact,
    SoftCurvedContact,
    SoftPad,
    Sphere,
    find_contacts,
)
from graspin.forces.selection import build_internal_force_qp, select_internal_forces
from graspin.forces.slip import (
    active_slip,
    force_along,
    moment_about,
    passive_response,
    passive_slip,
)
from graspin.forces.stability import stability_margin

MU = 0.5
PAD = SoftPad(young_modulus=2.5e6, thickness=0.003, width=0.008, mu=MU)  # the paper's rubber
G0 = 9.81  # gravity [m/s²]
HELD_MIN_NORMAL = 0.5  # smallest pressing force of the QP-selected forces [N]
SQUEEZES = np.geomspace(0.1, 30.0, 25)  # multiples of the gentlest internal forces [N]
MODELS = ("pointed", "rolling", "soft")
SLIP_DIRECTIONS = {
    "force +x": force_along([1, 0, 0]),
    "force +y": force_along([0, 1, 0]),
    "force +z (lift)": force_along([0, 0, 1]),
    "force −z (weight)": force_along([0, 0, -1]),
    "moment about x": moment_about([1, 0, 0]),
    "moment about z": moment_about([0, 0, 1]),
}


def _tip_centres(hand: Hand, q, tips) -> np.ndarray:
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    return np.array([data.oMf[hand.link_frame_id(t)].translation for t in tips])


def _pose(rotation, position) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rotation, position
    return T


def allegro_setups():
    """(name, hand, q, object, its centre, joint stiffness [N·m/rad], tip shapes, tip radius)."""
    hand = Hand.from_example("allegro_right")
    q = hand.configuration(JOINTS)
    centres = _tip_centres(hand, q, TIPS)
    centre, radius = circumsphere(centres)
    yield "Allegro, ball", hand, q, Sphere(radius - 0.012, pose=centre), centre, 3.0, None, 0.012
    # the box: top face on the plane of the three finger tips, bottom face on the thumb tip
    fingers, thumb = centres[:3], centres[3]
    n = np.cross(fingers[1] - fingers[0], fingers[2] - fingers[0])
    n /= np.linalg.norm(n)
    n *= np.sign((fingers[0] - thumb) @ n)  # from the thumb toward the fingers
    depth = (fingers[0] - thumb) @ n  # between the tip centres [m]
    e1 = fingers[1] - fingers[0]
    e1 -= (e1 @ n) * n
    e1 /= np.linalg.norm(e1)
    R = np.column_stack([e1, np.cross(n, e1), n])
    local = (centres - thumb) @ R  # tip centres in the box's axes
    middle = (local.max(axis=0) + local.min(axis=0)) / 2
    middle[2] = depth / 2
    size = (np.ptp(local[:, 0]) + 0.03, np.ptp(local[:, 1]) + 0.03, depth - 2 * 0.012)
    box = Box(size, pose=_pose(R, thumb + R @ middle))
    yield "Allegro, box", hand, q, box, thumb + R @ middle, 3.0, None, 0.012


def trifinger_setups():
    """The same for trifinger_edu (tips: spheres of radius 10 mm at the tip links' origins)."""
    hand = Hand.from_example("trifinger_edu")
    q = np.tile([0.0, 0.5, -1.0], 3)
    tips = [f.tip for f in hand.fingers]
    shapes = {t: Sphere(0.01) for t in tips}
    centres = _tip_centres(hand, q, tips)
    centre = np.array([0.0, 0.0, centres[0, 2]])
    r = np.linalg.norm(centres[0, :2])
    yield "TriFinger, ball", hand, q, Sphere(r - 0.01, pose=centre), centre, 5.0, shapes, 0.01
    u = np.append(centres[0, :2] / r, 0.0)  # toward finger 0, horizontal
    R = np.column_stack([u, np.cross([0.0, 0.0, 1.0], u), [0.0, 0.0, 1.0]])
    local = (centres - centre) @ R
    size = (np.ptp(local[:, 0]) - 0.02, np.ptp(local[:, 1]) + 0.03, 0.04)
    middle = centre + R @ [(local[:, 0].max() + local[:, 0].min()) / 2, 0.0, 0.0]
    yield "TriFinger, box", hand, q, Box(size, pose=_pose(R, middle)), middle, 5.0, shapes, 0.01


SETUPS = {"allegro_right": allegro_setups, "trifinger_edu": trifinger_setups}
#: joint torque limits [N·m] of the real hands (the URDFs' efforts, 15 and 1000 N·m, are
#: placeholders): Allegro's 0.7 N·m, TriFinger's 0.36 N·m
TORQUE_LIMITS = {"Allegro": 0.7, "TriFinger": 0.36}
MASS = {"Allegro": 0.1, "TriFinger": 0.05}  # the held objects [kg]


def grasps(found, hand, q, centre, kq, tip_radius) -> dict[str, Grasp]:
    """The grasp with each fingertip model, contacts where ``find_contacts`` put them."""
    out = {}
    for kind in MODELS:
        contacts = []
        for fc in found:
            c = fc.contact
            if kind == "pointed":
                model = PointContact(MU)
            elif kind == "rolling":
                model = RollingContact.from_curvatures(MU, fc.finger_curvature, fc.object_curvature)
            else:
                k_o = fc.object_curvature[0, 0]  # a sphere (isotropic) or a flat face (0)
                model = SoftCurvedContact(
                    MU, tip_radius, PAD.stiffness_matrix(), object_radius=1 / k_o if k_o else np.inf
                )
            # the curvature matrices are in the found frame's (l, m) axes: keep its tangent
            contacts.append(Contact(c.link, c.point, c.normal, model, tangent=c.rotation[:, 0]))
        out[kind] = Grasp(hand, q, contacts, joint_stiffness=kq, object_origin=centre)
    return out


def expand(grasp: Grasp, reference: Grasp, forces) -> np.ndarray:
    """Forces of the point-contact ``reference`` (3 per contact) as ``grasp``'s components."""
    out = np.zeros(grasp.nc)
    for src, dst in zip(reference.slices, grasp.slices, strict=True):
        out[dst.start : dst.start + 3] = forces[src]  # (f_l, f_m, f_n) come first in every model
    return out


def analyse(name, hand, q, obj, centre, kq, shapes, tip_radius) -> dict:
    """Stiffness, compliance, stability against squeeze and slip margins of one grasp."""
    found = find_contacts(hand, q, obj, model=PointContact(MU), tip_shapes=shapes)
    gs = grasps(found, hand, q, centre, kq, tip_radius)
    pointed = gs["pointed"]
    unit = select_internal_forces(pointed, None, limits=ForceLimits(min_normal=1.0)).forces
    margins = {
        k: np.array([stability_margin(g, expand(g, pointed, s * unit)) for s in SQUEEZES])
        for k, g in gs.items()
    }
    critical = {k: g.stiffness(expand(g, pointed, unit)).critical_load for k, g in gs.items()}
    nominal = 0.5 * min(critical.values())  # every model stable here
    stiff = {k: g.stiffness(expand(g, pointed, nominal * unit)) for k, g in gs.items()}
    f_nom = nominal * unit
    fd = QuasiStaticSolver(pointed, f_nom).wrench_jacobian()
    fd_error = float(np.abs(fd - stiff["pointed"].K).max() / np.abs(stiff["pointed"].K).max())
    which = name.split(",")[0]
    weight = np.array([0.0, 0.0, -MASS[which] * G0, 0.0, 0.0, 0.0])
    tau = np.full(hand.nv, TORQUE_LIMITS[which])
    held = select_internal_forces(
        pointed,
        weight,
        limits=ForceLimits(min_normal=HELD_MIN_NORMAL, friction_scale=0.6, torque_limits=tau),
    )
    # the loaded hand's limits: the pyramids, f_n ≥ 0 (a contact may unload), |Jᵗf| ≤ τ_max
    loaded = ForceLimits(min_normal=0.0, torque_limits=tau)
    limits = build_internal_force_qp(pointed, weight, limits=loaded)
    slips = {}
    for label, d in SLIP_DIRECTIONS.items():
        passive = passive_slip(pointed, held.forces, d, external_wrench=weight)
        active = active_slip(pointed, d, external_wrench=weight, limits=loaded)
        within = passive_within(pointed, held.forces, d, weight, limits)
        slips[label] = (passive.load, passive.event, active.load, within)
    return {
        "name": name,
        "contacts": [(fc.link, fc.contact.point, fc.gap) for fc in found],
        "margins": margins,
        "critical": critical,
        "nominal": nominal,
        "stiffness": stiff,
        "fd_error": fd_error,
        "held_alpha": np.array(passive.alpha_now),
        "slips": slips,
    }


def passive_within(grasp, forces, d, weight, limits) -> float:
    """The largest load along d for which the passive hand's forces stay within ``limits``.

    The structural response λ(s) = λ₀ + s δλ (``geometric=False``: it balances W₀ + s d at
    the grasp configuration exactly, as the re-optimising hand's LP does) checked against the
    LP's inequalities l ≤ C λ ≤ u. Every such λ(s) is feasible for the LP, so the
    re-optimising hand must hold at least this much.
    """
    dlam = passive_response(grasp, forces, d, external_wrench=weight, geometric=False).forces
    v0, dv = limits.C @ forces, limits.C @ dlam[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(dv > 0, (limits.u - v0) / dv, np.inf)
        down = np.where(dv < 0, (limits.l - v0) / dv, np.inf)
    return float(max(0.0, min(up.min(), down.min())))


def _ellipse(C, P, n=100):
    """Boundary (2, n) of the projection onto the plane P (2, 3) of {C f : |f| ≤ 1}."""
    w, V = np.linalg.eigh(P @ C @ C.T @ P.T)
    t = np.linspace(0, 2 * np.pi, n)
    return V @ (np.sqrt(np.clip(w, 0, None))[:, None] * np.vstack([np.cos(t), np.sin(t)]))


def _plot(plt, args, results, tag):
    fig, axes = plt.subplots(len(results), 4, figsize=(18, 4.2 * len(results)), squeeze=False)
    colours = dict(zip(MODELS, ("C3", "C0", "C2"), strict=True))
    for row, r in zip(axes, results, strict=True):
        for block, (sl, scale, unit) in enumerate(
            ((slice(0, 3), 1e3, "mm/N"), (slice(3, 6), 1.0, "rad/(N·m)"))
        ):
            # principal axes of the pointed grasp's ellipsoid (symmetric part)
            Cp = r["stiffness"]["pointed"].compliance[sl, sl]
            _, V = np.linalg.eigh(0.5 * (Cp + Cp.T))
            for col, (i, j) in enumerate(((2, 1), (1, 0))):  # planes (1, 2) and (2, 3)
                ax = row[2 * block + col]
                P = V[:, [i, j]].T
                for kind in MODELS:
                    C = r["stiffness"][kind].compliance[sl, sl]
                    e = scale * _ellipse(0.5 * (C + C.T), P)
                    ax.plot(e[0], e[1], colours[kind], label=kind)
                ax.set_aspect("equal", adjustable="datalim")
                ax.set(
                    xlabel=f"principal axis {3 - i} [{unit}]",
                    ylabel=f"principal axis {3 - j} [{unit}]",
                    title=f"{r['name']}: {'translation' if block == 0 else 'rotation'}, "
                    f"squeeze {r['nominal']:.2g}×",
                )
                ax.grid(alpha=0.3)
        row[0].legend(fontsize=7)
    fig.suptitle(
        "Compliance ellipses in the pointed grasp's principal planes (motion per unit load)"
    )
    fig.tight_layout()
    save(plt, fig, args, f"real_hands_{tag}_compliance.png")
    fig, axes = plt.subplots(1, len(results), figsize=(5 * len(results), 4), squeeze=False)
    for ax, r in zip(axes[0], results, strict=True):
        for kind in MODELS:
            ax.semilogx(SQUEEZES, r["margins"][kind], colours[kind], label=kind)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_yscale("symlog", linthresh=10)
        ax.set(
            xlabel="squeeze (× gentlest internal forces, f_n ≥ 1 N)",
            ylabel="stability margin [N/m]",
            title=r["name"],
        )
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    save(plt, fig, args, f"real_hands_{tag}_stability.png")


def main(argv=None) -> dict:
    """Print stiffness, stability and slip margins of the real-hand grasps, check, plot."""
    import argparse

    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--hand", choices=[*SETUPS, "all"], default="all")
    known, rest = pre.parse_known_args(argv)
    args = parse_args(rest, __doc__.splitlines()[0])
    hands = list(SETUPS) if known.hand == "all" else [known.hand]
    claims = Claims()
    out = {}
    for hand_name in hands:
        results = [analyse(*setup) for setup in SETUPS[hand_name]()]
        out[hand_name] = results
        for r in results:
            print(
                f"{r['name']}: contacts on "
                + ", ".join(f"{link} (gap {gap:.1e} m)" for link, _, gap in r["contacts"])
            )
            st = r["stiffness"]["pointed"]
            print(
                f"  pointed tips at {r['nominal']:.3g} × the gentlest internal forces: "
                "K [N/m, N, N·m/rad] ="
            )
            print(
                "    "
                + np.array2string(
                    st.K, precision=4, suppress_small=True, max_line_width=120
                ).replace("\n", "\n    ")
            )
            print(f"    central differences of the solver: {r['fd_error']:.1e} relative")
            for kind in MODELS:
                C = r["stiffness"][kind].compliance
                t = np.linalg.eigvalsh(0.5 * (C[:3, :3] + C[:3, :3].T))
                a = np.linalg.eigvalsh(0.5 * (C[3:, 3:] + C[3:, 3:].T))
                print(
                    f"  {kind:8s} critical squeeze {r['critical'][kind]:8.3g}×; compliance "
                    f"ellipsoid semi-axes¹ {np.array2string(1e3 * t, precision=3)} mm/N, "
                    f"{np.array2string(a, precision=3)} rad/(N·m); margin at 1×, 10×: "
                    f"{np.interp(1.0, SQUEEZES, r['margins'][kind]):.4g}, "
                    f"{np.interp(10.0, SQUEEZES, r['margins'][kind]):.4g} N/m"
                )
            print(
                f"  slip margins holding {MASS[r['name'].split(',')[0]]} kg, QP forces at 60 % "
                f"friction (α now {np.array2string(r['held_alpha'], precision=2)}):"
            )
            print(
                f"    {'load along':18s}{'passive':>10s}{'(first event)':>15s}"
                f"{'passive, LP limits':>20s}{'re-optimising':>15s}"
            )
            for label, (passive, event, active, within) in r["slips"].items():
                print(
                    f"    {label:18s}{passive:10.4g}{'(' + event + ')':>15s}"
                    f"{within:20.4g}{active:15.4g}"
                )
        for r in results:
            c = r["critical"]
            claims.check(
                f"{r['name']}: rolling tips stay stable to a harder squeeze than pointed ones, "
                "soft tips harder still "
                f"({c['pointed']:.3g} < {c['rolling']:.3g} < {c['soft']:.3g})",
                c["pointed"] < c["rolling"] < c["soft"],
            )
            claims.check(
                f"{r['name']}: squeezing harder lowers the pointed grasp's stability margin",
                bool(np.all(np.diff(r["margins"]["pointed"]) < 0)),
            )
            claims.check(
                f"{r['name']}: graspin's K equals the solver's central differences "
                f"({r['fd_error']:.1e})",
                r["fd_error"] < 1e-6,
            )
            claims.check(
                f"{r['name']}: a hand that re-optimises its forces holds at least what the passive "
                "hand holds within the same limits, in every direction",
                all(active >= within * (1 - 1e-7) for _, _, active, within in r["slips"].values()),
            )
    plt = pyplot(args)
    if plt is not None:
        for hand_name, results in out.items():
            _plot(plt, args, results, hand_name)
    print("¹ the eigenvalues of the compliance's blocks: the motion of O per unit force and the")
    print("  rotation per unit moment along each principal axis")
    return {"results": out, "claims": claims.results, "out": args.out}


if __name__ == "__main__":
    main()
