"""A design request: the target and options of a grasp file's ``[design]`` table."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from graspin.design.api import design_joint_stiffness
from graspin.design.result import StiffnessDesign
from graspin.design.target import StiffnessTarget

if TYPE_CHECKING:
    from graspin.grasp import Grasp


@dataclass(frozen=True)
class DesignRequest:
    """What :func:`graspin.design_joint_stiffness` is asked, as a grasp file states it.

    Attributes:
        target: the target stiffness.
        structure: ``diagonal``, ``block`` or ``full``.
        bounds: gain bounds (k_min, k_max), or None for the default.
        method: ``auto``, ``least_squares`` or ``cct``.
    """

    target: StiffnessTarget
    structure: str = "diagonal"
    bounds: tuple[float, float] | None = None
    method: str = "auto"

    def run(
        self,
        grasp: Grasp,
        forces: np.ndarray | None = None,
        external_wrench: np.ndarray | None = None,
    ) -> StiffnessDesign:
        """The design for ``grasp`` at ``forces`` (balancing ``external_wrench``)."""
        return design_joint_stiffness(
            grasp,
            self.target,
            forces,
            structure=self.structure,
            bounds=self.bounds,
            method=self.method,
            external_wrench=external_wrench,
        )
