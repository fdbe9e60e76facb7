r"""Visual features and their interaction matrices (ViSP conventions).

Every interaction matrix ``L`` satisfies ``ṡ = L v_c`` with ``v_c = (v, ω)`` the camera twist expressed in the
*current* camera frame; errors are ``e = s − s*``.
"""

from visuomotor.features.depth import log_depth_interaction
from visuomotor.features.point import check_points, point_interaction
from visuomotor.features.thetau import L_omega, thetau_interaction
from visuomotor.features.translation import translation_interaction

__all__ = [
    "L_omega",
    "check_points",
    "log_depth_interaction",
    "point_interaction",
    "thetau_interaction",
    "translation_interaction",
]
