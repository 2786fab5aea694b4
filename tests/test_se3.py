"""Property tests of the SE(3)/screw math against scipy's expm/logm and the group laws."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm, logm

from tooluse.core import se3

floats = st.floats(-1.0, 1.0, allow_nan=False)
vec3 = st.tuples(floats, floats, floats).map(np.array)


@st.composite
def twists(draw, max_angle=np.pi - 1e-3):
    w = draw(vec3)
    n = np.linalg.norm(w)
    angle = draw(st.floats(0.0, max_angle))
    w = w / n * angle if n > 1e-6 else np.zeros(3)
    v = draw(vec3) * draw(st.floats(0.0, 2.0))
    return np.concatenate([w, v])


def _hat(xi):
    X = np.zeros((4, 4))
    X[:3, :3] = se3.skew(xi[:3])
    X[:3, 3] = xi[3:]
    return X


@settings(deadline=None)  # timing is for benchmarks; a loaded machine overran the default 200 ms
@given(twists())
def test_exp_matches_scipy_expm(xi):
    assert np.allclose(se3.exp6(xi), expm(_hat(xi)), atol=1e-9)


@settings(deadline=None)  # timing is for benchmarks; a loaded machine overran the default 200 ms
@given(twists())
def test_exp_of_log_is_identity_map(xi):
    T = se3.exp6(xi)
    assert np.allclose(se3.exp6(se3.log6(T)), T, atol=1e-9)


@settings(deadline=None)
@given(twists(max_angle=3.0))
def test_log_matches_scipy_logm_away_from_pi(xi):
    T = se3.exp6(xi)
    L = np.real(logm(T))
    assert np.allclose(se3.log6(T), np.concatenate([se3.unskew(L[:3, :3]), L[:3, 3]]), atol=1e-6)


def test_log_of_identity():
    S, th = se3.se3_log(np.eye(4))
    assert th == 0.0 and np.all(S == 0)
    assert np.allclose(se3.log6(np.eye(4)), 0)


@pytest.mark.parametrize("angle", [1e-12, 1e-8, 1e-5, 1e-3, np.pi - 1e-3, np.pi - 1e-7, np.pi])
def test_angles_near_zero_and_pi(angle):
    rng = np.random.default_rng(3)
    w = rng.normal(size=3)
    w /= np.linalg.norm(w)
    xi = np.concatenate([w * angle, rng.normal(size=3)])
    T = se3.exp6(xi)
    back = se3.exp6(se3.log6(T))
    assert np.allclose(back, T, atol=1e-9)
    S, th = se3.se3_log(T)
    if angle > se3.TOL.zero:
        assert th == pytest.approx(angle, rel=1e-6, abs=1e-9)
    assert np.allclose(se3.se3_exp(S, th), T, atol=1e-9)


@settings(deadline=None)  # timing is for benchmarks; a loaded machine overran the default 200 ms
@given(twists(), twists())
def test_inverse_and_composition(x1, x2):
    A, B = se3.exp6(x1), se3.exp6(x2)
    assert np.allclose(se3.inv(A) @ A, np.eye(4), atol=1e-12)
    assert np.allclose(se3.inv(se3.inv(A)), A, atol=1e-12)
    assert np.allclose(se3.inv(A @ B), se3.inv(B) @ se3.inv(A), atol=1e-12)
    assert np.allclose(se3.inv_many(np.array([A, B])), np.array([se3.inv(A), se3.inv(B)]), atol=1e-12)


@settings(deadline=None)  # timing is for benchmarks; a loaded machine overran the default 200 ms
@given(twists(), twists())
def test_adjoint_maps_twists_between_frames(x1, x2):
    T = se3.exp6(x1)
    # T exp(xi) T^-1 == exp(Ad_T xi)
    assert np.allclose(T @ se3.exp6(x2) @ se3.inv(T), se3.exp6(se3.adjoint(T) @ x2), atol=1e-9)


@settings(deadline=None)  # timing is for benchmarks; a loaded machine overran the default 200 ms
@given(twists(), st.floats(-5, 5))
def test_exp_many_matches_exp(xi, scale):
    S, _ = se3.screw_from_twist(xi)
    ths = np.linspace(-3, 3, 7) * scale
    assert np.allclose(se3.se3_exp_many(S, ths), [se3.se3_exp(S, t) for t in ths], atol=1e-9)


@settings(deadline=None)  # timing is for benchmarks; a loaded machine overran the default 200 ms
@given(twists(), twists())
def test_screw_between_and_interpolation(x1, x2):
    A, B = se3.exp6(x1), se3.exp6(x2)
    S, th = se3.screw_between(A, B)
    assert np.allclose(A @ se3.se3_exp(S, th), B, atol=1e-8)
    Ss, ths = se3.screw_between(A, B, frame="space")
    assert np.allclose(se3.se3_exp(Ss, ths) @ A, B, atol=1e-8)
    poses = se3.interpolate_poses(A, B)
    assert np.allclose(poses[0], A) and np.allclose(poses[-1], B)
    for P, Q in zip(poses[:-1], poses[1:]):
        d, a = se3.pose_distance(P, Q)
        assert d <= 0.01 + 1e-9 and a <= np.deg2rad(5) + 1e-9


def test_screw_distance_parts():
    a = np.array([0, 0, 1, 0.1, 0, 0.0])
    b = np.array([0, 1, 0, 0.1, 0.2, 0.0])
    dw, dv = se3.screw_distance(a, b)
    assert dw == pytest.approx(np.sqrt(2)) and dv == pytest.approx(0.2)


def test_average_rotations_on_the_group():
    # two rotations of +-80 deg about z: their mean is the identity; the mean of matrices is not a rotation
    R1, R2 = se3.so3_exp([0, 0, np.deg2rad(80)]), se3.so3_exp([0, 0, -np.deg2rad(80)])
    M = se3.average_rotations(np.array([R1, R2]))
    assert np.allclose(M, np.eye(3), atol=1e-12)
    assert not np.allclose((R1 + R2) / 2 @ ((R1 + R2) / 2).T, np.eye(3), atol=1e-3)
    T = se3.average_poses(np.array([se3.transform_from(R1, [1, 0, 0]), se3.transform_from(R2, [0, 1, 0])]))
    assert np.allclose(T[:3, 3], [0.5, 0.5, 0]) and np.allclose(T[:3, :3], np.eye(3), atol=1e-12)


def test_average_screws_adds_angles_and_keeps_axis():
    S = np.array([0, 0, 1, 0.02, -0.01, 0.001])
    avg, total = se3.average_screws([S, S, S], [0.5, 0.7, 0.3])
    assert np.allclose(avg, S) and total == pytest.approx(1.5)
    # axes as lines: opposite signs agree
    avg, n = se3.average_screws([S, -S])
    assert np.allclose(np.abs(avg), np.abs(S)) and n == 2


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.eye(3), "4x4"),
        (np.full((4, 4), np.nan), "finite"),
        (np.diag([1, 1, -1, 1.0]), "reflection"),
        (np.diag([2, 1, 1, 1.0]), "orthonormal"),
    ],
)
def test_check_transform_says_what_was_wrong(bad, match):
    with pytest.raises(ValueError, match=match):
        se3.check_transform(bad)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda a: np.linalg.norm(a) > 1e-3),
       st.sampled_from([0.0, 1e-9, 1e-6, 1e-4, 0.3, 1.0, 2.5, np.pi - 1e-2, np.pi - 1e-4, np.pi - 1e-8]),
       st.floats(0, 1))
def test_closed_form_log_agrees_with_scipy(axis, base, jitter):
    """so3_log's closed form against scipy's quaternion route, singly and batched, near 0 and pi."""
    from scipy.spatial.transform import Rotation

    a = np.asarray(axis) / np.linalg.norm(axis)
    th = min(np.pi, base + jitter * (1e-3 if base > 3 else 1e-2))
    R = Rotation.from_rotvec(a * th).as_matrix()
    ref = Rotation.from_matrix(R).as_rotvec()
    got = se3.so3_log(R)
    if np.pi - th < 1e-6:  # at pi both signs are the same rotation
        assert np.allclose(np.abs(got), np.abs(ref), atol=1e-6)
    else:
        assert np.allclose(got, ref, atol=1e-9)
    assert np.allclose(se3.so3_exp(got), R, atol=1e-9)
    batch = se3.so3_log(np.stack([R, np.eye(3), R.T]))
    assert batch.shape == (3, 3) and np.allclose(batch[0], got) and np.allclose(batch[1], 0)


# ----------------------------------------------------------------------------- batched helpers


def test_quaternion_conversions_match_scipy_including_half_turns():
    from scipy.spatial.transform import Rotation as _R

    rots = _R.random(2000, random_state=3)
    half = _R.from_rotvec(np.pi * np.eye(3))
    near = _R.from_rotvec((np.pi - 1e-7) * np.array([[0.6, 0.8, 0.0]]))
    for r in (rots, half, near):
        M = r.as_matrix()
        q = se3.quaternions_from_matrices(M)
        ref = r.as_quat()
        ref = np.where(ref[:, 3:] < 0, -ref, ref)
        same = np.minimum(np.abs(q - ref).max(axis=1), np.abs(q + ref).max(axis=1))  # w = 0: either sign
        assert same.max() < 1e-12
        assert np.abs(se3.matrices_from_quaternions(q) - M).max() < 1e-12


def test_exp6_many_and_friends_match_their_single_versions():
    rng = np.random.default_rng(4)
    xis = np.vstack([rng.normal(size=(50, 6)), np.c_[np.zeros((3, 3)), rng.normal(size=(3, 3))],
                     1e-8 * rng.normal(size=(2, 6))])
    E = se3.exp6_many(xis)
    for xi, T in zip(xis, E):
        assert np.allclose(T, se3.exp6(xi), atol=1e-12)
    S, th = se3.screws_from_twists(xis)
    for xi, s_, t in zip(xis, S, th):
        s1, t1 = se3.screw_from_twist(xi)
        assert np.allclose(s_, s1) and t == pytest.approx(t1)
    A, B = se3.exp6_many(rng.normal(size=(2, 6)))
    assert np.allclose(se3.sandwich(A, E, B), A @ E @ B, atol=1e-12)
    assert np.allclose(se3.compose_all(E[:4], E[4:9]), E[:4, None] @ E[None, 4:9], atol=1e-12)
    assert np.allclose(se3.adjoint_many(E[:5]), np.array([se3.adjoint(T) for T in E[:5]]))


def test_average_rotations_is_scipys_chordal_mean():
    from scipy.spatial.transform import Rotation as _R

    R = _R.random(30, random_state=8)
    w = np.random.default_rng(0).uniform(0.1, 1.0, 30)
    assert np.allclose(se3.average_rotations(R.as_matrix(), w), R.mean(weights=w).as_matrix(), atol=1e-12)


def test_sandwich_and_compose_all_across_their_blocks():
    """Stacks longer than one block (se3._CHUNK poses) give what one broadcast product gives."""
    rng = np.random.default_rng(11)
    rand = lambda n: np.stack([se3.transform_from(se3.so3_exp(rng.normal(size=3)), rng.normal(size=3)) for _ in range(n)])  # noqa: E731
    A, B = rand(2)
    Ts = rand(2 * se3._CHUNK + 37)
    assert np.allclose(se3.sandwich(A, Ts, B), A @ Ts @ B, atol=1e-12)
    K, P = rand(53), rand(se3._CHUNK // 8 + 3)  # several rows of K per block, a short last block
    assert np.allclose(se3.compose_all(K, P), K[:, None] @ P[None], atol=1e-12)
