"""The action / proprioception layout (docs/design.md#conventions), in one place.

Per arm ``[x, y, z, r6d(6), gripper]`` = 10 numbers in the BEV frame; two arm slots always (20-D).
A single-arm robot fills slot 0 and its mask marks slot 1 empty (zeros in the vector).
"""

from __future__ import annotations

import numpy as np

from dexbev.geometry.se3 import matrix_to_rot6d, quat_to_matrix, rot6d_to_matrix

ARM_SLOTS = 2
ARM_DIM = 10
STATE_DIM = ARM_SLOTS * ARM_DIM
#: Names of the 20 entries, for metadata and plots.
STATE_NAMES = [
    f"arm{s}.{n}"
    for s in range(ARM_SLOTS)
    for n in ("x", "y", "z", "r11", "r21", "r31", "r12", "r22", "r32", "gripper")
]


def pack_state(positions, quaternions, grippers) -> tuple[np.ndarray, np.ndarray]:
    """(..., A, 3), (..., A, 4) ``[x, y, z, w]``, (..., A) -> (..., 20) vectors and the (2,) arm mask."""
    p = np.asarray(positions, np.float64)
    n_arms = p.shape[-2]
    if not 1 <= n_arms <= ARM_SLOTS:
        raise ValueError(f"the layout has {ARM_SLOTS} arm slots; got {n_arms} arms")
    per_arm = np.concatenate(
        [p, matrix_to_rot6d(quat_to_matrix(quaternions)), np.asarray(grippers, np.float64)[..., None]], axis=-1
    )
    out = np.zeros(p.shape[:-2] + (ARM_SLOTS, ARM_DIM))
    out[..., :n_arms, :] = per_arm
    mask = np.zeros(ARM_SLOTS, bool)
    mask[:n_arms] = True
    return out.reshape(p.shape[:-2] + (STATE_DIM,)), mask


def unpack_state(vectors, mask) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(..., 20) and the arm mask -> positions (..., A, 3), rotation matrices (..., A, 3, 3), grippers (..., A)."""
    v = np.asarray(vectors, np.float64).reshape(np.shape(vectors)[:-1] + (ARM_SLOTS, ARM_DIM))[
        ..., np.asarray(mask, bool), :
    ]
    return v[..., :3], rot6d_to_matrix(v[..., 3:9]), v[..., 9]
