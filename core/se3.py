"""SE(3), SO(3) and screw-axis math: the one module every algorithm takes its geometry from.

Conventions (stated once, used everywhere):

* ``T_a_b`` is a 4x4 homogeneous matrix, the pose of frame b in frame a, so
  ``T_a_b @ T_b_c == T_a_c``.
* A screw axis is a 6-vector ``S = (omega, v)``, angular part first (Lynch and Park,
  *Modern Robotics*). A *normalised* screw axis has ``|omega| == 1``, or ``omega == 0`` and
  ``|v| == 1`` (pure translation). A twist ``xi = S * theta`` is an unnormalised screw.
* "Body" screws are expressed in the moving frame: ``T_b = T_a @ exp(S theta)``; "space"
  screws in the fixed frame: ``T_b = exp(S theta) @ T_a``.
* Quaternions are ``[x, y, z, w]`` (scipy's order).

All functions are pure and work on numpy arrays; metres and radians.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray


class _LazyRotation:
    """scipy's ``Rotation``, imported on first use (scipy costs a third of a second to import)."""

    def __getattr__(self, name: str):
        from scipy.spatial.transform import Rotation as R

        globals()["Rotation"] = R  # later calls look the real class up directly
        return getattr(R, name)


Rotation = _LazyRotation()

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Tolerances:
    """Numerical tolerances of the geometry, in one place."""

    #: below this rotation angle (rad) a rotation counts as the identity in exp/log series
    small_angle: float = 1e-6
    #: below this norm a twist or translation counts as zero
    zero: float = 1e-12
    #: allowed deviation of R^T R from I for a matrix to count as a rotation
    orthonormal: float = 1e-6


TOL = Tolerances()


# ----------------------------------------------------------------------------- checks


def check_transform(T: ArrayLike, name: str = "T") -> Array:
    """Return ``T`` as a float 4x4 array after checking it is a rigid transform.

    Raises ``ValueError`` saying what was expected and what arrived.
    """
    A = np.asarray(T, dtype=float)
    if A.shape != (4, 4):
        raise ValueError(f"{name}: expected a 4x4 homogeneous matrix, got shape {A.shape}")
    # plain float arithmetic on purpose: np.allclose and np.linalg.det cost ~100 us and ~15 us a
    # call, and IK and the simulator check every pose they are given
    if not math.isfinite(float(A.sum())):
        raise ValueError(f"{name}: expected finite numbers, got NaN or infinity")
    a, b, c, d = A[3].tolist()
    if abs(a) > 1e-9 or abs(b) > 1e-9 or abs(c) > 1e-9 or abs(d - 1.0) > 1e-9 + 1e-5:  # np.allclose's test
        raise ValueError(f"{name}: expected last row [0, 0, 0, 1], got {A[3].tolist()}")
    _check_rotation(A[:3, :3], f"{name}[:3, :3]")
    return A


def check_rotation(R: ArrayLike, name: str = "R") -> Array:
    """Return ``R`` as a float 3x3 array after checking it is orthonormal with det +1."""
    A = np.asarray(R, dtype=float)
    if A.shape != (3, 3):
        raise ValueError(f"{name}: expected a 3x3 rotation matrix, got shape {A.shape}")
    _check_rotation(A, name)
    return A


_I3 = np.eye(3)


def _check_rotation(A: Array, name: str) -> None:
    """:func:`check_rotation`'s tests on a float (3, 3) array (the determinant as a triple product)."""
    err = float(np.abs(A.T @ A - _I3).max())
    if not math.isfinite(err) or err > TOL.orthonormal * 1e3:
        raise ValueError(f"{name}: expected an orthonormal matrix, R^T R deviates from I by {err:.3g}")
    (a, b, c), (d, e, f), (g, h, i) = A.tolist()
    if a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) < 0:
        raise ValueError(f"{name}: expected a proper rotation (det +1), got a reflection")


def check_screw(S: ArrayLike, name: str = "S") -> Array:
    """Return ``S`` as a float 6-vector ``(omega, v)``."""
    A = np.asarray(S, dtype=float).reshape(-1)
    if A.shape != (6,):
        raise ValueError(f"{name}: expected a screw 6-vector (omega, v), got shape {A.shape}")
    if not np.all(np.isfinite(A)):
        raise ValueError(f"{name}: expected finite numbers, got NaN or infinity")
    return A


# ----------------------------------------------------------------------------- basics


