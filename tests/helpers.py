"""Scenes with known geometry, rendered by MuJoCo: the ground truth of the geometry tests."""

from __future__ import annotations

import mujoco
import numpy as np

from dexbev.align.depth import TorchDepthEstimator
from dexbev.geometry import CameraView, compose, invert_transform
from dexbev.sim.cameras import RgbdRenderer
from dexbev.sim.tabletop import Camera, Shape, TabletopScene, orbit_camera

#: Boxes standing on the floor (z = 0): name -> (half sizes, centre x, y, yaw deg).
BOXES = {
    "box_a": ((0.05, 0.05, 0.05), (0.20, 0.10), 0.0),
    "box_b": ((0.12, 0.04, 0.08), (-0.25, 0.20), 30.0),
    "box_c": ((0.06, 0.09, 0.15), (0.05, -0.30), -15.0),
}


def box_scene(cameras: list[Camera], width: int, height: int) -> TabletopScene:
    shapes = tuple(
        Shape(name, "box", half, (x, y, half[2]), (0.2 + 0.3 * i, 0.5, 0.8 - 0.3 * i, 1), yaw)
        for i, (name, (half, (x, y), yaw)) in enumerate(BOXES.items())
    )
    return TabletopScene(shapes, tuple(cameras), np.eye(4), width, height)


def random_orbit_cameras(rng, n: int, fovy_deg: float = 60.0) -> list[Camera]:
    cams = []
    for i in range(n):
        target = (rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.0)
        cams.append(
            orbit_camera(
                f"cam{i}", target, rng.uniform(-180, 180), rng.uniform(30, 80), rng.uniform(0.9, 1.8), fovy_deg
            )
        )
    return cams


def render_scene(scene: TabletopScene, width: int, height: int, segmentation: bool = False):
    model = mujoco.MjModel.from_xml_string(scene.to_xml())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with RgbdRenderer(model, width, height) as renderer:
        frames = [renderer.render(data, cam.name, segmentation=segmentation) for cam in scene.cameras]
    return model, frames


def views_in_bev(scene: TabletopScene, frames) -> list[CameraView]:
    T_bev_world = invert_transform(scene.T_world_bev)
    return [CameraView(f.rgb, f.depth, f.K, compose(T_bev_world, f.T_world_cam), f.name) for f in frames]


def write_tabletop_lerobot(
    root, frames, n_frames: int = 3, fps: int = 10, tcp_pose=(0.3, 0.0, 0.3, 0.0, 1.0, 0.0, 0.0)
):
    """A LeRobot v3.0 dataset (written by lerobot itself) of a static box scene seen by rendered cameras.

    Like a public dataset it has no joint positions: only an EE pose feature, a gripper feature and,
    per camera, the image, metric depth, ``K`` and ``T_world_cam``. Returns the dataset root.
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    h, w = frames[0].rgb.shape[:2]
    features = {
        "observation.ee_pose": {"dtype": "float64", "shape": (1, 7), "names": None},
        "observation.gripper": {"dtype": "float32", "shape": (1,), "names": None},
    }
    for f in frames:
        features[f"observation.images.{f.name}"] = {
            "dtype": "image",
            "shape": (h, w, 3),
            "names": ["height", "width", "channels"],
        }
        features[f"observation.depth.{f.name}"] = {"dtype": "float32", "shape": (h, w), "names": ["height", "width"]}
        features[f"observation.camera.{f.name}.K"] = {"dtype": "float64", "shape": (3, 3), "names": None}
        features[f"observation.camera.{f.name}.T_world_cam"] = {"dtype": "float64", "shape": (4, 4), "names": None}
    ds = LeRobotDataset.create(
        "test/tabletop", fps=fps, features=features, root=root, robot_type="panda", use_videos=False
    )
    for t in range(n_frames):
        pose = np.array(tcp_pose, np.float64)
        pose[0] += 0.01 * t  # the TCP moves 1 cm per frame along x
        frame = {
            "observation.ee_pose": pose[None],
            "observation.gripper": np.array([0.2], np.float32),
            "task": "look at the boxes",
        }
        for f in frames:
            frame.update(camera_frame(f.name, f.rgb, f.depth, f.K, f.T_world_cam))
        ds.add_frame(frame)
    ds.save_episode()
    ds.finalize()
    return root


def camera_frame(cam: str, rgb, depth, K, T_world_cam) -> dict:
    """One camera's features of a LeRobot frame, named as the project's sim datasets name them."""
    return {
        f"observation.images.{cam}": rgb,
        f"observation.depth.{cam}": depth,
        f"observation.camera.{cam}.K": K,
        f"observation.camera.{cam}.T_world_cam": T_world_cam,
    }


def camera_fields(cameras) -> dict:
    """The ``source.cameras`` mapping of the LeRobot features the test writers name per camera."""
    return {
        c: {
            "rgb": f"observation.images.{c}",
            "depth": f"observation.depth.{c}",
            "K": f"observation.camera.{c}.K",
            "T_world_cam": f"observation.camera.{c}.T_world_cam",
        }
        for c in cameras
    }


def tabletop_source(root, cameras) -> dict:
    """The dataset-config ``source`` mapping for ``write_tabletop_lerobot``."""
    return {
        "type": "lerobot",
        "root": str(root),
        "fields": {"joint_positions": None, "tcp_pose": "observation.ee_pose", "T_world_base": None, "action": None},
        "gripper": {"feature": "observation.gripper"},
        "cameras": camera_fields(cameras),
    }


class PlaneDepthEstimator(TorchDepthEstimator):
    """A one-layer 'network' the tests set by hand: a 1x1 conv whose bias is the depth of a plane."""

    def build(self, **options):
        import torch

        return torch.nn.Conv2d(3, 1, kernel_size=1)


def through_every_stage(cfg, raw, root, steps: int = 1) -> dict:
    """A raw store through every later stage: aligned -> BEV cache -> loader -> training steps -> LeRobot
    export, reopened with ``LeRobotDataset``. Returns what each stage produced, for the caller's checks."""
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from dexbev.align.stage import align
    from dexbev.config import load_experiment_config
    from dexbev.data.cache_build import build_cache
    from dexbev.data.export import export_lerobot
    from dexbev.data.loader import BevCacheDataset, make_dataloader
    from dexbev.policies.flow.training import train

    aligned = align(cfg, raw, root / "aligned", progress=False)
    index = build_cache(cfg, aligned, root / "cache", workers=1, progress=False)
    ds = BevCacheDataset(root / "cache", views=True)
    batch = next(iter(make_dataloader(ds, batch_size=4, num_workers=0, seed=0)))
    exp = load_experiment_config(
        "demo", ["model=small", "train.init_checkpoint=null", f"train.steps={steps}", "train.batch_size=4"]
    )
    trained = train(exp, [root / "cache"], root / "training", progress=False)
    exported = export_lerobot(aligned, root / "export", repo_id=f"dexbev/{cfg.name}_aligned")
    reopened = LeRobotDataset(f"dexbev/{cfg.name}_aligned", root=exported)
    assert torch.isfinite(batch["actions"]).all() and torch.isfinite(batch["proprio"]).all()
    return {"aligned": aligned, "cache": index, "dataset": ds, "batch": batch, "train": trained, "export": reopened}


