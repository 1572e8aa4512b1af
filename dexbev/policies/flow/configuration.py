"""``PolicyConfig``: every knob of the policy, with its default and what it does."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

#: Observation encoders (``dexbev.policies.flow.encoders``): what the policy sees.
ENCODERS = ("bev", "state", "dexbev")
#: Per-view image backbones of the token encoder.
BACKBONES = ("cnn", "strided_cnn", "resnet18")
#: Extra channels of the BEV image (``dexbev.policies.flow.bev_input``).
BEV_LAYERS = ("observed", "robot")


@dataclass
class PolicyConfig:
    #: What the policy sees: ``bev`` (the BEV image with its 3D positional embedding) or ``state`` (the
    #: privileged-state baseline of the diagnostic ladder: proprioception + the simulator's object poses).
    encoder: str = "bev"
    #: Channels of the BEV backbone's stages (each halves the resolution twice: stride-2 conv, stride-2 conv).
    channels: tuple[int, ...] = (16, 32, 64)
    #: Width of the fused observation embedding and of the action expert's hidden layers.
    width: int = 128
    #: Hidden layers of the state encoder's MLP.
    state_layers: int = 2
    #: The frame of proprioception and actions: ``bev`` (the shared BEV frame) or ``base`` (each robot's base
    #: frame, the 2D ablation's convention; chunks are turned back into the BEV frame for the controller).
    frame: str = "bev"
    #: Actions per chunk (M) and per-step state size (20-D, two arm slots, docs/design.md#conventions).
    chunk_steps: int = 16
    state_dim: int = 20
    #: Entries of the privileged object state (9 per object: position + 6D rotation); 0 without objects.
    object_dim: int = 0
    #: Number of task ids the task embedding covers.
    n_tasks: int = 1
    #: Euler steps when sampling an action chunk (integrating the flow from noise to actions).
    flow_steps: int = 10
    #: Flow-matching times are drawn as ``sigma = time_max * (1 - Beta(a, b))`` (sigma = 0 is pure noise), so
    #: training favours the noisy end, as pi0 does (its Beta(1.5, 1) on the noise level).
    time_beta: tuple[float, float] = (1.5, 1.0)
    time_max: float = 0.999
    #: Height range (m) mapped to [0, 1] in the 3D positional embedding (x and y span the BEV square).
    height_range: tuple[float, float] = (-0.3, 1.0)
    #: Channels the BEV image carries besides its RGB (``dexbev.policies.flow.bev_input``): ``observed`` (the cells a
    #: camera saw, so an unseen cell is not a black one) and ``robot`` (the robot layer drawn from its model:
    #: occupancy and top height). Empty: RGB alone, as checkpoints before the robot layer were trained.
    bev_layers: tuple[str, ...] = ()
    #: Paint the robot layer into the BEV's colour and height (``bev_input.draw_robot``), so the vertex map's 3D
    #: embedding carries the robot drawn from its model: ``over`` (or true) wherever the robot is on top, ``under``
    #: only over the ground, so the robot never hides an object (the cube under a closing hand); false: not drawn.
    draw_robot: bool | str = False
    #: What the BEV shows where no camera saw: null (RGB 0, no height) or ``ground`` (the support surface: the
    #: ground's median colour and height, ``bev_input.fill_ground``), so a moved camera's shadows and frustum edge
    #: look like the table. Token encoder only.
    bev_fill: str | None = None
    # --- the Dex-BEV token encoder (encoder: dexbev) -------------------------------------------------
    #: Camera views as tokens, and the BEV branch. ``cameras`` picks which of the cache's views become tokens
    #: (empty: all of them; the BEV is built from all of them either way); which have depth comes from the data.
    views: bool = True
    bev: bool = True
    cameras: tuple[str, ...] = ()
    depth_cameras: tuple[str, ...] = ()
    #: ``3d``: each token's positional embedding from its 3D position (vertex map, or vertex spectrum without
    #: depth); ``2d``: a learned embedding per token index (the paper's 2D ablation).
    positional: str = "3d"
    #: Pixels per token side for camera views and for the BEV image; the views' size (from the cache).
    patch: int = 16
    bev_patch: int = 16
    view_size: tuple[int, int] = (128, 128)
    #: The per-view image backbone: ``cnn`` (a small CNN from scratch, the CPU default: a ``patch``-pixel patch
    #: stem, then stride-1 3×3 convs, ``channels``), ``strided_cnn`` (a patch stem of ``patch / 2^(n-1)`` pixels,
    #: then stride-2 3×3 convs, n = len(channels)) or ``resnet18`` (torchvision's, cut after the stage whose
    #: stride is ``patch``: 8 -> layer2, 16 -> layer3).
    #: ``backbone_weights`` is a local file holding a torchvision ResNet-18 ``state_dict`` (nothing downloads);
    #: null trains it from scratch.
    backbone: str = "cnn"
    backbone_weights: str | None = None
    #: Learned soft-prompt tokens per embodiment (X-VLA): ``embodiments`` names them (filled in from the data's
    #: robots); 0 tokens turns them off.
    soft_prompts: int = 0
    embodiments: tuple[str, ...] = ()
    #: The fusion transformer.
    heads: int = 4
    layers: int = 2
    #: 0: every layer is self-attention over all tokens (cost grows with the square of the ~400 view and BEV
    #: tokens); N > 0: N learned latent tokens join the readout, proprioception, language and prompt tokens, read
    #: the view and BEV tokens by one cross-attention, then pass the ``layers`` of self-attention among themselves
    #: (Perceiver-style; linear in the image tokens).
    fusion_latents: int = 0
    #: With latents, views and BEV: one cross-attention per branch, views then BEV, instead of one over both, so
    #: each branch has its own softmax (the BEV's 256 mostly-table tokens do not dilute the views' attention).
    fusion_per_branch: bool = False
    #: Cameras riding on the first arm's TCP (wrist cameras; from the cache, ``on_tcp``), and whether their tokens
    #: also get a 3D embedding of their points in the TCP frame (within ``tcp_bounds`` m of the TCP), which a moved
    #: wrist mount does not change for what the camera sees. Needs ``frame: bev`` and ``positional: 3d``.
    tcp_embedding: bool = False
    tcp_cameras: tuple[str, ...] = ()
    tcp_bounds: tuple = ((-0.4, 0.4), (-0.4, 0.4), (-0.4, 0.4))
    #: Also embed each BEV token's 3D position in the first arm's TCP frame (within ``tcp_bounds``), so a token says
    #: where it is relative to the gripper, a relation that is the same for every robot and camera; the BEV shows
    #: no robot without the robot layer, and the BEV-frame embedding alone leaves the model to subtract the
    #: proprioception itself. Needs ``frame: bev`` and ``positional: 3d``.
    bev_tcp_embedding: bool = False
    #: Probability, per training sample and camera, that the camera's tokens are left out of the fusion (one
    #: camera is always kept), so the view branch cannot lean on any one view; needs ``fusion_latents`` > 0.
    view_dropout: float = 0.0
    #: The instructions of the training set (their words are the language token's vocabulary).
    tasks: tuple[str, ...] = ()
    #: The RoI the 3D coordinates are normalised to, [[x_lo, x_hi], [y_lo, y_hi], [z_lo, z_hi]] in the BEV frame
    #: (filled in from the cache's grid), and the vertex spectrum's LID depths (M, d_min, d_max).
    roi_bounds: tuple = ((-0.75, 0.75), (-0.75, 0.75), (-0.05, 1.0))
    spectrum_depths: int = 16
    spectrum_range: tuple[float, float] = (0.2, 2.5)
    #: Normalisation fitted on the training set: the relative action chunk, and the state encoder's input.
    action_mean: list[float] = field(default_factory=list)
    action_std: list[float] = field(default_factory=list)
    obs_mean: list[float] = field(default_factory=list)
    obs_std: list[float] = field(default_factory=list)

    def __post_init__(self):
        if self.encoder not in ENCODERS:
            raise ValueError(f"policy encoder must be one of {ENCODERS}, got {self.encoder!r}")
        if self.frame not in ("bev", "base"):
            raise ValueError(f"frame must be bev or base, got {self.frame!r}")
        if self.positional not in ("3d", "2d"):
            raise ValueError(f"positional must be 3d or 2d, got {self.positional!r}")
        if self.backbone not in BACKBONES:
            raise ValueError(f"backbone must be one of {BACKBONES}, got {self.backbone!r}")
        if self.backbone == "resnet18" and (self.patch not in (8, 16) or self.bev_patch not in (8, 16)):
            raise ValueError(
                f"the resnet18 backbone gives tokens at stride 8 or 16; patch and bev_patch must be 8 or 16, "
                f"got {self.patch} and {self.bev_patch}"
            )
        if not 0.0 <= self.view_dropout < 1.0 or (self.view_dropout and not self.fusion_latents):
            raise ValueError(f"view_dropout must be in [0, 1) and needs fusion_latents > 0, got {self.view_dropout}")
        for knob in ("tcp_embedding", "bev_tcp_embedding"):
            if getattr(self, knob) and (self.frame != "bev" or self.positional != "3d"):
                raise ValueError(f"{knob} needs frame: bev and positional: 3d (the TCP pose from BEV-frame proprio)")
        unknown = sorted(set(self.bev_layers) - set(BEV_LAYERS))
        if unknown:
            raise ValueError(f"bev_layers: unknown {unknown}; the BEV image's extra channels are {BEV_LAYERS}")
        if self.draw_robot is True:
            self.draw_robot = "over"
        if self.draw_robot not in (False, None, "over", "under"):
            raise ValueError(f"draw_robot must be false, over (true) or under, got {self.draw_robot!r}")
        if self.bev_fill not in (None, "ground") or (self.bev_fill and self.encoder != "dexbev"):
            raise ValueError(f"bev_fill must be null or ground (encoder dexbev), got {self.bev_fill!r}")
        if self.bev_layers and self.backbone == "resnet18":
            raise ValueError("bev_layers need a backbone trained from scratch (cnn, strided_cnn): ResNet-18 reads RGB")
        if self.encoder == "state" and self.object_dim <= 0:
            raise ValueError(
                "the state encoder needs the privileged object state (object_dim > 0): a dataset recorded "
                "with the simulator's object poses (observation.object_pose)"
            )

    def to_dict(self) -> dict:
        d = asdict(self)
        for key in TUPLE_KEYS:
            d[key] = _lists(d[key])
        return d

    @classmethod
    def from_dict(cls, d: dict) -> PolicyConfig:
        d = dict(d)
        for key in TUPLE_KEYS:
            if key in d:
                d[key] = _tuples(d[key])
        return cls(**d)


#: Fields stored as lists in checkpoints and configs, tuples in the dataclass.
TUPLE_KEYS = (
    "channels",
    "height_range",
    "time_beta",
    "cameras",
    "depth_cameras",
    "view_size",
    "tasks",
    "roi_bounds",
    "spectrum_range",
    "embodiments",
    "bev_layers",
    "tcp_cameras",
    "tcp_bounds",
)


def _lists(x):
    return [_lists(v) for v in x] if isinstance(x, (list, tuple)) else x


def _tuples(x):
    return tuple(_tuples(v) for v in x) if isinstance(x, (list, tuple)) else x
