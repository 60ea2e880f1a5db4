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
from graspin.exceptions import (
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
from graspin.quasistatic import QuasiStaticResult, QuasiStaticSolver
from graspin.stiffness import GraspStiffness

__version__ = "0.1.0"

__all__ = [
    "Contact",
    "ContactModel",
    "ConvergenceError",
    "Finger",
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
    "URDFError",
    "UnbalancedForcesError",
    "UnknownNameError",
    "example_hand_path",
    "example_hands",
]
