"""Round trips and group laws of cellcal.geometry (property tests)."""

import numpy as np
from hypothesis import given, settings, strategies as st
from scipy.spatial.transform import Rotation

from cellcal.geometry import Pose, left_jacobian_so3, skew, so3_exp

finite = st.floats(-2.0, 2.0, allow_nan=False)
angle = st.floats(-3.0, 3.0, allow_nan=False)


@st.composite
def poses(draw):
    t = [draw(finite) for _ in range(3)]
    axis = np.array([draw(st.floats(-1, 1)) for _ in range(3)])
    if np.linalg.norm(axis) < 1e-3:
        axis = np.array([0.0, 0.0, 1.0])
    w = axis / np.linalg.norm(axis) * draw(st.floats(0.0, 3.1))
    return Pose(so3_exp(w), t)


def close(a: Pose, b: Pose, tol=1e-9):
    return np.allclose(a.R, b.R, atol=tol) and np.allclose(a.t, b.t, atol=tol)


@settings(max_examples=150, deadline=None)
@given(poses())
def test_ur_round_trip(T):
    assert close(Pose.from_ur(T.as_ur()), T)


@settings(max_examples=150, deadline=None)
@given(poses())
def test_matrix_kuka_abb_rpy_round_trips(T):
    assert close(Pose.from_matrix(T.as_matrix()), T)
    assert close(Pose.from_kuka(T.as_kuka()), T, 1e-7)
    trans, q = T.as_abb()
    assert q[0] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
    assert close(Pose.from_abb(trans, q), T)
    assert close(Pose.from_rpy(T.t, T.as_rpy()), T, 1e-7)


@settings(max_examples=100, deadline=None)
@given(poses(), poses(), poses())
def test_group_laws(a, b, c):
    assert close((a @ b) @ c, a @ (b @ c))
    assert close(a @ a.inverse(), Pose.identity())
    assert close(Pose.identity() @ a, a)
    p = np.array([0.3, -0.2, 0.7])
    assert np.allclose((a @ b) @ p, a @ (b @ p))


@settings(max_examples=100, deadline=None)
@given(poses())
def test_exp_log_inverse(T):
    assert close(Pose.exp(T.log()), T, 1e-8)


def test_kuka_convention_on_literal_numbers():
    # A=90 deg about Z: x axis of the tool maps to base y
    T = Pose.from_kuka([100, 200, 300, 90, 0, 0])
    assert np.allclose(T.t, [0.1, 0.2, 0.3])
    assert np.allclose(T.R @ [1, 0, 0], [0, 1, 0])
    # ABC order is Rz(A) Ry(B) Rx(C)
    R = Rotation.from_euler("ZYX", [10, 20, 30], degrees=True).as_matrix()
    assert np.allclose(Pose.from_kuka([0, 0, 0, 10, 20, 30]).R, R)


def test_abb_quaternion_literal():
    # 180 deg about x: q = [0, 1, 0, 0]
    T = Pose.from_abb([0, 0, 0], [0, 1, 0, 0])
    assert np.allclose(T.R, np.diag([1, -1, -1]))


def test_ur_rotation_vector_literal():
    T = Pose.from_ur([0, 0, 0, 0, 0, np.pi / 2])
    assert np.allclose(T.R @ [1, 0, 0], [0, 1, 0])


def test_left_jacobian_matches_finite_difference():
    w = np.array([0.3, -0.5, 0.2])
    J = left_jacobian_so3(w)
    # exp(w + e) ~ exp(J e) exp(w)
    e = 1e-7 * np.array([1.0, 0, 0])
    lhs = so3_exp(w + e) @ so3_exp(w).T
    approx = np.eye(3) + skew(J @ e)
    assert np.allclose(lhs, approx, atol=1e-12)


def test_bad_inputs_raise():
    import pytest
    with pytest.raises(ValueError):
        Pose.from_ur([1, 2, 3, 4, 5])
    with pytest.raises(ValueError):
        Pose.from_matrix(np.diag([1.0, 1, -1, 1]))
