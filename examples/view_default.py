"""The bundled default grasp's 3-D view, written as one self-contained HTML file.

Run ``python examples/view_default.py [--out DIR]`` and open ``DIR/default_grasp.html`` in a
browser (it needs no network): the Allegro right hand with its visual meshes, the ball, each
contact's frame, friction cone and force (coloured by the used friction α, Cutkosky & Wright,
Section 2.1), the compliance ellipsoids at O, a ghost of the ball along the softest mode and a
panel with stability, critical load and slip margins. ``graspin view`` does the same from the
command line.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import graspin
from graspin.io.grasp_file import load_grasp_file


def main(argv=None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("."), help="folder for the HTML file")
    args = parser.parse_args(argv)
    spec = load_grasp_file(graspin.default_grasp_path())
    path = graspin.view(
        spec.grasp,
        spec.forces,
        external_wrench=spec.external_wrench,
        object=spec.object,
        path=args.out / "default_grasp.html",
    )
    K = spec.stiffness()
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
    print(f"stable: {K.is_stable}, critical load factor {K.critical_load:.3f} (3.859 expected)")
    print(f"softest eigenvalue {K.eigenvalues[0]:.4f} (0.5621 expected)")
    return path


if __name__ == "__main__":
    main(sys.argv[1:])