def skew(w: ArrayLike) -> Array:
    """The 3x3 skew-symmetric matrix ``[w]`` with ``[w] @ x == cross(w, x)``."""
    x, y, z = np.asarray(w, dtype=float).reshape(3)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def unskew(W: ArrayLike) -> Array:
    """Inverse of :func:`skew`."""
    W = np.asarray(W, dtype=float)
    return np.array([W[2, 1], W[0, 2], W[1, 0]])


def transform_from(R: ArrayLike | None = None, p: ArrayLike | None = None) -> Array:
    """A 4x4 transform from a rotation matrix and a translation (either may be omitted)."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = np.asarray(R, dtype=float)
    if p is not None:
        T[:3, 3] = np.asarray(p, dtype=float).reshape(3)
    return T


def transform_from_pq(position: ArrayLike, quaternion: ArrayLike) -> Array:
    """A 4x4 transform from a position and a quaternion ``[x, y, z, w]``."""
    return transform_from(matrices_from_quaternions(quaternion)[0], position)


def pq_from_transform(T: ArrayLike) -> tuple[Array, Array]:
    """Position and quaternion ``[x, y, z, w]`` (w >= 0) of a 4x4 transform."""
    T = np.asarray(T, dtype=float)
    return T[:3, 3].copy(), quaternions_from_matrices(T[None, :3, :3])[0]


def norms(x: ArrayLike, axis: int = -1, keepdims: bool = False) -> Array:
    """Euclidean norms along ``axis``: what ``np.linalg.norm(x, axis=axis)`` computes for real
    input (``sqrt(add.reduce(x * x))``, the same floats), without its per-call overhead."""
    x = np.asarray(x, dtype=float)
    return np.sqrt(np.add.reduce(x * x, axis=axis, keepdims=keepdims))


def cross(a: ArrayLike, b: ArrayLike) -> Array:
    """``np.cross`` of 3-vectors along the last axis (broadcast), with the same products and
    differences, without its axis handling (~15 us a call)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def quaternions_from_matrices(R: ArrayLike) -> Array:
    """Quaternions ``[x, y, z, w]`` (N, 4), w >= 0, of rotation matrices (N, 3, 3): Shepperd's method
    (from the largest of the trace and the diagonal, as scipy's ``Rotation.from_matrix`` does for a
    rotation matrix, without its per-call cost)."""
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    N = len(R)
    R00, R01, R02 = R[:, 0, 0], R[:, 0, 1], R[:, 0, 2]
    R10, R11, R12 = R[:, 1, 0], R[:, 1, 1], R[:, 1, 2]
    R20, R21, R22 = R[:, 2, 0], R[:, 2, 1], R[:, 2, 2]
    d = np.empty((N, 4))
    d[:, 0], d[:, 1], d[:, 2] = R00, R11, R22
    tr = d[:, 3] = R00 + R11 + R22
    k = np.argmax(d, axis=1)
    # the four cases' quaternions for every matrix (largest of x, y, z or w first), then each
    # matrix's own case picked: no masked copies
    s01, s02, s12 = R10 + R01, R20 + R02, R21 + R12
    d21, d02, d10 = R21 - R12, R02 - R20, R10 - R01
    one_m = 1.0 - tr
    Q = np.empty((4, N, 4))
    Q[0, :, 0], Q[0, :, 1], Q[0, :, 2], Q[0, :, 3] = one_m + 2.0 * R00, s01, s02, d21
    Q[1, :, 0], Q[1, :, 1], Q[1, :, 2], Q[1, :, 3] = s01, one_m + 2.0 * R11, s12, d02
    Q[2, :, 0], Q[2, :, 1], Q[2, :, 2], Q[2, :, 3] = s02, s12, one_m + 2.0 * R22, d10
    Q[3, :, 0], Q[3, :, 1], Q[3, :, 2], Q[3, :, 3] = d21, d02, d10, 1.0 + tr
    q = Q[k, np.arange(N)]
    q /= norms(q)[:, None]
    return np.where(q[:, 3:] < 0, -q, q)


def inv(T: ArrayLike) -> Array:
    """Inverse of a rigid transform, computed as ``[R^T, -R^T p]``."""
    T = np.asarray(T, dtype=float)
    R, p = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ p
    return out


