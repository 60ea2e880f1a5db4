"""The reports of ``graspin design FILE`` (text and JSON).

Kq per joint, the achieved K beside the target, the compliance centre before and after,
stability, and what was not reached and why.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from graspin.design.result import StiffnessDesign
from graspin.design.target import compliance_centre

if TYPE_CHECKING:
    from graspin.io.grasp_file import GraspSpec
    from graspin.mechanics.stiffness import GraspStiffness


def _centre(K: np.ndarray, origin: np.ndarray) -> dict[str, Any]:
    point, coupling = compliance_centre(K, origin)
    return {"point": point.tolist(), "coupling_left": coupling}


def design_report(
    spec: GraspSpec, before: GraspStiffness, design: StiffnessDesign
) -> dict[str, Any]:
    """The design as JSON-ready data (SI units; matrices as lists of rows)."""
    origin = np.asarray(spec.grasp.object_origin)
    after = design.stiffness
    return {
        "reached": design.reached,
        "summary": design.summary(),
        "structure": design.structure,
        "method": design.method,
        "joint_names": list(design.joint_names),
        "joint_stiffness": np.asarray(design.joint_stiffness).tolist(),
        "gains_before": np.diag(spec.grasp.joint_stiffness).tolist(),
        "gains": np.diag(design.joint_stiffness).tolist(),
        "target_labels": list(design.target.labels),
        "target": np.asarray(design.target.stiffness).tolist(),
        "achieved": np.asarray(design.achieved).tolist(),
        "relative_residual": design.relative_residual,
        "block_residuals": dict(design.block_residuals),
        "map_rank": design.map_rank,
        "components": design.components,
        "unreachable": [
            {
                "component": u.component,
                "target": u.target,
                "achieved": u.achieved,
                "reason": u.reason,
            }
            for u in design.unreachable
        ],  # fmt: skip
        "origin": origin.tolist(),
        "compliance_centre_before": _centre(np.asarray(before.K), origin),
        "compliance_centre_after": None if after is None else _centre(np.asarray(after.K), origin),
        "stable_before": before.is_stable,
        "stable_after": None if after is None else after.is_stable,
    }


def design_text(
    spec: GraspSpec, before: GraspStiffness, design: StiffnessDesign, label: str
) -> str:
    """The design as text for a terminal."""
    data = design_report(spec, before, design)
    lines = [f"Stiffness design for {label}", "", data["summary"], ""]
    lines.append("Joint stiffness Kq (diagonal) [N·m/rad, N/m]:   before -> after")
    for name, a, b in zip(data["joint_names"], data["gains_before"], data["gains"], strict=True):
        lines.append(f"  {name:<16} {a:12.5g} -> {b:12.5g}")
    if design.structure != "diagonal":
        lines.append(f"  (a {design.structure} Kq: the off-diagonal entries are in --json)")
    lines += ["", "Target and achieved stiffness (about O; rows / columns as labelled):"]
    labels = data["target_labels"]
    head = "        " + "".join(f"{c:>11}" for c in labels)
    for title, M in (("target", data["target"]), ("achieved", data["achieved"])):
        lines += [f"  {title}:", head]
        lines += [f"    {r:<4}" + "".join(f"{x:>11.4g}" for x in row) for r, row in zip(labels, M)]
    lines.append(
        "  relative residual: "
        + ", ".join(f"{k} {v:.2e}" for k, v in data["block_residuals"].items())
        + f"; map rank {design.map_rank} of {design.components} components"
    )
    if design.unreachable:
        lines += ["", "Not reached:"]
        lines += [f"  {u['component']}: {u['reason']}" for u in data["unreachable"]]
    lines += ["", "Compliance centre (where translation and rotation decouple) [m]:"]
    for when in ("before", "after"):
        c = data[f"compliance_centre_{when}"]
        if c is None:
            lines.append(f"  {when}: none (the designed Kq is not positive definite)")
        else:
            p = " ".join(f"{x:+.4f}" for x in c["point"])
            lines.append(f"  {when:<6}: [{p}], coupling left {c['coupling_left']:.2e}")
    lines += ["", f"Stable: before {data['stable_before']}, after {data['stable_after']}"]
    return "\n".join(lines)
