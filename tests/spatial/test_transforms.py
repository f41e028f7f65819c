"""spatial.transforms against an independent computation (scipy.spatial.transform.Rotation, x y z w)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spatial.transforms import (
    mat_between,
    mat_from_yaw,
    quat_between,
    quat_error,
    quat_from_rpy,
    quat_to_mat,
    skew,
    so3_left_jacobian_inv,
    wrap_angle,
)


def _wxyz(r: Rotation) -> np.ndarray:
    return np.roll(r.as_quat(), 1, axis=-1)


def _same_rotation(q: np.ndarray, r: Rotation, atol: float = 1e-12) -> None:
    np.testing.assert_allclose(quat_to_mat(q), r.as_matrix(), atol=atol)


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def test_quat_error_is_the_rotation_vector_of_q_times_conj_target(rng):
    a, b = Rotation.random(200, random_state=1), Rotation.random(200, random_state=2)
    got = quat_error(_wxyz(a), _wxyz(b))
    np.testing.assert_allclose(got, (a * b.inv()).as_rotvec(), atol=1e-12)
    assert np.all(np.linalg.norm(got, axis=-1) <= np.pi + 1e-12)
    np.testing.assert_allclose(quat_error(_wxyz(a), _wxyz(a)), np.zeros((200, 3)), atol=1e-15)
    # the sign of either quaternion does not matter
    np.testing.assert_allclose(quat_error(-_wxyz(a), _wxyz(b)), got, atol=1e-12)


def test_quat_from_rpy_is_extrinsic_xyz(rng):
    rpy = rng.uniform(-np.pi, np.pi, size=(100, 3))
    _same_rotation(quat_from_rpy(rpy), Rotation.from_euler("xyz", rpy))
    assert quat_from_rpy(rpy).shape == (100, 4) and quat_from_rpy(rpy[0]).shape == (4,)
    # the right hand's mount, rpy (pi, 0, -pi/2): Rz(-pi/2) @ Rx(pi), written out
    np.testing.assert_allclose(quat_to_mat(quat_from_rpy([np.pi, 0.0, -np.pi / 2])),
                               [[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]], atol=1e-15)


def test_quat_between_takes_a_onto_b_by_the_smallest_angle(rng):
    a, b = rng.normal(size=(300, 3)), rng.normal(size=(300, 3)) * 5.0
    q = quat_between(a, b)
    ua, ub = a / np.linalg.norm(a, axis=1, keepdims=True), b / np.linalg.norm(b, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", quat_to_mat(q), ua), ub, atol=1e-12)
    # the smallest rotation: its angle is the angle between the directions, about their common normal
    r, _ = Rotation.align_vectors(ub[:1], ua[:1])
    _same_rotation(q[0], r, atol=1e-9)
    angle = 2.0 * np.arccos(np.clip(np.abs(q[:, 0]), 0.0, 1.0))
    np.testing.assert_allclose(angle, np.arccos(np.clip(np.sum(ua * ub, axis=1), -1, 1)), atol=1e-7)


@pytest.mark.parametrize("a", [(0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.3, -0.4, 0.2)])
def test_quat_between_parallel_and_antiparallel(a):
    a = np.asarray(a)
    np.testing.assert_array_equal(quat_between(a, 2.0 * a), [1.0, 0.0, 0.0, 0.0])
    q = quat_between(a, -3.0 * a)
    assert abs(q[0]) < 1e-15  # a half turn ...
    np.testing.assert_allclose(quat_to_mat(q) @ a, -a, atol=1e-12)  # ... that reverses a
    assert abs(np.dot(q[1:], a)) < 1e-12  # about an axis perpendicular to a


def test_mat_between_matches_quat_between_on_unit_vectors(rng):
    a = rng.normal(size=(200, 3))
    b = rng.normal(size=(200, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    R = mat_between(a, b)
    np.testing.assert_allclose(R, quat_to_mat(quat_between(a, b)), atol=1e-9)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-9)
    np.testing.assert_array_equal(mat_between(a[0], a[0]), np.eye(3))
    np.testing.assert_allclose(mat_between(a[0], -a[0]), quat_to_mat(quat_between(a[0], -a[0])), atol=1e-12)
    # one pair gives the same matrix as a batch of one
    np.testing.assert_allclose(mat_between(a[3], b[3]), R[3], atol=1e-15)


def test_mat_from_yaw(rng):
    yaw = rng.uniform(-4, 4, size=50)
    np.testing.assert_allclose(mat_from_yaw(yaw), Rotation.from_euler("z", yaw[:, None]).as_matrix(), atol=1e-12)


def test_skew_is_the_cross_product(rng):
    v, u = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", skew(v), u), np.cross(v, u), atol=1e-14)
    np.testing.assert_array_equal(skew(v[0]), -skew(v[0]).T)


def _log(R: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(R).as_rotvec()


@pytest.mark.parametrize("scale", [1e-9, 0.3, 2.0, 3.0])
def test_so3_left_jacobian_inv_is_the_derivative_of_the_log(rng, scale):
    """``d log(exp(w) R) / dw`` at ``w = 0`` by central differences of scipy's exp/log."""
    phi = rng.normal(size=(5, 3))
    phi *= scale / np.linalg.norm(phi, axis=1, keepdims=True)
    J = so3_left_jacobian_inv(phi)
    h = 1e-6
    for n in range(len(phi)):
        R = Rotation.from_rotvec(phi[n]).as_matrix()
        num = np.stack([(_log(Rotation.from_rotvec(h * e).as_matrix() @ R)
                         - _log(Rotation.from_rotvec(-h * e).as_matrix() @ R)) / (2 * h) for e in np.eye(3)], axis=1)
        np.testing.assert_allclose(J[n], num, atol=1e-6)
    assert so3_left_jacobian_inv(phi[0]).shape == (3, 3)


def test_wrap_angle_maps_to_minus_pi_pi_and_keeps_the_direction():
    a = np.array([0.0, 0.5, np.pi - 1e-9, 3 * np.pi / 2, -3 * np.pi / 2, 7.0, -7.0, 4 * np.pi + 0.25])
    w = wrap_angle(a)
    np.testing.assert_allclose(w, [0.0, 0.5, np.pi - 1e-9, -np.pi / 2, np.pi / 2, 7.0 - 2 * np.pi,
                                   -7.0 + 2 * np.pi, 0.25], atol=1e-12)
    assert np.all(np.abs(w) <= np.pi)
    np.testing.assert_allclose(np.exp(1j * w), np.exp(1j * a), atol=1e-12)  # the same direction
