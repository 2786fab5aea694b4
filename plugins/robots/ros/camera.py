"""Depth cameras through ROS: ``sensor_msgs/Image`` (``32FC1`` metres or ``16UC1`` millimetres) and
``sensor_msgs/CameraInfo`` into a depth array and pinhole intrinsics, over ROS 1 or ROS 2, and the
simulated camera a stand-in publishes.

Frames: the optical frame of ROS cameras (x right, y down, z forward), named by the
``CameraInfo``'s ``header.frame_id`` (:attr:`DepthFrame.frame_id`). The camera's pose in the world
(``T_world_cam``) is not part of these messages: :mod:`.perceive` takes it from a calibration file
or from tf (:mod:`.tf`); the stand-in's is :func:`look_at` of its ``--camera`` eye and target, and
it publishes it on ``/tf_static`` as a robot's description and camera driver would.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

DEPTH_TOPIC = "/camera/depth/image_rect"
INFO_TOPIC = "/camera/depth/camera_info"
OPTICAL_FRAME = "camera_depth_optical_frame"  # the stand-in's, as a RealSense driver names it


@dataclass(frozen=True)
class DepthFrame:
    """A depth image (H, W) in metres (NaN where nothing was measured), intrinsics (pixels) and
    the optical frame (the CameraInfo's ``header.frame_id``, else the Image's)."""

    depth: np.ndarray
    fx: float
    fy: float
    cx: float
    cy: float
    frame_id: str
    stamp: float


def look_at(eye: Any, target: Any, up: Any = (0.0, 0.0, 1.0)) -> np.ndarray:
    """``T_world_cam`` (4, 4) of an optical frame at ``eye`` looking at ``target`` (z forward, y down)."""
    eye, target, up = (np.asarray(v, dtype=float) for v in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, z])
    T[:3, 3] = eye
    return T


def points_world(frame: DepthFrame, T_world_cam: np.ndarray, stride: int = 1) -> np.ndarray:
    """The measured pixels as points (M, 3) in the world frame."""
    d = frame.depth[::stride, ::stride]
    v, u = np.mgrid[0:frame.depth.shape[0]:stride, 0:frame.depth.shape[1]:stride]
    ok = np.isfinite(d) & (d > 0)
    z = d[ok]
    pts = np.column_stack([(u[ok] - frame.cx) / frame.fx * z, (v[ok] - frame.cy) / frame.fy * z, z])
    return pts @ T_world_cam[:3, :3].T + T_world_cam[:3, 3]


def depth_from_image(encoding: str, height: int, width: int, step: int, data: bytes, bigendian: bool) -> np.ndarray:
    """A ``sensor_msgs/Image``'s depth as float metres (H, W); 0 and NaN become NaN."""
    if encoding == "32FC1":
        dt, scale = np.dtype(">f4" if bigendian else "<f4"), 1.0
    elif encoding in ("16UC1", "mono16"):
        dt, scale = np.dtype(">u2" if bigendian else "<u2"), 1e-3
    else:
        raise ValueError(f"depth image encoding {encoding!r}: expected 32FC1 (m) or 16UC1 (mm)")
    rows = np.frombuffer(bytes(data), dtype=np.uint8).reshape(height, step)[:, : width * dt.itemsize]
    d = rows.copy().view(dt).reshape(height, width).astype(float) * scale
    d[~np.isfinite(d) | (d <= 0)] = np.nan
    return d


