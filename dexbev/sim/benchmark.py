"""The simulated benchmark: robosuite tasks with the paper's perturbation conditions, seeded and recorded.

``BenchmarkEnv(task, robot)`` wraps a robosuite 1.5.1 environment (OSC end-effector control, soft
resets only: robosuite's ``hard_reset`` would rebuild the model and undo the mutations, so every
mutation is re-applied from the canonical values after each reset, by ``dexbev.sim.mutator``).
Observations are rendered by our own MuJoCo renderer in the OpenCV convention with metric depth, so
they carry everything a policy needs: images, depth, ``K`` and ``T_world_cam`` per camera, joint positions, per-arm TCP
poses and gripper states, and the instruction. ``observation["privileged"]`` holds the simulator's
object state for scripted experts only.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import mujoco
import numpy as np
from omegaconf import OmegaConf

from dexbev.config import conf_dir
from dexbev.protocol import atoms, check_task, layout_part
from dexbev.robots import Robot, load_robot
from dexbev.sim.cameras import RgbdRenderer
from dexbev.sim.mutator import SceneMutator, from_mujoco_pose
from dexbev.sim.osc_stepper import OscStepper
from dexbev.sim.perturbation import Perturbation
from dexbev.sim.render_mesh import RENDER_MESHES, RenderMeshes


def load_benchmark(task: str):
    """The task's benchmark config (``conf/benchmark/<task>.yaml``)."""
    return OmegaConf.load(conf_dir() / "benchmark" / f"{check_task(task)}.yaml")


#: Each perturbation atom's draw (``dexbev.protocol``), applied in the order of ``atoms(condition)``.
MUTATIONS = {
    "layout": lambda mutator, rng, perturbation: mutator.apply_layout(
        rng, perturbation, layout_part(perturbation.condition)
    ),
    "camera": SceneMutator.apply_camera,
    "mount": SceneMutator.apply_mount,
}