def adjoint(T: ArrayLike) -> Array:
    """The 6x6 adjoint ``Ad_T`` mapping twists ``(omega, v)`` in frame b to frame a for ``T = T_a_b``."""
    T = np.asarray(T, dtype=float)
    R, p = T[:3, :3], T[:3, 3]
    Ad = np.zeros((6, 6))
    Ad[:3, :3] = R
    Ad[3:, 3:] = R
    Ad[3:, :3] = skew(p) @ R
    return Ad


def rotation_angle(R: ArrayLike) -> float:
    """Rotation angle in [0, pi] of a rotation matrix."""
    return float(np.linalg.norm(so3_log(np.asarray(R, dtype=float))))


# ----------------------------------------------------------------------------- SO(3)


def so3_exp(omega_theta: ArrayLike) -> Array:
    """``exp([omega theta])`` for an exponential-coordinates 3-vector (Rodrigues' formula)."""
    w = np.asarray(omega_theta, dtype=float).reshape(3)
    return exp6_many(np.concatenate([w, np.zeros(3)])[None])[0, :3, :3]


def _rotvec_many(R: Array) -> Array:
    """Exponential coordinates (N, 3) of rotation matrices (N, 3, 3), in closed form.

    ``theta = atan2(|vee(R - R^T)| / 2, (trace R - 1) / 2)``; the axis is ``vee(R - R^T)`` scaled
    by ``theta / (2 sin theta)`` (its series below 1e-4 rad), and within 0.01 rad of pi, where
    that vector vanishes, the column of largest diagonal of the symmetric part
    ``(sym(R) - cos theta I) / (1 - cos theta) = a a^T``, signed by the vee vector. Accurate near
    0 and near pi; scipy's ``Rotation.from_matrix`` gives the same to 1e-12 but costs about 100
    microseconds a call, which IK paid thousands of times per trajectory.
    """
    v = np.empty((len(R), 3))
    v[:, 0], v[:, 1], v[:, 2] = R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]
    c = np.clip((R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2] - 1.0) / 2.0, -1.0, 1.0)
    sn = 0.5 * norms(v)
    th = np.arctan2(sn, c)
    factor = np.where(th < 1e-4, 0.5 * (1.0 + th**2 / 6.0), th / (2.0 * np.where(sn > 0, sn, 1.0)))
    out = v * factor[:, None]
    near_pi = np.pi - th < 1e-2
    if near_pi.any():
        Rp = R[near_pi]
        cp = c[near_pi][:, None, None]
        M = (0.5 * (Rp + np.transpose(Rp, (0, 2, 1))) - cp * np.eye(3)) / (1.0 - cp)
        k = np.argmax(np.diagonal(M, axis1=1, axis2=2), axis=1)
        idx = np.arange(len(Rp))
        a = M[idx, :, k] / np.sqrt(np.maximum(M[idx, k, k], 1e-300))[:, None]
        a /= norms(a, keepdims=True)
        flip = np.einsum("ni,ni->n", a, v[near_pi]) < 0
        out[near_pi] = np.where(flip[:, None], -a, a) * th[near_pi, None]
    return out


def so3_log(R: ArrayLike) -> Array:
    """Exponential coordinates ``omega * theta`` (theta in [0, pi]) of a rotation matrix (3, 3),
    or (N, 3) of a stack (N, 3, 3); accurate near 0 and near pi (see :func:`_rotvec_many`)."""
    R = np.asarray(R, dtype=float)
    if R.ndim == 2:
        return _rotvec_many(R[None])[0]
    return _rotvec_many(R.reshape(-1, 3, 3))


# ----------------------------------------------------------------------------- SE(3)


def _G(omega_theta: Array) -> Array:
    """The matrix G with ``p = G v_theta / theta``... in closed form: translation part of exp.

    For a twist xi = (w, u) (unnormalised, w = omega*theta, u = v*theta), the translation of
    exp([xi]) is ``J @ u`` with J the left Jacobian of SO(3); this returns J.
    """
    th = float(np.linalg.norm(omega_theta))
    W = skew(omega_theta)
    if th < 1e-4:
        # series: J = I + W/2 + W^2/6 + O(th^3)
        return np.eye(3) + W / 2.0 + W @ W / 6.0
    return np.eye(3) + (1.0 - np.cos(th)) / th**2 * W + (th - np.sin(th)) / th**3 * (W @ W)


