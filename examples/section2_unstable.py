"""Cutkosky & Wright, Section 2.4.2: squeezed rectangle and coin, stability against the squeeze.

Cutkosky & Wright, Section 2.4.2 (Figure 2-6): a rectangle held by two opposed pointed fingers of
lateral stiffness k_l, squeezed with f_n, turned by δθ, feels δm_e = (f_n − k_l r) 2r δθ, so it is
stable only while f_n < k_l r (r half its length): pressing harder makes it less stable, a longer
rectangle more. A coin held on edge collapses onto its faces when squeezed; yet with pointed
fingers the faces (r = half the thickness) are *less* stable, which is wrong for human
fingertips: their curvature and softness stabilise the coin (the conclusion of Section 2.4.2).

Here both go through their planar fingers (``graspin.hands.synthetic.planar_two_finger_urdf``:
joints a toward the object, b along its face, pivot c, the tip r_f in front of c):

1. the rectangle, pointed tips, stiff pivots (k_c = 50 N·m/rad, so the tip's lateral stiffness
   K_1 is close to k_b = k_l): K_θθ against the squeeze f for three lengths w, the paper's
   (w²/2)k_l − w f beside graspin's exact (w²/2)K_1(f) − w f, and the critical squeeze against w;
2. a coin (24 mm across, 2 mm thick) held on edge (w = 24 mm) and on its faces (w = 2 mm) by
   fingertips of radius r_f = 8 mm: pointed (``PointContact``), rolling (``RollingContact`` of
   radius r_f, the tip circle centred on the pivot) and soft (``SoftCurvedContact`` with a
   ``SoftPad`` of the paper's rubber).

What it should be close to: graspin's K_θθ equals the central differences of the nonlinear
quasi-static solver (about 1e-9 relative, printed); the critical squeeze is the root of the
paper's criterion f = k_l r with k_l = K_1(f), the finger's lateral stiffness at that squeeze, and
tends to k_b w/2 for stiff pivots. Each of the text's claims is printed with whether it holds.

Run: python examples/section2_unstable.py [--out DIR]
"""

from __future__ import annotations

import numpy as np
from _common import Claims, parse_args, pyplot, save, squeeze, two_fingers
from scipy.optimize import brentq

from graspin.contacts.models import PointContact, RollingContact, SoftCurvedContact
from graspin.contacts.soft_pad import SoftPad
from graspin.mechanics.quasistatic import QuasiStaticSolver

MU = 0.8
IN_PLANE = [0, 1, 5]  # x, y, θz

# the rectangle: finger springs k_a, k_b [N/m], k_c [N·m/rad]; tip offset r_f [m]
RECT = {"ka": 1000.0, "kb": 800.0, "kc": 50.0, "rf": 0.03}
LENGTHS = (0.03, 0.05, 0.08)  # w [m]
SQUEEZES = np.linspace(0.0, 40.0, 21)  # f per finger [N]

# the coin: diameter and thickness [m]; fingertip radius [m]; finger springs
COIN_D, COIN_T, TIP_R = 0.024, 0.002, 0.008
COIN_SPRINGS = {"ka": 1000.0, "kb": 1000.0, "kc": 1.0}
COIN_SQUEEZES = np.linspace(0.0, 40.0, 21)
#: Cutkosky & Wright's rubber (E = 250 N/cm², ν = 1/2), a 6 mm square pad 2 mm thick
PAD = SoftPad(young_modulus=2.5e6, thickness=0.002, width=0.006, mu=MU)


def k1(rf, kb, kc, f):
    """The finger's exact lateral tip stiffness K_1 = k_b (k_c − f r_f)/(k_b r_f² + k_c − f r_f)."""
    return kb * (kc - f * rf) / (kb * rf**2 + kc - f * rf)


def critical_squeeze_by_hand(w, rf, kb, kc) -> float:
    """The root of Cutkosky & Wright's criterion f = k_l r with k_l = K_1(f), r = w/2 [N]."""
    upper = min(kc / rf, kb * w / 2) * (1 - 1e-12)  # K_1 ≤ k_b, and K_1 = 0 at f = k_c/r_f
    return brentq(lambda f: w / 2 * k1(rf, kb, kc, f) - f, 0.0, upper, xtol=1e-14, rtol=1e-14)


def rectangle_curves() -> dict:
    """K_θθ(f) for each length, graspin and Cutkosky & Wright; critical squeezes [N]."""
    p = RECT
    out = {}
    for w in LENGTHS:
        grasp = two_fingers(w, p["rf"], p["ka"], p["kb"], p["kc"], PointContact(MU))
        stiff = [grasp.stiffness(squeeze(grasp, f)) for f in SQUEEZES]
        out[w] = {
            "K": np.array([s.K[5, 5] for s in stiff]),
            "paper": w**2 / 2 * p["kb"] - w * SQUEEZES,  # 2r(k_l r − f), r = w/2, k_l = k_b
            "critical": stiff[1].critical_load * SQUEEZES[1],  # a factor on the forces
            "critical_by_hand": critical_squeeze_by_hand(w, p["rf"], p["kb"], p["kc"]),
            "paper_critical": p["kb"] * w / 2,
        }
    return out


