"""Serial robot-arm kinematics (DH / modified DH chains) and manufacturers' models."""

from visuomotor.robots.dynamics import (
    LinkInertia,
    MassModel,
    cartesian_mass_matrix,
    fzi_inertia,
    iiwa14_inertia,
    mass_matrix,
)
from visuomotor.robots.models import ROBOTS, get_robot, iiwa14_r820, panda, ur10e
from visuomotor.robots.serial import (
    MANIPULABILITY_EPS,
    KinematicState,
    SerialChain,
    kinematic_hessian,
    manipulability_and_gradient_from_jacobian,
    manipulability_from_jacobian,
    manipulability_gradient_from_jacobian,
)

__all__ = [
    "MANIPULABILITY_EPS",
    "LinkInertia",
    "MassModel",
    "cartesian_mass_matrix",
    "fzi_inertia",
    "iiwa14_inertia",
    "mass_matrix",
    "ROBOTS",
    "KinematicState",
    "SerialChain",
    "get_robot",
    "iiwa14_r820",
    "kinematic_hessian",
    "manipulability_and_gradient_from_jacobian",
    "manipulability_from_jacobian",
    "manipulability_gradient_from_jacobian",
    "panda",
    "ur10e",
]