def _G_inv(omega_theta: Array) -> Array:
    """Inverse of :func:`_G` (the inverse left Jacobian of SO(3))."""
    th = float(np.linalg.norm(omega_theta))
    W = skew(omega_theta)
    if th < 1e-4:
        return np.eye(3) - W / 2.0 + W @ W / 12.0
    half = th / 2.0
    coef = (1.0 - half * np.cos(half) / np.sin(half)) / th**2
    return np.eye(3) - W / 2.0 + coef * (W @ W)


def exp6(xi: ArrayLike) -> Array:
    """``exp([xi])`` for a twist ``xi = S * theta = (omega*theta, v*theta)`` (Modern Robotics' MatrixExp6)."""
    xi = check_screw(xi, "xi")
    T = np.eye(4)
    T[:3, :3] = so3_exp(xi[:3])
    T[:3, 3] = _G(xi[:3]) @ xi[3:]
    return T


def log6(T: ArrayLike) -> Array:
    """Twist ``xi = (omega*theta, v*theta)`` with ``exp6(xi) == T`` and rotation angle in [0, pi]."""
    T = np.asarray(T, dtype=float)
    w = so3_log(T[:3, :3])
    return np.concatenate([w, _G_inv(w) @ T[:3, 3]])


def se3_exp(S: ArrayLike, theta: float) -> Array:
    """``exp([S] theta)`` for a screw axis ``S = (omega, v)`` and an angle (rad, or metres for translation)."""
    return exp6(check_screw(S) * float(theta))


def se3_log(T: ArrayLike) -> tuple[Array, float]:
    """Normalised screw axis ``S = (omega, v)`` and angle ``theta >= 0`` with ``se3_exp(S, theta) == T``.

    ``|omega| == 1`` when T rotates; for a pure translation ``omega == 0`` and ``|v| == 1``, theta
    being the distance. The identity gives ``S == 0`` and ``theta == 0``.
    """
    xi = log6(T)
    return screw_from_twist(xi)


def screw_from_twist(xi: ArrayLike) -> tuple[Array, float]:
    """Split a twist into a normalised screw axis and its angle (see :func:`se3_log`)."""
    xi = check_screw(xi, "xi")
    th = float(np.linalg.norm(xi[:3]))
    if th > TOL.zero:  # any rotation at all: exact, even if the axis is then far away (large v)
        return xi / th, th
    d = float(np.linalg.norm(xi[3:]))
    if d > TOL.zero:
        return np.concatenate([np.zeros(3), xi[3:] / d]), d
    return np.zeros(6), 0.0


def screw_between(T_w_a: ArrayLike, T_w_b: ArrayLike, frame: str = "body") -> tuple[Array, float]:
    """Normalised screw and angle moving pose a to pose b.

    ``frame="body"``: ``T_w_b == T_w_a @ se3_exp(S, theta)`` (S in frame a).
    ``frame="space"``: ``T_w_b == se3_exp(S, theta) @ T_w_a`` (S in frame w).
    """
    if frame == "body":
        return se3_log(inv(T_w_a) @ np.asarray(T_w_b, dtype=float))
    if frame == "space":
        return se3_log(np.asarray(T_w_b, dtype=float) @ inv(T_w_a))
    raise ValueError(f"frame: expected 'body' or 'space', got {frame!r}")


def screw_path_length(S: ArrayLike, theta: float) -> tuple[float, float]:
    """(distance travelled by the frame origin in metres, rotation in rad) along ``exp(S t)``, t in [0, theta]."""
    S = check_screw(S)
    th = abs(float(theta))
    return th * float(np.linalg.norm(S[3:])), th * float(np.linalg.norm(S[:3]))


def screw_steps(dist: ArrayLike, rot: ArrayLike, max_step_m: float, max_step_rad: float) -> np.ndarray:
    """How many equal steps (int, at least 1; the shape of ``dist`` and ``rot``) keep neighbours along
    screw paths of length ``dist`` (m) and turn ``rot`` (rad) at most ``max_step_m`` and ``max_step_rad``
    apart. A whole number of steps give or take float noise (12 pi / 4.5 degrees = 480 + 1 ulp) is that
    number."""
    n = np.ceil(np.maximum(np.asarray(dist, dtype=float) / max_step_m, np.asarray(rot, dtype=float) / max_step_rad) - 1e-9)
    return np.maximum(1, n.astype(int))


