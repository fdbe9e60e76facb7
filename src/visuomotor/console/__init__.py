"""The operator console: a web page on 127.0.0.1 with the cell's camera views, the plan, the flagged step, live
force/torque and takeover controls (keyboard, browser gamepad, clutch, done/abort) — thesis §5.5, §6.3."""