def coin_models() -> dict:
    """The three fingertips of radius TIP_R."""
    return {
        "pointed": PointContact(MU),
        "rolling": RollingContact(MU, TIP_R),
        "soft": SoftCurvedContact(MU, TIP_R, PAD.stiffness_matrix()),
    }


def coin_curves() -> dict:
    """K_θθ(f), the critical squeeze [N] and stability for each hold and fingertip."""
    out = {}
    for hold, w in (("edge", COIN_D), ("faces", COIN_T)):
        for name, model in coin_models().items():
            grasp = two_fingers(w, TIP_R, **COIN_SPRINGS, model=model)
            stiff = [grasp.stiffness(squeeze(grasp, f)) for f in COIN_SQUEEZES]
            out[hold, name] = {
                "K": np.array([s.K[5, 5] for s in stiff]),
                "stable": np.array([s.is_stable for s in stiff]),
                "critical": stiff[1].critical_load * COIN_SQUEEZES[1],
            }
    return out


def finite_difference_checks() -> list[tuple[str, float, float]]:
    """(case, graspin K_θθ, central difference of the solver) at a few loaded grasps."""
    p = RECT
    cases = [
        (
            "rectangle w = 0.05 m, f = 10 N",
            two_fingers(0.05, p["rf"], p["ka"], p["kb"], p["kc"], PointContact(MU)),
            10.0,
        ),
        (
            "coin on faces, pointed, f = 5 N",
            two_fingers(COIN_T, TIP_R, **COIN_SPRINGS, model=PointContact(MU)),
            5.0,
        ),
        (
            "coin on faces, rolling, f = 5 N",
            two_fingers(COIN_T, TIP_R, **COIN_SPRINGS, model=RollingContact(MU, TIP_R)),
            5.0,
        ),
        (
            "coin on edge, rolling, f = 20 N",
            two_fingers(COIN_D, TIP_R, **COIN_SPRINGS, model=RollingContact(MU, TIP_R)),
            20.0,
        ),
    ]
    rows = []
    for label, grasp, f in cases:
        forces = squeeze(grasp, f)
        K = grasp.stiffness(forces).K
        fd = QuasiStaticSolver(grasp, forces).wrench_jacobian(np.eye(6)[:, [5]])[5, 0]
        rows.append((label, float(K[5, 5]), float(fd)))
    return rows


def _plot(plt, args, rect, coin):
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for w, colour in zip(LENGTHS, ("C0", "C1", "C2"), strict=True):
        axes[0].plot(SQUEEZES, rect[w]["K"], colour, label=f"w = {100 * w:g} cm (graspin)")
        axes[0].plot(SQUEEZES, rect[w]["paper"], colour, ls="--", lw=0.8)
    axes[0].axhline(0, color="k", lw=0.5)
    axes[0].set(
        xlabel="squeeze f [N]",
        ylabel="K_θθ [N·m/rad]",
        title="Rectangle, pointed tips (dashed: C&W 2r(k_l r − f))",
    )
    ws = np.linspace(0.01, 0.1, 19)
    p = RECT
    axes[1].plot(
        100 * ws,
        [critical_squeeze_by_hand(w, p["rf"], p["kb"], p["kc"]) for w in ws],
        label="graspin (exact)",
    )
    axes[1].plot(100 * ws, p["kb"] * ws / 2, "--", label="C&W f = k_l r")
    axes[1].plot(
        [100 * w for w in LENGTHS],
        [rect[w]["critical"] for w in LENGTHS],
        "ko",
        ms=4,
        label="critical_load",
    )
    axes[1].set(
        xlabel="rectangle length w [cm]",
        ylabel="critical squeeze [N]",
        title="Longer is more stable",
    )
    styles = {"pointed": ":", "rolling": "-", "soft": "--"}
    for (hold, name), c in coin.items():
        colour = "C3" if hold == "edge" else "C0"
        axes[2].plot(COIN_SQUEEZES, c["K"], colour, ls=styles[name], label=f"{hold}, {name}")
    axes[2].axhline(0, color="k", lw=0.5)
    axes[2].set(
        xlabel="squeeze f [N]",
        ylabel="K_θθ [N·m/rad]",
        ylim=(-0.2, 0.8),
        title=f"Coin ({1000 * COIN_D:g} × {1000 * COIN_T:g} mm), tip radius {1000 * TIP_R:g} mm",
    )
    for ax in axes:
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    save(plt, fig, args, "section_2_4_2_rectangle_and_coin.png")