class _Latest:
    """The latest intrinsics and depth frame of one subscription (either middleware's messages)."""

    def __init__(self) -> None:
        self.lock, self.info, self.frame, self.info_frame = threading.Lock(), None, None, ""

    def on_info(self, K: Any, frame_id: str = "") -> None:
        """A ``CameraInfo``'s 3 x 3 matrix K (row-major, 9 values) and its header's frame."""
        with self.lock:
            self.info = (K[0], K[4], K[2], K[5])
            self.info_frame = frame_id

    def on_image(self, m: Any, data: bytes, stamp: float) -> None:
        """An ``Image`` (its pixel bytes and stamp in seconds given): a frame once intrinsics arrived."""
        with self.lock:
            info = self.info
        if info is None:
            return
        d = depth_from_image(m.encoding, m.height, m.width, m.step, data, bool(m.is_bigendian))
        with self.lock:
            self.frame = DepthFrame(d, *info, self.info_frame or m.header.frame_id, stamp)


def subscribe_ros1(depth_topic: str = DEPTH_TOPIC, info_topic: str = INFO_TOPIC, master_uri: str | None = None) -> Any:
    """Subscribe over ROS 1; returns a function giving the latest :class:`DepthFrame` or None."""
    from ._ros1 import init_node
    from ._ros1_env import ros1

    rospy, sm = init_node(master_uri), ros1().sensor_msgs
    st = _Latest()
    st.subs = [rospy.Subscriber(info_topic, sm.CameraInfo, lambda m: st.on_info(m.K, m.header.frame_id), queue_size=1),
               rospy.Subscriber(depth_topic, sm.Image, lambda m: st.on_image(m, m.data, m.header.stamp.to_sec()),
                                queue_size=1, buff_size=2**24)]
    return lambda: st.frame


def subscribe_ros2(depth_topic: str = DEPTH_TOPIC, info_topic: str = INFO_TOPIC, domain_id: int = 0) -> Any:
    """Subscribe over ROS 2 (Cyclone DDS); returns a function giving the latest :class:`DepthFrame` or
    None, whose ``close()`` stops the subscription."""
    from . import _ros2

    st = _Latest()
    st.subs = [_ros2.reader(domain_id, info_topic, _ros2.CameraInfo, lambda m: st.on_info(m.k, m.header.frame_id),
                            reliable=True),
               _ros2.reader(domain_id, depth_topic, _ros2.Image,
                            lambda m: st.on_image(m, bytes(m.data), m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec),
                            reliable=True)]

    def latest() -> DepthFrame | None:
        return st.frame

    latest.close = lambda: [_ros2.detach(rd) for rd in st.subs]  # type: ignore[attr-defined]
    return latest


