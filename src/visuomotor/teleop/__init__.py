"""Teleoperation: master devices, master→slave mappings, a simulated human operator, sessions that drive an arm
of the disassembly cell, and demonstration recording (thesis §5.5, §4.5)."""