class BenchmarkEnv:
    """One task x robot of the benchmark; ``reset(seed, condition)`` samples and applies a perturbation."""

    def __init__(
        self,
        task: str,
        robot: str,
        image_size: tuple[int, int] | None = None,
        osc_stepper: bool = True,
        render_meshes: RenderMeshes | None = RENDER_MESHES,
    ):
        import robosuite

        import dexbev.sim.tasks  # noqa: F401  (registers our own tasks' environments with robosuite)

        self.spec = load_benchmark(task)
        if robot not in self.spec.robots:
            raise ValueError(f"task {task!r} runs with robots {list(self.spec.robots)}, not {robot!r}")
        self.task = task
        self.robot: Robot = load_robot(robot)
        self.image_size = tuple(image_size or self.spec.image_size)
        # robosuite draws some model parameters (e.g. Lift's cube size) from numpy's global RNG
        # while building the model: fix it, so every BenchmarkEnv of a task is the same model.
        np.random.seed(0)
        self.env = robosuite.make(
            self.spec.env,
            robots=[r.robot for r in self.robot.config.model.robots],
            has_renderer=False,
            has_offscreen_renderer=False,
            use_camera_obs=False,
            use_object_obs=True,
            horizon=self.spec.horizon,
            control_freq=self.spec.control_freq,
            hard_reset=False,
            ignore_done=True,
            **(OmegaConf.to_container(self.spec.env_kwargs) if "env_kwargs" in self.spec else {}),
        )
        self.model, self.data = self.env.sim.model._model, self.env.sim.data._data
        # Our arm name for each robosuite robot (robot0, robot1, ...), from the joint name prefixes.
        self.arm_order = [
            next(arm for arm, spec in self.robot.arms.items() if spec.joints[0].startswith(f"robot{i}_"))
            for i in range(len(self.env.robots))
        ]
        self.cameras = [self.spec.third_person, *self.spec.wrist]
        self.render_meshes = render_meshes
        self._renderer = RgbdRenderer(self.model, self.image_size[1], self.image_size[0], render_meshes)
        self.mutator = SceneMutator(self.env, self.spec, self.robot, task, render_meshes)
        self.perturbation: Perturbation | None = None
        # robosuite's own step where OscStepper cannot reproduce it (dexbev/sim/osc_stepper.py)
        self.use_osc_stepper = bool(osc_stepper) and OscStepper.unsupported(self.env) is None
        self._stepper: OscStepper | None = None
        self._success_streak = 0
        self.steps = 0

    # -- episodes ---------------------------------------------------------------------------------
    def reset(self, seed: int, condition: str = "official", render: bool = True) -> dict:
        drawn = atoms(condition)
        rng = np.random.default_rng(seed)
        np.random.seed(seed % (2**32))  # robosuite's object placement draws from numpy's global RNG
        self.mutator.restore()
        self.env.reset()
        perturbation = Perturbation(condition=condition, seed=seed)
        for atom in drawn:  # in ATOMS' order: a combination keeps the draws of the atoms before its last
            MUTATIONS[atom](self.mutator, rng, perturbation)
        mujoco.mj_forward(self.model, self.data)
        self.perturbation = perturbation
        # robosuite's reset may rebuild the controllers that the stepper reads its goals from
        self._stepper = OscStepper(self.env) if self.use_osc_stepper else None
        self._success_streak = 0
        self.steps = 0
        return self.observation(render)

    def step(self, action, render: bool = True) -> tuple[dict, bool]:
        """Apply one action; returns (observation, success), where success held for the configured streak.

        ``render=False`` leaves the camera entries of the observation empty (for state-based experts).
        """
        action = np.asarray(action, dtype=np.float64)
        if self._stepper is not None:
            self._stepper.step(action)
        else:
            self.env.step(action)
        self.steps += 1
        self._success_streak = self._success_streak + 1 if self.env._check_success() else 0
        return self.observation(render), self._success_streak >= self.spec.success_hold_steps

    def observation(self, render: bool = True) -> dict:
        m, d = self.model, self.data
        frames = [self._renderer.render(d, cam) for cam in self.cameras] if render else []
        T_world_base = self.robot.base_pose(m, d)
        joint_adr = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in self.robot.joint_names]
        return {
            "images": {f.name: f.rgb for f in frames},
            "depth": {f.name: f.depth for f in frames},
            "K": {f.name: f.K for f in frames},
            "T_world_cam": {f.name: f.T_world_cam for f in frames},
            "joint_positions": d.qpos[joint_adr].copy(),
            "T_world_base": T_world_base,
            "T_base_tcp": self.robot.tcp_poses(m, d),
            "gripper": self.robot.gripper_state(m, d),
            "instruction": str(self.spec.instruction),
            "object_poses": self.object_poses(),
            # Forced: robosuite's own per-step observables can lag a step when their sampling
            # timer rounds the wrong way, which made experts' runs differ by a step.
            "privileged": self.env._get_observations(force_update=True),
        }

    def robot_geoms(self) -> np.ndarray:
        """Per scene geom, and one more (False) for the background's -1: is it a body of the robot's own model?"""
        m, rm = self.model, self.robot.model
        bodies = {mujoco.mj_id2name(rm, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, rm.nbody)}
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.geom_bodyid[g]) for g in range(m.ngeom)]
        return np.array([n in bodies for n in names] + [False])

    def object_poses(self) -> dict[str, np.ndarray]:
        """``T_world_obj`` of each of the task's objects (``objects`` in its benchmark config), from the simulator."""
        out = {}
        for name in self.spec.get("objects") or []:
            obj = getattr(self.env, name, None)  # robosuite keeps each task object as an attribute
            body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, obj.root_body) if obj is not None else -1
            if body < 0:
                raise ValueError(f"task {self.task!r}: the robosuite environment has no object {name!r}")
            out[name] = from_mujoco_pose(self.data.xpos[body], self.data.xquat[body])
        return out

    def close(self):
        self._renderer.close()
        self.mutator.close()
        self.env.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


