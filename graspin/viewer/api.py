"""``graspin.view``: write a grasp's 3-D view as one self-contained HTML file.

This module stays light so that ``import graspin`` does not load the view's heavy optional
dependencies (plotly, trimesh): they load on the first call.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from graspin.io.grasp_file import load_grasp_file
from graspin.tolerances import DEFAULT_BALANCE_TOL

if TYPE_CHECKING:
    import trimesh
    from numpy.typing import ArrayLike

    from graspin.contacts.shapes import Shape
    from graspin.grasp import Grasp
    from graspin.mechanics.stiffness import GraspStiffness

__all__ = ["view", "view_file"]


def view(
    grasp: Grasp,
    forces: ArrayLike | None = None,
    *,
    stiffness: GraspStiffness | None = None,
    external_wrench: ArrayLike | None = None,
    balance_tol: float = DEFAULT_BALANCE_TOL,
    object: Shape | trimesh.Trimesh | None = None,  # noqa: A002 (the grasp file's name)
    path: str | Path = "grasp.html",
    visual: bool = True,
    slip: bool = True,
    title: str | None = None,
) -> Path:
    """Write the grasp's interactive 3-D view to ``path``, one HTML file that works offline.

    It shows the hand at q (visual meshes where its file has them, else the collision
    primitives), the object, each contact's frame (l, m, n) and friction cone, the contact
    forces as arrows coloured by the used friction α (Cutkosky & Wright, Section 2.1), the
    translational and rotational compliance ellipsoids at O, free and rigid directions, a ghost
    of the object displaced along the softest mode, and a panel with stability, critical load,
    softest eigenvalue, used friction and passive slip margins. See
    :func:`graspin.viewer.scene.build_scene` for the arguments.

    Args:
        grasp: the grasp.
        forces: contact forces (nc,) [N, N·m] in the column order of ``grasp.G``, or None.
        stiffness: the grasp's stiffness; default ``grasp.stiffness(forces, ...)``.
        external_wrench: the wrench the world applies to the object [N; N·m about O].
        balance_tol: relative tolerance of the forces' balance check (see
            :meth:`graspin.Grasp.contact_forces`).
        object: the object (a graspin shape posed in the hand's base frame, or a
            ``trimesh.Trimesh``), or None.
        path: the HTML file to write.
        visual: draw the visual meshes of the hand's file where it has them.
        slip: compute the passive slip margins for the panel (needs forces).
        title: the page's title.

    Returns:
        The path written.

    Raises:
        ModuleNotFoundError: plotly or trimesh is missing (``pip install 'graspin[view]'``).
    """
    # loaded here, not at the top: import graspin must not load plotly and trimesh
    try:
        from graspin.viewer.html import write_html
        from graspin.viewer.scene import build_scene
    except ModuleNotFoundError as exc:
        raise ModuleNotFoundError(
            f"graspin.view needs {exc.name}: pip install 'graspin[view]'", name=exc.name
        ) from exc

    scene = build_scene(
        grasp,
        forces,
        stiffness=stiffness,
        external_wrench=external_wrench,
        balance_tol=balance_tol,
        object=object,
        visual=visual,
        slip=slip,
        title=title,
    )
    return write_html(scene, path)


def view_file(grasp_file: str | Path, path: str | Path = "grasp.html", **options) -> Path:
    """Write the view of a grasp file (its grasp, forces, external wrench and object).

    Args:
        grasp_file: the grasp file (TOML), e.g. :func:`graspin.default_grasp_path`.
        path: the HTML file to write.
        **options: ``visual``, ``slip``, ``title`` as for :func:`view`.

    Returns:
        The path written.
    """
    spec = load_grasp_file(grasp_file)
    return view(
        spec.grasp,
        spec.forces,
        stiffness=spec.stiffness(),
        external_wrench=spec.external_wrench,
        balance_tol=spec.balance_tol,
        object=spec.object,
        path=path,
        **options,
    )
