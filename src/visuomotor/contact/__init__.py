"""Contact-rich manipulation (thesis ch. 4): workpiece surfaces, a 50 Hz-stable quasi-static contact model,
rewards and domain randomization, classical baselines (hybrid force/position, admittance, FDM, LBMPC),
demonstration storage and demonstration-bounded workspaces."""

from visuomotor.contact.domain import CASE_STUDIES, FRICTION, STIFFNESS, LinearCurriculum, ParameterRange
from visuomotor.contact.fdm import FDMConfig, FDMController, fdm_h, fdm_l
from visuomotor.contact.quasistatic import ContactParams, ContactResult, QuasiStaticContact
from visuomotor.contact.rewards import REWARD_PRESETS, RewardWeights, reward_weights
from visuomotor.contact.surface import HeightmapSurface, PlanarSurface, random_heightmap
from visuomotor.contact.workspace import AlphaShapeWorkspace, ConvexHullWorkspace, Workspace, boundary

__all__ = [
    "CASE_STUDIES", "FRICTION", "REWARD_PRESETS", "STIFFNESS", "AlphaShapeWorkspace", "ContactParams", "ContactResult",
    "ConvexHullWorkspace", "FDMConfig", "FDMController", "HeightmapSurface", "LinearCurriculum", "ParameterRange",
    "PlanarSurface", "QuasiStaticContact", "RewardWeights", "Workspace", "boundary", "fdm_h", "fdm_l",
    "random_heightmap", "reward_weights",
]
