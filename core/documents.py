"""Documents that cross a boundary (files, CLI, registry, network): pydantic v2 models.

Every top-level document has a ``format`` field naming its kind and version
(``tooluse.demonstrations/1`` ...). Numbers are validated: finite, quaternions of unit norm
within 1e-3 (nearly-unit ones are normalised), screw axes of six numbers, sizes bounded. JSON
Schemas of the top-level documents are exported by :func:`export_schemas` to ``docs/schemas/``.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from . import se3
from .errors import DocumentError

#: quaternions whose norm is off by more than this are rejected; closer ones are normalised
QUATERNION_NORM_TOLERANCE = 1e-3
#: the largest document file read (bytes)
MAX_DOCUMENT_BYTES = 32 * 1024 * 1024
MAX_DEMONSTRATIONS = 1000
MAX_KEYFRAMES = 10000
MAX_TRAJECTORY_POSES = 200_000
#: coordinates beyond this (metres) are taken for a units mistake
MAX_COORDINATE_M = 1000.0

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
Name = Annotated[str, Field(min_length=1, max_length=200, pattern=r"^[A-Za-z0-9_.+\-/ ]+$")]


class _Doc(BaseModel):
    # defer_build: a model's validator is built when first used, not at import (-40 ms of every start)
    model_config = ConfigDict(extra="forbid", frozen=False, ser_json_inf_nan="strings", defer_build=True)


class Pose(_Doc):
    """A pose: ``{"position": [x, y, z], "quaternion": [x, y, z, w]}``, metres, world frame unless said."""

    position: Annotated[list[FiniteFloat], Field(min_length=3, max_length=3)]
    quaternion: Annotated[list[FiniteFloat], Field(min_length=4, max_length=4)]

    @field_validator("position")
    @classmethod
    def _bounded(cls, v: list[float]) -> list[float]:
        # (written out: a skill has several poses and a registry sync validates 1,000 skills;
        # finite numbers, so "every |x| <= M" is "max |x| <= M")
        x, y, z = v
        m = MAX_COORDINATE_M
        if not (-m <= x <= m and -m <= y <= m and -m <= z <= m):
            raise ValueError(f"position must be within {MAX_COORDINATE_M} m of the origin, got {v}")
        return v

    @field_validator("quaternion")
    @classmethod
    def _unit(cls, q: list[float]) -> list[float]:
        x, y, z, w = q
        n = math.sqrt(x * x + y * y + z * z + w * w)  # the same additions, in the same order, as sum()
        if abs(n - 1.0) > QUATERNION_NORM_TOLERANCE:
            raise ValueError(
                f"quaternion [x, y, z, w] must have unit norm (within {QUATERNION_NORM_TOLERANCE}), got norm {n:.6g}"
            )
        # already unit to rounding: keep the numbers as they are, so a parse of a dumped document
        # gives the same floats (and the same content hash)
        return q if abs(n - 1.0) <= 1e-12 else [x / n for x in q]

    @classmethod
    def from_matrix(cls, T: np.ndarray) -> "Pose":
        """The pose of a 4x4 transform (checked to be rigid)."""
        T = se3.check_transform(T)
        p, q = se3.pq_from_transform(T)
        return cls(position=p.tolist(), quaternion=q.tolist())

    def matrix(self) -> np.ndarray:
        """The 4x4 homogeneous transform of this pose."""
        return se3.transform_from_pq(self.position, self.quaternion)


def pose_matrices(poses: list[Pose]) -> np.ndarray:
    """(N, 4, 4) transforms of a list of poses, converted in one vectorised call."""
    return se3.transforms_from_pq([p.position for p in poses], [p.quaternion for p in poses])


class ObjectRef(_Doc):
    """A tool or manipulandum: a name and, optionally, a mesh file."""

    name: Name
    mesh: str | None = Field(default=None, max_length=4096)


class Demonstration(_Doc):
    """One demonstration: the manipulandum's start and goal and the tool's keyframes (world frame)."""

    manipulandum_start: Pose
    manipulandum_goal: Pose
    tool_keyframes: Annotated[list[Pose], Field(max_length=MAX_KEYFRAMES)]

    @field_validator("tool_keyframes")
    @classmethod
    def _enough(cls, v: list[Pose]) -> list[Pose]:
        if len(v) < 2:
            raise ValueError(f"a demonstration needs at least 2 tool keyframes, got {len(v)}")
        return v


class Demonstrations(_Doc):
    """``tooluse.demonstrations/1``: demonstrations of one task with one tool and manipulandum."""

    format: Literal["tooluse.demonstrations/1"] = "tooluse.demonstrations/1"
    task: Name
    tool: ObjectRef
    manipulandum: ObjectRef
    demonstrations: Annotated[list[Demonstration], Field(min_length=1, max_length=MAX_DEMONSTRATIONS)]


class TaskParams(_Doc):
    """Parameters of an application: circles of a periodic task, scale and rotation of a letter."""

    model_config = ConfigDict(extra="allow")
    circles: Annotated[int, Field(ge=1, le=100)] | None = None
    scale: Annotated[float, Field(gt=0.0, le=100.0, allow_inf_nan=False)] | None = None
    rotation_deg: Annotated[float, Field(ge=-3600.0, le=3600.0, allow_inf_nan=False)] | None = None


class TaskConfig(_Doc):
    """``tooluse.task-config/1``: where the manipulandum is, where it should go, and parameters."""

    format: Literal["tooluse.task-config/1"] = "tooluse.task-config/1"
    manipulandum_start: Pose
    manipulandum_goal: Pose | None = None
    params: TaskParams = Field(default_factory=TaskParams)


Component = Literal["preparation", "contact", "functional", "finishing"]


class TrajectoryPose(Pose):
    """A tool pose of a trajectory with the component it belongs to."""

    component: Component


class Trajectory(_Doc):
    """``tooluse.trajectory/1``: a dense tool trajectory (world frame) and, with a robot, its execution."""

    format: Literal["tooluse.trajectory/1"] = "tooluse.trajectory/1"
    frame: Literal["world"] = "world"
    poses: Annotated[list[TrajectoryPose], Field(min_length=1, max_length=MAX_TRAJECTORY_POSES)]
    skill: str | None = None
    candidates: Annotated[int, Field(ge=0)] | None = None
    chosen_candidate: Annotated[int, Field(ge=0)] | None = None
    contact_angle_rad: FiniteFloat | None = None
    robot: str | None = None
    grasp: Pose | None = None
    flange_poses: list[Pose] | None = None
    joints: list[list[FiniteFloat]] | None = None
    joint_names: list[str] | None = None


Screw = Annotated[list[FiniteFloat], Field(min_length=6, max_length=6)]


class ScrewSegment(_Doc):
    """One segment of a functional template: body screw ``(omega, v)`` and angle (rad, or m)."""

    screw: Screw
    theta: FiniteFloat


class TrajectoryTemplate(_Doc):
    """The learned trajectory: preparation relative to the functional start, functional segments,
    finishing relative to the functional end (section 3.2.3's parametrisation)."""

    T_fs_prep_start: Pose
    T_fs_prep_end: Pose
    functional: list[ScrewSegment] = Field(default_factory=list, max_length=10000)
    periodic: bool = False
    T_fe_fin_end: Pose


class ContactClass(_Doc):
    """A class of contact poses: ``T_tool_man(theta) = origin @ exp(axis * theta)``.

    ``kind`` is ``unique`` (angles == [0]), ``discrete`` (a few angles) or ``range``
    (``angles == [min, max]``). ``frame`` says which manipulandum frame the poses are in: its own,
    or the goal-directed one of infinite-effects tasks.
    """

    origin: Pose
    axis: Screw
    kind: Literal["unique", "discrete", "range"]
    angles: Annotated[list[FiniteFloat], Field(min_length=1, max_length=1000)]
    frame: Literal["manipulandum", "goal_directed"] = "manipulandum"
    used: int = 0
    dropped: int = 0


class Effect(_Doc):
    """The learned effect of a finite-effects task: screw axis in the manipulandum start frame."""

    screw: Screw
    theta_min: FiniteFloat
    theta_max: FiniteFloat
    theta_mean: FiniteFloat


class AffordanceAxis(_Doc):
    """One possible affordance: a screw axis with its range of angles."""

    screw: Screw
    theta_min: FiniteFloat
    theta_max: FiniteFloat
    count: int = 0


class PossibleAffordances(_Doc):
    """Possible affordances of the task (section 4.2.1, Table 4.1).

    ``frame`` is ``world`` or ``manipulandum`` (whichever needs fewer axes), ``none`` for a task that
    does not move the manipulandum, or ``any`` when both frames need infinitely many axes; then
    ``span`` holds an orthonormal basis of the twists seen (rows) and ``span_min``/``span_max``
    their extent, in the world frame.
    """

    frame: Literal["world", "manipulandum", "any", "none"]
    axes: list[AffordanceAxis] = Field(default_factory=list)
    span: list[Screw] = Field(default_factory=list)
    span_min: list[FiniteFloat] = Field(default_factory=list)
    span_max: list[FiniteFloat] = Field(default_factory=list)
    clusters_world: int = 0
    clusters_manipulandum: int = 0


class Provenance(_Doc):
    """Where a skill came from."""

    robot: str | None = None
    tool: str | None = None
    manipulandum: str | None = None
    demonstrations: int = 0
    created: str | None = None
    learner: str = "tristar"


class LearningReport(_Doc):
    """What learning saw: counts and the clusters it found."""

    demonstrations: int
    used: int
    dropped: int
    effect_clusters: int
    functional_segments: int


TaskType = Literal["non_pose_based", "finite_effects", "infinite_effects"]

from .substitution.model import Substitution  # noqa: E402  (self-contained: no import cycle)


class Skill(_Doc):
    """``tooluse.skill/1``: a learned tool-use skill (content-addressed by :attr:`content_hash`)."""

    format: Literal["tooluse.skill/1"] = "tooluse.skill/1"
    name: Name
    version: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.+\-]+$")]
    task: Name
    task_type: TaskType
    tool: ObjectRef
    manipulandum: ObjectRef
    trajectory: TrajectoryTemplate
    contact: ContactClass
    effect: Effect | None = None
    affordances: PossibleAffordances
    report: LearningReport
    provenance: Provenance = Field(default_factory=Provenance)
    substitution: Substitution | None = None
    content_hash: str | None = Field(default=None, pattern=r"^sha256:[0-9a-f]{64}$")

    @model_validator(mode="after")
    def _consistent(self) -> "Skill":
        if self.task_type == "finite_effects" and self.effect is None:
            raise ValueError("a finite_effects skill needs its learned effect")
        if self.task_type == "non_pose_based" and not self.trajectory.functional:
            raise ValueError("a non_pose_based skill needs a functional template")
        return self

    def compute_hash(self) -> str:
        """sha256 of the canonical JSON of everything but the hash itself."""
        return "sha256:" + hashlib.sha256(canonical_json(self, exclude={"content_hash"})).hexdigest()

    def with_hash(self) -> "Skill":
        """A copy carrying its content hash."""
        return self.model_copy(update={"content_hash": self.compute_hash()})

    def verify_hash(self) -> bool:
        """True when the stored hash matches the content."""
        return self.content_hash is not None and self.content_hash == self.compute_hash()


