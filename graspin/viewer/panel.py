"""The side panel's numbers: stability, critical load, softest eigenvalue, α, slip margins."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from graspin import GraspinError, SingularGraspError, passive_slip

if TYPE_CHECKING:
    from graspin import Grasp, GraspStiffness

__all__ = ["SLIP_DIRECTIONS", "panel_lines"]

#: The load directions of the panel's slip margins (label, wrench [N; N·m about O]).
SLIP_DIRECTIONS = (
    ("force +x", (1, 0, 0, 0, 0, 0)),
    ("force -x", (-1, 0, 0, 0, 0, 0)),
    ("force +y", (0, 1, 0, 0, 0, 0)),
    ("force -y", (0, -1, 0, 0, 0, 0)),
    ("force +z", (0, 0, 1, 0, 0, 0)),
    ("force -z", (0, 0, -1, 0, 0, 0)),
    ("moment x", (0, 0, 0, 1, 0, 0)),
    ("moment y", (0, 0, 0, 0, 1, 0)),
    ("moment z", (0, 0, 0, 0, 0, 1)),
)


def panel_lines(
    grasp: Grasp,
    f: np.ndarray | None,
    stiffness: GraspStiffness,
    external_wrench: ArrayLike | None,
    balance_tol: float,
    alphas: Sequence[float],
    slip: bool,
) -> list[tuple[str, str]]:
    """The panel's (label, value) lines; passive slip margins along SLIP_DIRECTIONS with ``slip``.

    A margin that cannot be computed reads "not resisted" (the load pushes along a motion the
    grasp does not resist) or "not computed (the error's type)": the other lines stand.
    """
    lines = [
        ("hand", f"{Path(str(grasp.hand.path)).name} ({grasp.hand.nv} joints)"),
        (
            "contacts",
            ", ".join(sorted({type(c.model).__name__ for c in grasp.contacts}))
            + f" × {len(grasp.contacts)}, {grasp.nc} components",
        ),
        ("object origin O [m]", np.array2string(np.asarray(grasp.object_origin), precision=4)),
        ("stability", "stable" if stiffness.is_stable else "UNSTABLE"),
    ]
    try:
        lines.append(("critical load factor", f"{stiffness.critical_load:.4g}"))
    except GraspinError as exc:
        lines.append(("critical load factor", f"not computed ({type(exc).__name__})"))
    if stiffness.eigenvalues.size:
        mode = np.round(stiffness.modes[:, 0], 3).tolist()
        lines.append(("softest eigenvalue", f"{stiffness.eigenvalues[0]:.4g} along {mode}"))
    lines.append(
        ("rigid / free directions", f"{stiffness.rigid.shape[1]} / {stiffness.free.shape[1]}")
    )
    for i, a in enumerate(alphas):
        lines.append((f"contact {i} used friction α", f"{a:.3g}"))
    if f is not None and slip:
        for label, d in SLIP_DIRECTIONS:
            try:
                result = passive_slip(
                    grasp,
                    f,
                    np.array(d, float),
                    external_wrench=external_wrench,
                    balance_tol=balance_tol,
                )
                unit = "N" if label.startswith("force") else "N·m"
                value = (
                    "never slips"
                    if math.isinf(result.load)
                    else f"{result.load:.4g} {unit} (contact {result.contact}, {result.event})"
                )
            except SingularGraspError:
                value = "not resisted"
            except GraspinError as exc:
                value = f"not computed ({type(exc).__name__})"
            lines.append((f"slip margin {label}", value))
    return lines
