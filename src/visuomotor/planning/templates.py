r"""Step templates: thesis Table 5.1 as data (``table51.yaml``), validated.

A template is one row of the table — its number, name, automation level (``M`` manual, ``S-At``
semi-autonomous, ``At`` autonomous) — and the actions that carry it out. An action names a skill (or ``manual``)
and a *selector* of targets in the pack model (component types, fastener kinds, in a stack or not), so the plan
of a pack follows from its description (:func:`visuomotor.planning.plan.build_plan`).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

Level = Literal["M", "S-At", "At"]
LEVELS: tuple[str, ...] = ("M", "S-At", "At")
#: the actions a template can use: the cell's skills and the operator's hands
ACTIONS: tuple[str, ...] = ("unbolt", "remove_part", "sort", "cut", "manual")


class TemplateError(ValueError):
    """An invalid template file; the message names the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class FastenerSelector(_Strict):
    of: list[str] = Field(min_length=1)  # types of the components they hold
    kind: list[Literal["bolt", "nut", "screw", "clip", "connector"]] | None = None
    stack: Literal["any", "none"] | None = None  # in a module stack, outside one, or either (None)


class ComponentSelector(_Strict):
    type: list[str] = Field(min_length=1)
    stack: Literal["any", "none"] | None = None


class ActionTemplate(_Strict):
    skill: Literal["unbolt", "remove_part", "sort", "cut", "manual"]
    fasteners: FastenerSelector | None = None
    components: ComponentSelector | None = None
    assist: Literal["stage"] | None = None
    expected_s: float = Field(40.0, gt=0, le=3600)
    manual_s: float = Field(60.0, gt=0, le=3600)
    force_limit_n: float = Field(40.0, gt=0, le=500)

    @model_validator(mode="after")
    def _one(self) -> "ActionTemplate":
        if (self.fasteners is None) == (self.components is None):
            raise ValueError("an action selects either fasteners or components (exactly one)")
        if self.skill == "unbolt" and self.fasteners is None:
            raise ValueError("skill unbolt acts on fasteners: give a 'fasteners' selector")
        if self.skill in ("remove_part", "sort", "cut") and self.components is None:
            raise ValueError(f"skill {self.skill} acts on components: give a 'components' selector")
        return self


class StepTemplate(_Strict):
    step: int = Field(ge=1, le=999)
    name: str
    group: str = ""
    level: Level
    goal: Literal["modules", "cells"] = "modules"
    after_children: bool = False
    actions: list[ActionTemplate] = Field(min_length=1)


class TemplateSet(_Strict):
    thesis_counts: dict[str, int] = Field(default_factory=dict)
    steps: list[StepTemplate] = Field(min_length=1)

    @model_validator(mode="after")
    def _unique(self) -> "TemplateSet":
        seen = [s.step for s in self.steps]
        dup = sorted({s for s in seen if seen.count(s) > 1})
        if dup:
            raise ValueError(f"steps: step numbers must be unique, repeated: {dup}")
        return self


def load_templates(path: str | Path | None = None) -> TemplateSet:
    """The shipped Table 5.1 templates, or a user's file of the same schema."""
    if path is None:
        text = resources.files("visuomotor.planning").joinpath("table51.yaml").read_text()
        where = "table51.yaml"
    else:
        p = Path(path)
        if not p.is_file():
            raise TemplateError(f"template file {str(p)!r} not found")
        text, where = p.read_text(), str(p)
    try:
        data = yaml.safe_load(text)
        return TemplateSet.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(x) for x in err["loc"])
        raise TemplateError(f"{where}: {loc}: {err['msg']}") from None
    except yaml.YAMLError as exc:
        raise TemplateError(f"{where}: not valid YAML ({exc})") from None