@dataclass
class EpisodeResult:
    task: str
    robot: str
    condition: str
    seed: int
    success: bool
    steps: int
    seconds: float
    perturbation: dict
    #: Where a failure happened (``OutcomeTracker``): the closest any TCP came to the task's first object (m),
    #: and the most that object rose above its height at reset (m); None for a task without objects.
    min_tcp_object_m: float | None = None
    max_object_lift_m: float | None = None
    #: For a task with a target (its second object: Stack's green cube, pick_place's plate), the horizontal
    #: distance from the first object to it at the end (m), and the closest any TCP came to the target (m): a
    #: failure that reached the target but never the object went for the wrong one.
    final_target_m: float | None = None
    min_tcp_target_m: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)


class OutcomeTracker:
    """Per step of an episode, the closest TCP-to-object distance and the object's rise, for the task's first
    object, and where it ended relative to the second (the target, where the task has one): what tells a missed
    reach from a missed grasp from a drop or a wrong placement, when an episode fails."""

    def __init__(self, obs: dict):
        poses = obs.get("object_poses") or {}
        names = list(poses)
        self.name = names[0] if names else None
        self.target = names[1] if len(names) > 1 else None
        self.z0 = float(poses[self.name][2, 3]) if self.name else None
        self.min_distance, self.max_lift, self.final_target, self.min_target = np.inf, -np.inf, None, np.inf

    def update(self, obs: dict):
        if self.name is None:
            return
        T_world_obj = obs["object_poses"][self.name]
        tcps = [(obs["T_world_base"] @ T)[:3, 3] for T in obs["T_base_tcp"].values()]
        self.min_distance = min(self.min_distance, min(float(np.linalg.norm(p - T_world_obj[:3, 3])) for p in tcps))
        self.max_lift = max(self.max_lift, float(T_world_obj[2, 3]) - self.z0)
        if self.target is not None:
            T_world_target = obs["object_poses"][self.target]
            self.final_target = float(np.linalg.norm(T_world_obj[:2, 3] - T_world_target[:2, 3]))
            self.min_target = min(self.min_target, min(float(np.linalg.norm(p - T_world_target[:3, 3])) for p in tcps))

    def fields(self) -> dict:
        if self.name is None:
            return {}
        out = {"min_tcp_object_m": self.min_distance, "max_object_lift_m": self.max_lift}
        if self.target is None:
            return out
        return {**out, "final_target_m": self.final_target, "min_tcp_target_m": self.min_target}


def rollout(policy, task: str, robot: str, condition: str, seed: int, env: BenchmarkEnv | None = None) -> EpisodeResult:
    """Run one seeded episode of ``policy`` (any object with ``act(observation) -> action chunk``).

    A policy's ``needs_images`` (read before every step) says whether the next observation must carry
    camera images: False for the scripted experts, True only on replanning steps for a chunk controller.
    """
    own = env is None
    env = env or BenchmarkEnv(task, robot)
    start = time.perf_counter()
    try:
        if hasattr(policy, "reset"):
            policy.reset(seed)
        obs = env.reset(seed, condition, render=getattr(policy, "needs_images", True))
        outcome = OutcomeTracker(obs)
        outcome.update(obs)
        success = False
        while env.steps < env.spec.horizon and not success:
            for action in np.atleast_2d(policy.act(obs)):
                obs, success = env.step(action, render=getattr(policy, "needs_images", True))
                outcome.update(obs)
                if success or env.steps >= env.spec.horizon:
                    break
        return EpisodeResult(
            task,
            robot,
            condition,
            seed,
            bool(success),
            env.steps,
            time.perf_counter() - start,
            env.perturbation.to_dict(),
            **outcome.fields(),
        )
    finally:
        if own:
            env.close()


def deploy_observation(obs: dict, robot) -> dict:
    """A benchmark observation in a deployed policy's raw format (``dexbev.policies.flow.deployed``,
    docs/deploy.md): what a robot would send to ``act()`` or ``python -m dexbev.serve``."""
    return {
        "images": dict(obs["images"]),
        "depth": dict(obs["depth"]),
        "K": dict(obs["K"]),
        "T_world_cam": dict(obs["T_world_cam"]),
        "T_world_base": obs["T_world_base"],
        "joint_positions": np.asarray(obs["joint_positions"], np.float64),
        "gripper": np.array([obs["gripper"][a] for a in robot.arm_names]),
        "instruction": obs["instruction"],
    }