def canonical_json(doc: BaseModel | dict[str, Any], exclude: set[str] | None = None) -> bytes:
    """Canonical JSON bytes: sorted keys, no whitespace, UTF-8, absent (None) fields left out; the
    input of content hashes. Leaving None out keeps a document's hash unchanged when a later version
    adds an optional field, so installations of either version agree on it."""
    if isinstance(doc, BaseModel):
        data = doc.model_dump(mode="json", exclude=exclude, exclude_none=True)
    else:
        data = _drop_none({k: v for k, v in dict(doc).items() if k not in (exclude or set())})
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()


def _drop_none(obj: Any) -> Any:
    """``obj`` with every None-valued key of every nested object removed (as pydantic's exclude_none)."""
    if isinstance(obj, dict):  # (scalars are kept without a call each: a skill has ~80 numbers)
        return {k: _drop_none(v) if isinstance(v, (dict, list)) else v for k, v in obj.items() if v is not None}
    if isinstance(obj, list):
        return [_drop_none(v) if isinstance(v, (dict, list)) else v for v in obj]
    return obj


M = TypeVar("M", bound=BaseModel)

DOCUMENTS: dict[str, type[BaseModel]] = {
    "tooluse.demonstrations/1": Demonstrations,
    "tooluse.task-config/1": TaskConfig,
    "tooluse.trajectory/1": Trajectory,
    "tooluse.skill/1": Skill,
    "tooluse.pose/1": Pose,
}


