"""robosuite's ``env.step`` for fixed-base arms under OSC_POSE, without its per-substep Python overhead.

A control step of robosuite is 25 physics substeps (500 Hz physics, 20 Hz control). At each one,
robosuite recomputes the OSC torques through several layers of Python objects (composite controller,
part controllers, properties that rebuild arrays), and that bookkeeping is about 70% of a step on one
core (docs/policy.md, "Evaluation speed"). The torques themselves are a few small matrix products.

``OscStepper.step`` runs the first substep of each control step through robosuite itself: the goal is set
there from the action, with all of robosuite's scaling and bookkeeping. The other substeps recompute the
same OSC law (robosuite's own ``opspace_matrices``, ``nullspace_torques`` and ``orientation_error``, on the
same state, in the same order of operations) straight from ``mjData``. The gripper's command is constant
within a control step (robosuite's ``GRIP`` maps the action to a fixed actuator target), so it is left as
robosuite wrote it. ``tests/sim/test_osc_stepper.py`` checks the states against robosuite's own ``env.step``.

Only what it reproduces is accepted: ``OscStepper.unsupported(env)`` names the first thing it does not
(another controller, an interpolator, variable impedance, a moving base, full physics), and
``BenchmarkEnv`` then keeps robosuite's step.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass
class _Arm:
    controller: object  # robosuite's OSC part controller: goal_pos, goal_ori and initial_joint are read from it
    ref_site: int
    center_site: int
    qpos_index: np.ndarray
    qvel_index: np.ndarray
    actuators: np.ndarray
    ctrl_low: np.ndarray
    ctrl_high: np.ndarray


class OscStepper:
    def __init__(self, env):
        reason = self.unsupported(env)
        if reason:
            raise ValueError(f"OscStepper: {reason}")
        from robosuite.utils.control_utils import nullspace_torques, opspace_matrices, orientation_error

        self._opspace, self._nullspace, self._ori_error = opspace_matrices, nullspace_torques, orientation_error
        self.env = env
        self.model, self.data = env.sim.model._model, env.sim.data._data
        self.substeps = int(round(env.control_timestep / env.model_timestep))
        nv = self.model.nv
        self._mass = np.zeros((nv, nv))
        self._jacp, self._jacr = np.zeros((3, nv)), np.zeros((3, nv))
        self._center_jacp, self._center_jacr = np.zeros((3, nv)), np.zeros((3, nv))
        self.arms: list[_Arm] = []
        for robot in env.robots:
            for arm in (a for a in robot.arms if robot._enabled_parts.get(a, False)):  # as robosuite runs them
                c = robot.part_controllers[arm]
                actuators = np.asarray(robot._ref_actuators_indexes_dict[arm])
                self.arms.append(
                    _Arm(
                        controller=c,
                        ref_site=self.model.site(c.ref_name).id,
                        center_site=self.model.site(f"{c.naming_prefix}{c.part_name}_center").id,
                        qpos_index=np.asarray(c.qpos_index),
                        qvel_index=np.asarray(c.qvel_index),
                        actuators=actuators,
                        ctrl_low=self.model.actuator_ctrlrange[actuators, 0].copy(),
                        ctrl_high=self.model.actuator_ctrlrange[actuators, 1].copy(),
                    )
                )

    @staticmethod
    def unsupported(env) -> str | None:
        """Why ``OscStepper`` cannot reproduce ``env.step`` for this environment, or None when it can."""
        from robosuite.controllers.composite.composite_controller import CompositeController
        from robosuite.controllers.parts.arm.osc import OperationalSpaceController
        from robosuite.controllers.parts.gripper.simple_grip import SimpleGripController
        from robosuite.robots.fixed_base_robot import FixedBaseRobot

        if not getattr(env, "lite_physics", False):
            return "the environment runs full physics (lite_physics=False)"
        for robot in env.robots:
            if not isinstance(robot, FixedBaseRobot):
                return f"{robot.name} is not a fixed-base robot"
            if type(robot.composite_controller) is not CompositeController:
                return f"{robot.name} uses the composite controller {type(robot.composite_controller).__name__}"
            for part, c in robot.part_controllers.items():
                if part in robot.arms:
                    if type(c) is not OperationalSpaceController:
                        return f"{robot.name}'s {part} arm uses {type(c).__name__}, not OSC"
                    if c.interpolator_pos is not None or c.interpolator_ori is not None:
                        return f"{robot.name}'s {part} OSC interpolates its goal"
                    if c.impedance_mode != "fixed" or c.input_ref_frame != "base" or c.num_ref_sites != 1:
                        return f"{robot.name}'s {part} OSC is not fixed-impedance in the base frame with one site"
                elif part in robot.composite_controller.grippers:
                    if type(c) is not SimpleGripController:
                        return f"{robot.name}'s {part} gripper uses {type(c).__name__}, not GRIP"
                    if c.interpolator is not None:
                        return f"{robot.name}'s {part} gripper interpolates its goal"
                elif robot._enabled_parts.get(part, False):
                    return f"{robot.name} has a controlled part {part!r} that is neither an arm nor a gripper"
        return None

    def step(self, action: np.ndarray) -> None:
        """One control step, as robosuite's ``env.step(action)`` (its observables are not sampled: read them with
        ``env._get_observations(force_update=True)``, as ``BenchmarkEnv.observation`` does)."""
        env, m, d = self.env, self.model, self.data
        if env.done:
            raise ValueError("executing action in terminated episode")  # robosuite's own check
        env.timestep += 1
        env.sim.step1()
        env._pre_action(action, policy_step=True)  # robosuite sets each goal and the first substep's torques
        env.sim.step2()
        for _ in range(self.substeps - 1):
            mujoco.mj_step1(m, d)
            for arm in self.arms:
                d.ctrl[arm.actuators] = np.clip(self._osc_torques(arm), arm.ctrl_low, arm.ctrl_high)
            mujoco.mj_step2(m, d)
        env.cur_time += env.control_timestep
        for arm in self.arms:
            arm.controller.new_update = True  # robosuite's next update() must refresh its cached state
        env._post_action(action)  # the reward: some tasks (Wipe) change their state in it

    def _osc_torques(self, arm: _Arm) -> np.ndarray:
        """robosuite's ``OperationalSpaceController.run_controller`` for the current (mj_step1) state."""
        m, d, c = self.model, self.data, arm.controller
        qv = arm.qvel_index
        mujoco.mj_jacSite(m, d, self._jacp, self._jacr, arm.ref_site)
        mujoco.mj_jacSite(m, d, self._center_jacp, self._center_jacr, arm.center_site)
        J_pos, J_ori = self._jacp[:, qv], self._jacr[:, qv]
        J_full = np.vstack([J_pos, J_ori])
        mujoco.mj_fullM(m, self._mass, d.qM)
        mass_matrix = self._mass[qv, :][:, qv]
        # The goal is in the arm's base frame, read at every substep as robosuite's update_state does.
        origin_pos = np.array(d.site_xpos[arm.center_site])
        origin_ori = np.array(d.site_xmat[arm.center_site].reshape([3, 3]))
        ref_pos = np.array(d.site_xpos[arm.ref_site])
        ref_ori = np.array(d.site_xmat[arm.ref_site].reshape([3, 3]))
        desired_pos = origin_pos + np.dot(origin_ori, c.goal_pos)
        ori_error = self._ori_error(np.dot(origin_ori, c.goal_ori), ref_ori)
        vel_pos_error = -(np.dot(self._jacp, d.qvel) - np.dot(self._center_jacp, d.qvel))
        vel_ori_error = -(np.dot(self._jacr, d.qvel) - np.dot(self._center_jacr, d.qvel))
        desired_force = np.multiply(desired_pos - ref_pos, np.array(c.kp[0:3])) + np.multiply(vel_pos_error, c.kd[0:3])
        desired_torque = np.multiply(np.array(ori_error), np.array(c.kp[3:6])) + np.multiply(vel_ori_error, c.kd[3:6])
        lambda_full, lambda_pos, lambda_ori, nullspace_matrix = self._opspace(mass_matrix, J_full, J_pos, J_ori)
        if c.uncoupling:
            wrench = np.concatenate([np.dot(lambda_pos, desired_force), np.dot(lambda_ori, desired_torque)])
        else:
            wrench = np.dot(lambda_full, np.concatenate([desired_force, desired_torque]))
        torques = np.dot(J_full.T, wrench) + d.qfrc_bias[qv]
        torques += self._nullspace(
            mass_matrix, nullspace_matrix, c.initial_joint, np.array(d.qpos[arm.qpos_index]), np.array(d.qvel[qv])
        )
        c.torques = torques
        return torques
