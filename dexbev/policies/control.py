"""Executing action chunks: absolute BEV-frame TCP poses turned into robosuite OSC deltas at a pace the arm follows.

A chunk is ``M`` poses (the layout of docs/design.md#conventions) at ``chunk_spacing`` seconds of
*normalised* time apart (``cache.chunk_spacing_s``; 0.1 s is 1 cm at ``v_std``). Normalised time is not wall
time, so a chunk step cannot simply be one control step (the controller before ``ChunkTracker`` did, and ran
3-4x ahead of the arm: docs/policy.md).
``ChunkTracker`` is a time-parametrised tracker:

* the reference is the chunk as a path, starting at the TCP pose the chunk was planned from, with
  positions interpolated linearly and rotations by slerp between its knots;
* each control step advances the reference by ``rate`` normalised seconds, slowed in proportion
  when the TCP lags the reference by more than ``lag_m`` (so the reference never runs away);
* the OSC command puts the controller's goal on the reference: the delta, in the robot's base frame
  (robosuite's OSC ``input_ref_frame``), divided by the controller's ``output_max``;
* the gripper command follows the reference's gripper state relative to the measured one, with hysteresis
  (``grip_margin``), so a half-closed start or a part-closed grasp is never misread.

``ChunkController`` replans every ``replan_steps`` control steps from any chunk source (the policy, or
a demo's own cached chunks for the diagnostic replay), and says ahead of time whether the next step
replans, so the rollout renders images only on those steps.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from dexbev.geometry import invert_transform, rot6d_to_matrix
from dexbev.layout import ARM_DIM
from dexbev.policies.frames import needs_view, start_episode

#: robosuite's OSC_POSE default scaling: an action of 1 moves the goal 5 cm / 0.5 rad.
OSC_OUTPUT_MAX = (0.05, 0.5)


@dataclass
class ChunkTracker:
    """Follows one chunk per arm; ``start`` with a new chunk, then ``step`` once per control step."""

    chunk_spacing: float
    rate: float = (
        0.1  # normalised seconds of chunk consumed per control step (0.05 would be v_std in real time at 20 Hz)
    )
    lag_m: float = 0.01  # TCP-to-reference distance beyond which the reference slows down
    # Gripper states are normalised joint positions: a parallel gripper holding an object stops part-way (the
    # Panda at 0.5 on Lift's cube), and one may start half-closed. So no fixed threshold on the state decides
    # the command; the reference's motion relative to the measured state does, with hysteresis: close when
    # the reference is ``grip_margin`` above the state, open when it is twice that below, else keep.
    grip_margin: float = 0.1
    output_max: tuple[float, float] = OSC_OUTPUT_MAX
    _command: np.ndarray = field(default_factory=lambda: np.zeros(0))  # per arm: +1 close, -1 open
    _u: float = 0.0
    _knots: np.ndarray = field(default_factory=lambda: np.zeros(0))
    _positions: list = field(default_factory=list)
    _rotations: list = field(default_factory=list)
    _grippers: list = field(default_factory=list)

    def reset(self, n_arms: int) -> None:
        """A new episode: every gripper command starts open (as robosuite's grippers do)."""
        self._command = -np.ones(n_arms)

    def start(self, chunk: np.ndarray, arms: list[int], T_bev_tcp: np.ndarray, gripper: np.ndarray) -> None:
        """``chunk`` (M, 20) in the BEV frame; ``arms`` the layout slots to follow; ``T_bev_tcp`` (A, 4, 4) and
        ``gripper`` (A,) the arms' state now (the path's first knot)."""
        M = len(chunk)
        self._u = 0.0
        self._knots = np.arange(M + 1) * self.chunk_spacing
        self._positions, self._rotations, self._grippers = [], [], []
        for a, slot in enumerate(arms):
            s = chunk[:, slot * ARM_DIM : (slot + 1) * ARM_DIM]
            self._positions.append(np.vstack([T_bev_tcp[a, :3, 3], s[:, :3]]))
            R = np.concatenate([T_bev_tcp[a, None, :3, :3], rot6d_to_matrix(s[:, 3:9])])
            self._rotations.append(Slerp(self._knots, Rotation.from_matrix(R)))
            self._grippers.append(np.r_[gripper[a], s[:, 9]])

    @property
    def consumed(self) -> float:
        """Normalised seconds of the current chunk the reference has advanced."""
        return self._u

    @property
    def exhausted(self) -> bool:
        return self._u >= self._knots[-1] - 1e-9

    def reference(self, a: int) -> tuple[np.ndarray, np.ndarray, float]:
        u = min(self._u, self._knots[-1])
        p = np.array([np.interp(u, self._knots, self._positions[a][:, k]) for k in range(3)])
        return p, self._rotations[a](u).as_matrix(), float(np.interp(u, self._knots, self._grippers[a]))

    def step(self, T_bev_tcp: np.ndarray, R_bev_base: np.ndarray, gripper: np.ndarray) -> np.ndarray:
        """(A, 7) OSC actions ``[dx, dy, dz, rx, ry, rz, grip]`` (delta in the base frame, grip +1 closes) from the
        arms' poses ``T_bev_tcp`` (A, 4, 4), base rotations (A, 3, 3) and measured gripper states (A,)."""
        n = len(self._positions)
        if len(self._command) != n:
            self.reset(n)
        lag = max(np.linalg.norm(self.reference(a)[0] - T_bev_tcp[a, :3, 3]) for a in range(n))
        self._u = min(self._u + self.rate * min(1.0, self.lag_m / max(lag, 1e-9)), self._knots[-1])
        out = np.zeros((n, 7))
        for a in range(n):
            p, R, g = self.reference(a)
            d_pos = R_bev_base[a].T @ (p - T_bev_tcp[a, :3, 3])
            d_rot = R_bev_base[a].T @ Rotation.from_matrix(R @ T_bev_tcp[a, :3, :3].T).as_rotvec()
            out[a, :3] = np.clip(d_pos / self.output_max[0], -1.0, 1.0)
            out[a, 3:6] = np.clip(d_rot / self.output_max[1], -1.0, 1.0)
            if g > gripper[a] + self.grip_margin:
                self._command[a] = 1.0
            elif g < gripper[a] - 2 * self.grip_margin:
                self._command[a] = -1.0
            out[a, 6] = self._command[a]
        return out


class ChunkController:
    """A policy for ``rollout``: ``plan(obs, T_world_bev) -> (M, 20)`` chunks, executed by a ``ChunkTracker``.

    Subclasses (or the ``plan`` callable) provide the chunks; this class owns the BEV frame, the
    replanning schedule and the conversion to robosuite actions (one control step per ``act``).
    """

    def __init__(
        self, robot, arm_order: list[str], T_world_bev_of, tracker: ChunkTracker, replan_steps: int = 8, plan=None
    ):
        self.robot, self.arm_order = robot, arm_order
        self.T_world_bev_of = T_world_bev_of
        self.tracker = tracker
        self.replan_steps = int(replan_steps)
        self._plan = plan
        self._since_replan = None

    @property
    def chunk_source(self):
        """What ``plan`` asks for chunks (``PolicyChunks`` for DexBEV's policies), or None where a subclass plans."""
        return self._plan

    @property
    def replans_next(self) -> bool:
        return self._since_replan is None or self._since_replan >= self.replan_steps or self.tracker.exhausted

    @property
    def needs_images(self) -> bool:
        """Whether the next ``act`` needs camera images: it replans, and the chunk source reads images, or the BEV
        frame has not seen this episode's table yet (the rollout renders the cameras only then)."""
        return (self.replans_next and getattr(self._plan, "needs_images", True)) or needs_view(self.T_world_bev_of)

    def reset(self, seed: int):
        self._since_replan = None
        self.tracker.reset(len(self.arm_order))
        start_episode(self.T_world_bev_of)
        if hasattr(self._plan, "reset"):
            self._plan.reset(seed)

    def plan(self, obs: dict, T_world_bev: np.ndarray) -> np.ndarray:
        return self._plan(obs, T_world_bev)

    def arm_state(self, obs: dict, T_bev_world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``T_bev_tcp`` (A, 4, 4), grippers (A,), ``R_bev_base`` (A, 3, 3) in the robosuite arm order."""
        T_bev_base = T_bev_world @ obs["T_world_base"]
        T = np.stack([T_bev_base @ obs["T_base_tcp"][arm] for arm in self.arm_order])
        g = np.array([obs["gripper"][arm] for arm in self.arm_order])
        return T, g, np.repeat(T_bev_base[None, :3, :3], len(self.arm_order), axis=0)

    def act(self, obs: dict) -> np.ndarray:
        T_world_bev = self.T_world_bev_of(obs)
        T_bev_world = invert_transform(T_world_bev)
        T_bev_tcp, g, R_bev_base = self.arm_state(obs, T_bev_world)
        if self.replans_next:
            chunk = self.plan(obs, T_world_bev)
            slots = [self.robot.arm_names.index(arm) for arm in self.arm_order]
            self.tracker.start(chunk, slots, T_bev_tcp, g)
            self._since_replan = 0
        self._since_replan += 1
        return self.tracker.step(T_bev_tcp, R_bev_base, g).reshape(1, -1)
