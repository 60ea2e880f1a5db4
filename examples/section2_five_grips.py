"""Cutkosky & Wright's Section 2.4.1: five four-finger grips of a rectangle (Figures 2-3 to 2-5).

Cutkosky & Wright compare five four-finger grips of a rectangle by their rotational stiffness
k_θ, their translational stiffness k_q(θ_q) for a force at angle θ_q, and the largest force
f_e,max(θ_q) and moment m_e,max they hold before a finger slips, with identical fingers of normal
stiffness k_n = 2 k_l. Figure 2-3 is lost; the grips here fit the text (grips 1, 4 and 5 share
one configuration with different spacings; grip 3's stiffness is the same in every direction):

- rectangle 2A × 2B = 10 cm × 5 cm, centre O at the origin;
- grips 1, 4, 5: two fingers on each long face (y = ±B), at x = ±0.045, ±0.040, ±0.035 m;
- grip 2: two fingers on each end (x = ±A), at y = ±0.01 m;
- grip 3: one finger at the centre of each face.

Each finger is theirs: prismatic joints along its contact normal n (stiffness k_n) and
tangent l (k_l) (``graspin.hands.synthetic.cartesian_fingers_urdf(axes="nl")``), pointed, μ = 0.5,
squeezing with f_n = 5 N. k_θ and k_q come from ``Grasp.stiffness(forces).K``; the slip loads
from ``graspin.forces.slip.passive_slip`` (their first-order, structural response,
``geometric=False``), printed beside their formulas m_e,max = k_θ μ f_n/(k_l r_j |cos β_j|)
and f_e,max = k_q μ f_n/(k_l |sin φ_j|).

What it should be close to: k_θ is their Σ r²(k_n sin²β + k_l cos²β) less the squeeze term
Σ f_n (r·n) (Section 2.4.2's 2 f_n r); graspin's slip loads are below theirs where a finger's
normal force drops as the object turns (their α_i keeps f_n fixed), equal where it does not
(grip 3's moment, a force along a face). The script prints each of the text's claims with whether
it holds.

Run: python examples/section2_five_grips.py [--out DIR]
"""

from __future__ import annotations

import numpy as np
from _common import Claims, parse_args, pyplot, save

from graspin.contacts.contact import Contact
from graspin.contacts.models import PointContact
from graspin.forces.slip import force_along, moment_about, passive_slip
from graspin.grasp import Grasp
from graspin.hands.hand import Hand
from graspin.hands.synthetic import cartesian_fingers_urdf

A, B = 0.05, 0.025  # half length and half height of the rectangle [m]
MU, FN = 0.5, 5.0  # friction coefficient, squeeze per finger [N]
KL = 1000.0  # lateral finger stiffness [N/m]; k_n = 2 k_l for the figures
ANGLES = np.radians(np.arange(0.0, 180.1, 10.0))  # θ_q (the curves repeat after 180°)
Z = np.array([0.0, 0.0, 1.0])


def _pinch(a):
    """Two fingers on each long face y = ±B, at x = ±a."""
    return [[a, B, 0], [-a, B, 0], [-a, -B, 0], [a, -B, 0]], [[0, 1, 0]] * 2 + [[0, -1, 0]] * 2


#: grip number -> (contact points [m], outward normals)
GRIPS = {
    1: _pinch(0.045),
    2: (
        [[A, 0.01, 0], [A, -0.01, 0], [-A, 0.01, 0], [-A, -0.01, 0]],
        [[1, 0, 0]] * 2 + [[-1, 0, 0]] * 2,
    ),
    3: (
        [[A, 0, 0], [0, B, 0], [-A, 0, 0], [0, -B, 0]],
        [[1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]],
    ),
    4: _pinch(0.040),
    5: _pinch(0.035),
}


def grip(number: int, kn: float, kl: float) -> Grasp:
    """Grip ``number`` with fingers of normal and lateral stiffness k_n, k_l [N/m]."""
    points, normals = (np.asarray(x, dtype=float) for x in GRIPS[number])
    hand = Hand.from_xml(cartesian_fingers_urdf(points, normals, axes="nl"))
    contacts = [
        Contact(f"finger{i}_tip", p, n, PointContact(MU))
        for i, (p, n) in enumerate(zip(points, normals, strict=True))
    ]
    return Grasp(
        hand,
        hand.neutral(),
        contacts,
        joint_stiffness=np.tile([kn, kl], len(points)),  # joints n, l of each finger
        object_origin=np.zeros(3),
    )


