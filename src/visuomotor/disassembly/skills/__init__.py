"""Disassembly skills: each a class with a typed config whose ``run`` returns an :class:`Outcome`."""

from visuomotor.disassembly.skills.base import SKILLS, Context, Skill, SkillConfig, SkillFailure
from visuomotor.disassembly.skills.cut import Cut, CutConfig
from visuomotor.disassembly.skills.remove_part import RemovePart, RemovePartConfig
from visuomotor.disassembly.skills.sort import Sort, SortConfig
from visuomotor.disassembly.skills.unbolt import Unbolt, UnboltConfig

__all__ = ["SKILLS", "Context", "Cut", "CutConfig", "RemovePart", "RemovePartConfig", "Skill", "SkillConfig", "SkillFailure", "Sort",
           "SortConfig", "Unbolt", "UnboltConfig"]
