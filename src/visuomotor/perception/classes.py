"""The object classes the detector learns, and which pack items make up each instance (thesis Table 5.3 plus
fasteners and connectors).

The thesis' YOLOv3 detector knows five classes: module, back stack, BMS board, terminal cover and bus bar. We add
the fasteners (bolt or nut, one class: from a camera above the pack a hexagon head and a nut look alike) and the
connectors. An *instance* is what a person would draw one box around:

* ``module`` — a module with its cover (and its cells once the cover is off);
* ``stack`` — a whole module stack (the thesis' "back stack"): its modules, their covers and cells, its frame and
  end plate;
* ``bms_board`` — the battery controller (the Leaf's "Li-ion battery controller", the thesis' BMS board);
* ``terminal_cover``, ``bus_bar`` — one component each;
* ``bolt_nut`` — a bolt, nut or screw head; ``connector`` — a connector.

Every other component (cases, covers, frames, heaters, …) is background for the detector.
"""

from __future__ import annotations

from dataclasses import dataclass

from visuomotor.disassembly.pack import PackModel

CLASSES: tuple[str, ...] = ("module", "stack", "bms_board", "terminal_cover", "bus_bar", "bolt_nut", "connector")
#: COCO category ids (1-based; 0 is the background of torchvision's detectors)
CATEGORY_ID: dict[str, int] = {c: i + 1 for i, c in enumerate(CLASSES)}
#: thesis Table 5.3: AP@0.5 (%) of the YOLOv3 detector, for the classes it had
THESIS_AP50: dict[str, float] = {"module": 63.97, "stack": 88.89, "bms_board": 66.67, "terminal_cover": 50.0,
                                 "bus_bar": 47.28}

_COMPONENT_CLASS = {"module": "module", "controller": "bms_board", "terminal_cover": "terminal_cover",
                    "bus_bar": "bus_bar"}
_FASTENER_CLASS = {"bolt": "bolt_nut", "nut": "bolt_nut", "screw": "bolt_nut", "connector": "connector"}


@dataclass(frozen=True)
class Instance:
    """One thing to detect: its id (a pack item's, or a stack's), class, the pack item whose pose is its pose,
    and every pack item whose pixels belong to it."""

    id: str
    cls: str
    pose_item: str
    members: tuple[str, ...]


def check_class(name: str) -> str:
    if name not in CATEGORY_ID:
        raise ValueError(f"unknown class {name!r}; classes: {', '.join(CLASSES)}")
    return name


def instances(pack: PackModel) -> list[Instance]:
    """Every detectable instance of ``pack`` (whatever the disassembly stage: the renderer decides what is seen)."""
    out: list[Instance] = []
    children: dict[str, list[str]] = {}
    for c in pack.components.values():
        if c.parent is not None:
            children.setdefault(c.parent, []).append(c.id)

    def with_children(cid: str) -> list[str]:
        items = [cid]
        for k in children.get(cid, []):
            if pack.components[k].type in ("module_cover", "cell"):
                items += with_children(k)
        return items

    for c in pack.components.values():
        cls = _COMPONENT_CLASS.get(c.type)
        if cls is None:
            continue
        members = with_children(c.id) if c.type == "module" else [c.id]
        out.append(Instance(c.id, cls, c.id, tuple(members)))
    for s in pack.stacks.values():
        members = []
        for m in s.modules:
            members += with_children(m)
        members += [x for x in (s.frame, s.end_plate) if x in pack.components]
        out.append(Instance(f"stack:{s.id}", "stack", s.frame if s.frame in pack.components else s.modules[0],
                            tuple(members)))
    for f in pack.fasteners.values():
        cls = _FASTENER_CLASS.get(f.kind)
        if cls is not None:
            out.append(Instance(f.id, cls, f.id, (f.id,)))
    return out
