"""A substitute container's convex parts keep its cavity open (issue 14, stop 19).

The CLI simulates a substitute's mesh as convex parts (``convex_parts``). The generator's mug is its cup
and the three boxes of its handle, four pieces: before stop 19 each piece of a several-piece mesh was
taken as its hull, so the cup was a solid cylinder (nothing to stir in, the spoon met its top).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tooluse.core.cli import substitute_eval as se
from tooluse.core.substitution import container
from tooluse.plugins.tasks.substitutes.generate import make

pytest.importorskip("coacd")


def _free(mesh: trimesh.Trimesh, parts: list, n: int = 1500) -> float:
    """The share of points drawn in ``mesh``'s own cavity that no part covers."""
    box = container(mesh)
    lo, hi = mesh.bounds
    P = np.random.default_rng(0).uniform(lo, hi, (n * 8, 3))
    P = P[box.inside(P)][:n]
    assert len(P) > 0.5 * n
    return 1.0 - float(np.any([p.contains(P) for p in parts], axis=0).mean())


def test_the_mugs_parts_leave_its_cavity_free_and_are_reproducible():
    man = make("stir", "manipulandum", "mug", 0)
    mesh = man.mesh()
    pieces = mesh.split(only_watertight=False)
    assert len(pieces) == 4  # the cup and the handle's three boxes
    se._PARTS.clear()
    parts = se.convex_parts(mesh)
    assert all(p.is_convex for p in parts)
    assert _free(mesh, parts) > 0.9
    box, own = container(trimesh.util.concatenate(parts)), container(mesh)
    t = man.truth
    assert box.floor == pytest.approx(own.floor, abs=0.0015)  # the parts' floor where the cup's is
    assert box.rim == pytest.approx(t["height"], abs=0.002)
    assert np.median(box.radii[2]) > 0.95 * t["inner"]  # the inner wall where the cup's is, at mid-height
    assert box.radii.min() > 0.85 * t["inner"]
    # the volume is the mug's (the cup's wall and floor and the handle), not a solid cylinder's
    assert se.parts_volume(parts) < 1.3 * mesh.volume
    # a convex piece (each box of the handle) is its own hull, whole
    boxes = [q for q in pieces if q.volume > 0.99 * q.convex_hull.volume]
    assert len(boxes) == 3 and all(sum(np.allclose(p.bounds, q.bounds, atol=1e-9) for p in parts) == 1 for q in boxes)
    # kept for the next call, and the same parts when computed again (CoACD's seed)
    assert len(se._PARTS) == 1
    again = se.convex_parts(mesh)
    assert all(np.allclose(p.vertices, q.vertices) for p, q in zip(parts, again))
    se._PARTS.clear()
    fresh = se.convex_parts(mesh)
    assert len(fresh) == len(parts) and all(np.allclose(p.vertices, q.vertices) for p, q in zip(parts, fresh))
    with pytest.raises(ValueError):
        se.convex_parts(mesh, "nope")