def _add_recording() -> None:
    """Adds ``tooluse.recording/1`` (its own module: a run's 3-D replay, ``tooluse view``) to
    :data:`DOCUMENTS`; called where the table is read, not at import (it costs every start ~0.1 s)."""
    from .recording._document import Recording

    DOCUMENTS["tooluse.recording/1"] = Recording


def _first_error(exc: ValidationError) -> str:
    err = exc.errors()[0]
    loc = ".".join(str(x) for x in err.get("loc", ())) or "document"
    more = f" (and {exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
    return f"{loc}: {err.get('msg', 'invalid')}{more}"


def parse_document(data: Any, model: type[M], source: str = "<data>") -> M:
    """Validate decoded JSON as ``model``; :class:`DocumentError` with a one-line reason otherwise."""
    if not isinstance(data, dict):
        raise DocumentError(f"expected a JSON object, got {type(data).__name__}", file=source)
    fmt_field = model.model_fields.get("format")
    if fmt_field is not None:
        want = fmt_field.default
        got = data.get("format")
        if got != want:
            raise DocumentError(f"wrong format field: expected {want!r}, got {got!r}", file=source)
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise DocumentError(_first_error(exc), file=source) from None


def loads_document(text: str | bytes, model: type[M], source: str = "<data>", max_bytes: int = MAX_DOCUMENT_BYTES) -> M:
    """Parse JSON text as ``model`` with a size bound."""
    size = len(text.encode() if isinstance(text, str) else text)
    if size > max_bytes:
        raise DocumentError(f"document too large: {size} bytes, at most {max_bytes} accepted", file=source)
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DocumentError(f"not valid JSON: {exc}", file=source) from None
    except ValueError as exc:
        raise DocumentError(str(exc), file=source) from None
    except RecursionError:
        raise DocumentError("not valid JSON: nested too deeply", file=source) from None
    return parse_document(data, model, source)


