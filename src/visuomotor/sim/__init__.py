"""Closed-loop simulation: the kinematic servo loop and its metrics, the MuJoCo scenes (rendered tag, calibration
views) and the dynamic arm backend."""
