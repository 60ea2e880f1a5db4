"""A live 3-D view in meshcat, redrawn as the forces and the configuration change.

Run ``python examples/view_live.py`` and open the printed URL (a local meshcat server, no
network needed). The default grasp's ball gets heavier (the contact forces scale with its
weight, so the used friction α stays and the geometric stiffness grows), then the thumb's last
joint bends, its contact moving with its link (no forces: the structural stiffness). In a
notebook, ``live.viewer.jupyter_cell()`` shows the same session in a cell.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import pinocchio as pin

import graspin
from graspin.io.grasp_file import load_grasp_file
from graspin.viewer.live import LiveView


def moved_contacts(grasp, q):
    """The grasp's contacts carried by their links from grasp.q to q."""
    model, data = grasp.hand.model, grasp.hand.model.createData()
    pin.framesForwardKinematics(model, data, grasp.q)
    before = {c.link: data.oMf[grasp.hand.link_frame_id(c.link)].copy() for c in grasp.contacts}
    pin.framesForwardKinematics(model, data, q)
    contacts = []
    for c in grasp.contacts:
        motion = data.oMf[grasp.hand.link_frame_id(c.link)] * before[c.link].inverse()
        point = motion.act(np.asarray(c.point))
        normal = motion.rotation @ c.normal
        contacts.append(graspin.Contact(c.link, point, normal, c.model))
    return contacts


def main(argv=None, viewer=None, pause: float = 0.3) -> list:
    spec = load_grasp_file(graspin.default_grasp_path())
    live = LiveView(viewer, object=spec.object, slip=False)  # slip margins: the HTML file's
    print(f"meshcat: {live.url()}" if viewer is None else "meshcat: the given viewer")
    scenes = []
    for weight in (1.0, 2.0, 4.0):  # the ball's weight, times the file's
        scenes.append(
            live.update(
                spec.grasp, weight * spec.forces, external_wrench=weight * spec.external_wrench
            )
        )
        time.sleep(pause)
    g = spec.grasp
    thumb = g.hand.model.joints[g.hand.joint_id("joint_15.0")].idx_q
    for bend in (0.05, 0.1, 0.15):
        q = np.array(g.q)
        q[thumb] += bend
        grasp = graspin.Grasp(g.hand, q, moved_contacts(g, q), joint_stiffness=g.joint_stiffness)
        scenes.append(live.update(grasp))
        time.sleep(pause)
    print(f"{len(scenes)} scenes drawn; force arrows 1 N = {1000 * scenes[0].force_scale:.3g} mm")
    return scenes


if __name__ == "__main__":
    main(sys.argv[1:])