def interpolate_screw(
    T_w_a: ArrayLike,
    S: ArrayLike,
    theta: float,
    max_step_m: float = 0.009,
    max_step_rad: float = np.deg2rad(4.5),
    include_start: bool = True,
) -> list[Array]:
    """Poses along the body screw ``T_w_a @ exp(S t)`` for t from 0 to theta, dense enough that
    neighbours are at most ``max_step_m`` and ``max_step_rad`` apart."""
    T_w_a = np.asarray(T_w_a, dtype=float)
    dist, rot = screw_path_length(S, theta)
    n = int(screw_steps(dist, rot, max_step_m, max_step_rad))
    ts = np.linspace(0.0, float(theta), n + 1)
    if not include_start:
        ts = ts[1:]
    return list(T_w_a @ se3_exp_many(S, ts))


def interpolate_poses(
    T_w_a: ArrayLike, T_w_b: ArrayLike, max_step_m: float = 0.009, max_step_rad: float = np.deg2rad(4.5),
    include_start: bool = True,
) -> list[Array]:
    """Screw interpolation from pose a to pose b (both in frame w), dense as :func:`interpolate_screw`."""
    S, th = screw_between(T_w_a, T_w_b)
    poses = interpolate_screw(T_w_a, S, th, max_step_m, max_step_rad, include_start)
    poses[-1] = np.asarray(T_w_b, dtype=float).copy()
    return poses


def screw_distance(S1: ArrayLike, S2: ArrayLike) -> tuple[float, float]:
    """Euclidean distances between the omega parts and between the v parts of two screw axes."""
    S1, S2 = check_screw(S1, "S1"), check_screw(S2, "S2")
    return float(np.linalg.norm(S1[:3] - S2[:3])), float(np.linalg.norm(S1[3:] - S2[3:]))


def pose_distance(T1: ArrayLike, T2: ArrayLike) -> tuple[float, float]:
    """(translation distance in metres, rotation angle in rad) between two poses."""
    T1, T2 = np.asarray(T1, dtype=float), np.asarray(T2, dtype=float)
    return float(np.linalg.norm(T1[:3, 3] - T2[:3, 3])), rotation_angle(T1[:3, :3].T @ T2[:3, :3])


# ----------------------------------------------------------------------------- averages


def _quaternion_scatter(Rsum: Array, wsum: Array) -> Array:
    """``sum_i w_i q_i q_i^T`` (..., 4, 4), quaternions ``[x, y, z, w]``, from the weighted sums of
    the rotation matrices ``Rsum = sum_i w_i R_i`` (..., 3, 3) and of the weights ``wsum`` (...,).

    For a unit quaternion every product of two of its components is linear in the entries of its
    rotation matrix (4 x^2 = 1 + R00 - R11 - R22, 4 x y = R01 + R10, 4 w x = R21 - R12, ...), so the
    scatter of N quaternions is a linear function of their summed matrices: no quaternion is
    computed. Exact for rotation matrices (the sign of each q drops out of q q^T)."""
    R00, R01, R02 = Rsum[..., 0, 0], Rsum[..., 0, 1], Rsum[..., 0, 2]
    R10, R11, R12 = Rsum[..., 1, 0], Rsum[..., 1, 1], Rsum[..., 1, 2]
    R20, R21, R22 = Rsum[..., 2, 0], Rsum[..., 2, 1], Rsum[..., 2, 2]
    M = np.empty(Rsum.shape[:-2] + (4, 4))
    M[..., 0, 0] = wsum + R00 - R11 - R22
    M[..., 1, 1] = wsum - R00 + R11 - R22
    M[..., 2, 2] = wsum - R00 - R11 + R22
    M[..., 3, 3] = wsum + R00 + R11 + R22
    M[..., 0, 1] = M[..., 1, 0] = R01 + R10
    M[..., 0, 2] = M[..., 2, 0] = R02 + R20
    M[..., 1, 2] = M[..., 2, 1] = R12 + R21
    M[..., 0, 3] = M[..., 3, 0] = R21 - R12
    M[..., 1, 3] = M[..., 3, 1] = R02 - R20
    M[..., 2, 3] = M[..., 3, 2] = R10 - R01
    return 0.25 * M


def average_rotations(Rs: ArrayLike, weights: ArrayLike | None = None) -> Array:
    """Chordal L2 mean of rotations computed on the quaternion sphere, as scipy's ``Rotation.mean``:
    the eigenvector of the largest eigenvalue of the weighted sum of ``q q^T`` (built from the
    weighted sum of the matrices, :func:`_quaternion_scatter`)."""
    Rs = np.asarray(Rs, dtype=float).reshape(-1, 3, 3)
    w = np.ones(len(Rs)) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
    _, vecs = np.linalg.eigh(_quaternion_scatter((w[:, None, None] * Rs).sum(axis=0), w.sum()))
    return matrices_from_quaternions(vecs[:, -1])[0]


