"""Depth for views that lack it: sim replay for sim-born data, or a learned ``DepthEstimator``.

* **Sim replay** (``alignment.depth.missing: sim_replay``): the episode's scene is rebuilt from its
  recorded seed and perturbation (``meta/dexbev_episodes.jsonl``), its recorded actions are
  replayed in MuJoCo, and each camera's depth is rendered at every frame. The replayed joint
  positions are compared with the recorded ones, and a replay that drifts is refused.
* **Estimators** (``alignment.depth.missing: estimator``): any class implementing
  ``DepthEstimator``, named in config as ``module:Class`` with a **local** weights path. Nothing
  downloads: a missing path is an error. The paper uses DepthAnything V3 and FoundationStereo;
  wrap either by subclassing ``TorchDepthEstimator``.
"""

from __future__ import annotations

import importlib
import re
from abc import ABC, abstractmethod
from pathlib import Path

import numpy as np

from dexbev.data.episode import Episode


class DepthEstimator(ABC):
    """Monocular (or stereo, via ``extra``) metric depth from an RGB image and its intrinsics."""

    @abstractmethod
    def predict(self, rgb: np.ndarray, K: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 and 3x3 K -> (H, W) float32 metres (0 where unknown)."""

    def predict_batch(self, rgb: np.ndarray, K: np.ndarray) -> np.ndarray:
        """(T, H, W, 3) and (T, 3, 3) -> (T, H, W). Override to batch on an accelerator."""
        return np.stack([self.predict(im, k) for im, k in zip(rgb, K)])


class TorchDepthEstimator(DepthEstimator):
    """A torch model rebuilt by ``build()`` and loaded from a local state dict (``weights_only=True``)."""

    def __init__(self, weights: str | Path, device: str = "cpu", **options):
        import torch

        path = Path(weights).expanduser()
        if not path.is_file():
            raise FileNotFoundError(
                f"depth estimator weights {path} do not exist; weights load from a local path only "
                "(nothing is downloaded)"
            )
        self.options = options
        self.device = torch.device(device)
        self.model = self.build(**options)
        state = torch.load(path, map_location=self.device, weights_only=True)
        self.model.load_state_dict(state)
        self.model.to(self.device).eval()

    @abstractmethod
    def build(self, **options):
        """Construct the (untrained) torch module whose state dict the weights file holds."""

    def preprocess(self, rgb: np.ndarray, K: np.ndarray):
        import torch

        x = torch.from_numpy(np.array(rgb, order="C")).to(self.device).permute(2, 0, 1).float().div(255.0)
        return x.unsqueeze(0)

    def predict(self, rgb: np.ndarray, K: np.ndarray) -> np.ndarray:
        import torch

        with torch.inference_mode():
            depth = self.model(self.preprocess(rgb, K))
        return depth.reshape(rgb.shape[:2]).float().cpu().numpy()


_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _module_source(module_name: str) -> Path:
    """The source file of a module, found without executing it or any of its parent packages."""
    from importlib.machinery import PathFinder

    path, spec = None, None
    parts = module_name.split(".")
    for i in range(len(parts)):
        spec = PathFinder.find_spec(".".join(parts[: i + 1]), path)
        if spec is None:
            raise ValueError(f"depth estimator module {module_name!r} is not found on the Python path")
        path = spec.submodule_search_locations
    if not spec.origin or not spec.origin.endswith(".py"):
        raise ValueError(
            f"depth estimator module {module_name!r} has no Python source ({spec.origin}); it cannot be "
            "checked before import"
        )
    return Path(spec.origin)


def _declares_estimator(source: Path, class_name: str) -> bool:
    """True when ``source`` defines ``class_name`` deriving (directly or through classes of the same module)
    from a class named ``*DepthEstimator``: the contract, checked on the parsed source, not by running it."""
    import ast

    tree = ast.parse(source.read_text(), str(source))
    bases = {
        node.name: [b.attr if isinstance(b, ast.Attribute) else getattr(b, "id", "") for b in node.bases]
        for node in tree.body
        if isinstance(node, ast.ClassDef)
    }

    def derives(name: str, seen: set) -> bool:
        if name.endswith("DepthEstimator") and name not in bases:
            return True
        if name in seen or name not in bases:
            return False
        return any(derives(b, seen | {name}) for b in bases[name])

    return class_name in bases and derives(class_name, set())


def load_depth_estimator(cfg) -> DepthEstimator:
    """``{class: "package.module:Class", weights: /local/path, options: {...}}`` -> an estimator.

    Importing a module runs its code, so the name is checked first: ``module:Class`` must be plain
    identifiers, the module's source must be found on the Python path without running it (nor its
    parent packages), and that source must define ``Class`` as a subclass of a ``*DepthEstimator``.
    Only then is it imported (and ``issubclass(Class, DepthEstimator)`` checked for real). Name
    only modules you trust: the check proves the shape of the contract, not the code's intent.
    """
    if not cfg or not cfg.get("class"):
        raise ValueError("alignment.depth.estimator must name a class (`module:Class`) and local weights")
    module_name, _, class_name = str(cfg["class"]).partition(":")
    if not class_name:
        module_name, _, class_name = module_name.rpartition(".")
    if not all(_IDENTIFIER.match(p) for p in [*module_name.split("."), class_name]):
        raise ValueError(f"depth estimator class {cfg['class']!r} must be `package.module:Class` (plain identifiers)")
    if not _declares_estimator(_module_source(module_name), class_name):
        raise TypeError(
            f"depth estimator class {cfg['class']!r}: {module_name} defines no class {class_name} derived "
            "from DepthEstimator; it was not imported"
        )
    try:
        cls = getattr(importlib.import_module(module_name), class_name)
    except (ImportError, AttributeError) as err:
        raise ValueError(f"depth estimator class {cfg['class']!r} cannot be imported: {err}") from err
    if not (isinstance(cls, type) and issubclass(cls, DepthEstimator)):
        raise TypeError(f"{cfg['class']!r} is not a DepthEstimator")
    return cls(weights=cfg.get("weights"), **dict(cfg.get("options") or {}))


def replay_depth(ep: Episode, cameras: list[str], joint_tolerance: float = 1e-3) -> tuple[dict[str, np.ndarray], float]:
    """Render ``cameras``' depth for every frame by replaying a sim-born episode; also the max joint drift.

    Needs ``ep.meta`` as written by the sim source (``seed``, ``sim.task``, ``sim.condition``,
    ``sim.robot``, ``sim.image_size``) and the recorded actions.
    """
    # Lazy: only sim datasets replay their scenes, and the benchmark imports robosuite.
    from dexbev.sim.benchmark import BenchmarkEnv
    from dexbev.sim.generate import camera_key
    from dexbev.sim.render_mesh import recorded_render_meshes

    sim = ep.meta.get("sim")
    if not sim or "seed" not in ep.meta:
        raise ValueError(
            f"episode {ep.index}: no sim provenance (seed, task, robot) to replay; only sim-born data can be"
        )
    if ep.action is None or ep.joint_positions is None:
        raise ValueError(f"episode {ep.index}: a replay needs the recorded actions and joint positions")
    depth = {cam: np.empty((ep.n_frames, *ep.cameras[cam].size), np.float32) for cam in cameras}
    drift = 0.0
    with BenchmarkEnv(
        sim["task"], sim["robot"], image_size=tuple(sim["image_size"]), render_meshes=recorded_render_meshes(sim)
    ) as env:
        by_key = {camera_key(c): c for c in env.cameras}
        missing = [c for c in cameras if c not in by_key]
        if missing:
            raise ValueError(f"episode {ep.index}: cameras {missing} are not in the replayed scene ({sorted(by_key)})")
        obs = env.reset(int(ep.meta["seed"]), sim["condition"])
        for t in range(ep.n_frames):
            drift = max(drift, float(np.abs(obs["joint_positions"] - ep.joint_positions[t]).max()))
            if drift > joint_tolerance:
                raise ValueError(
                    f"episode {ep.index} frame {t}: the replay drifted {drift:.2e} rad from the recorded joints "
                    f"(tolerance {joint_tolerance:g}); is this the scene the episode was recorded in?"
                )
            for cam in cameras:
                depth[cam][t] = obs["depth"][by_key[cam]]
            if t + 1 < ep.n_frames:
                obs, _ = env.step(ep.action[t].astype(np.float64))
    return depth, drift
