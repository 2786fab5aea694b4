"""The recording document, ``tooluse.recording/1``: what a run showed, replayable in 3-D.

A recording is pydantic (it crosses a boundary: a file read by ``tooluse view``); numeric arrays are
stored as little-endian base64 blobs (:class:`Blob`) so a trial's thousands of poses stay small, and
the whole JSON is gzip-compressed on disk (:func:`save_recording`, :func:`load_recording`).

Frames: every pose is ``T_world_<thing>`` stored as 7 numbers ``[x, y, z, qx, qy, qz, qw]`` (metres,
quaternion ``[x, y, z, w]``, the project's convention); mesh vertices are in their link's frame.
"""

from __future__ import annotations

import base64
import gzip
import json
from pathlib import Path
from typing import Any, Literal, Optional, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..errors import DocumentError

#: the largest recording file read (bytes, compressed) and the largest decompressed JSON
MAX_RECORDING_BYTES = 256 * 1024 * 1024
MAX_RECORDING_JSON_BYTES = 1024 * 1024 * 1024
_DTYPES = {"float32": "<f4", "int32": "<i4", "uint8": "u1"}
#: what a run's recording is of
KINDS = ("trial", "plan", "scan", "handover", "substitute", "run")


class _Rec(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Blob(_Rec):
    """A numpy array: dtype, shape and the bytes (little-endian) in base64."""

    dtype: Literal["float32", "int32", "uint8"]
    shape: list[int] = Field(max_length=4)
    data: str

    @model_validator(mode="after")
    def _size(self) -> "Blob":
        if any(s < 0 for s in self.shape):
            raise ValueError(f"array shape must not be negative, got {self.shape}")
        want = int(np.prod(self.shape)) * np.dtype(_DTYPES[self.dtype]).itemsize
        got = len(self.data) * 3 // 4 - self.data[-2:].count("=") if self.data else 0
        if got != want:
            raise ValueError(f"array of shape {self.shape} ({self.dtype}) needs {want} bytes, got {got}")
        return self

    @classmethod
    def of(cls, a: Any, dtype: str = "float32") -> "Blob":
        """The blob of array ``a`` converted to ``dtype``; non-finite floats are refused."""
        arr = np.ascontiguousarray(np.asarray(a), dtype=_DTYPES[dtype])
        if dtype == "float32" and not np.all(np.isfinite(arr)):
            raise ValueError("recording arrays must be finite")
        return cls(dtype=dtype, shape=list(arr.shape), data=base64.b64encode(arr.tobytes()).decode("ascii"))

    def array(self) -> np.ndarray:
        """The array (a fresh copy)."""
        return np.frombuffer(base64.b64decode(self.data), dtype=_DTYPES[self.dtype]).reshape(self.shape).copy()


class MeshPart(_Rec):
    """One visual shape of a body's link: triangles in the link frame, one colour."""

    vertices: Blob  # (V, 3) float32, metres, link frame
    faces: Blob  # (F, 3) int32
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)


class BodyTrack(_Rec):
    """A rigid link (a body's base or one of its links) and its pose over the recording.

    ``poses`` (K, 7) holds ``T_world_link`` at ``times[first:first + K]``; K == 1 for a link that did
    not move (one pose from ``times[first]`` on). ``last``: the index of the last time the link was
    there (None: to the end; a body removed during the run). ``visual_only``: drawn for the picture,
    not a body of the physics (a gripper drawn at the flange where the physics holds the tool by a
    friction constraint: :meth:`~tooluse.core.recording.Recorder.draw_gripper`)."""

    name: str = Field(min_length=1, max_length=300)
    parts: list[MeshPart]
    first: int = Field(0, ge=0)
    poses: Blob
    last: Optional[int] = Field(None, ge=0)
    visual_only: bool = False


class Polyline(_Rec):
    """A path or line in the world frame: ``kind`` says what it is (``commanded``, ``reached``, ``goal``,
    ``sampled``, ``rejected``, ``receiver`` ...)."""

    name: str = Field(min_length=1, max_length=300)
    kind: str = Field(min_length=1, max_length=60)
    points: Blob  # (N, 3) float32, world frame
    rgba: tuple[float, float, float, float] = (1.0, 0.0, 1.0, 1.0)


class Marker(_Rec):
    """A frame drawn as axes (a target pose, a receiver's hand, a sampled contact pose)."""

    name: str = Field(min_length=1, max_length=300)
    kind: str = Field(min_length=1, max_length=60)
    pose: tuple[float, float, float, float, float, float, float]  # T_world_marker: x y z qx qy qz qw
    size_m: float = Field(0.05, gt=0, le=10)


