"""Robotic disassembly of EV battery packs: pack models as data, the simulated cell, tools and skills."""
