"""Spatial maths: homogeneous transforms, θu rotation vectors, twists and their transforms."""

from visuomotor.spatial.transforms import (
    exp_map,
    homogeneous,
    inverse,
    pose_from_vector,
    pose_to_vector,
    quaternion_wxyz,
    rotation_from_thetau,
    skew,
    thetau_from_rotation,
    twist_transform,
    unskew,
)

__all__ = [
    "exp_map",
    "homogeneous",
    "inverse",
    "pose_from_vector",
    "pose_to_vector",
    "quaternion_wxyz",
    "rotation_from_thetau",
    "skew",
    "thetau_from_rotation",
    "twist_transform",
    "unskew",
]
