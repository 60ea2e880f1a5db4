"""Cutkosky & Wright's Sections 5.2 and 5.3: rounded and soft fingertips squeezing a rectangle.

Their Tables 5-4 to 5-7, through graspin's planar URDF of the paper's two fingers
(``graspin.hands.synthetic.planar_two_finger_urdf``; the pointed case, Tables 5-1 to 5-3, is
``examples/section5_pointed.py``). Each entry is printed as the paper gives it, as graspin's
exact value (``Grasp.stiffness``) and as the central difference of the nonlinear quasi-static
solver, with K = −[Kb] (δg_b = [Kb] d_b).

- **Rounded** (Section 5.2): ``RollingContact`` of radius r_f, the tip circle centred on the
  pivot c as the paper assumes. Table 5-5 is read as the sum of Table 5-4 over the two fingers:
  its "δg_z" row is δg_θz and holds one finger's entry, so two fingers give twice it (our
  reading of the scanned table). graspin's K_θθ is also compared with the exact closed form
  2(A − B²/C) of ``docs/contact_models.md``.
- **Soft, small contact area** (Table 5-6, k_a = k_b, B → 0): a compliant ``PointContact`` whose
  pad stiffness is the paper's diag(k_p/3, k_p/3, k_p) (shear k_p/3, compression k_p). Table
  5-6's δg_x is one finger's (k_b k_p/(k_b + k_p)); two fingers give twice it.
- **Soft, large contact area** (Table 5-7, B → ∞, k_p ≫ k_b): the finger glued to the object, a
  rigid ``PlanarContact``; the table's "w/l" is w/2.
- **Soft, any area**: a compliant ``PlanarContact`` with the paper's pad
  diag(k_p/3, k_p/3, k_p, B k_p, B k_p, ⅔ B k_p), B = A/12, swept from Table 5-6 to Table 5-7.

What it should be close to: graspin and the finite differences agree to about 1e-8 relative;
the paper equals graspin without squeeze (the structural stiffness is exact). With a squeeze it
keeps first-order preload terms only (docs/section5.md, docs/examples.md): rounded
tips' K_yy is exactly 2β (the normal passes through the pivot; the paper keeps the pointed
tips' 2(β − αf)); a pad's preload turns with the fingertip, so the small-area K_yy is neither the
paper's nor the exact pointed K_1 in series with k_p/3; glued tips lose 2 f (w/2 + r_f) of K_θθ,
a term Table 5-7 does not have.

Run: python examples/section5_rounded_soft.py [--out DIR]
"""

from __future__ import annotations

import numpy as np
from _common import Claims, parse_args, pyplot, save, squeeze, two_fingers
from section5_pointed import IN_PLANE, LABELS, alpha_beta, graspin_and_fd

from graspin.contacts.models import PlanarContact, PointContact, RollingContact

MU = 0.5
#: (name, w [m], r_f [m], k_a [N/m], k_b [N/m], k_c [N·m/rad], f [N]) for the rounded tips
ROUNDED = [
    ("no preload", 0.05, 0.03, 1000.0, 800.0, 0.5, 0.0),
    ("light squeeze", 0.05, 0.03, 1000.0, 800.0, 0.5, 5.0),
    ("stiff pivots", 0.05, 0.03, 1000.0, 800.0, 50.0, 8.0),
    ("r_f < w/2, stiff pivots", 0.08, 0.02, 1000.0, 800.0, 50.0, 8.0),
]
#: (name, w, r_f, k_b (= k_a), k_c, k_p [N/m], f) for the soft tips
SOFT = [
    ("no preload", 0.05, 0.03, 800.0, 0.5, 2.0e4, 0.0),
    ("light squeeze", 0.05, 0.03, 800.0, 0.5, 2.0e4, 5.0),
    ("stiff pivots", 0.05, 0.03, 800.0, 50.0, 2.0e4, 8.0),
]
AREA_B = np.geomspace(1e-12, 1e-1, 23)  # Cutkosky & Wright's B = A/12 [m²]


def pad(kp: float, B: float | None):
    """Cutkosky & Wright's pad stiffness in (l, m, n) axes (Section 5.3) [N/m, N·m/rad].

    Shear k_p/3 and compression k_p; with B, also bending B k_p and torsion ⅔ B k_p.
    """
    k = [kp / 3, kp / 3, kp]
    if B is not None:
        k += [B * kp, B * kp, 2 / 3 * B * kp]
    return np.diag(k)


# -- Cutkosky & Wright's tables ------------------------------------------------------------


def paper_table_5_5(w, rf, ka, kb, kc, f):
    """Diagonal of K = −[Kb] (x, y, θz): two fingers of Table 5-4."""
    a, b = alpha_beta(rf, kb, kc)
    g = a * f - b
    return np.array(
        [2 * ka, -2 * g, -2 * 0.25 * (g * w**2 + 2 * f * (1 - a * rf) * w - 4 * f * rf)]
    )


