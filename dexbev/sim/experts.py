"""Scripted experts for the benchmark tasks, acting in end-effector space (robosuite's OSC_POSE deltas).

Each expert is a small phase machine over waypoints computed from the simulator's object state
(``observation["privileged"]``). Like human teleoperators, each episode gets a speed factor
(uniform 0.6x to 1.6x) and short pauses at some phase changes, so demonstrations differ in timing
and temporal alignment has real work to do.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from scipy.spatial.transform import Rotation

OPEN, CLOSE = -1.0, 1.0


@dataclass
class Waypoint:
    """Move every arm's TCP to ``targets(state)[arm]`` with the gripper command, until within ``tol``.

    ``targets`` is re-evaluated every step on the simulator state, so a waypoint tracks an object
    that is still settling or being pushed. A ``timed`` waypoint ends after that many steps whether
    or not it is reached (closing on an object stops the fingers short of the target).
    """

    targets: Callable[[dict], dict[int, np.ndarray]]
    grip: dict[int, float]
    tol: float = 0.01
    hold: int = 0  # extra steps once reached
    timed: int | None = None
    jaw: dict[int, np.ndarray] | None = None  # world direction the jaw line should take (about z)


@dataclass
class ScriptedExpert:
    """``act(observation) -> (1, action_dim)``; ``reset(seed)`` draws this episode's speed and pauses."""

    needs_images: ClassVar[bool] = False  # acts on the simulator state

    task: str
    arms: list[str]  # our arm name for each robosuite robot index (robot0, robot1)
    speed_range: tuple[float, float] = (0.6, 1.6)
    pause_probability: float = 0.3
    pause_steps: tuple[int, int] = (3, 12)
    gain: float = 10.0
    speed: float = 1.0
    _plan: list = field(default_factory=list)
    _held: int = 0
    _pause: int = 0
    _trail: list = field(default_factory=list)
    _rng: np.random.Generator = field(default_factory=np.random.default_rng)

    def reset(self, seed: int):
        self._rng = np.random.default_rng([seed, 7])
        self.speed = float(self._rng.uniform(*self.speed_range))
        self._plan, self._held, self._pause, self._trail = [], 0, 0, []

    @property
    def n_arms(self) -> int:
        return len(self.arms)

    def act(self, observation: dict) -> np.ndarray:
        state = observation["privileged"]
        # Control the TCP (between the jaw tips), not robosuite's grip site: they differ by up to 3 cm.
        eef = [self._tcp(observation, i)[:3, 3] for i in range(self.n_arms)]
        if not self._plan:
            self._plan = self._make_plan(state, observation)
        action = np.zeros((self.n_arms, 7))
        wp = self._plan[0]
        for i in range(self.n_arms):
            action[i, 6] = wp.grip[i]
        if self._pause > 0:
            self._pause -= 1
            return action.reshape(1, -1)
        targets = wp.targets(state)
        reached = all(np.linalg.norm(targets[i] - eef[i]) < wp.tol for i in range(self.n_arms))
        # A move stopped by contact (fingertips on the table) counts as reached once it stalls.
        self._trail = (self._trail + [np.concatenate(eef)])[-12:]
        stalled = len(self._trail) == 12 and np.abs(self._trail[-1] - self._trail[0]).max() < 1e-3
        reached = reached or stalled
        if reached or wp.timed is not None:
            self._held += 1
            if self._held > (wp.timed if wp.timed is not None else wp.hold) and len(self._plan) > 1:
                self._plan.pop(0)
                self._held = 0
                self._trail = []
                if self._rng.random() < self.pause_probability:
                    self._pause = int(self._rng.integers(*self.pause_steps))
                wp = self._plan[0]
                targets = wp.targets(state)
        limit = 0.6 * self.speed
        for i in range(self.n_arms):
            action[i, :3] = np.clip(self.gain * self.speed * (targets[i] - eef[i]), -limit, limit)
            action[i, 6] = wp.grip[i]
            if wp.jaw is not None:
                action[i, 5] = np.clip(2.0 * self._yaw_error(observation, i, wp.jaw[i]), -limit, limit)
        return action.reshape(1, -1)

    def _tcp(self, observation: dict, arm_index: int) -> np.ndarray:
        return observation["T_world_base"] @ observation["T_base_tcp"][self.arms[arm_index]]

    def _yaw_error(self, observation: dict, arm_index: int, direction: np.ndarray) -> float:
        """Signed angle about world z from the TCP's jaw line (its x axis) to ``direction``, mod 180 deg."""
        jaw = self._tcp(observation, arm_index)[:3, 0]
        err = np.arctan2(direction[1], direction[0]) - np.arctan2(jaw[1], jaw[0])
        return float((err + np.pi / 2) % np.pi - np.pi / 2)

    def _cube_jaw(self, observation: dict, quat, away_from=None) -> dict[int, np.ndarray]:
        """Grasp a cube across two faces: of its x and y axes, the one nearer the jaw line now, or,
        with ``away_from`` (a neighbour's position), the one across the line to it, so that the open
        fingers do not land on the neighbour."""
        R = Rotation.from_quat(quat).as_matrix()
        axes = [R[:, 0], R[:, 1]]
        if away_from is None:
            return {0: min(axes, key=lambda a: abs(self._yaw_error(observation, 0, a)))}
        d = np.asarray(away_from[:2]) / max(np.linalg.norm(away_from[:2]), 1e-9)
        return {0: min(axes, key=lambda a: abs(a[:2] @ d))}

    @staticmethod
    def _pick_and_place(s: dict, obj: str, target: str, place: float, jaw, approach: tuple[float, float]):
        """Grasp ``obj``, lift it 12 cm, move above ``target`` (``approach``: height above the place, tolerance),
        lower it to ``place`` metres above the target's centre, open, and back off."""
        start = np.asarray(s[f"{obj}_pos"])
        grasp, goal = f"{obj}_pos", f"{target}_pos"
        return [
            Waypoint(_at(grasp, 0.10), {0: OPEN}, tol=0.02, jaw=jaw),
            Waypoint(_at(grasp), {0: OPEN}, tol=0.008, jaw=jaw),
            Waypoint(_at(grasp), {0: CLOSE}, timed=15),
            Waypoint(lambda st: {0: start + 0.12 * UP}, {0: CLOSE}, tol=0.02),
            Waypoint(_at(goal, place + approach[0]), {0: CLOSE}, tol=approach[1]),
            Waypoint(_at(goal, place), {0: CLOSE}, tol=0.006),
            Waypoint(_at(goal, place), {0: OPEN}, timed=10),
            Waypoint(_at(goal, place + 0.10), {0: OPEN}),
        ]

    def _make_plan(self, s: dict, observation: dict) -> list[Waypoint]:
        if self.task not in PLANS:
            raise ValueError(f"no scripted expert for task {self.task!r}; experts exist for {sorted(PLANS)}")
        return PLANS[self.task](self, s, observation)

    def _plan_lift(self, s: dict, observation: dict) -> list[Waypoint]:
        jaw = self._cube_jaw(observation, s["cube_quat"])
        top = np.asarray(s["cube_pos"]) + 0.25 * UP
        return [
            Waypoint(_at("cube_pos", 0.10), {0: OPEN}, tol=0.02, jaw=jaw),
            Waypoint(_at("cube_pos"), {0: OPEN}, tol=0.008, jaw=jaw),
            Waypoint(_at("cube_pos"), {0: CLOSE}, timed=15),
            Waypoint(lambda st: {0: top}, {0: CLOSE}),
        ]

    def _plan_stack(self, s: dict, observation: dict) -> list[Waypoint]:
        a, b = np.asarray(s["cubeA_pos"]), np.asarray(s["cubeB_pos"])
        jaw = self._cube_jaw(observation, s["cubeA_quat"], away_from=b - a)
        place = 0.047  # cubeB half height 0.025 + cubeA half height 0.02, plus 2 mm
        return self._pick_and_place(s, "cubeA", "cubeB", place, jaw, approach=(0.06, 0.01))

    def _plan_pick_place(self, s: dict, observation: dict) -> list[Waypoint]:
        from dexbev.sim.tasks import CUBE_HALF, PLATE_HALF  # robosuite's import is slow: only when needed

        jaw = self._cube_jaw(observation, s["cube_quat"])
        place = PLATE_HALF[2] + CUBE_HALF + 0.004  # the cube's centre over the plate's centre, 4 mm above
        return self._pick_and_place(s, "cube", "plate", place, jaw, approach=(0.10, 0.015))

    def _plan_two_arm_lift(self, s: dict, observation: dict) -> list[Waypoint]:
        h = [np.asarray(s["handle0_xpos"]), np.asarray(s["handle1_xpos"])]
        # Grasp across each handle bar: the jaw line along the line between the two handles.
        across = (h[1] - h[0]) / np.linalg.norm(h[1] - h[0])
        jaw = {0: across, 1: across}

        def handles(offset):
            return lambda st: {
                0: np.asarray(st["handle0_xpos"]) + offset * UP,
                1: np.asarray(st["handle1_xpos"]) + offset * UP,
            }

        lifted = {0: h[0] + 0.25 * UP, 1: h[1] + 0.25 * UP}
        return [
            Waypoint(handles(0.10), {0: OPEN, 1: OPEN}, tol=0.02, jaw=jaw),
            Waypoint(handles(-0.01), {0: OPEN, 1: OPEN}, tol=0.01, jaw=jaw),
            Waypoint(handles(-0.01), {0: CLOSE, 1: CLOSE}, timed=18),
            Waypoint(lambda st: lifted, {0: CLOSE, 1: CLOSE}),
        ]


UP = np.array([0.0, 0.0, 1.0])


def _at(key: str, offset: float = 0.0):
    """A waypoint target: the simulator state's ``key`` position, ``offset`` metres above it."""
    return lambda st: {0: np.asarray(st[key]) + offset * UP}


#: Each benchmark task's scripted plan (``dexbev.protocol.task_names``; a test checks that every task has one).
PLANS = {
    "lift": ScriptedExpert._plan_lift,
    "stack": ScriptedExpert._plan_stack,
    "pick_place": ScriptedExpert._plan_pick_place,
    "two_arm_lift": ScriptedExpert._plan_two_arm_lift,
}
