"""Step 3's reach-past rule and the surface shift's line (issue 14, stop 24): what a re-sample must not move."""

from __future__ import annotations

import numpy as np

from tooluse.core.substitution import align as al
from tooluse.core.substitution._geometry import spacing


def _face(z: float, n: int = 400, half: float = 0.0125, seed: int = 0) -> np.ndarray:
    """``n`` points on the square ``|x|, |y| <= half`` at height ``z``."""
    rng = np.random.default_rng(seed)
    return np.c_[rng.uniform(-half, half, (n, 2)), np.full(n, z)]


def test_a_rod_standing_out_of_the_contact_reaches_past_it_and_one_lying_on_it_does_not() -> None:
    contact = _face(0.0)
    up = np.array([0.0, 0.0, 1.0])
    t = np.linspace(-0.05, 0.10, 300)
    standing = np.c_[np.zeros_like(t), np.zeros_like(t), t]   # through the face, 10 cm past it
    lying = np.c_[t, np.zeros_like(t), np.full_like(t, -0.001)]   # across the face, just under its level
    assert al.reach_past(contact, standing, up) > 0.09
    assert al.reach_past(contact, lying, up) <= 0.0
    aside = standing + [0.05, 0.0, 0.0]   # beside the contact area: it does not meet the object there
    assert al.reach_past(contact, aside, up) == 0.0


def _layer(z: float, pitch: float, half: float, seed: int) -> np.ndarray:
    """An evenly sampled square (a jittered grid of ``pitch``, as even sampling lays points) at height ``z``."""
    g = np.arange(-half, half + 1e-12, pitch)
    P = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    P = P + np.random.default_rng(seed).uniform(-pitch / 4, pitch / 4, P.shape)
    return np.c_[P, np.full(len(P), z)]


def test_the_surface_shift_finds_a_thin_walls_outer_layer_however_sparse_its_samples() -> None:
    """A wall 8 mm thick sampled about 5 mm apart (a mug's lower wall): on a line narrower than that
    spacing the outer layer often has no sample and the inner one is taken (8 mm off); the line holds
    two spacings (``LINE_SPACINGS``) and finds the outer layer within a millimetre in every draw."""
    src = _layer(0.0, 0.002, 0.05, 0)
    toward = np.array([0.0, 0.0, 1.0])
    errors = []
    for seed in range(10):
        wall = np.vstack([_layer(-0.004, 0.006, 0.04, seed), _layer(-0.012, 0.006, 0.04, seed + 100)])
        shift, _ = al._surface_shift(src, wall, np.zeros(3), toward, diag=0.2)
        errors.append(abs(shift[2] - 0.004))
    assert spacing(_layer(-0.004, 0.006, 0.04, 0)) > 0.003   # sparser than the old line's 3 mm radius
    assert max(errors) < 0.001, errors


def test_spacing_is_the_median_nearest_sample_distance() -> None:
    g = np.stack(np.meshgrid(np.arange(10), np.arange(10)), -1).reshape(-1, 2) * 0.002
    assert abs(spacing(np.c_[g, np.zeros(len(g))]) - 0.002) < 1e-12


def test_with_canonical_clouds_the_mug_is_laid_on_the_scoops_floor() -> None:
    """``test_the_mug_is_laid_with_its_opening_to_the_scoops_front`` with the canonical clouds' samples:
    the old 3.2 mm line found the mug's inner wall and left it 6.3 mm low (red with ``LINE_SPACINGS = 0``)."""
    import dataclasses

    from tooluse.core.substitution import DEFAULT
    from tooluse.core.substitution.skill import substitute_skill
    from tooluse.core.tristar import learn_skill
    from tooluse.plugins.tasks.scoop import Tr
    from tooluse.plugins.tasks.substitutes import make_task, source_meshes, substitutes

    st_mesh, sm_mesh = source_meshes("scoop")
    pairs = substitutes("scoop")
    skill = learn_skill(make_task("scoop", *pairs[0]).task.demonstrate(20, 0))
    mug, can = pairs[2]
    res = substitute_skill(skill, st_mesh, mug.mesh(), sm_mesh, can.mesh(), mug.name, can.name,
                           settings=dataclasses.replace(DEFAULT, canonical_clouds=True))
    A, H = res.T_srctool_subtool, Tr(0.10, 0, -0.066) @ mug.T_conv_obj  # H: the hand-set pose that scoops
    P = mug.mesh().vertices
    hi_A, hi_H = (P @ A[:3, :3].T + A[:3, 3]).max(0), (P @ H[:3, :3].T + H[:3, 3]).max(0)
    assert abs(hi_A[0] - hi_H[0]) < 0.012 and abs(hi_A[2] - hi_H[2]) < 0.006, hi_A - hi_H
