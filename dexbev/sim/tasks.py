"""Benchmark tasks of our own design, as robosuite environments (registered with robosuite when this module is
imported, so ``robosuite.make`` finds them by class name).

``CubeToPlate`` (task ``pick_place``): put the red cube on the green plate. The plate lies 20-28 cm from the cube in
a random direction, so at grasp time it is outside the wrist camera's view: where to carry the cube has to come
from the third-person camera (or from memory of it). It keeps Lift's and Stack's table, so the mutator moves its
scene the same way and one BEV RoI covers all three tasks.
"""

from __future__ import annotations

import numpy as np
from robosuite.environments.manipulation.stack import Stack
from robosuite.models.arenas import TableArena
from robosuite.models.objects import BoxObject
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.mjcf_utils import CustomMaterial
from robosuite.utils.observables import Observable, sensor
from robosuite.utils.transform_utils import convert_quat

CUBE_HALF = 0.02  # m, Stack's red cube
PLATE_HALF = (0.05, 0.05, 0.006)  # m: a 10 cm square plate, 1.2 cm thick
# Where the centres may lie, as ((x_min, x_max), (y_min, y_max)) from the table-top centre (m; +x points away from
# the robot). The far edge stays at Stack's: with the layout moving the table out by 10 cm and the base back by 10 cm,
# a cube 12 cm further out put the Panda's shoulder on its joint limit, 4 cm short of the cube.
CUBE_RANGE = ((-0.10, 0.04), (-0.12, 0.12))
PLATE_RANGE = ((-0.14, 0.06), (-0.18, 0.18))
PLATE_DISTANCE = (0.20, 0.28)  # cube-to-plate centre distance (m)


def _wood(texture: str, name: str) -> CustomMaterial:
    return CustomMaterial(
        texture=texture,
        tex_name=name,
        mat_name=f"{name}_mat",
        tex_attrib={"type": "cube"},
        mat_attrib={"texrepeat": "1 1", "specular": "0.4", "shininess": "0.1"},
    )


def sample_placement(rng) -> tuple[np.ndarray, np.ndarray, float, float]:
    """(cube xy, plate xy, cube yaw, plate yaw) relative to the table-top centre, drawn from ``rng`` (numpy's
    global RNG in robosuite's resets, so a seeded reset is reproducible): both centres uniform in their ranges,
    conditioned on the distance between them."""
    for _ in range(10000):
        cube, plate = rng.uniform(*np.array(CUBE_RANGE).T), rng.uniform(*np.array(PLATE_RANGE).T)
        if PLATE_DISTANCE[0] <= np.linalg.norm(plate - cube) <= PLATE_DISTANCE[1]:
            return cube, plate, float(rng.uniform(0, 2 * np.pi)), float(rng.uniform(0, 2 * np.pi))
    raise RuntimeError(f"no cube and plate {PLATE_DISTANCE} m apart inside {CUBE_RANGE} and {PLATE_RANGE} m")


def _yaw_quat_wxyz(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


class CubeToPlate(Stack):
    """Pick the red cube up and put it down on the green plate; success: the cube rests on the plate, released."""

    def _load_model(self):
        # ManipulationEnv's model set-up, skipping Stack's own objects.
        super(Stack, self)._load_model()
        xpos = self.robots[0].robot_model.base_xpos_offset["table"](self.table_full_size[0])
        self.robots[0].robot_model.set_base_xpos(xpos)
        arena = TableArena(
            table_full_size=self.table_full_size, table_friction=self.table_friction, table_offset=self.table_offset
        )
        arena.set_origin([0, 0, 0])
        self.cube = BoxObject(
            name="cube", size=[CUBE_HALF] * 3, rgba=[1, 0, 0, 1], material=_wood("WoodRed", "redwood")
        )
        # Heavy, so a cube dragged across it does not shift it.
        self.plate = BoxObject(
            name="plate", size=list(PLATE_HALF), rgba=[0, 1, 0, 1], material=_wood("WoodGreen", "greenwood"),
            density=5000,
        )  # fmt: skip
        self.model = ManipulationTask(
            mujoco_arena=arena,
            mujoco_robots=[robot.robot_model for robot in self.robots],
            mujoco_objects=[self.cube, self.plate],
        )

    def _setup_references(self):
        super(Stack, self)._setup_references()
        self.cube_body_id = self.sim.model.body_name2id(self.cube.root_body)
        self.plate_body_id = self.sim.model.body_name2id(self.plate.root_body)

    def _reset_internal(self):
        super(Stack, self)._reset_internal()
        if self.deterministic_reset:
            return
        cube, plate, cube_yaw, plate_yaw = sample_placement(np.random)
        top = self.table_offset[2]
        for obj, xy, z, yaw in [(self.cube, cube, CUBE_HALF, cube_yaw), (self.plate, plate, PLATE_HALF[2], plate_yaw)]:
            pos = np.r_[self.table_offset[:2] + xy, top + z]
            self.sim.data.set_joint_qpos(obj.joints[0], np.concatenate([pos, _yaw_quat_wxyz(yaw)]))

    def _setup_observables(self):
        observables = super(Stack, self)._setup_observables()
        if not self.use_object_obs:
            return observables
        sensors = []
        for name, body in [("cube", self.cube_body_id), ("plate", self.plate_body_id)]:

            def pos(obs_cache, body=body):
                return np.array(self.sim.data.body_xpos[body])

            def quat(obs_cache, body=body):
                return convert_quat(np.array(self.sim.data.body_xquat[body]), to="xyzw")

            pos.__name__, quat.__name__ = f"{name}_pos", f"{name}_quat"
            sensors += [sensor(modality="object")(pos), sensor(modality="object")(quat)]
        for s in sensors:
            observables[s.__name__] = Observable(name=s.__name__, sensor=s, sampling_rate=self.control_freq)
        return observables

    def cube_on_plate(self) -> bool:
        """The cube's centre over the plate's top face (in the plate's frame) and resting on it."""
        cube = self.sim.data.body_xpos[self.cube_body_id]
        plate = self.sim.data.body_xpos[self.plate_body_id]
        R_world_plate = self.sim.data.body_xmat[self.plate_body_id].reshape(3, 3)
        local = R_world_plate.T @ (cube - plate)
        over = abs(local[0]) <= PLATE_HALF[0] and abs(local[1]) <= PLATE_HALF[1]
        resting = abs(local[2] - (PLATE_HALF[2] + CUBE_HALF)) <= 0.01
        return bool(over and resting)

    def _check_success(self):
        return self.cube_on_plate() and not self._check_grasp(gripper=self.robots[0].gripper, object_geoms=self.cube)

    def reward(self, action=None):
        return float(self._check_success())

    def visualize(self, vis_settings):
        super(Stack, self).visualize(vis_settings=vis_settings)