def average_poses(Ts: ArrayLike, weights: ArrayLike | None = None) -> Array:
    """Mean pose: rotations averaged as rotations, positions averaged arithmetically."""
    Ts = np.asarray(Ts, dtype=float)
    if Ts.ndim != 3 or Ts.shape[1:] != (4, 4) or len(Ts) == 0:
        raise ValueError(f"Ts: expected a non-empty stack of 4x4 transforms, got shape {Ts.shape}")
    w = np.ones(len(Ts)) if weights is None else np.asarray(weights, dtype=float)
    out = np.eye(4)
    out[:3, :3] = average_rotations(Ts[:, :3, :3], w)
    out[:3, 3] = (w[:, None] * Ts[:, :3, 3]).sum(axis=0) / w.sum()
    return out


def average_pq_many(Ts: ArrayLike) -> tuple[Array, Array]:
    """:func:`average_poses_many` as positions (K, 3) and quaternions ``[x, y, z, w]`` (K, 4, unit,
    w >= 0, as :func:`quaternions_from_matrices` gives them): the mean quaternion itself, without the
    round trip through a matrix."""
    Ts = np.asarray(Ts, dtype=float)
    if Ts.ndim != 4 or Ts.shape[2:] != (4, 4) or Ts.shape[1] == 0:
        raise ValueError(f"Ts: expected K non-empty stacks of 4x4 transforms, got shape {Ts.shape}")
    K, N = Ts.shape[:2]
    _, vecs = np.linalg.eigh(_quaternion_scatter(Ts[:, :, :3, :3].sum(axis=1), np.full(K, float(N))))
    q = vecs[:, :, -1]
    q = q / norms(q, keepdims=True)
    return Ts[:, :, :3, 3].sum(axis=1) / float(N), np.where(q[:, 3:] < 0, -q, q)


def average_poses_many(Ts: ArrayLike) -> Array:
    """:func:`average_poses` (unweighted) of K stacks at once: (K, 4, 4) means of Ts (K, N, 4, 4),
    the K quaternion scatters built from the summed matrices and their eigenproblems solved in one batch."""
    Ts = np.asarray(Ts, dtype=float)
    if Ts.ndim != 4 or Ts.shape[2:] != (4, 4) or Ts.shape[1] == 0:
        raise ValueError(f"Ts: expected K non-empty stacks of 4x4 transforms, got shape {Ts.shape}")
    K, N = Ts.shape[:2]
    _, vecs = np.linalg.eigh(_quaternion_scatter(Ts[:, :, :3, :3].sum(axis=1), np.full(K, float(N))))
    out = np.zeros((K, 4, 4))
    out[:, :3, :3] = matrices_from_quaternions(vecs[:, :, -1])
    out[:, :3, 3] = Ts[:, :, :3, 3].sum(axis=1) / float(N)
    out[:, 3, 3] = 1.0
    return out


def average_screws(Ss: ArrayLike, thetas: ArrayLike | None = None) -> tuple[Array, float]:
    """Average of normalised screw axes, and the summed angle.

    With angles, the twists ``S_i * theta_i`` are summed and the sum normalised: for screws that
    share one axis this gives that axis back exactly with the total angle, and noise averages out
    in proportion to the angles ("average the axis, add the angles"). Without angles, the axes are
    treated as lines (``S`` and ``-S`` alike): each is flipped to agree with the first, the unit
    axes are averaged and the result renormalised; the angle returned is then the count.
    The result keeps the orientation of the largest contribution; ``(0, 0)`` if everything cancels.
    """
    Ss = np.asarray(Ss, dtype=float).reshape(-1, 6)
    if len(Ss) == 0:
        raise ValueError("Ss: expected at least one screw axis, got none")
    if thetas is None:
        ref = Ss[0]
        signs = np.where(Ss @ ref < 0.0, -1.0, 1.0)
        S, _ = screw_from_twist((Ss * signs[:, None]).mean(axis=0))
        return S, float(len(Ss))
    th = np.asarray(thetas, dtype=float).reshape(-1)
    if th.shape != (len(Ss),):
        raise ValueError(f"thetas: expected {len(Ss)} angles, got shape {th.shape}")
    ref = Ss[int(np.argmax(np.abs(th)))] * np.sign(th[int(np.argmax(np.abs(th)))] or 1.0)
    S, total = screw_from_twist((Ss * th[:, None]).sum(axis=0))
    if S @ ref < 0:
        S, total = -S, -total
    return S, total


