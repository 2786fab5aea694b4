"""Star 2 does not flip a coin (issue 14, part 3): the alignment of a symmetric generated tool is the
same on five seeds (``AlignSettings.seed_free``); with the seed's own clouds (``seed_free=False``,
the behaviour before) the same double-faced mallet turned 58 and 180 degrees between seeds."""

import dataclasses

import numpy as np
import pytest


def _alignments(seed_free: bool, seeds: range) -> list[np.ndarray]:
    from tooluse.core.substitution._geometry import DEFAULT
    from tooluse.core.substitution.skill import substitute_skill
    from tooluse.core.tristar import learn_skill
    from tooluse.plugins.tasks.substitutes import make_task, source_meshes
    from tooluse.plugins.tasks.substitutes.generate import generate

    tool, man = generate("knock", 3, 10_000)[2]  # the double-faced mallet: symmetric
    assert tool.family == "double mallet"
    st, sm = source_meshes("knock")
    skill = learn_skill(make_task("knock", tool, man).task.demonstrate(8, 0))
    settings = dataclasses.replace(DEFAULT, seed_free=seed_free)
    return [substitute_skill(skill, st, tool.mesh(), sm, None, tool.name, settings=settings, seed=k).T_srctool_subtool
            for k in seeds]


@pytest.mark.slow
def test_a_symmetric_generated_tool_aligns_the_same_on_five_seeds():
    As = _alignments(True, range(5))
    assert all(np.allclose(A, As[0], atol=1e-9) for A in As[1:])


@pytest.mark.slow
def test_with_the_seeds_own_clouds_it_did_not():  # the check above can fail: the behaviour before
    As = _alignments(False, range(3))
    assert not all(np.allclose(A, As[0], atol=1e-3) for A in As[1:])