class SimCamera:
    """A pinhole depth camera in a pybullet world (TinyRenderer), as the stand-in publishes it.

    ``noise_m``: Gaussian depth noise (standard deviation, m) and 1 % of pixels dropped, drawn from
    a generator seeded by ``seed``; 0 publishes exact depth. ``principal_error_px``: the published
    ``CameraInfo`` puts the principal point this many pixels off (in u and v) from where the image
    was rendered: a badly calibrated camera, to check that perception through it goes wrong."""

    def __init__(self, eye: Any = (1.0, -0.45, 0.65), target: Any = (0.5, 0.0, 0.0), width: int = 160,
                 height: int = 120, fov_deg: float = 50.0, near: float = 0.05, far: float = 5.0,
                 noise_m: float = 0.0, principal_error_px: float = 0.0, seed: int = 0) -> None:
        self.eye, self.target = np.asarray(eye, float), np.asarray(target, float)
        self.width, self.height, self.fov_deg, self.near, self.far = width, height, fov_deg, near, far
        self.fy = (height / 2.0) / np.tan(np.deg2rad(fov_deg) / 2.0)
        # TinyRenderer samples a pixel half a pixel right of and above its centre (the rgbd plugin
        # measured it: PIXEL_U, PIXEL_V in perception/_camera.py), so its principal point is here
        self.fx, self.cx, self.cy = self.fy, width / 2.0, height / 2.0 - 1.0
        self.noise_m, self.principal_error_px = float(noise_m), float(principal_error_px)
        self.rng = np.random.default_rng(seed)
        self.T_world_cam = look_at(self.eye, self.target)

    @property
    def K(self) -> list[float]:
        """The 3 x 3 intrinsics (row-major) the camera publishes (with ``principal_error_px``)."""
        e = self.principal_error_px
        return [self.fx, 0.0, self.cx + e, 0.0, self.fy, self.cy + e, 0.0, 0.0, 1.0]

    def render(self, client: Any, T_world_cam: np.ndarray | None = None) -> np.ndarray:
        """Metric depth (H, W) along the optical axis (with the noise), NaN where nothing; from
        ``T_world_cam`` (an optical frame, 4 x 4) when given (a camera on a moving link), else from
        the eye and target."""
        import pybullet as p

        if T_world_cam is None:
            view = client.computeViewMatrix(self.eye.tolist(), self.target.tolist(), [0, 0, 1])
        else:  # the optical frame looks along its z, its y points down the image
            T = np.asarray(T_world_cam, float)
            view = client.computeViewMatrix(T[:3, 3].tolist(), (T[:3, 3] + T[:3, 2]).tolist(), (-T[:3, 1]).tolist())
        proj = client.computeProjectionMatrixFOV(self.fov_deg, self.width / self.height, self.near, self.far)
        img = client.getCameraImage(self.width, self.height, view, proj, renderer=p.ER_TINY_RENDERER,
                                    flags=p.ER_NO_SEGMENTATION_MASK)
        buf = np.reshape(np.asarray(img[3], dtype=float), (self.height, self.width))
        z = self.far * self.near / (self.far - (self.far - self.near) * buf)
        z[buf >= 1.0 - 1e-7] = np.nan
        if self.noise_m > 0:
            z = z + self.rng.standard_normal(z.shape) * self.noise_m
            z[self.rng.random(z.shape) < 0.01] = np.nan
        return z


def ros1_messages(cam: SimCamera, depth: np.ndarray, R: Any, rospy: Any, stamp: float | None = None) -> tuple[Any, Any]:
    """``(Image, CameraInfo)`` ROS 1 messages of a depth image (32FC1, metres) taken at ``stamp``
    (wall-clock s; None: now)."""
    now = rospy.Time.now() if stamp is None else rospy.Time.from_sec(stamp)
    img = R.sensor_msgs.Image(height=cam.height, width=cam.width, encoding="32FC1", is_bigendian=0,
                              step=cam.width * 4, data=np.nan_to_num(depth, nan=0.0).astype("<f4").tobytes())
    img.header.stamp, img.header.frame_id = now, OPTICAL_FRAME
    K = cam.K
    info = R.sensor_msgs.CameraInfo(height=cam.height, width=cam.width, distortion_model="plumb_bob", D=[0.0] * 5,
                                    K=K, R=[1, 0, 0, 0, 1, 0, 0, 0, 1], P=K[:3] + [0.0] + K[3:6] + [0.0] + K[6:] + [0.0])
    info.header = img.header
    return img, info


def ros2_messages(cam: SimCamera, depth: np.ndarray, stamp: float | None = None) -> tuple[Any, Any]:
    """``(Image, CameraInfo)`` ROS 2 messages (Cyclone DDS structs) of a depth image (32FC1, metres)."""
    from . import _ros2

    h = _ros2.Header(_ros2.stamp(stamp), OPTICAL_FRAME)
    img = _ros2.Image(h, cam.height, cam.width, "32FC1", 0, cam.width * 4,
                      np.nan_to_num(depth, nan=0.0).astype("<f4").tobytes())
    K = cam.K
    info = _ros2.CameraInfo(h, cam.height, cam.width, "plumb_bob", [0.0] * 5, K, [1.0, 0, 0, 0, 1, 0, 0, 0, 1],
                            K[:3] + [0.0] + K[3:6] + [0.0] + K[6:] + [0.0])
    return img, info


def wait(get: Any, timeout: float) -> DepthFrame | None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        f = get()
        if f is not None:
            return f
        time.sleep(0.05)
    return None