def main(argv=None) -> dict:
    """Print the stability of the squeezed rectangle and of the coin, check the claims, plot."""
    args = parse_args(argv, __doc__.splitlines()[0])
    claims = Claims()
    p = RECT
    print(
        f"Rectangle on two pointed fingers: k_a = {p['ka']:g}, k_b = {p['kb']:g} N/m, "
        f"k_c = {p['kc']:g} N·m/rad, r_f = {p['rf']} m"
    )
    rect = rectangle_curves()
    print(
        f"  {'w [m]':8s}{'K_θθ(0)':>10s}{'K_θθ(10 N)':>12s}{'C&W':>10s}"
        f"{'critical f':>12s}{'by hand':>12s}{'C&W k_b w/2':>14s}"
    )
    i10 = int(np.argmin(np.abs(SQUEEZES - 10)))
    for w, r in rect.items():
        print(
            f"  {w:<8g}{r['K'][0]:10.5g}{r['K'][i10]:12.5g}{r['paper'][i10]:10.5g}"
            f"{r['critical']:12.6g}{r['critical_by_hand']:12.6g}{r['paper_critical']:14.6g}"
        )
    claims.check(
        "pressing harder makes the grip less stable (K_θθ falls with f at every length)",
        all(np.all(np.diff(r["K"]) < 0) for r in rect.values()),
    )
    # dK_θθ/dw = w K_1 − f > 0 exactly while the shorter grip is stable (f < K_1 w/2); past
    # its limit the longer one's −w f is more negative, but both are unstable there
    claims.check(
        "a longer rectangle is more stable (the critical squeeze grows with w, and so does "
        "K_θθ at every f where the shorter one is stable)",
        all(
            np.all((rect[a]["K"] < rect[b]["K"])[rect[a]["K"] > 0])
            and rect[a]["critical"] < rect[b]["critical"]
            for a, b in zip(LENGTHS, LENGTHS[1:])
        ),
    )
    claims.check(
        "stable while f_n < k_l r, with k_l the finger's lateral stiffness K_1 at that squeeze "
        "(critical_load equals the root of f = (w/2) K_1(f))",
        all(np.isclose(r["critical"], r["critical_by_hand"], rtol=1e-8) for r in rect.values()),
    )
    stiff_pivot = two_fingers(0.05, p["rf"], p["ka"], p["kb"], 1e6, PointContact(MU))
    crit = stiff_pivot.stiffness(squeeze(stiff_pivot, 1.0)).critical_load
    claims.check(
        f"with rigid pivots the limit is the paper's f = k_b w/2 = {p['kb'] * 0.025:g} N "
        f"(k_c = 1e6 N·m/rad: {crit:.6g} N)",
        np.isclose(crit, p["kb"] * 0.025, rtol=1e-5),
    )
    print()
    print(
        f"Coin {1000 * COIN_D:g} mm across, {1000 * COIN_T:g} mm thick, fingertips of radius "
        f"{1000 * TIP_R:g} mm; k_a = {COIN_SPRINGS['ka']:g}, k_b = {COIN_SPRINGS['kb']:g} N/m, "
        f"k_c = {COIN_SPRINGS['kc']:g} N·m/rad; pad k = {np.round(PAD.stiffness_vector(), 4)}"
    )
    coin = coin_curves()
    i5, i30 = (int(np.argmin(np.abs(COIN_SQUEEZES - f))) for f in (5, 30))
    print(
        f"  {'hold':7s}{'fingertip':10s}{'K_θθ(0)':>10s}{'K_θθ(5 N)':>11s}{'K_θθ(30 N)':>12s}"
        f"{'critical f [N]':>16s}"
    )
    for (hold, name), c in coin.items():
        print(
            f"  {hold:7s}{name:10s}{c['K'][0]:10.4g}{c['K'][i5]:11.4g}{c['K'][i30]:12.4g}"
            f"{c['critical']:16.5g}"
        )
    claims.check(
        "pointed fingers: the coin on its faces is less stable than on edge (critical squeeze "
        f"{coin['faces', 'pointed']['critical']:.3g} N < "
        f"{coin['edge', 'pointed']['critical']:.3g} N)",
        coin["faces", "pointed"]["critical"] < coin["edge", "pointed"]["critical"],
    )
    fmax = COIN_SQUEEZES[-1]
    claims.check(
        f"rolling and soft fingertips stabilise the coin on its faces (stable for every squeeze "
        f"up to {fmax:g} N, where pointed ones are unstable beyond "
        f"{coin['faces', 'pointed']['critical']:.3g} N)",
        all(
            coin["faces", m]["stable"].all() and coin["faces", m]["critical"] > fmax
            for m in ("rolling", "soft")
        ),
    )
    claims.check(
        "squeezing a coin held by rolling or soft fingertips destabilises it on edge and "
        "stiffens it on its faces (K_θθ falls with f on edge, grows on the faces), so it "
        "collapses onto its faces",
        all(
            np.all(np.diff(coin["edge", m]["K"]) < 0) and np.all(np.diff(coin["faces", m]["K"]) > 0)
            for m in ("rolling", "soft")
        ),
    )
    print()
    print("graspin K_θθ against central differences of the quasi-static solver [N·m/rad]")
    fd = finite_difference_checks()
    for label, ours, diff in fd:
        print(
            f"  {label:36s}{ours:14.8g}{diff:14.8g}   rel. diff {abs(ours - diff) / abs(ours):.1e}"
        )
    plt = pyplot(args)
    if plt is not None:
        _plot(plt, args, rect, coin)
    return {"rectangle": rect, "coin": coin, "fd": fd, "claims": claims.results, "out": args.out}


if __name__ == "__main__":
    main()
