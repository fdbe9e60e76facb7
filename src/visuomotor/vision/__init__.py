"""Vision: pose estimation from image points (rendered-image detection arrives with the MuJoCo scenes)."""

from visuomotor.vision.planar_pose import PoseEstimationError, estimate_pose, homography_pose, refine_pose

__all__ = ["PoseEstimationError", "estimate_pose", "homography_pose", "refine_pose"]
