"""``visuomotor doctor``: check what the toolkit needs on this machine, and say how to fix what is missing.

Each check returns a :class:`Check` (name, status ``ok`` / ``fail`` / ``missing``, detail, fix). Required checks
failing make the command exit 1; optional extras that are absent are reported as ``missing`` with the install
line and do not fail it.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import shutil
import sys
from dataclasses import dataclass
from typing import Callable

TORCH_PIN = "2.13.0"


@dataclass(frozen=True)
class Check:
    name: str
    status: str  # "ok" | "fail" | "missing"
    detail: str
    fix: str = ""
    required: bool = True


def _python() -> Check:
    ok = sys.version_info[:2] == (3, 11)
    return Check("python", "ok" if ok else "fail", sys.version.split()[0],
                 "" if ok else "visuomotor supports Python 3.11 (pyproject: >=3.11,<3.12)")


def _mujoco_render() -> Check:
    backend = os.environ.get("MUJOCO_GL", "")
    fix = ("export MUJOCO_GL=egl (headless; Debian: apt-get install libegl1 libgl1-mesa-dri) "
           "or MUJOCO_GL=osmesa (apt-get install libosmesa6)")
    try:
        import mujoco
    except ImportError as exc:
        return Check("mujoco", "fail", f"import failed: {exc}", "pip install 'mujoco>=3.1'")
    try:
        model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
        with mujoco.Renderer(model, 8, 8) as r:
            r.update_scene(mujoco.MjData(model))
            r.render()
    except Exception as exc:  # any GL failure is the finding
        return Check("mujoco rendering", "fail", f"MUJOCO_GL={backend or '(unset)'}: {type(exc).__name__}: {exc}", fix)
    return Check("mujoco rendering", "ok",
                 f"mujoco {mujoco.__version__}, MUJOCO_GL={backend or '(unset)'}, offscreen render works")


def _opencv() -> Check:
    try:
        import cv2
    except ImportError as exc:
        return Check("opencv", "fail", f"import failed: {exc}", "pip install 'opencv-python-headless!=5.0.0.93'")
    missing = [f for f in ("calibrateHandEye", "calibrateCamera", "solvePnP") if not hasattr(cv2, f)]
    if missing:
        return Check("opencv", "fail", f"cv2 {cv2.__version__} lacks {', '.join(missing)}",
                     "pip install 'opencv-python-headless!=5.0.0.93' (5.0.0.93's Python build has no calibrateHandEye)")
    return Check("opencv", "ok", f"cv2 {cv2.__version__} with calibrateHandEye")


def _torch() -> Check:
    try:
        import torch
    except ImportError as exc:
        return Check("torch", "fail", f"import failed: {exc}", f"pip install torch=={TORCH_PIN}")
    v = torch.__version__.split("+")[0]
    if v != TORCH_PIN:
        return Check("torch", "fail", f"torch {torch.__version__}", f"pip install torch=={TORCH_PIN} (the tested pin)")
    return Check("torch", "ok", f"torch {torch.__version__}, {torch.get_num_threads()} threads")


def _module(name: str, label: str, fix: str, required: bool) -> Callable[[], Check]:
    def check() -> Check:
        if importlib.util.find_spec(name) is None:
            return Check(label, "fail" if required else "missing", "not installed", fix, required)
        try:
            mod = importlib.import_module(name)
        except Exception as exc:
            return Check(label, "fail", f"import failed: {type(exc).__name__}: {exc}", fix, required)
        return Check(label, "ok", f"{name} {getattr(mod, '__version__', '')}".strip(), "", required)
    return check


def _planner() -> Check:
    try:
        from unified_planning.shortcuts import get_environment

        names = get_environment().factory.engines
    except Exception as exc:
        return Check("fast downward", "fail", f"unified-planning: {exc}", "pip install up-fast-downward==1.0.0")
    ok = "fast-downward" in names
    return Check("fast downward", "ok" if ok else "fail", "engine registered" if ok else f"engines: {names}",
                 "" if ok else "pip install up-fast-downward==1.0.0 (planner binary in the wheel)")


def _chromium() -> Check:
    path = next((p for p in (shutil.which("chromium"), shutil.which("chromium-browser")) if p), None)
    return Check("chromium (browser test)", "ok" if path else "missing", path or "not on PATH",
                 "" if path else "apt-get install chromium (only the console's browser test needs it)", False)


CHECKS: tuple[Callable[[], Check], ...] = (
    _python, _mujoco_render, _opencv, _torch,
    _module("stable_baselines3", "stable-baselines3", "pip install 'stable-baselines3>=2.7,<3'", True),
    _module("pycocotools", "pycocotools", "pip install 'pycocotools>=2.0.8'", True),
    _planner,
    _module("ray", "extra [ray]", "pip install 'visuomotor[ray]'", False),
    _module("pyspacemouse", "extra [teleop]", "pip install 'visuomotor[teleop]'", False),
    _module("sbx", "extra [sbx]", "pip install 'visuomotor[sbx]' (the JAX backend of bench rl-throughput)", False),
    _module("tensorboard", "extra [tensorboard]", "pip install 'visuomotor[tensorboard]'", False),
    _module("playwright", "extra [test]: playwright", "pip install 'visuomotor[test]'", False),
    _chromium,
)


def run_checks() -> list[Check]:
    """Every check, in order."""
    return [c() for c in CHECKS]


def report(checks: list[Check]) -> tuple[str, int]:
    """Text for the terminal and the exit code (1 when a required check failed)."""
    lines = []
    for c in checks:
        mark = {"ok": "ok     ", "fail": "FAIL   ", "missing": "missing"}[c.status]
        lines.append(f"{mark} {c.name}: {c.detail}")
        if c.fix and c.status != "ok":
            lines.append(f"        fix: {c.fix}")
    bad = [c for c in checks if c.status == "fail" and c.required]
    lines.append(f"{len(bad)} required check(s) failed" if bad else "all required checks passed")
    return "\n".join(lines), 1 if bad else 0
