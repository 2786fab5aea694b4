"""A robot driven through its ROS driver: the kinematic model of a simulated robot plugin, plus joint
states in and joint trajectories out, with the tracking and liveness checks of a real run.

:class:`RosRobot` satisfies the robot contract of :mod:`tooluse.core.robot` by delegating the
kinematics to the model (``fk``, ``ik``, limits, home); its descriptions work while disconnected.
:meth:`RosRobot.connect` reaches the driver through a *transport* (ROS 1: :mod:`._ros1`, ROS 2 over
DDS: :mod:`._ros2`); :meth:`RosRobot.follow` sends one timed trajectory and watches it until the
driver reports the end, stopping the arm (cancelling the goal, after which the standard drivers
hold position) when the tracking error passes ``max_tracking_error`` or no joint state arrived for
``state_timeout`` seconds.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

import numpy as np
from numpy.typing import ArrayLike

from tooluse.core.errors import TaskFailed
from tooluse.core.robot import IKResult, Robot

from .motion import Limits, Timed, sample


class RobotConnectionError(TaskFailed):
    """The driver cannot be reached, or stopped answering (joint states, action server)."""


class MotionStopped(TaskFailed):
    """A motion was stopped by a safety check (tracking error, lost joint states) or the driver."""


@dataclass(frozen=True)
class DriverConfig:
    """Where the driver listens: the joint-state topic, the FollowJointTrajectory action (or the
    controller's trajectory topic), the driver's joint names in the model's joint order, how the
    driver counts each joint: ``driver = joint_signs * model + joint_offsets`` ((dof,) each; signs +1
    or -1, default +1; offsets in rad, default zero), and ``tf_base``, the tf frame of the model's
    base link (what cameras' poses are looked up in)."""

    joint_states: str
    action: str
    joint_names: tuple[str, ...]
    joint_offsets: tuple[float, ...] | None = None
    tf_base: str = ""
    joint_signs: tuple[float, ...] | None = None

    def _map(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        signs = np.ones(n) if self.joint_signs is None else np.asarray(self.joint_signs, float)
        return signs, (np.zeros(n) if self.joint_offsets is None else np.asarray(self.joint_offsets, float))

    def to_driver(self, q: ArrayLike, velocity: bool = False) -> np.ndarray:
        """Model joints (..., dof) as the driver counts them (a velocity: signs only)."""
        q = np.asarray(q, dtype=float)
        signs, offsets = self._map(q.shape[-1])
        return signs * q if velocity else signs * q + offsets

    def to_model(self, q: ArrayLike, velocity: bool = False) -> np.ndarray:
        """Driver joints (..., dof) as the model counts them (a velocity: signs only)."""
        q = np.asarray(q, dtype=float)
        signs, offsets = self._map(q.shape[-1])
        return signs * q if velocity else signs * (q - offsets)


class Transport(Protocol):
    """What a middleware gives :class:`RosRobot` (joints in the driver's names and values)."""

    description: str

    def connect(self, timeout: float) -> None: ...
    def close(self) -> None: ...
    def latest(self) -> tuple[np.ndarray, float] | None: ...   # (q (dof,), monotonic receive time)
    def send(self, traj: Timed, start_delay: float) -> None: ...
    def cancel(self) -> None: ...
    def result(self) -> tuple[bool, str] | None: ...           # None while running


class JointStateCache:
    """The newest joint values of ``self.config.joint_names`` from sensor_msgs/JointState messages
    (any object with ``name`` and ``position``), for both transports: reordered from the message's
    joint order (looked up again only when the message's names change) and stamped on arrival.
    Call :meth:`_init_joint_states` in ``__init__``; the middleware's subscriber calls :meth:`_on_state`."""

    config: DriverConfig

    def _init_joint_states(self) -> None:
        self._lock = threading.Lock()
        self._latest: tuple[np.ndarray, float] | None = None
        self._index: list[int] | None = None
        self._names: tuple[str, ...] = ()

    def _on_state(self, msg: Any) -> None:
        names = tuple(msg.name)
        if names != self._names:
            pos = {n: i for i, n in enumerate(names)}
            self._index = [pos[n] for n in self.config.joint_names] if all(n in pos for n in self.config.joint_names) else None
            self._names = names
        if self._index is None or len(msg.position) < len(names):
            return
        q = np.array([msg.position[i] for i in self._index])
        with self._lock:
            self._latest = (q, time.monotonic())

    def latest(self) -> tuple[np.ndarray, float] | None:
        """(q (dof,) in the driver's joint order, monotonic receive time), or None before the first state."""
        with self._lock:
            return self._latest

@dataclass
class FollowReport:
    """How a :meth:`RosRobot.follow` went: the wall-clock times (``time.time()``) it was sent and the
    first motion was seen in the joint states, the largest tracking error (rad) and the samples
    (t since sent, q (dof,)) of the joint states received."""

    sent_at: float
    first_motion_at: float | None
    finished_at: float
    max_tracking_error_rad: float
    samples: list[tuple[float, np.ndarray]] = field(default_factory=list, repr=False)


class RosRobot(Robot):
    """``model`` (a :class:`tooluse.core.robot.Robot`) driven through ``transport_factory(config)``."""

    def __init__(self, name: str, model: Robot, config: DriverConfig, transport_factory: Callable[[DriverConfig], Transport],
                 acceleration_limits: ArrayLike, middleware: str) -> None:
        self.name, self.model, self.config, self.middleware = name, model, config, middleware
        if len(config.joint_names) != model.dof:
            raise ValueError(f"{name}: {len(config.joint_names)} driver joint names for a {model.dof}-joint model")
        for attr in ("joint_names", "lower", "upper", "velocity_limits", "T_world_base", "flange_link", "home",
                     "workspace", "urdf_path", "base_link"):
            setattr(self, attr, getattr(model, attr))
        self.acceleration_limits = np.broadcast_to(np.asarray(acceleration_limits, dtype=float), (model.dof,)).copy()
        self.source = f"{middleware} driver ({config.joint_states}, {config.action}); model: {model.source}"
        self._factory = transport_factory
        self.transport: Transport | None = None

    # ---------------------------------------------------------------- the robot contract (kinematics)
    def fk(self, q: ArrayLike) -> np.ndarray:
        return self.model.fk(q)

    def ik(self, T_base_flange: ArrayLike, q_seed: ArrayLike | None = None) -> IKResult:
        return self.model.ik(T_base_flange, q_seed)

    def ik_track(self, T_base_flange: ArrayLike, q_seed: ArrayLike) -> Any:
        return self.model.ik_track(T_base_flange, q_seed)

    def ik_many(self, T_base_flange: ArrayLike, q_pref: ArrayLike) -> Any:
        return self.model.ik_many(T_base_flange, q_pref)

    def reach(self) -> Any:
        return self.model.reach()

    @property
    def limits(self) -> Limits:
        """Position, velocity and acceleration limits in the model's joint order."""
        return Limits(tuple(self.joint_names), self.lower, self.upper, self.velocity_limits, self.acceleration_limits)

    # ---------------------------------------------------------------- the driver
    @property
    def connected(self) -> bool:
        return self.transport is not None

    def connect(self, timeout: float = 10.0) -> "RosRobot":
        """Reach the driver: the first joint state and the action server within ``timeout`` s."""
        if self.transport is None:
            tr = self._factory(self.config)
            tr.connect(timeout)
            self.transport = tr
        return self

    def disconnect(self) -> None:
        if self.transport is not None:
            self.transport.close()
            self.transport = None

    def _tr(self) -> Transport:
        if self.transport is None:
            raise RobotConnectionError(f"{self.name} is not connected (call connect())")
        return self.transport

    def joint_state(self, max_age: float = 1.0) -> np.ndarray:
        """The latest joints (dof,) in the model's convention; :class:`RobotConnectionError` when the
        last joint state is older than ``max_age`` s."""
        got = self._tr().latest()
        if got is None:
            raise RobotConnectionError(f"no joint state received on {self.config.joint_states}")
        q, at = got
        if time.monotonic() - at > max_age:
            raise RobotConnectionError(f"the last joint state on {self.config.joint_states} is "
                                       f"{time.monotonic() - at:.2f} s old")
        return self.config.to_model(q)

    def stop(self) -> float:
        """Cancel the running goal (the driver holds position); returns the wall time it was sent."""
        at = time.time()
        if self.transport is not None:
            self.transport.cancel()
        return at

    def follow(self, traj: Timed, max_tracking_error: float = np.deg2rad(5.0), state_timeout: float = 0.3,
               start_tolerance: float = np.deg2rad(2.0), goal_time_tolerance: float = 2.0,
               on_stop: Callable[[str, float], None] | None = None, period: float = 0.005,
               lag_window: float = 0.5) -> FollowReport:
        """Run ``traj`` (model joints) on the arm and watch it (see the module docstring).

        The tracking error is the joints' distance (largest joint, rad) to the nearest point of the
        plan over the last ``lag_window`` s. Refuses when the arm is farther than
        ``start_tolerance`` (rad) from the first point. Raises
        :class:`MotionStopped` after stopping the arm on a tracking fault or a driver error, and
        :class:`RobotConnectionError` when the joint states stop; ``on_stop(reason, wall time)`` is
        called when the stop command is sent."""
        tr = self._tr()
        q_now = self.joint_state(state_timeout)
        off = np.abs(q_now - traj.q[0])
        if off.max() > start_tolerance:
            j = int(np.argmax(off))
            raise MotionStopped(f"the arm is not at the trajectory's start: joint {self.joint_names[j]} is "
                                f"{np.rad2deg(off[j]):.1f} deg away (tolerance {np.rad2deg(start_tolerance):.1f} deg)")
        driver = Timed(traj.t, self.config.to_driver(traj.q), self.config.to_driver(traj.qd, velocity=True))
        sent = time.time()
        t0 = time.monotonic()
        tr.send(driver, 0.0)
        rep = FollowReport(sent, None, sent, 0.0)
        last_at = t0
        q0 = q_now
        while True:
            time.sleep(period)
            now = time.monotonic()
            got = tr.latest()
            if got is not None and got[1] > last_at:
                q, last_at = self.config.to_model(got[0]), got[1]
                t = last_at - t0
                rep.samples.append((t, q))
                if rep.first_motion_at is None and np.abs(q - q0).max() > 1e-3:
                    rep.first_motion_at = sent + t
                # the off-path error: against the plan over the last ``lag_window`` s, so a late start or
                # transport delay is not a fault, an arm off its path (or stuck longer than that) is
                window = sample(traj, np.linspace(max(0.0, t - lag_window), t, 26))[0]
                errs = np.abs(q[None] - window)
                err = errs[int(np.argmin(errs.max(axis=1)))]
                rep.max_tracking_error_rad = max(rep.max_tracking_error_rad, float(err.max()))
                if err.max() > max_tracking_error:
                    j = int(np.argmax(err))
                    reason = (f"tracking error of joint {self.joint_names[j]} reached {np.rad2deg(err[j]):.1f} deg "
                              f"(limit {np.rad2deg(max_tracking_error):.1f}) at t = {t:.2f} s: stopped the arm")
                    self._stop(on_stop, reason)
                    raise MotionStopped(reason, robot=self.name)
            if now - last_at > state_timeout:
                reason = (f"joint states stopped arriving on {self.config.joint_states} ({now - last_at:.2f} s without "
                          f"one, limit {state_timeout:.2f} s) at t = {now - t0:.2f} s: sent the stop command; "
                          "check the driver and the arm")
                self._stop(on_stop, reason)
                raise RobotConnectionError(reason, robot=self.name)
            res = tr.result()
            if res is not None:
                ok, text = res
                rep.finished_at = time.time()
                if not ok:
                    raise MotionStopped(f"the driver ended the trajectory: {text}", robot=self.name)
                return rep
            if now - t0 > traj.duration + goal_time_tolerance + state_timeout + 2.0:
                reason = f"the driver did not finish the trajectory within {goal_time_tolerance:.1f} s of its end"
                self._stop(on_stop, reason)
                raise MotionStopped(reason, robot=self.name)

    def _stop(self, on_stop: Callable[[str, float], None] | None, reason: str) -> None:
        at = self.stop()
        if on_stop is not None:
            on_stop(reason, at)
