"""From a camera twist to joint velocities: damped inverses, null-space tasks, joint limits."""

from visuomotor.kinematics.dls import DAMPING_MODES, damped_pinv
from visuomotor.kinematics.limits import enforce_joint_limits, scale_joint_velocity
from visuomotor.kinematics.nullspace import dls_projector, exact_projector, leakage

__all__ = [
    "DAMPING_MODES",
    "damped_pinv",
    "dls_projector",
    "enforce_joint_limits",
    "exact_projector",
    "leakage",
    "scale_joint_velocity",
]