def se3_exp_many(S: ArrayLike, thetas: ArrayLike) -> Array:
    """``exp([S] theta)`` for one screw axis and many angles: an (N, 4, 4) stack (vectorised)."""
    S = check_screw(S)
    th = np.asarray(thetas, dtype=float).reshape(-1)
    return exp6_many(th[:, None] * S[None, :])


def exp6_many(xis: ArrayLike) -> Array:
    """``exp([xi])`` (N, 4, 4) for a stack of twists ``xi = (omega*theta, v*theta)`` (N, 6): :func:`exp6`
    vectorised (Rodrigues for the rotation, the left Jacobian for the translation)."""
    xi = np.asarray(xis, dtype=float).reshape(-1, 6)
    w, v = xi[:, :3], xi[:, 3:]
    th = norms(w)
    small = th < 1e-6
    safe = np.where(small, 1.0, th)
    W = skew_many(w)
    W2 = W @ W
    A = np.where(small, 1.0 - th**2 / 6.0, np.sin(safe) / safe)
    B = np.where(small, 0.5 - th**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    C = np.where(small, 1.0 / 6.0 - th**2 / 120.0, (safe - np.sin(safe)) / safe**3)
    out = np.zeros((len(xi), 4, 4))
    out[:, :3, :3] = np.eye(3) + A[:, None, None] * W + B[:, None, None] * W2
    G = np.eye(3) + B[:, None, None] * W + C[:, None, None] * W2
    out[:, :3, 3] = np.einsum("nij,nj->ni", G, v)
    out[:, 3, 3] = 1.0
    return out


def inv_many(Ts: ArrayLike) -> Array:
    """Inverses of an (N, 4, 4) stack of rigid transforms (vectorised :func:`inv`)."""
    Ts = np.asarray(Ts, dtype=float)
    out = np.zeros((len(Ts), 4, 4))
    out[:, 3, 3] = 1.0
    Rt = np.transpose(Ts[:, :3, :3], (0, 2, 1))
    out[:, :3, :3] = Rt
    out[:, :3, 3] = -np.einsum("nij,nj->ni", Rt, Ts[:, :3, 3])
    return out


def sandwich(A: ArrayLike, Ts: ArrayLike, B: ArrayLike) -> Array:
    """``A @ T @ B`` for every pose of a stack ``Ts`` (N, 4, 4) and fixed transforms ``A``, ``B`` (4, 4).

    Written as two plain matrix products on the flattened stack, block by block: numpy's broadcast
    matmul of many 4x4s is about ten times slower. (On a loaded machine, multi-threaded BLAS contends: the
    benchmarks run with one BLAS thread.)
    """
    A, Ts, B = (np.asarray(x, dtype=float) for x in (A, Ts, B))
    out = np.empty((len(Ts), 4, 4))
    for a in range(0, len(Ts), _CHUNK):
        T = Ts[a:a + _CHUNK]
        n = len(T)
        TB = (T.reshape(-1, 4) @ B).reshape(n, 4, 4)
        out[a:a + n] = (A @ TB.transpose(1, 0, 2).reshape(4, -1)).reshape(4, n, 4).transpose(1, 0, 2)
    return out


#: poses per block of :func:`sandwich`: temporaries of 128 KB come from memory the allocator reuses;
#: a fresh multi-megabyte temporary per product costs page faults, 3-4x the arithmetic here
_CHUNK = 1024


def compose_all(A: ArrayLike, B: ArrayLike) -> Array:
    """Every ``A_k @ B_p``: (K, P, 4, 4) for stacks A (K, 4, 4) and B (P, 4, 4), as one matrix product."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    K, P = len(A), len(B)
    Bt = B.transpose(1, 0, 2).reshape(4, P * 4)
    out = np.empty((K, P, 4, 4))
    step = max(1, _CHUNK // max(P, 1))  # rows of A per block (see _CHUNK)
    for a in range(0, K, step):
        k = len(A[a:a + step])
        out[a:a + k] = (A[a:a + k].reshape(k * 4, 4) @ Bt).reshape(k, 4, P, 4).transpose(0, 2, 1, 3)
    return out


def adjoint_many(Ts: ArrayLike) -> Array:
    """Adjoint maps (N, 6, 6) of a stack of transforms (N, 4, 4): :func:`adjoint` vectorised."""
    Ts = np.asarray(Ts, dtype=float).reshape(-1, 4, 4)
    R, p = Ts[:, :3, :3], Ts[:, :3, 3]
    Ad = np.zeros((len(Ts), 6, 6))
    Ad[:, :3, :3] = R
    Ad[:, 3:, 3:] = R
    Ad[:, 3:, :3] = skew_many(p) @ R
    return Ad


def skew_many(w: ArrayLike) -> Array:
    """(N, 3, 3) skew-symmetric matrices of an (N, 3) stack of vectors."""
    w = np.asarray(w, dtype=float).reshape(-1, 3)
    W = np.zeros((len(w), 3, 3))
    W[:, 0, 1], W[:, 0, 2], W[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    W[:, 1, 0], W[:, 2, 0], W[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    return W


def log6_many(Ts: ArrayLike) -> Array:
    """Twists (N, 6) of an (N, 4, 4) stack of transforms: :func:`log6` vectorised."""
    Ts = np.asarray(Ts, dtype=float).reshape(-1, 4, 4)
    if len(Ts) == 0:
        return np.zeros((0, 6))
    out = np.empty((len(Ts), 6))
    w = out[:, :3]
    w[...] = _rotvec_many(Ts[:, :3, :3])
    th = norms(w)
    small = th < 1e-4
    safe = np.where(small, 1.0, th)
    half = safe / 2.0
    coef = np.where(small, 1.0 / 12.0 + th**2 / 720.0, (1.0 - half * np.cos(half) / np.sin(half)) / safe**2)
    # v = G^-1 p = p - (w x p) / 2 + coef w x (w x p), component by component (no 3x3 products)
    w0, w1, w2 = w[:, 0], w[:, 1], w[:, 2]
    p0, p1, p2 = Ts[:, 0, 3], Ts[:, 1, 3], Ts[:, 2, 3]
    c0, c1, c2 = w1 * p2 - w2 * p1, w2 * p0 - w0 * p2, w0 * p1 - w1 * p0
    out[:, 3] = p0 - 0.5 * c0 + coef * (w1 * c2 - w2 * c1)
    out[:, 4] = p1 - 0.5 * c1 + coef * (w2 * c0 - w0 * c2)
    out[:, 5] = p2 - 0.5 * c2 + coef * (w0 * c1 - w1 * c0)
    return out


def matrices_from_quaternions(quaternions: ArrayLike) -> Array:
    """Rotation matrices (N, 3, 3) of quaternions ``[x, y, z, w]`` (N, 4), normalised first (as
    scipy's ``Rotation.from_quat``, which costs about 100 microseconds a call)."""
    q = np.asarray(quaternions, dtype=float).reshape(-1, 4)
    q = q / norms(q, keepdims=True)
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    R = np.empty((len(q), 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - z * w)
    R[:, 0, 2] = 2 * (x * z + y * w)
    R[:, 1, 0] = 2 * (x * y + z * w)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - x * w)
    R[:, 2, 0] = 2 * (x * z - y * w)
    R[:, 2, 1] = 2 * (y * z + x * w)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def screws_from_twists(xis: ArrayLike) -> tuple[Array, Array]:
    """:func:`screw_from_twist` for a stack of twists (N, 6): normalised screws (N, 6), angles (N,)."""
    xi = np.asarray(xis, dtype=float).reshape(-1, 6)
    th = norms(xi[:, :3])
    d = norms(xi[:, 3:])
    rot = th > TOL.zero
    tr = ~rot & (d > TOL.zero)
    S = np.zeros_like(xi)
    S[rot] = xi[rot] / th[rot, None]
    S[tr, 3:] = xi[tr, 3:] / d[tr, None]
    return S, np.where(rot, th, np.where(tr, d, 0.0))


def transforms_from_pq(positions: ArrayLike, quaternions: ArrayLike) -> Array:
    """(N, 4, 4) transforms from (N, 3) positions and (N, 4) quaternions ``[x, y, z, w]``."""
    P = np.asarray(positions, dtype=float).reshape(-1, 3)
    out = np.zeros((len(P), 4, 4))
    out[:, 3, 3] = 1.0
    if len(P):
        out[:, :3, :3] = matrices_from_quaternions(quaternions)
        out[:, :3, 3] = P
    return out
