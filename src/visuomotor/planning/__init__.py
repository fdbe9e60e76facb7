"""Disassembly planning and execution (thesis §5.1, §6.3): plan graph, allocation, re-planning, behaviour tree."""
