"""The benchmark's conditions: the unperturbed scene, and combinations of atomic perturbations.

A condition's name is its atoms joined by ``+`` (``camera+layout``). A reset draws the atoms in ``ATOMS`` order
from the episode's seed, so a condition keeps the draws of every atom that comes before its last: the scene and
camera of ``camera+layout+mount`` are those of ``camera+layout`` on the same seed.
"""

from __future__ import annotations

#: The unperturbed benchmark.
OFFICIAL = "official"
#: The atomic perturbations, in the order a reset draws them: the robot base and the table (``layout``), the
#: third-person camera (``camera``), the wrist cameras' mounts (``mount``).
ATOMS = ("layout", "camera", "mount")
#: Every condition the benchmark runs, in order of difficulty: the paper's four, then the wrist mount's.
CONDITIONS = (OFFICIAL, "camera", "layout", "camera+layout", "mount", "camera+layout+mount")
#: The conditions of the suite's table (Tab. 2's columns).
HEADLINE_CONDITIONS = (OFFICIAL, "camera+layout", "camera+layout+mount")
#: The layout's parts: the robot base's translation and rotation, the table's (and its objects') translation, its
#: height alone, its tilt (about x and y) and its turn (about z).
LAYOUT_PARTS = ("base_shift", "base_turn", "table_shift", "table_height", "table_tilt", "table_turn")
#: Screening conditions, one part of ``layout`` at a time at its full range (``layout.<part>``): where the layout
#: hurts. They are not benchmark cells (no partition, no table of record): tuning seeds only.
LAYOUT_PART_CONDITIONS = tuple(f"layout.{part}" for part in LAYOUT_PARTS)


def check_condition(condition: str) -> str:
    """``condition`` if the benchmark runs it (or it screens one part of the layout), else a ``ValueError`` naming
    the known ones."""
    if condition not in CONDITIONS and condition not in LAYOUT_PART_CONDITIONS:
        raise ValueError(
            f"unknown benchmark condition {condition!r}; expected one of {CONDITIONS} or {LAYOUT_PART_CONDITIONS}"
        )
    return condition


def layout_part(condition: str) -> str | None:
    """The one part of the layout ``condition`` moves, or None when it moves the whole layout or none of it."""
    return check_condition(condition).split(".", 1)[1] if condition in LAYOUT_PART_CONDITIONS else None


def atoms(condition: str) -> tuple[str, ...]:
    """The perturbations ``condition`` applies, in the order a reset draws them (none for ``official``)."""
    check_condition(condition)
    if condition == OFFICIAL:
        return ()
    if condition in LAYOUT_PART_CONDITIONS:
        return ("layout",)
    parts = condition.split("+")
    unknown = [p for p in parts if p not in ATOMS]
    if unknown or len(set(parts)) != len(parts):
        raise ValueError(f"condition {condition!r}: {parts} must be distinct atoms of {ATOMS}")
    return tuple(a for a in ATOMS if a in parts)
