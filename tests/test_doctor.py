"""``visuomotor doctor``: the checks run here and a failed required check sets the exit code."""

from __future__ import annotations

from visuomotor.cli import main
from visuomotor.doctor import Check, report, run_checks


def test_doctor_checks_pass_on_the_test_machine(capsys) -> None:  # type: ignore[no-untyped-def]
    checks = {c.name: c for c in run_checks()}
    for name in ("python", "mujoco rendering", "opencv", "torch", "stable-baselines3", "fast downward"):
        assert checks[name].status == "ok", checks[name]
    assert main(["doctor"]) == 0
    assert "all required checks passed" in capsys.readouterr().out


def test_doctor_report_fails_only_on_required_checks() -> None:
    text, rc = report([Check("a", "ok", "fine"), Check("extra", "missing", "absent", "pip install x", required=False)])
    assert rc == 0 and "fix: pip install x" in text
    text, rc = report([Check("opencv", "fail", "cv2 lacks calibrateHandEye", "pip install y")])
    assert rc == 1 and "FAIL" in text and "fix: pip install y" in text