def paper_table_5_6(w, rf, kb, kc, kp, f):
    """Diagonal of K = −[Kb] (x, y, θz) for a small contact area; δg_x doubled (two fingers)."""
    den = kb * kp * rf**2 + kc * kp + 3 * kb * kc
    return np.array(
        [
            2 * kb * kp / (kb + kp),
            2 * kp * kb * (kc - f * rf) / den,
            -(kb * kp * (f * rf - kc) * w**2 + 2 * f * w * kp * (kb * rf**2 + kc)) / (2 * den),
        ]
    )


def paper_table_5_7(w, rf, kb, kc):
    """Diagonal of K = −[Kb] (x, y, θz) for a large contact area (glued), "w/l" read as w/2."""
    return np.array([2 * kb, 2 * kb, 2 * (kc + (w / 2 + rf) ** 2 * kb)])


def rolling_closed_form(w, rf, kb, kc, f) -> float:
    """The exact K_θz = 2(A − B²/C) of rounded tips centred on the pivot [N·m/rad].

    See docs/contact_models.md.
    """
    D = w / 2 + rf
    A, B, C = kb * D**2 + kc - f * D, kb * D * rf + kc - f * rf, kb * rf**2 + kc
    return 2 * (A - B**2 / C)


def glued_closed_form(w, rf, kb, kc, f) -> float:
    """The exact K_θz of glued fingertips [N·m/rad]: 2(k_c + D² k_b − f D), D = w/2 + r_f.

    The finger turns with the object, so its pivot, D from the centre, moves D θ sideways (the b
    spring) and D θ²/2 toward the object, where the squeeze does −f D θ²/2 of work: the paper's
    Table 5-7 has no squeeze term.
    """
    D = w / 2 + rf
    return 2 * (kc + D**2 * kb - f * D)


# -- rows ----------------------------------------------------------------------------------


def _rows(paper, grasp, f):
    K, fd = graspin_and_fd(grasp, squeeze(grasp, f))
    return [(LABELS[i], paper[i], K[i, i], fd[i, i]) for i in range(3)]


def rounded_rows(case):
    """(label, Cutkosky & Wright, graspin, finite difference) of Table 5-5 for one case."""
    _, w, rf, ka, kb, kc, f = case
    grasp = two_fingers(w, rf, ka, kb, kc, RollingContact(MU, rf))
    return _rows(paper_table_5_5(w, rf, ka, kb, kc, f), grasp, f)


def small_area_rows(case):
    """The same for Table 5-6 (compliant pointed pad, k_a = k_b)."""
    _, w, rf, kb, kc, kp, f = case
    grasp = two_fingers(w, rf, kb, kb, kc, PointContact(MU, stiffness=pad(kp, None)))
    return _rows(paper_table_5_6(w, rf, kb, kc, kp, f), grasp, f)


def large_area_rows(case):
    """The same for Table 5-7 (glued: rigid planar contact, k_a = k_b)."""
    _, w, rf, kb, kc, _, f = case
    grasp = two_fingers(w, rf, kb, kb, kc, PlanarContact(MU))
    return _rows(paper_table_5_7(w, rf, kb, kc), grasp, f)


def area_sweep(case):
    """K_θθ [N·m/rad] of a compliant planar pad against B, with the two limits."""
    _, w, rf, kb, kc, kp, f = case
    values = []
    for B in AREA_B:
        grasp = two_fingers(w, rf, kb, kb, kc, PlanarContact(MU, stiffness=pad(kp, B)))
        values.append(grasp.stiffness(squeeze(grasp, f) if f else None).K[5, 5])
    small = two_fingers(w, rf, kb, kb, kc, PointContact(MU, stiffness=pad(kp, None)))
    glued = two_fingers(w, rf, kb, kb, kc, PlanarContact(MU))
    limits = [g.stiffness(squeeze(g, f) if f else None).K[5, 5] for g in (small, glued)]
    return np.array(values), limits


def _print(rows):
    print(f"    {'entry':18s}{'C&W':>14s}{'graspin':>14s}{'finite diff.':>14s}{'C&W/exact':>12s}")
    for label, paper, exact, fd in rows:
        ratio = f"{paper / exact:12.4f}" if abs(exact) > 1e-12 * max(abs(paper), 1) else " " * 12
        print(f"    {label:18s}{paper:14.6g}{exact:14.6g}{fd:14.6g}{ratio}")


