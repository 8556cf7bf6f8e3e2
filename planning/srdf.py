"""SRDF reading: planning groups, named states and disabled collision pairs, as the file writes them.

A group is kept in the forms the SRDF uses (``<joint>``, ``<chain>``, ``<link>`` and nested ``<group>``
entries); turning a group into the joints of a robot needs the URDF's tree, which ``planning.robot`` does.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from planning.errors import PlanningError

__all__ = ["SrdfGroup", "SrdfInfo"]


@dataclass(frozen=True)
class SrdfGroup:
    """One ``<group>`` of an SRDF, its entries in file order.

    Attributes:
        name: the group's name.
        joints: names of its ``<joint>`` entries (fixed joints of the URDF included, as SRDFs often list them).
        chains: its ``<chain>`` entries as (base link, tip link) pairs.
        links: names of its ``<link>`` entries (each stands for the joint that moves that link).
        subgroups: names of its nested ``<group>`` entries.
    """

    name: str
    joints: tuple[str, ...] = ()
    chains: tuple[tuple[str, str], ...] = ()
    links: tuple[str, ...] = ()
    subgroups: tuple[str, ...] = ()


@dataclass(frozen=True)
class SrdfInfo:
    """What the planning library reads from an SRDF.

    Attributes:
        groups: the planning groups by name, in file order.
        states: the named states (``<group_state>``) by name, in file order: joint name -> its value(s) as
            written (rad or m; one number for a revolute or prismatic joint, several for a floating base).
        state_groups: the group each named state is written for ("" when the file names none).
        disabled_pairs: link pairs whose collisions are not checked.
        path: the file read (None for an empty description).
    """

    groups: dict[str, SrdfGroup] = field(default_factory=dict)
    states: dict[str, dict[str, tuple[float, ...]]] = field(default_factory=dict)
    state_groups: dict[str, str] = field(default_factory=dict)
    disabled_pairs: list[tuple[str, str]] = field(default_factory=list)
    path: Path | None = None

    @classmethod
    def read(cls, path: str | Path) -> SrdfInfo:
        """Read an SRDF file.

        Raises:
            PlanningError: the file is missing, is not XML, or an entry lacks the attribute it needs.
        """
        path = Path(path)
        if not path.is_file():
            raise PlanningError(f"SRDF file not found: {path}")
        try:
            root = ET.parse(path).getroot()
        except ET.ParseError as exc:
            raise PlanningError(f"{path}: not valid XML ({exc})") from exc

        def attribute(element: ET.Element, name: str) -> str:
            value = element.get(name)
            if not value:
                raise PlanningError(f"{path}: a <{element.tag}> entry has no '{name}' attribute")
            return value

        groups: dict[str, SrdfGroup] = {}
        for g in root.findall("group"):
            name = attribute(g, "name")
            groups[name] = SrdfGroup(
                name=name,
                joints=tuple(attribute(j, "name") for j in g.findall("joint")),
                chains=tuple((attribute(c, "base_link"), attribute(c, "tip_link")) for c in g.findall("chain")),
                links=tuple(attribute(k, "name") for k in g.findall("link")),
                subgroups=tuple(attribute(s, "name") for s in g.findall("group")),
            )
        states: dict[str, dict[str, tuple[float, ...]]] = {}
        state_groups: dict[str, str] = {}
        for s in root.findall("group_state"):
            name = attribute(s, "name")
            values: dict[str, tuple[float, ...]] = {}
            for j in s.findall("joint"):
                text = attribute(j, "value")
                try:
                    values[attribute(j, "name")] = tuple(float(x) for x in text.split())
                except ValueError as exc:
                    raise PlanningError(f"{path}: state '{name}': joint value {text!r} is not a number") from exc
            states[name] = values
            state_groups[name] = s.get("group", "")
        pairs = [(attribute(d, "link1"), attribute(d, "link2")) for d in root.findall("disable_collisions")]
        return cls(groups=groups, states=states, state_groups=state_groups, disabled_pairs=pairs, path=path)
