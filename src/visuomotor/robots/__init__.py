"""Serial robot-arm kinematics (DH / modified DH chains) and manufacturers' models."""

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