class Contacts(_Rec):
    """Contact points over time: ``frame`` (M,) the index into ``times`` of each point, ``position``
    (M, 3) world, ``normal`` (M, 3) unit, on the second body towards the first, ``force`` (M,) N (the
    normal force), ``friction`` (M, 3) N, world frame: the lateral (friction) force at the point, the
    sum of pybullet's two lateral friction directions times their forces (absent in older files).
    ``normal * force + friction`` is the force the second body puts on the first (pybullet's A, B);
    the second body feels the opposite."""

    frame: Blob
    position: Blob
    normal: Blob
    force: Blob
    friction: Optional[Blob] = None


class Image(_Rec):
    """A camera image taken at time ``t`` (PNG bytes in base64)."""

    name: str = Field(min_length=1, max_length=300)
    t: float
    png: str


class Cloud(_Rec):
    """A point cloud (world frame) at time ``t``, e.g. what a depth camera saw."""

    name: str = Field(min_length=1, max_length=300)
    t: float
    points: Blob  # (N, 3) float32
    colors: Optional[Blob] = None  # (N, 3) uint8


class Span(_Rec):
    """A stretch of the timeline with one label (a trajectory component: preparation, contact, ...)."""

    label: str = Field(min_length=1, max_length=60)
    t0: float
    t1: float


Figure = Union[bool, float, int, str, None]


class Recording(_Rec):
    """``tooluse.recording/1``: the scene of a run over time (see the module docstring)."""

    format: Literal["tooluse.recording/1"] = "tooluse.recording/1"
    kind: Literal["trial", "plan", "scan", "handover", "substitute", "run"]
    title: str = Field("", max_length=500)
    #: the rate poses were sampled at (Hz), as stated by the recorder
    rate_hz: float = Field(gt=0, le=10000)
    times: Blob  # (K,) float32 seconds, ascending
    spans: list[Span] = []
    figures: dict[str, Figure] = {}
    bodies: list[BodyTrack] = []
    lines: list[Polyline] = []
    markers: list[Marker] = []
    contacts: Optional[Contacts] = None
    images: list[Image] = []
    clouds: list[Cloud] = []

    @field_validator("times")
    @classmethod
    def _ascending(cls, v: Blob) -> Blob:
        t = v.array()
        if t.ndim != 1 or len(t) == 0 or np.any(np.diff(t) < 0):
            raise ValueError("times must be a non-empty ascending (K,) array")
        return v

    @model_validator(mode="after")
    def _tracks_fit(self) -> "Recording":
        k = self.times.shape[0]
        for b in self.bodies:
            n = b.poses.shape[0]
            if b.poses.shape[1:] != [7] or b.first + n > k:
                raise ValueError(f"body {b.name!r}: poses must be (K, 7) within the {k} times, got {b.poses.shape} from {b.first}")
        return self

    def duration_s(self) -> float:
        """The recording's last time (s)."""
        return float(self.times.array()[-1])


def save_recording(rec: Recording, path: str | Path) -> Path:
    """Write ``rec`` as gzip-compressed JSON, atomically; returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    tmp = p.with_name(f".{p.name}.tmp")
    try:
        with gzip.open(tmp, "wb", compresslevel=6) as f:
            f.write(rec.model_dump_json(exclude_none=True).encode())
        tmp.replace(p)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return p


def load_recording(path: str | Path) -> Recording:
    """Read a recording written by :func:`save_recording` (gzip or plain JSON); :class:`DocumentError`
    with a one-line reason for a missing, oversized or invalid file."""
    p = Path(path)
    try:
        if p.stat().st_size > MAX_RECORDING_BYTES:
            raise DocumentError(f"file too large: at most {MAX_RECORDING_BYTES} bytes accepted", file=str(p))
        raw = p.read_bytes()
    except OSError as exc:
        raise DocumentError(f"cannot read: {exc.strerror}", file=str(p)) from None
    if raw[:2] == b"\x1f\x8b":
        try:
            with gzip.GzipFile(fileobj=__import__("io").BytesIO(raw)) as f:
                raw = f.read(MAX_RECORDING_JSON_BYTES + 1)
        except (OSError, EOFError) as exc:
            raise DocumentError(f"not a gzip file: {exc}", file=str(p)) from None
        if len(raw) > MAX_RECORDING_JSON_BYTES:
            raise DocumentError("recording too large once decompressed", file=str(p))
    try:
        data = json.loads(raw)
    except (ValueError, UnicodeDecodeError) as exc:
        raise DocumentError(f"not valid JSON: {exc}", file=str(p)) from None
    from ..documents import parse_document

    return parse_document(data, Recording, str(p))


__all__ = ["KINDS", "Blob", "BodyTrack", "Cloud", "Contacts", "Figure", "Image", "Marker", "MeshPart", "Polyline",
           "Recording", "Span", "load_recording", "save_recording"]
