"""The benchmark's vocabulary, at the bottom of the library, so that the simulator, the results, the reports and
the diagnostics name tasks and conditions one way: the tasks (one ``conf/benchmark/<task>.yaml`` each), the atomic
perturbations and the conditions that combine them (what each atom moves: ``dexbev.sim.perturbation``), and the
seed ranges of demos, evaluation and tuning."""

from dexbev.protocol.conditions import (
    ATOMS,
    CONDITIONS,
    HEADLINE_CONDITIONS,
    LAYOUT_PART_CONDITIONS,
    LAYOUT_PARTS,
    OFFICIAL,
    atoms,
    check_condition,
    layout_part,
)
from dexbev.protocol.seeds import EVALUATION, TUNING, demo_seed, demo_seeds
from dexbev.protocol.tasks import check_task, task_names

__all__ = [
    "ATOMS",
    "EVALUATION",
    "TUNING",
    "CONDITIONS",
    "HEADLINE_CONDITIONS",
    "LAYOUT_PARTS",
    "LAYOUT_PART_CONDITIONS",
    "OFFICIAL",
    "atoms",
    "check_condition",
    "check_task",
    "layout_part",
    "demo_seed",
    "demo_seeds",
    "task_names",
]
