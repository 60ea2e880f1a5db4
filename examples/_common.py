"""What the worked-example scripts share: the --out option, optional matplotlib, claim lines.

Not part of graspin: the scripts import it from their own folder (``python examples/x.py`` puts
that folder on ``sys.path``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

DEFAULT_OUT = Path(__file__).parent / "figures"


def parse_args(argv, description: str) -> argparse.Namespace:
    """The scripts' command line: ``--out DIR`` for the figures (default examples/figures/)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder for the PNG figures")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    return parser.parse_args(argv)


def pyplot(args):
    """matplotlib.pyplot with the non-interactive Agg backend, or None (one line printed)."""
    if args.no_plots:
        print("plots skipped (--no-plots)")
        return None
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: plots skipped (pip install 'graspin[plot]')")
        return None
    args.out.mkdir(parents=True, exist_ok=True)
    return plt


def save(plt, fig, args, name: str) -> Path:
    """Write ``fig`` as ``args.out/name`` and close it."""
    path = args.out / name
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    print(f"wrote {path}")
    return path


class Claims:
    """Cutkosky & Wright's claims checked by a script: printed as decided, kept for tests."""

    def __init__(self):
        self.results: dict[str, bool] = {}

    def check(self, text: str, holds: bool) -> bool:
        """Record and print whether the claim ``text`` holds."""
        self.results[text] = bool(holds)
        print(f"  [{'holds' if holds else 'DOES NOT HOLD'}] {text}")
        return bool(holds)


def two_fingers(w, rf, ka, kb, kc, model):
    """The paper's two planar fingers squeezing a rectangle of width ``w`` [m] (tips on x = ∓w/2).

    Joint springs k_a, k_b [N/m] and k_c [N·m/rad] on both fingers, fingertip ``model``, O at
    the rectangle's centre.
    """
    from graspin.contacts.contact import Contact
    from graspin.grasp import Grasp
    from graspin.hands.hand import Hand
    from graspin.hands.synthetic import planar_two_finger_urdf

    hand = Hand.from_xml(planar_two_finger_urdf(w, rf))
    contacts = [
        Contact(f"{side}_tip", [sign * w / 2, 0, 0], [sign, 0, 0], model)
        for side, sign in (("left", -1.0), ("right", 1.0))
    ]
    return Grasp(
        hand, hand.neutral(), contacts, joint_stiffness=[ka, kb, kc] * 2, object_origin=[0, 0, 0]
    )


def squeeze(grasp, f: float):
    """Every contact presses with f [N] along its normal (pressing: negative n component)."""
    import numpy as np

    forces = np.zeros(grasp.nc)
    for s in grasp.slices:
        forces[s.start + 2] = -f
    return forces