def squeeze(grasp: Grasp) -> np.ndarray:
    """f_n = FN at every finger, no tangential force (pressing: negative n component)."""
    f = np.zeros(grasp.nc)
    for s in grasp.slices:
        f[s] = [0.0, 0.0, -FN]
    return f


def _angle(a, b) -> float:
    """Signed angle from a to b in the plane [rad]."""
    return float(np.arctan2(np.cross(a, b)[2], a @ b))


def paper_formulas(number: int, kn: float, kl: float) -> dict:
    """The paper's k_θ, m_e,max, k_q(θ_q) and f_e,max(θ_q) (Section 2.4), from the geometry."""
    points, normals = (np.asarray(x, dtype=float) for x in GRIPS[number])
    r = np.linalg.norm(points, axis=1)
    beta = np.array([_angle(n, p) for p, n in zip(points, normals, strict=True)])
    k_theta = float(np.sum(r**2 * (kn * np.sin(beta) ** 2 + kl * np.cos(beta) ** 2)))
    lever = np.abs(r * np.cos(beta))  # the worst finger has the largest lateral lever arm
    m_max = k_theta * MU * FN / (kl * lever.max())
    k_q, f_max = [], []
    for t in ANGLES:
        q = np.array([np.cos(t), np.sin(t), 0.0])
        phi = np.array([_angle(q, n) for n in normals])
        kq = float(np.sum(kn * np.cos(phi) ** 2 + kl * np.sin(phi) ** 2))
        worst = np.abs(np.sin(phi)).max()
        k_q.append(kq)
        f_max.append(np.inf if worst < 1e-12 else kq * MU * FN / (kl * worst))
    return {"k_theta": k_theta, "m_max": m_max, "k_q": np.array(k_q), "f_max": np.array(f_max)}


def analyse(number: int, kn: float, kl: float) -> dict:
    """Graspin's k_θ, m_e,max, k_q(θ_q), f_e,max(θ_q) and the first event along each load."""
    grasp = grip(number, kn, kl)
    f = squeeze(grasp)
    stiffness = grasp.stiffness(f)
    K = stiffness.K
    moment = passive_slip(grasp, f, moment_about(Z), geometric=False)
    k_q, f_max, events = [], [], []
    for t in ANGLES:
        q = np.array([np.cos(t), np.sin(t), 0.0])
        k_q.append(float(q @ K[:3, :3] @ q))
        result = passive_slip(grasp, f, force_along(q), geometric=False)
        f_max.append(result.load)
        events.append(result.event)
    return {
        "k_theta": float(K[5, 5]),
        "k_theta_structural": float(stiffness.K_structural[5, 5]),
        "m_max": moment.load,
        "m_event": moment.event,
        "k_q": np.array(k_q),
        "f_max": np.array(f_max),
        "f_events": events,
        "stable": stiffness.is_stable,
    }


def _spread(values) -> float:
    """max/min of a curve (inf if it reaches zero or infinity)."""
    v = np.asarray(values, dtype=float)
    return float(v.max() / v.min()) if np.all(np.isfinite(v)) and v.min() > 0 else np.inf


def _plot(plt, args, ours, paper):
    deg = np.degrees(ANGLES)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for number, colour in zip(GRIPS, ("C0", "C1", "C2", "C3", "C4"), strict=True):
        if number in (4, 5):
            continue  # same normals as grip 1: the same translational curves
        label = "grips 1, 4, 5" if number == 1 else f"grip {number}"
        axes[0].plot(deg, ours[number]["k_q"] / 1e3, colour, label=label)
        axes[1].plot(deg, ours[number]["f_max"], colour, label=label)
        axes[1].plot(deg, np.minimum(paper[number]["f_max"], 1e3), colour, ls="--", lw=0.8)
    axes[0].set(xlabel="θ_q [deg]", ylabel="k_q [kN/m]", title="Figure 2-4: k_q(θ_q), k_n = 2 k_l")
    axes[1].set(
        xlabel="θ_q [deg]",
        ylabel="f_e,max [N]",
        ylim=(0, 40),
        title="Figure 2-5: f_e,max(θ_q) (dashed: Cutkosky & Wright's formula)",
    )
    x = np.arange(len(GRIPS))
    axes[2].bar(x - 0.2, [ours[n]["k_theta"] for n in GRIPS], 0.4, label="k_θ [N·m/rad]")
    axes[2].bar(x + 0.2, [10 * ours[n]["m_max"] for n in GRIPS], 0.4, label="10 × m_e,max [N·m]")
    axes[2].set(xticks=x, xticklabels=[f"grip {n}" for n in GRIPS], title="moments")
    for ax in axes:
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    save(plt, fig, args, "section_2_4_1_five_grips.png")