def _reject_constant(name: str) -> float:
    raise ValueError(f"numbers must be finite, got {name}")


def load_document(path: str | Path, model: type[M], max_bytes: int = MAX_DOCUMENT_BYTES) -> M:
    """Read and validate a JSON document file."""
    p = Path(path)
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise DocumentError(f"cannot read: {exc.strerror}", file=str(p)) from None
    if size > max_bytes:
        raise DocumentError(f"file too large: {size} bytes, at most {max_bytes} accepted", file=str(p))
    try:
        text = p.read_bytes()
    except OSError as exc:
        raise DocumentError(f"cannot read: {exc.strerror}", file=str(p)) from None
    return loads_document(text, model, str(p), max_bytes)


def dump_document(doc: BaseModel, path: str | Path) -> None:
    """Write a document as indented JSON, atomically (temporary file, then rename)."""
    p = Path(path)
    tmp = p.with_name(f".{p.name}.tmp")
    try:
        tmp.write_text(doc.model_dump_json(indent=1, exclude_none=True) + "\n")
        tmp.replace(p)
    except BaseException:
        tmp.unlink(missing_ok=True)  # nothing written when the rename fails (a folder in the way ...)
        raise


def export_schemas(folder: str | Path) -> list[Path]:
    """Write the JSON Schema of every top-level document to ``folder``; returns the paths."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    _add_recording()
    for fmt, model in DOCUMENTS.items():
        name = fmt.replace("tooluse.", "").replace("/", "-v") + ".schema.json"
        path = out / name
        path.write_text(json.dumps(model.model_json_schema(), indent=1, sort_keys=True) + "\n")
        written.append(path)
    return written