def _plot(plt, args, sweeps):
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    fs = np.linspace(0, 20, 41)
    for (w, rf, kc), colour in zip(
        ((0.05, 0.03, 0.5), (0.05, 0.03, 50.0), (0.08, 0.02, 50.0)), ("C0", "C1", "C2"), strict=True
    ):
        kb = 800.0
        a, b = alpha_beta(rf, kb, kc)
        exact = [rolling_closed_form(w, rf, kb, kc, f) for f in fs]
        paper = [paper_table_5_5(w, rf, 1000.0, kb, kc, f)[2] for f in fs]
        pointed = [w**2 / 2 * kb * (kc - f * rf) / (kb * rf**2 + kc - f * rf) - w * f for f in fs]
        label = f"w = {w}, r_f = {rf} m, k_c = {kc:g}"
        axes[0].plot(fs, exact, colour, label=f"rounded, {label}")
        axes[0].plot(fs, paper, colour, ls="--", lw=0.8)
        axes[0].plot(fs, pointed, colour, ls=":", lw=0.8)
    axes[0].axhline(0, color="k", lw=0.5)
    axes[0].set(
        xlabel="squeeze f [N]",
        ylabel="K_θθ [N·m/rad]",
        ylim=(-1.5, 3),
        title="Rounded tips (dashed: Table 5-5, dotted: pointed)",
    )
    for f, (values, (small, glued)) in sweeps.items():
        line = axes[1].semilogx(12 * AREA_B * 1e4, values, label=f"compliant pad, f = {f:g} N")[0]
        axes[1].axhline(small, color=line.get_color(), ls=":", lw=0.8)
        axes[1].axhline(glued, color=line.get_color(), ls="--", lw=0.8)
    axes[1].set(
        xlabel="contact area A = 12 B [cm²]",
        ylabel="K_θθ [N·m/rad]",
        title="Soft tips: Table 5-6 (dotted) to Table 5-7 (dashed)",
    )
    for ax in axes:
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    save(plt, fig, args, "section_5_rounded_soft.png")


