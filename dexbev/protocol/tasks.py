"""The benchmark's tasks: one ``conf/benchmark/<task>.yaml`` each (its robots, cameras, objects, horizon, and the
perturbations' ranges). A task is added by its file there, a scene (``dexbev.sim.tasks`` where robosuite has
none) and a scripted expert's plan (``dexbev.sim.experts``)."""

from __future__ import annotations

from dexbev.names import check_name
from dexbev.paths import conf_dir


def task_names() -> tuple[str, ...]:
    """Every task of the benchmark, sorted."""
    return tuple(sorted(p.stem for p in (conf_dir() / "benchmark").glob("*.yaml")))


def check_task(task: str) -> str:
    """``task`` if the benchmark has it, else a ``ValueError`` naming its file and the known tasks."""
    check_name(task, "task")
    if task not in task_names():
        path = conf_dir() / "benchmark" / f"{task}.yaml"
        raise ValueError(f"unknown task {task!r}: {path} does not exist; known tasks: {list(task_names())}")
    return task
