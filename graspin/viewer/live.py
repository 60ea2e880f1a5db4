"""A live 3-D view in a meshcat session, updated as the configuration or the forces change.

meshcat is the viewer Pinocchio's ``pinocchio.visualize.MeshcatVisualizer`` drives: a browser
tab (or a notebook cell, ``viewer.jupyter_cell()``) served by a local ``meshcat-server``. The
scene is the same as the HTML file's (:func:`graspin.viewer.scene.build_scene`); each part goes
to the path ``graspin/<kind>/<name>`` so that the meshcat tree toggles the parts by kind.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import meshcat
import meshcat.geometry as mg
import numpy as np

from graspin.viewer.scene import Mesh, Scene, build_scene

if TYPE_CHECKING:
    from graspin.grasp import Grasp

__all__ = ["LiveView", "meshcat_objects"]

#: The meshcat path under which graspin draws.
ROOT = "graspin"


def meshcat_objects(scene: Scene) -> list[tuple[str, mg.TriangularMeshGeometry, mg.Material]]:
    """(path, geometry, material) of every part of the scene, as meshcat draws them."""
    out = []
    for mesh in scene.all_meshes():
        out.append((_path(mesh), _geometry(mesh), _material(mesh)))
    return out


def _path(mesh: Mesh) -> str:
    name = mesh.name.replace(" ", "_")
    return f"{ROOT}/{mesh.kind}/{name}"


def _geometry(mesh: Mesh) -> mg.TriangularMeshGeometry:
    return mg.TriangularMeshGeometry(
        np.asarray(mesh.vertices, dtype=np.float32), np.asarray(mesh.faces, dtype=np.uint32)
    )


def _material(mesh: Mesh) -> mg.MeshLambertMaterial:
    return mg.MeshLambertMaterial(
        color=int(mesh.color[1:], 16), opacity=mesh.opacity, transparent=mesh.opacity < 1.0
    )


class LiveView:
    """A meshcat session showing a grasp; :meth:`update` redraws it.

    Args:
        viewer: a ``meshcat.Visualizer`` to draw in; default a new one, which starts a local
            ``meshcat-server`` (its URL is :meth:`url`).
        **scene_options: default keyword arguments of :func:`graspin.viewer.scene.build_scene`
            (e.g. ``object=``, ``visual=``, ``slip=False`` for fast updates).

    Example:
        >>> live = LiveView(object=ball)  # doctest: +SKIP
        >>> live.update(grasp, forces)  # doctest: +SKIP
        >>> live.update(grasp_at_new_q, new_forces)  # doctest: +SKIP
    """

    def __init__(self, viewer: meshcat.Visualizer | None = None, **scene_options):
        self._owns_server = viewer is None
        self.viewer = meshcat.Visualizer() if viewer is None else viewer
        self.scene_options = scene_options
        self.scene: Scene | None = None

    def close(self) -> None:
        """Stop the meshcat server this session started (a given viewer is left running)."""
        server = getattr(getattr(self.viewer, "window", None), "server_proc", None)
        if self._owns_server and server is not None:
            server.terminate()
            server.wait(timeout=10)

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def url(self) -> str:
        """The URL of the session's browser page."""
        return self.viewer.url()

    def show(self, scene: Scene) -> None:
        """Replace what the session shows by ``scene``."""
        self.viewer[ROOT].delete()
        for path, geometry, material in meshcat_objects(scene):
            self.viewer[path].set_object(geometry, material)
        self.scene = scene

    def update(self, grasp: Grasp, forces=None, **options) -> Scene:
        """Draw ``grasp`` with ``forces`` (see :func:`graspin.viewer.scene.build_scene`).

        Args:
            grasp: the grasp (a new configuration q is a new :class:`graspin.Grasp`).
            forces: contact forces (nc,) [N, N·m], or None.
            **options: keyword arguments of ``build_scene``, over the session's defaults.

        Returns:
            The scene drawn.
        """
        scene = build_scene(grasp, forces, **{**self.scene_options, **options})
        self.show(scene)
        return scene
