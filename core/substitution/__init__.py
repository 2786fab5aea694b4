"""Star 2: use tools and manipulanda never seen before by aligning them to the learned ones
(section 3.2.4 of the dissertation; ``docs/star2.md``).

* :mod:`.segment` -- shape-diameter-function segmentation of a mesh into parts;
* :mod:`.align` -- the three-step alignment (global, local, choice) of two point clouds;
* :mod:`.skill` -- a learned skill turned into the substitute's skill (``tooluse substitute``);
* :mod:`.partial` -- one simulated depth view of an object, for alignment from a partial cloud;
* :mod:`.model` -- the ``Skill.substitution`` record;
* :mod:`.evaluate` -- trials with substitutes in physics, and the random-contact baseline;
* :mod:`.cavity` -- where a container opens, and the inside of one standing (floor, rim, wall);
* :mod:`.frame` -- the convention frame of a substitute manipulandum that arrives in an arbitrary frame.

Names are loaded on first use, so ``tooluse.core.documents`` can import :mod:`.model` cheaply.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "AlignSettings": "._geometry", "DEFAULT": "._geometry", "load_mesh": "._geometry",
    "surface_moments": "._geometry",
    "Segmentation": ".segment", "segment": ".segment",
    "Alignment": ".align", "Cloud": ".align", "align": ".align",
    "SubstituteResult": ".skill", "substitute_skill": ".skill", "source_contact": ".skill",
    "depth_view": ".partial",
    "estimate_frame": ".frame",
    "Container": ".cavity", "container": ".cavity",
    "Substitution": ".model", "ObjectAlignment": ".model",
}


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = sorted(_EXPORTS)
