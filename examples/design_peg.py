"""Servo gains for a remote centre of compliance: the Allegro hand holding a peg.

The peg is held by its ball-shaped head (the bundled default grasp: four fingertips, QP forces
holding its weight); its tip is 8 cm below the head's centre O. For insertion the compliance
centre should sit at the tip (Whitney's remote centre of compliance; Cutkosky & Kao 1989): a
lateral force at the tip then moves the peg sideways without turning it, and a moment about
the tip turns it without moving the tip. ``examples/design_peg.toml`` asks for that with
principal stiffnesses 150, 150, 300 N/m and 0.4 N·m/rad; graspin designs a full (coupled) Kq,
geometric terms of the grasp forces included, and this script shows the grasp before and after.

It writes the 3-D views before and after (``design_peg_before.html``, ``design_peg_after.html``:
the compliance ellipsoids at O) and a plot of the gains and the compliance centres.

Run: python examples/design_peg.py [--out DIR]   (same as: graspin design examples/design_peg.toml)
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from _common import Claims, parse_args, pyplot, save

from graspin import Grasp, view
from graspin.design.report import design_report
from graspin.io.grasp_file import load_grasp_file

FILE = Path(__file__).with_name("design_peg.toml")


def tip_response(K_compliance: np.ndarray, tip: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """The object twist about O (6,) under a 1 N force along x applied at the peg's tip."""
    wrench = np.concatenate([[1.0, 0.0, 0.0], np.cross(tip - origin, [1.0, 0.0, 0.0])])
    return K_compliance @ wrench


def designed_grasp(grasp: Grasp, Kq: np.ndarray) -> Grasp:
    """The same grasp with the designed joint stiffness."""
    return Grasp(
        grasp.hand, grasp.q, grasp.contacts, joint_stiffness=Kq, object_origin=grasp.object_origin
    )


def main(argv=None) -> dict:
    args = parse_args(argv, __doc__.splitlines()[0])
    spec = load_grasp_file(FILE)
    before = spec.stiffness()
    design = spec.design.run(spec.grasp, spec.forces, spec.external_wrench)
    report = design_report(spec, before, design)
    origin = np.asarray(spec.grasp.object_origin)
    tip = np.asarray(spec.design.target.point)
    print(design.summary())
    for when in ("before", "after"):
        c = report[f"compliance_centre_{when}"]
        print(f"compliance centre {when}: {np.round(c['point'], 4).tolist()} [m]")
    turn = {}
    for when, stiffness in (("before", before), ("after", design.stiffness)):
        twist = tip_response(stiffness.compliance, tip, origin)
        turn[when] = float(np.linalg.norm(twist[3:]))
        print(f"1 N along x at the tip, {when}: the peg turns by {turn[when]:.3g} rad")
    claims = Claims()
    claims.check("the design reaches the target", design.reached)
    claims.check(
        "the compliance centre is at the peg's tip (within 1 µm)",
        np.linalg.norm(np.asarray(report["compliance_centre_after"]["point"]) - tip) <= 1e-6,
    )
    claims.check(
        "a lateral force at the tip no longer turns the peg",
        turn["after"] <= 1e-9 * turn["before"],
    )
    claims.check("the designed grasp is stable", bool(design.stiffness.is_stable))
    if not args.no_plots:  # the 3-D views before and after (compliance ellipsoids at O)
        args.out.mkdir(parents=True, exist_ok=True)
        for when, grasp, stiffness in (
            ("before", spec.grasp, before),
            ("after", designed_grasp(spec.grasp, design.joint_stiffness), design.stiffness),
        ):
            path = view(
                grasp, spec.forces, stiffness=stiffness, external_wrench=spec.external_wrench,
                object=spec.object, path=args.out / f"design_peg_{when}.html", slip=False,
                title=f"Allegro holding a peg: servo gains {when} the design",
            )  # fmt: skip
            print(f"wrote {path}")
    plt = pyplot(args)
    if plt is not None:
        fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
        names = list(design.joint_names)
        x = np.arange(len(names))
        left.bar(x - 0.2, report["gains_before"], 0.4, label="before")
        left.bar(x + 0.2, report["gains"], 0.4, label="after (diagonal of Kq)")
        left.set_xticks(x, [n.replace("joint_", "") for n in names], rotation=90)
        left.set_ylabel("servo stiffness [N·m/rad]")
        left.legend()
        for when, colour in (("before", "tab:blue"), ("after", "tab:orange")):
            c = report[f"compliance_centre_{when}"]["point"]
            right.plot(c[0], c[2], "o", color=colour, label=f"compliance centre {when}")
        right.plot(origin[0], origin[2], "k+", ms=12, label="O (the head's centre)")
        right.plot([origin[0], tip[0]], [origin[2], tip[2]], "k-", lw=3, alpha=0.3, label="peg")
        right.plot(tip[0], tip[2], "kx", ms=10, label="peg tip (target)")
        right.set_xlabel("x [m]")
        right.set_ylabel("z [m]")
        right.set_aspect("equal", adjustable="datalim")
        right.margins(0.15)
        right.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0))
        save(plt, fig, args, "design_peg.png")
    return {"claims": claims.results, "design": design, "report": report}


if __name__ == "__main__":
    sys.exit(0 if all(main()["claims"].values()) else 1)
