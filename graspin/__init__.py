"""graspin: grasp stiffness, stability and internal forces for multi-finger hands from URDF."""

from graspin.catalog import example_hand_path, example_hands
from graspin.contact import Contact
from graspin.contact_models import (
    ContactModel,
    PlanarContact,
    PointContact,
    RollingContact,
    SoftCurvedContact,
    SoftFinger,
)
from graspin.contact_finder import FoundContact, find_contacts
from graspin.exceptions import (
    ContactGapError,
    ConvergenceError,
    GraspinError,
    GraspinWarning,
    InfeasibleError,
    InvalidInputError,
    SingularGraspError,
    UnbalancedForcesError,
    UnknownNameError,
    URDFError,
)
from graspin.grasp import Grasp
from graspin.hand import Finger, Hand
from graspin.objects import Box, Capsule, Cylinder, Sphere
from graspin.quasistatic import QuasiStaticResult, QuasiStaticSolver
from graspin.soft_pad import SoftPad, series_compliance
from graspin.stiffness import GraspStiffness

__version__ = "0.1.0"

__all__ = [
    "Box",
    "Capsule",
    "Contact",
    "ContactGapError",
    "ContactModel",
    "ConvergenceError",
    "Cylinder",
    "Finger",
    "FoundContact",
    "Grasp",
    "GraspStiffness",
    "GraspinError",
    "GraspinWarning",
    "Hand",
    "InfeasibleError",
    "InvalidInputError",
    "PlanarContact",
    "PointContact",
    "QuasiStaticResult",
    "QuasiStaticSolver",
    "RollingContact",
    "SingularGraspError",
    "SoftCurvedContact",
    "SoftFinger",
    "SoftPad",
    "Sphere",
    "URDFError",
    "UnbalancedForcesError",
    "UnknownNameError",
    "example_hand_path",
    "example_hands",
    "find_contacts",
    "series_compliance",
]
