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


def check_condition(condition: str) -> str:
    """``condition`` if the benchmark runs it, else a ``ValueError`` naming the known ones."""
    if condition not in CONDITIONS:
        raise ValueError(f"unknown benchmark condition {condition!r}; expected one of {CONDITIONS}")
    return condition


def atoms(condition: str) -> tuple[str, ...]:
    """The perturbations ``condition`` applies, in the order a reset draws them (none for ``official``)."""
    check_condition(condition)
    if condition == OFFICIAL:
        return ()
    parts = condition.split("+")
    unknown = [p for p in parts if p not in ATOMS]
    if unknown or len(set(parts)) != len(parts):
        raise ValueError(f"condition {condition!r}: {parts} must be distinct atoms of {ATOMS}")
    return tuple(a for a in ATOMS if a in parts)