def main(argv=None) -> dict:
    """Print Tables 5-5 to 5-7 beside graspin and the solver, check the claims, plot."""
    args = parse_args(argv, __doc__.splitlines()[0])
    claims = Claims()
    tables = {}
    print("Table 5-5 (rounded fingertips, two fingers = twice Table 5-4): K = −[Kb]")
    for case in ROUNDED:
        name, w, rf, ka, kb, kc, f = case
        print(
            f"  {name}: w = {w}, r_f = {rf} m, k_a = {ka:g}, k_b = {kb:g} N/m, "
            f"k_c = {kc:g} N·m/rad, f = {f:g} N"
        )
        rows = rounded_rows(case)
        tables["5-5", name] = rows
        _print(rows)
        print(
            "    exact closed form 2(A − B²/C) for K_θθ: "
            f"{rolling_closed_form(w, rf, kb, kc, f):.6g}"
        )
    print("Table 5-6 (soft, small contact area, k_a = k_b; δg_x doubled): K = −[Kb]")
    for case in SOFT:
        name, w, rf, kb, kc, kp, f = case
        print(
            f"  {name}: w = {w}, r_f = {rf} m, k_b = {kb:g} N/m, k_c = {kc:g} N·m/rad, "
            f"k_p = {kp:g} N/m, f = {f:g} N"
        )
        tables["5-6", name] = small_area_rows(case)
        _print(tables["5-6", name])
    print("Table 5-7 (soft, large contact area: glued, w/l read as w/2): K = −[Kb]")
    for case in SOFT:
        print(f"  {case[0]}: f = {case[-1]:g} N")
        tables["5-7", case[0]] = large_area_rows(case)
        _print(tables["5-7", case[0]])
        _, w, rf, kb, kc, _, f = case
        print(
            "    exact closed form 2(k_c + D² k_b − f D), D = w/2 + r_f: "
            f"{glued_closed_form(w, rf, kb, kc, f):.6g}"
        )
    every = [row for rows in tables.values() for row in rows]
    worst = max(
        abs(fd - ours) / max(abs(ours), 1e-300) for _, _, ours, fd in every if abs(ours) > 1e-9
    )
    claims.check(
        f"graspin equals the solver's central differences (worst {worst:.1e} relative)",
        worst < 1e-6,
    )
    claims.check(
        "glued tips: K_θθ is the exact closed form 2(k_c + D² k_b − f D) (Table 5-7 without "
        "its squeeze term)",
        all(
            np.isclose(tables["5-7", c[0]][2][2], glued_closed_form(*c[1:5], c[6]), rtol=1e-9)
            for c in SOFT
        ),
    )
    unloaded = [tables[key] for key in tables if key[1] == "no preload"]
    claims.check(
        "without squeeze the paper's Tables 5-5, 5-6 and 5-7 are exact",
        all(np.isclose(paper, ours, rtol=1e-9) for rows in unloaded for _, paper, ours, _ in rows),
    )
    claims.check(
        "rounded tips: K_θθ is the exact closed form 2(A − B²/C)",
        all(
            np.isclose(tables["5-5", c[0]][2][2], rolling_closed_form(*c[1:3], *c[4:]), rtol=1e-9)
            for c in ROUNDED
        ),
    )
    same, k_yy = _rounded_translations()
    claims.check(
        "Section 5.2.1: with rounded tips the results in x and y are those of pointed tips "
        "(exact: K_xx is; K_yy = 2β whatever the squeeze, "
        + ", ".join(f"{v:.6g}" for v in k_yy)
        + " N/m, since the normal passes through the pivot)",
        same,
    )
    # Section 5.2.1: r_f ≥ w/2 is stable in rotation whatever the finger stiffnesses (first
    # order in f: dK_θθ/df at f = 0 is 2(r_f − w/2 + α w r_f) > 0)
    slopes = [
        (rolling_closed_form(0.05, rf, kb, kc, 1e-3) - rolling_closed_form(0.05, rf, kb, kc, -1e-3))
        / 2e-3
        for rf in (0.025, 0.04)
        for kb in (10.0, 1e4)
        for kc in (1e-3, 1e3)
    ]
    claims.check(
        "rounded tips with r_f ≥ w/2 are stabilised by the squeeze whatever the finger "
        f"stiffnesses (first-order slopes {min(slopes):.3g} to {max(slopes):.3g} m > 0)",
        min(slopes) > 0,
    )
    free = rolling_closed_form(0.05, 0.03, 800.0, 1e-9, 50.0)
    claims.check(
        "... to first order only: free pivots squeezed beyond k_b(w/2 + r_f) = 44 N turn "
        f"unstable (f = 50 N: K_θθ = {free:.3g} N·m/rad)",
        free < 0,
    )
    name, w, rf, kb, kc, _, f = SOFT[1]
    hard = two_fingers(w, rf, kb, kb, kc, PointContact(MU, stiffness=pad(1e10, None)))
    pointed = two_fingers(w, rf, kb, kb, kc, PointContact(MU))
    Kh, Kp = (g.stiffness(squeeze(g, f)).K[np.ix_(IN_PLANE, IN_PLANE)] for g in (hard, pointed))
    claims.check(
        "small soft pads with k_p ≫ k_b give the point-contact results (k_p = 1e10 N/m: "
        f"{np.abs(Kh - Kp).max() / np.abs(Kp).max():.1e} relative)",
        np.allclose(Kh, Kp, rtol=1e-5),
    )
    sweeps = {f: area_sweep((None, 0.05, 0.03, 800.0, 0.5, 2.0e4, f)) for f in (0.0, 5.0)}
    values, (small, glued) = sweeps[0.0]
    kb, kp3, D = 800.0, 2.0e4 / 3, 0.05 / 2 + 0.03
    series = 2 * (0.5 + D**2 * kb * kp3 / (kb + kp3))  # Table 5-7 with k_b in series with k_p/3
    claims.check(
        f"the compliant pad spans Table 5-6 (small area, {small:.5g}) to Table 5-7 (large area: "
        f"{glued:.5g} glued; {series:.5g} with the pad's shear k_p/3 in series with k_b, as "
        f"k_p ≫ k_b is not assumed): K_θθ {values[0]:.5g} → {values[-1]:.5g}, growing",
        np.isclose(values[0], small, rtol=1e-6)
        and np.isclose(values[-1], series, rtol=1e-3)
        and np.all(np.diff(values) > 0),
    )
    plt = pyplot(args)
    if plt is not None:
        _plot(plt, args, sweeps)
    return {"tables": tables, "sweeps": sweeps, "claims": claims.results, "out": args.out}


def _rounded_translations():
    """Whether rounded tips' K_xx, K_yy equal the pointed tips' (every ROUNDED case).

    Returns:
        (whether they are equal, the rounded K_yy of each case [N/m]).
    """
    same, k_yy = True, []
    for _, w, rf, ka, kb, kc, f in ROUNDED:
        Ks = [
            g.stiffness(squeeze(g, f) if f else None).K[np.ix_(IN_PLANE, IN_PLANE)]
            for g in (
                two_fingers(w, rf, ka, kb, kc, RollingContact(MU, rf)),
                two_fingers(w, rf, ka, kb, kc, PointContact(MU)),
            )
        ]
        same &= bool(np.allclose(Ks[0][:2, :2], Ks[1][:2, :2], rtol=1e-9, atol=1e-6))
        k_yy.append(float(Ks[0][1, 1]))
    return same, k_yy


if __name__ == "__main__":
    main()
