"""Scripted experts for the benchmark tasks, acting in end-effector space (robosuite's OSC_POSE deltas).

Each expert is a small phase machine over waypoints computed from the simulator's object state
(``observation["privileged"]``). Like human teleoperators, each episode gets a speed factor
(uniform 0.6x to 1.6x) and short pauses at some phase changes, so demonstrations differ in timing
and temporal alignment has real work to do.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

OPEN, CLOSE = -1.0, 1.0


@dataclass
class Waypoint:
    """Move every arm's grip site to ``targets[arm]`` with the gripper command, until within ``tol``."""

    targets: dict[int, np.ndarray]
    grip: dict[int, float]
    tol: float = 0.01
    hold: int = 0  # extra steps once reached (e.g. to let the gripper close)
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
    _rng: np.random.Generator = field(default_factory=np.random.default_rng)

    def reset(self, seed: int):
        self._rng = np.random.default_rng([seed, 7])
        self.speed = float(self._rng.uniform(*self.speed_range))
        self._plan, self._held, self._pause = [], 0, 0

    @property
    def n_arms(self) -> int:
        return len(self.arms)

    def act(self, observation: dict) -> np.ndarray:
        state = observation["privileged"]
        eef = [np.asarray(state[f"robot{i}_eef_pos"]) for i in range(self.n_arms)]
        if not self._plan:
            self._plan = self._make_plan(state)
        action = np.zeros((self.n_arms, 7))
        wp = self._plan[0]
        for i in range(self.n_arms):
            action[i, 6] = wp.grip[i]
        if self._pause > 0:
            self._pause -= 1
            return action.reshape(1, -1)
        reached = all(np.linalg.norm(wp.targets[i] - eef[i]) < wp.tol for i in range(self.n_arms))
        if reached:
            self._held += 1
            if self._held > wp.hold and len(self._plan) > 1:
                self._plan.pop(0)
                self._held = 0
                if self._rng.random() < self.pause_probability:
                    self._pause = int(self._rng.integers(*self.pause_steps))
                wp = self._plan[0]
        limit = 0.6 * self.speed
        for i in range(self.n_arms):
            action[i, :3] = np.clip(self.gain * self.speed * (wp.targets[i] - eef[i]), -limit, limit)
            action[i, 6] = wp.grip[i]
            if wp.jaw is not None:
                action[i, 5] = np.clip(2.0 * self._yaw_error(observation, i, wp.jaw[i]), -limit, limit)
        return action.reshape(1, -1)

    def _yaw_error(self, observation: dict, arm_index: int, direction: np.ndarray) -> float:
        """Signed angle about world z from the TCP's jaw line (its x axis) to ``direction``, mod 180 deg."""
        jaw = (observation["T_world_base"] @ observation["T_base_tcp"][self.arms[arm_index]])[:3, 0]
        err = np.arctan2(direction[1], direction[0]) - np.arctan2(jaw[1], jaw[0])
        return float((err + np.pi / 2) % np.pi - np.pi / 2)

    def _make_plan(self, s: dict) -> list[Waypoint]:
        up = np.array([0.0, 0.0, 1.0])
        if self.task == "lift":
            cube = np.asarray(s["cube_pos"])
            return [
                Waypoint({0: cube + 0.10 * up}, {0: OPEN}, tol=0.02),
                Waypoint({0: cube - 0.005 * up}, {0: OPEN}, tol=0.008),
                Waypoint({0: cube - 0.005 * up}, {0: CLOSE}, hold=12),
                Waypoint({0: cube + 0.25 * up}, {0: CLOSE}),
            ]
        if self.task == "stack":
            a, b = np.asarray(s["cubeA_pos"]), np.asarray(s["cubeB_pos"])
            place = b + 0.047 * up  # cubeB half height 0.025 + cubeA half height 0.02, plus 2 mm
            return [
                Waypoint({0: a + 0.10 * up}, {0: OPEN}, tol=0.02),
                Waypoint({0: a - 0.003 * up}, {0: OPEN}, tol=0.008),
                Waypoint({0: a - 0.003 * up}, {0: CLOSE}, hold=12),
                Waypoint({0: a + 0.12 * up}, {0: CLOSE}, tol=0.02),
                Waypoint({0: place + 0.06 * up}, {0: CLOSE}, tol=0.01),
                Waypoint({0: place}, {0: CLOSE}, tol=0.006),
                Waypoint({0: place}, {0: OPEN}, hold=8),
                Waypoint({0: place + 0.10 * up}, {0: OPEN}),
            ]
        if self.task == "two_arm_lift":
            h = [np.asarray(s["handle0_xpos"]), np.asarray(s["handle1_xpos"])]
            # Grasp across each handle bar: the jaw line along the line between the two handles.
            across = (h[1] - h[0]) / np.linalg.norm(h[1] - h[0])
            jaw = {0: across, 1: across}
            both = lambda f, g, **kw: Waypoint({0: f(h[0]), 1: f(h[1])}, {0: g, 1: g}, jaw=jaw, **kw)  # noqa: E731
            return [
                both(lambda p: p + 0.10 * up, OPEN, tol=0.02),
                both(lambda p: p - 0.01 * up, OPEN, tol=0.01),
                both(lambda p: p - 0.01 * up, CLOSE, hold=15),
                both(lambda p: p + 0.25 * up, CLOSE),
            ]
        raise ValueError(f"no scripted expert for task {self.task!r}")