#: franka_ros names of the Panda's joints, as its driver publishes them (model joint -> driver name).
FRANKA_NAMES = {
    **{f"robot0_joint{i}": f"panda_joint{i}" for i in range(1, 8)},
    "gripper0_right_finger_joint1": "panda_finger_joint1",
}


def write_lab_lerobot(raw, root, names: dict[str, str], order: list[str], depth_dtype="float32", edit=None):
    """The episodes of a raw (world-frame) Panda store as a LeRobot v3.0 dataset a lab might record: a
    joints-only ``observation.state`` in the driver's names and order (both fingers), no EE field, per
    camera the image, metric depth, ``K`` and ``T_world_cam``, and the base pose. Written by lerobot.

    ``depth_dtype``: the depth feature's type (an integer type stores millimetres); ``edit(episode, t, frame)``
    may change a frame before it is added (bad data)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from dexbev.robots import load_robot

    robot = load_robot(raw.info.robot)
    model = robot.joint_names + [robot.arms["right"].gripper.joint]
    by_driver = {names.get(j, j): j for j in model}
    features = {
        "observation.state": {"dtype": "float64", "shape": (len(order),), "names": order},
        "observation.T_world_base": {"dtype": "float64", "shape": (4, 4), "names": None},
    }
    for cam, spec in raw.info.cameras.items():
        h, w = spec["height"], spec["width"]
        features[f"observation.images.{cam}"] = {
            "dtype": "image",
            "shape": (h, w, 3),
            "names": ["height", "width", "channels"],
        }
        features[f"observation.depth.{cam}"] = {"dtype": depth_dtype, "shape": (h, w), "names": ["height", "width"]}
        features[f"observation.camera.{cam}.K"] = {"dtype": "float64", "shape": (3, 3), "names": None}
        features[f"observation.camera.{cam}.T_world_cam"] = {"dtype": "float64", "shape": (4, 4), "names": None}
    ds = LeRobotDataset.create(
        "lab/panda_pick",
        fps=int(round(raw.info.fps)),
        features=features,
        root=root,
        robot_type="franka",
        use_videos=False,
    )
    finger = robot.arms["right"].gripper
    for ep in raw:
        for t in range(ep.n_frames):
            values = dict(zip(robot.joint_names, ep.joint_positions[t]))
            values[finger.joint] = float(finger.joint_value(ep.gripper[t, 0]))
            state = [
                values[by_driver[n]] if n in by_driver else values[finger.joint] for n in order
            ]  # finger 2 mirrors 1
            frame = {
                "observation.state": np.array(state),
                "observation.T_world_base": ep.T_ref_base[t],
                "task": ep.tasks[t],
            }
            for cam, c in ep.cameras.items():
                depth = c.depth[t]
                if np.issubdtype(np.dtype(depth_dtype), np.integer):
                    depth = np.rint(np.nan_to_num(depth * 1000.0, nan=0.0, posinf=0.0)).clip(0, 65535)
                frame.update(camera_frame(cam, c.rgb[t], depth.astype(depth_dtype), c.K[t], c.T_ref_cam[t]))
            if edit is not None:
                edit(ep.index, t, frame)
            ds.add_frame(frame)
        ds.save_episode()
    ds.finalize()
    return root


def lab_lerobot_source(root, cameras) -> dict:
    """The dataset-config ``source`` of ``write_lab_lerobot``: driver names mapped, the gripper from its finger
    joint."""
    return {
        "type": "lerobot",
        "root": str(root),
        "fields": {
            "joint_positions": "observation.state",
            "tcp_pose": None,
            "T_world_base": "observation.T_world_base",
            "action": None,
        },
        "joint_map": dict(FRANKA_NAMES),
        "cameras": camera_fields(cameras),
    }
