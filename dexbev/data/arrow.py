"""The episode's Arrow encoding: the Parquet schema of a store's episodes, and the conversions both ways.

One row per frame. Camera columns are prefixed with the camera's name and named after their frame
(``agentview.T_world_cam`` in the raw stage, ``agentview.T_bev_cam`` in the aligned one; docs/geometry.md, Conventions).
``docs/data.md`` documents the columns.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from dexbev.data.episode import REFERENCE_FRAME, CameraFrames, Episode, Stage


def _fsl(type_, n: int) -> pa.DataType:
    return pa.list_(type_, n)


def episode_schema(
    stage: Stage,
    cameras: dict[str, dict],
    n_arms: int,
    n_joints: int | None,
    action_dim: int | None,
    has_tcp_pose: bool,
    has_base: bool,
    n_objects: int = 0,
) -> pa.Schema:
    """The Arrow schema of one episode file. ``cameras`` maps name -> ``{"height", "width", "depth"}``.

    Images are raw bytes (row-major, ``uint8`` RGB / ``float32`` depth, shape from the dataset
    info); Parquet's zstd compresses them. Matrices are row-major fixed-size lists.
    """
    ref = REFERENCE_FRAME[stage]
    fields = [
        pa.field("episode_index", pa.int32(), nullable=False),
        pa.field("frame_index", pa.int32(), nullable=False),
        pa.field("timestamp", pa.float64(), nullable=False),
        pa.field("task", pa.string(), nullable=False),
        pa.field("gripper", _fsl(pa.float64(), n_arms), nullable=False),
    ]
    if n_joints:
        fields.append(pa.field("joint_positions", _fsl(pa.float64(), n_joints), nullable=False))
    if has_tcp_pose:
        name = "tcp_pose_base" if stage == "raw" else "tcp_pose_bev"
        fields.append(pa.field(name, _fsl(_fsl(pa.float64(), 7), n_arms), nullable=False))
    if has_base:
        fields.append(pa.field(f"T_{ref}_base", _fsl(pa.float64(), 16), nullable=False))
    if action_dim:
        fields.append(pa.field("action", _fsl(pa.float32(), action_dim), nullable=False))
    if stage == "aligned":
        fields.append(pa.field("tau", pa.float64(), nullable=False))
    if n_objects:
        fields.append(pa.field(f"object_pose_{ref}", _fsl(_fsl(pa.float64(), 7), n_objects), nullable=False))
    for cam, spec in cameras.items():
        fields.append(pa.field(f"{cam}.rgb", pa.binary(), nullable=False))
        if spec.get("depth"):
            fields.append(pa.field(f"{cam}.depth", pa.binary(), nullable=False))
        fields.append(pa.field(f"{cam}.K", _fsl(pa.float64(), 9), nullable=False))
        fields.append(pa.field(f"{cam}.T_{ref}_cam", _fsl(pa.float64(), 16), nullable=False))
    return pa.schema(fields)


def _fixed(values: np.ndarray, type_: pa.DataType) -> pa.Array:
    """A (T, ...) array as a (nested) fixed-size list column."""
    n = len(values)
    flat = pa.array(np.ascontiguousarray(values).reshape(-1), type=_leaf_type(type_))
    arr = flat
    for size in reversed(_list_sizes(type_)):
        arr = pa.FixedSizeListArray.from_arrays(arr, size)
    assert len(arr) == n
    return arr


def _leaf_type(t: pa.DataType) -> pa.DataType:
    while pa.types.is_fixed_size_list(t):
        t = t.value_type
    return t


def _list_sizes(t: pa.DataType) -> list[int]:
    sizes = []
    while pa.types.is_fixed_size_list(t):
        sizes.append(t.list_size)
        t = t.value_type
    return sizes


def _unfixed(column: pa.ChunkedArray | pa.Array, shape: tuple[int, ...], dtype) -> np.ndarray:
    arr = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    while pa.types.is_fixed_size_list(arr.type):
        arr = arr.flatten()
    return arr.to_numpy(zero_copy_only=False).astype(dtype, copy=False).reshape((-1, *shape))


def episode_to_table(ep: Episode, stage: Stage, schema: pa.Schema) -> pa.Table:
    """Encode an episode as a table of the given schema (one row per frame)."""
    ref = REFERENCE_FRAME[stage]
    n = ep.n_frames
    columns = {
        "episode_index": pa.array(np.full(n, ep.index, np.int32)),
        "frame_index": pa.array(np.arange(n, dtype=np.int32)),
        "timestamp": pa.array(np.asarray(ep.timestamps, np.float64)),
        "task": pa.array(list(ep.tasks), pa.string()),
    }

    def put(name, values):
        columns[name] = _fixed(np.asarray(values), schema.field(name).type)

    put("gripper", ep.gripper)
    if "joint_positions" in schema.names:
        put("joint_positions", ep.joint_positions)
    tcp_name = "tcp_pose_base" if stage == "raw" else "tcp_pose_bev"
    if tcp_name in schema.names:
        put(tcp_name, ep.tcp_pose)
    if f"T_{ref}_base" in schema.names:
        put(f"T_{ref}_base", ep.T_ref_base.reshape(n, 16))
    if "action" in schema.names:
        put("action", ep.action)
    if "tau" in schema.names:
        columns["tau"] = pa.array(np.asarray(ep.tau, np.float64))
    if f"object_pose_{ref}" in schema.names:
        put(f"object_pose_{ref}", ep.object_pose)
    for cam, frames in ep.cameras.items():
        columns[f"{cam}.rgb"] = pa.array([np.ascontiguousarray(im).tobytes() for im in frames.rgb], pa.binary())
        if f"{cam}.depth" in schema.names:
            columns[f"{cam}.depth"] = pa.array(
                [np.ascontiguousarray(d, np.float32).tobytes() for d in frames.depth], pa.binary()
            )
        put(f"{cam}.K", frames.K.reshape(n, 9))
        put(f"{cam}.T_{ref}_cam", frames.T_ref_cam.reshape(n, 16))
    missing = set(schema.names) - set(columns)
    if missing:
        raise ValueError(f"episode {ep.index}: no data for columns {sorted(missing)}")
    dropped = _fields_without_column(ep, stage, schema)
    if dropped:
        raise ValueError(
            f"episode {ep.index}: the {stage} store's schema has no column for {dropped}, which the episode carries; "
            "the dataset info must declare every field its episodes hold (writing it would silently drop data)"
        )
    return pa.table([columns[name] for name in schema.names], schema=schema)


def _fields_without_column(ep: Episode, stage: Stage, schema: pa.Schema) -> list[str]:
    """The columns an episode has data for that the schema lacks."""
    ref = REFERENCE_FRAME[stage]
    carried = {
        "joint_positions": ep.joint_positions,
        ("tcp_pose_base" if stage == "raw" else "tcp_pose_bev"): ep.tcp_pose,
        f"T_{ref}_base": ep.T_ref_base,
        "action": ep.action,
        "tau": ep.tau,
        f"object_pose_{ref}": ep.object_pose,
    }
    for cam, frames in ep.cameras.items():
        carried[f"{cam}.rgb"] = frames.rgb
        carried[f"{cam}.depth"] = frames.depth
    return sorted(name for name, values in carried.items() if values is not None and name not in schema.names)


def table_to_episode(table: pa.Table, stage: Stage, cameras: dict[str, dict], n_arms: int, meta: dict) -> Episode:
    """Decode a table written by ``episode_to_table``."""
    ref = REFERENCE_FRAME[stage]
    n = table.num_rows
    names = set(table.column_names)

    def col(name, shape, dtype=np.float64):
        return _unfixed(table.column(name), shape, dtype) if name in names else None

    cams = {}
    for cam, spec in cameras.items():
        h, w = int(spec["height"]), int(spec["width"])
        rgb = np.frombuffer(b"".join(table.column(f"{cam}.rgb").to_pylist()), np.uint8).reshape(n, h, w, 3)
        depth = None
        if f"{cam}.depth" in names:
            depth = np.frombuffer(b"".join(table.column(f"{cam}.depth").to_pylist()), np.float32).reshape(n, h, w)
        cams[cam] = CameraFrames(rgb, depth, col(f"{cam}.K", (3, 3)), col(f"{cam}.T_{ref}_cam", (4, 4)))
    tcp = col("tcp_pose_base" if stage == "raw" else "tcp_pose_bev", (n_arms, 7))
    objects = None
    if f"object_pose_{ref}" in names:
        objects = col(f"object_pose_{ref}", (table.schema.field(f"object_pose_{ref}").type.list_size, 7))
    base = col(f"T_{ref}_base", (4, 4))
    action = col("action", (table.schema.field("action").type.list_size,), np.float32) if "action" in names else None
    joints = None
    if "joint_positions" in names:
        joints = col("joint_positions", (table.schema.field("joint_positions").type.list_size,))
    return Episode(
        index=int(table.column("episode_index")[0].as_py()),
        timestamps=table.column("timestamp").to_numpy(),
        tasks=table.column("task").to_pylist(),
        gripper=col("gripper", (n_arms,)),
        cameras=cams,
        joint_positions=joints,
        tcp_pose=tcp,
        T_ref_base=base,
        action=action,
        tau=table.column("tau").to_numpy() if "tau" in names else None,
        object_pose=objects,
        meta=dict(meta),
    )