def main(argv=None) -> dict:
    """Print the five grips' stiffness and slip loads, check the paper's claims, plot them."""
    args = parse_args(argv, __doc__.splitlines()[0])
    claims = Claims()
    results = {}
    for kn, kl in ((2 * KL, KL), (KL, 2 * KL)):
        ours = {n: analyse(n, kn, kl) for n in GRIPS}
        paper = {n: paper_formulas(n, kn, kl) for n in GRIPS}
        results[(kn, kl)] = {"graspin": ours, "paper": paper}
        print(f"k_n = {kn:g} N/m, k_l = {kl:g} N/m, μ = {MU}, f_n = {FN} N per finger")
        print(
            f"  {'grip':6s}{'k_θ C&W':>10s}{'structural':>12s}{'with f_n':>10s}"
            f"{'m_e,max C&W':>14s}{'graspin':>10s}  {'k_q(0°)':>9s}{'k_q(90°)':>9s}"
            f"{'f_e(0°)':>9s}{'f_e(45°)':>9s}{'f_e(90°)':>9s}"
        )
        i0, i45, i90 = (int(np.argmin(np.abs(ANGLES - np.radians(a)))) for a in (0, 45, 90))
        for n in GRIPS:
            o, s = ours[n], paper[n]
            print(
                f"  {n:<6d}{s['k_theta']:10.4g}{o['k_theta_structural']:12.4g}{o['k_theta']:10.4g}"
                f"{s['m_max']:14.4g}{o['m_max']:10.4g}  {o['k_q'][i0]:9.0f}{o['k_q'][i90]:9.0f}"
                f"{o['f_max'][i0]:9.3g}{o['f_max'][i45]:9.3g}{o['f_max'][i90]:9.3g}"
            )
        best_k = max(GRIPS, key=lambda n: ours[n]["k_theta"])
        expected = 1 if kn > kl else 2
        claims.check(
            f"highest k_θ with {'k_n > k_l' if kn > kl else 'k_l > k_n'} is grip {expected}'s "
            f"(graspin: grip {best_k})",
            best_k == expected and max(GRIPS, key=lambda n: paper[n]["k_theta"]) == expected,
        )
        if kn > kl:
            figure = (ours, paper)
    ours, paper = figure
    print("claims of Section 2.4.1 for k_n = 2 k_l:")
    kq3 = ours[3]["k_q"]
    claims.check(
        f"grip 3's k_q is the same in every direction ({kq3.min():.6g} to {kq3.max():.6g} N/m)",
        np.ptp(kq3) <= 1e-9 * kq3.max(),
    )
    for source, table in (("graspin", ours), ("C&W's formula", paper)):
        worst_145 = min(table[n]["m_max"] for n in (1, 4, 5))
        best_23 = max(table[n]["m_max"] for n in (2, 3))
        claims.check(
            f"grips 1, 4 and 5 resist moments best ({source}: min {worst_145:.4g} N·m > "
            f"{best_23:.4g} N·m of grips 2, 3)",
            worst_145 > best_23,
        )
    claims.check(
        "grip 1 combines rotational stiffness and slip resistance best (largest k_θ and "
        "largest m_e,max)",
        max(GRIPS, key=lambda n: ours[n]["k_theta"]) == 1
        and max(GRIPS, key=lambda n: ours[n]["m_max"]) == 1,
    )
    spreads = {n: _spread(ours[n]["f_max"]) for n in GRIPS}
    claims.check(
        "grip 3 offers the most nearly constant resistance to slipping (max/min of f_e,max: "
        + ", ".join(f"{n}: {v:.3g}" for n, v in spreads.items())
        + ")",
        min(spreads, key=spreads.get) == 3,
    )
    plt = pyplot(args)
    if plt is not None:
        _plot(plt, args, ours, paper)
    return {"results": results, "claims": claims.results, "out": args.out}


if __name__ == "__main__":
    main()
