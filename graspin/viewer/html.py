"""The scene as one self-contained HTML file: plotly's JavaScript embedded, no network needed.

plotly (``include_plotlyjs=True``) draws every part as a ``Mesh3d`` trace that the user turns,
zooms and hovers over; its legend toggles the parts by kind; a side panel lists the numbers
(stability, critical load, softest eigenvalue, used friction, slip margins) and the scales.
The file also holds the scene's summary as JSON (``<script id="graspin-scene">``): the kinds
and names of its parts, the scales and the panel, for scripts and tests.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np
import plotly.graph_objects as go

from graspin.viewer.scene import Mesh, Scene

__all__ = ["scene_figure", "scene_html", "write_html"]

#: Legend label of each kind of part.
KIND_LABELS = {
    "hand": "hand",
    "object": "object",
    "ghost": "softest mode (ghost)",
    "cone": "friction cones",
    "tip": "fingertips",
    "pad": "soft pads",
    "ellipsoid": "compliance ellipsoids",
    "rigid": "rigid directions",
    "free": "free directions",
    "force": "contact forces",
    "axes": "object frame O (x, y, z)",
    "frame": "contact frames (l, m, n)",
}


def scene_figure(scene: Scene) -> go.Figure:
    """The plotly figure of a scene: one ``Mesh3d`` trace per part, grouped by kind."""
    traces = []
    seen: set[str] = set()
    parts = [(m, m.kind) for m in scene.meshes]
    parts += [(a.mesh(), a.kind) for a in scene.arrows]
    parts += [(e.mesh(), "ellipsoid") for e in scene.ellipsoids]
    for mesh, kind in parts:
        traces.append(_trace(mesh, kind, first=kind not in seen))
        seen.add(kind)
    fig = go.Figure(traces)
    fig.update_layout(
        title={"text": html.escape(scene.title), "x": 0.02},
        scene={
            "aspectmode": "data",
            **{f"{axis}axis": {"title": f"{axis} [m]", "showbackground": False} for axis in "xyz"},
            # eye in units of the scene box, looking at its centre
            "camera": {
                "eye": dict(zip("xyz", (1.7 * scene.view_direction).tolist())),
                "up": {"x": 0, "y": 0, "z": 1},
            },
        },
        legend={"itemsizing": "constant", "x": 0.0, "y": 0.95},
        margin={"l": 0, "r": 0, "t": 40, "b": 0},
        paper_bgcolor="white",
    )
    return fig


def _trace(mesh: Mesh, kind: str, *, first: bool) -> go.Mesh3d:
    # float32 halves the file: 0.1 µm resolution at 1 m is far below what a screen shows
    v = np.asarray(mesh.vertices, dtype=np.float32)
    t = np.asarray(mesh.faces, dtype=np.int32)
    return go.Mesh3d(
        x=v[:, 0],
        y=v[:, 1],
        z=v[:, 2],
        i=t[:, 0],
        j=t[:, 1],
        k=t[:, 2],
        color=mesh.color,
        opacity=mesh.opacity,
        name=KIND_LABELS.get(kind, kind),
        legendgroup=kind,
        showlegend=first,
        hovertext=mesh.text or mesh.name,
        hoverinfo="text",
        flatshading=kind == "hand",
        lighting={"ambient": 0.75, "diffuse": 0.6, "specular": 0.1},
    )


def scene_html(scene: Scene) -> str:
    """The scene as a complete HTML page (str) that needs no network."""
    figure = scene_figure(scene).to_html(
        include_plotlyjs=True,  # embedded: the file works offline and from a mail attachment
        full_html=False,
        div_id="graspin-view",
        default_width="100%",
        default_height="100%",
        config={"displaylogo": False, "responsive": True},
    )
    rows = "\n".join(
        f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in scene.panel
    )
    legend = "\n".join(
        f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in scene.legend
    )
    summary = {
        "title": scene.title,
        "kinds": sorted(scene.kinds() | ({"ellipsoid"} if scene.ellipsoids else set())),
        "meshes": [m.name for m in scene.meshes],
        "arrows": [a.name for a in scene.arrows],
        "ellipsoids": [e.name for e in scene.ellipsoids],
        "force_scale": scene.force_scale,
        "alphas": list(scene.alphas),
        "size": scene.size,
        "panel": [list(p) for p in scene.panel],
        "legend": [list(p) for p in scene.legend],
    }
    # "</" cannot close the script element once escaped as "<\/"
    data = json.dumps(summary).replace("</", "<\\/")
    return _PAGE.format(
        title=html.escape(scene.title), figure=figure, rows=rows, legend=legend, data=data
    )


def write_html(scene: Scene, path: str | Path) -> Path:
    """Write :func:`scene_html` to ``path`` (UTF-8) and return the path."""
    path = Path(path)
    path.write_text(scene_html(scene), encoding="utf-8")
    return path


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<style>
html, body {{ margin: 0; height: 100%; font-family: sans-serif; }}
#graspin-plot {{ position: fixed; left: 0; top: 0; bottom: 0; right: 25em; }}
#graspin-panel {{ position: fixed; right: 0; top: 0; bottom: 0; width: 23em; overflow-y: auto;
  padding: 0 1em; font-size: 12px; border-left: 1px solid #ccc; background: #fafafa; }}
#graspin-panel th {{ text-align: left; font-weight: normal; color: #555; padding-right: 1em; }}
#graspin-panel td {{ font-family: monospace; }}
#graspin-panel h2 {{ font-size: 14px; margin: 0.8em 0 0.3em; }}
</style>
</head>
<body>
<div id="graspin-plot">
{figure}
</div>
<aside id="graspin-panel">
<h2>The grasp</h2>
<table>
{rows}
</table>
<h2>Scales</h2>
<table>
{legend}
</table>
</aside>
<script type="application/json" id="graspin-scene">{data}</script>
</body>
</html>
"""
