"""The side panel's numbers: stability, critical load, softest eigenvalue, α, slip margins."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from graspin.exceptions import GraspinError
from graspin.forces.margins import slip_margins

if TYPE_CHECKING:
    from graspin import Grasp, GraspStiffness

__all__ = ["panel_lines"]


def panel_lines(
    grasp: Grasp,
    f: np.ndarray | None,
    stiffness: GraspStiffness,
    external_wrench: ArrayLike | None,
    balance_tol: float,
    alphas: Sequence[float],
    slip: bool,
) -> list[tuple[str, str]]:
    """The panel's (label, value) lines, with ``slip`` the passive hand's slip margins.

    The margins are those of :func:`graspin.forces.margins.slip_margins` (as ``graspin
    stiffness`` prints them).

    A margin that cannot be computed reads "not resisted" (the load pushes along a motion the
    grasp does not resist) or "not computed (the reason)": the other lines stand.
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
        margins = slip_margins(grasp, f, external_wrench=external_wrench, balance_tol=balance_tol)
        for m in margins:
            unit = "N" if m.label.startswith("force") else "N·m"
            if m.passive_error is not None:
                value = f"not computed ({m.passive_error})"
            elif m.passive is None:
                value = "not resisted"
            elif math.isinf(m.passive.load):
                value = "never slips"
            else:
                p = m.passive
                value = f"{p.load:.4g} {unit} (contact {p.contact}, {p.event})"
            lines.append((f"slip margin {m.label}", value))
    return lines
