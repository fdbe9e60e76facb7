"""Visual-servoing control laws (features + desired features + gain → camera twist), one per module."""

from __future__ import annotations

from typing import Any

from visuomotor.servo.base import ControlLaw, FeaturesUnavailable, Measurement, Servo, ServoOutput
from visuomotor.servo.gain import AdaptiveGain, ConstantGain
from visuomotor.servo.hdvs import HDVS
from visuomotor.servo.hvs import HVS
from visuomotor.servo.ibvs import IBVS
from visuomotor.servo.partitioned import PartitionedIBVS
from visuomotor.servo.pbvs import PBVS

#: method names accepted by scenario files and the CLI
METHODS: tuple[str, ...] = (
    "ibvs", "pbvs", "hvs", "hdvs", "partitioned", "hdvs_as_coded", "hdvs_as_coded_dhvs", "hdvs_nn",
)
#: laws provided by higher layers, imported by name only when requested (the servo layer never depends on them)
_PLUGINS = {"hdvs_nn": ("visuomotor.learn.hdvs_nn", "HDVSNN")}


def make_law(method: str, interaction: str = "current", **options: Any) -> ControlLaw:
    """Build a control law by name (see :data:`METHODS`). ``interaction`` applies to image-based laws."""
    if method == "ibvs":
        return IBVS(interaction=interaction, **options)  # type: ignore[arg-type]
    if method == "pbvs":
        return PBVS(**options)
    if method == "hvs":
        return HVS(**options)
    if method == "hdvs":
        return HDVS(interaction=interaction, **options)  # type: ignore[arg-type]
    if method in ("hdvs_as_coded", "hdvs_as_coded_dhvs"):
        return HDVS(interaction=interaction, variant=method[5:], **options)  # type: ignore[arg-type]
    if method == "partitioned":
        return PartitionedIBVS(interaction=interaction, **options)  # type: ignore[arg-type]
    if method in _PLUGINS:
        import importlib

        module, cls = _PLUGINS[method]
        return getattr(importlib.import_module(module), cls)(**options)  # type: ignore[no-any-return]
    raise ValueError(f"method must be one of {METHODS}, got {method!r}")


__all__ = [
    "METHODS",
    "AdaptiveGain",
    "ConstantGain",
    "ControlLaw",
    "FeaturesUnavailable",
    "HDVS",
    "HVS",
    "IBVS",
    "Measurement",
    "PBVS",
    "PartitionedIBVS",
    "Servo",
    "ServoOutput",
    "make_law",
]
