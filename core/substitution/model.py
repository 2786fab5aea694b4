"""The ``substitution`` record a substitute skill carries (the optional ``Skill.substitution``).

Self-contained (no import of :mod:`tooluse.core.documents`, which imports this module to type
the field): poses use the same ``{"position", "quaternion"}`` form and the same checks.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

_Finite = Annotated[float, Field(allow_inf_nan=False)]
_Point = Annotated[list[_Finite], Field(min_length=3, max_length=3)]
#: contact-area points kept in the record, at most
MAX_CONTACT_POINTS = 400


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class AlignedPose(_Model):
    """A rigid transform ``T_src_sub`` as position (m) and quaternion ``[x, y, z, w]``."""

    position: _Point
    quaternion: Annotated[list[_Finite], Field(min_length=4, max_length=4)]

    @field_validator("position")
    @classmethod
    def _bounded(cls, v: list[float]) -> list[float]:
        if max(abs(x) for x in v) > 1000.0:
            raise ValueError(f"position must be within 1000 m of the origin, got {v}")
        return v

    @field_validator("quaternion")
    @classmethod
    def _unit(cls, q: list[float]) -> list[float]:
        n = math.sqrt(sum(x * x for x in q))
        if abs(n - 1.0) > 1e-3:
            raise ValueError(f"quaternion [x, y, z, w] must have unit norm (within 0.001), got norm {n:.6g}")
        return [x / n for x in q]


class ObjectAlignment(_Model):
    """How one substitute object (tool or manipulandum) stands in for the source's.

    ``method``: ``three_step`` (section 3.2.4's alignment; ``step`` says which candidate won),
    ``identity`` (infinite-effects manipulanda: the goal decides), or ``shifted`` (infinite
    effects with a substitute of another size: the identity moved along the direction of motion
    so the tool still touches). ``T_src_sub`` is the substitute's frame in the source's frame;
    ``contact_area`` are points of the substitute's contact area in its own frame (m).
    """

    name: Annotated[str, Field(min_length=1, max_length=200)]
    mesh: Annotated[str, Field(max_length=4096)] | None = None
    source: Annotated[str, Field(min_length=1, max_length=200)]
    method: Literal["three_step", "identity", "shifted"]
    step: Literal["global", "local"] | None = None
    T_src_sub: AlignedPose
    score_m: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] | None = None
    scale: Annotated[float, Field(gt=0.0, allow_inf_nan=False)] = 1.0
    contact_area: Annotated[list[_Point], Field(max_length=MAX_CONTACT_POINTS)] = Field(default_factory=list)
    from_partial_view: bool = False


class Substitution(_Model):
    """What made a skill a substitute skill: the source skill, the tool's and the manipulandum's
    alignment, and the scale of the functional part (ratio of the manipulanda's longest sides, or of
    their cavities' inner radii between two containers; non-pose-based tasks only; 1 otherwise)."""

    source_skill: Annotated[str, Field(min_length=1, max_length=300)]
    source_hash: Annotated[str, Field(pattern=r"^sha256:[0-9a-f]{64}$")] | None = None
    tool: ObjectAlignment
    manipulandum: ObjectAlignment
    functional_scale: Annotated[float, Field(gt=0.0, le=100.0, allow_inf_nan=False)] = 1.0
    time_s: Annotated[float, Field(ge=0.0, allow_inf_nan=False)] = 0.0


__all__ = ["AlignedPose", "MAX_CONTACT_POINTS", "ObjectAlignment", "Substitution"]
