import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dexbev.geometry import (
    check_transform,
    compose,
    invert_transform,
    make_transform,
    matrix_to_quat,
    matrix_to_rot6d,
    pose_to_transform,
    quat_to_matrix,
    rot6d_to_matrix,
    transform_points,
    transform_to_pose,
)


def random_transform(rng):
    return make_transform(Rotation.random(random_state=rng.integers(1 << 31)).as_matrix(), rng.normal(size=3))


def test_quaternion_order_is_xyzw_like_scipy(rng):
    q = Rotation.random(50, random_state=1).as_quat()  # scipy: [x, y, z, w]
    np.testing.assert_allclose(quat_to_matrix(q), Rotation.from_quat(q).as_matrix(), atol=1e-12)
    # A 90 degree turn about z, written out: [x, y, z, w] = [0, 0, sin 45, cos 45].
    Rz = quat_to_matrix([0, 0, np.sqrt(0.5), np.sqrt(0.5)])
    np.testing.assert_allclose(Rz @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_matrix_to_quat_round_trip_and_sign(rng):
    R = Rotation.random(50, random_state=2).as_matrix()
    q = matrix_to_quat(R)
    assert np.all(q[:, 3] >= 0)
    np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), R, atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(-q), R, atol=1e-12)  # q and -q: the same rotation


def test_rot6d_layout_and_gram_schmidt(rng):
    R = Rotation.random(20, random_state=3).as_matrix()
    r6 = matrix_to_rot6d(R)
    # [r11, r21, r31, r12, r22, r32]: the first two columns, column-major.
    np.testing.assert_array_equal(r6[0], [R[0, 0, 0], R[0, 1, 0], R[0, 2, 0], R[0, 0, 1], R[0, 1, 1], R[0, 2, 1]])
    np.testing.assert_allclose(rot6d_to_matrix(r6), R, atol=1e-12)
    # A scaled, slightly skewed 6D vector maps to the nearest-by-Gram-Schmidt rotation.
    noisy = r6 * 3.0 + rng.normal(scale=1e-3, size=r6.shape)
    back = rot6d_to_matrix(noisy)
    np.testing.assert_allclose(np.swapaxes(back, -1, -2) @ back, np.broadcast_to(np.eye(3), back.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(back), 1.0, atol=1e-12)
    np.testing.assert_allclose(back[..., :, 0], noisy[..., :3] / np.linalg.norm(noisy[..., :3], axis=-1, keepdims=True))


def test_inverse_and_compose_against_numpy(rng):
    T_a_b, T_b_c = random_transform(rng), random_transform(rng)
    np.testing.assert_allclose(invert_transform(T_a_b), np.linalg.inv(T_a_b), atol=1e-12)
    np.testing.assert_allclose(compose(T_a_b, T_b_c), T_a_b @ T_b_c, atol=1e-12)
    p_c = rng.normal(size=(7, 3))
    p_a = transform_points(compose(T_a_b, T_b_c), p_c)
    np.testing.assert_allclose(p_a, (T_a_b @ T_b_c @ np.c_[p_c, np.ones(7)].T).T[:, :3], atol=1e-12)


def test_pose_round_trip(rng):
    T = random_transform(rng)
    p, q = transform_to_pose(T)
    np.testing.assert_allclose(pose_to_transform(p, q), T, atol=1e-12)


@pytest.mark.parametrize(
    "T, message",
    [
        (np.eye(3), "expected a 4x4"),
        (np.diag([1.0, 1.0, 2.0, 1.0]), "not orthonormal"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "det"),
        (np.where(np.eye(4) == 1, np.nan, 0.0), "NaN"),
        (np.vstack([np.eye(4)[:3], [0, 0, 1, 1]]), "bottom row"),
    ],
)
def test_bad_transforms_are_named(T, message):
    with pytest.raises(ValueError, match=message) as err:
        check_transform(T, name="episode 3 frame 17 T_world_cam")
    assert "episode 3 frame 17 T_world_cam" in str(err.value)


@pytest.mark.parametrize(
    "q, message", [([0, 0, 0, 0], "norm 0"), ([0, 0, 0, 1.5], "norm 1.5"), ([0, np.nan, 0, 1], "NaN")]
)
def test_bad_quaternions(q, message):
    with pytest.raises(ValueError, match=message):
        quat_to_matrix(q)


def test_nan_in_pose_is_refused():
    with pytest.raises(ValueError, match="position"):
        pose_to_transform([0.0, np.nan, 0.0], [0, 0, 0, 1])
