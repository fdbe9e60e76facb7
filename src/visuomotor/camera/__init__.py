"""Pinhole cameras with ViSP (kud/kdu) or OpenCV distortion, projection and miscalibration."""

from visuomotor.camera.pinhole import Distortion, PinholeCamera, project_points

__all__ = ["Distortion", "PinholeCamera", "project_points"]
