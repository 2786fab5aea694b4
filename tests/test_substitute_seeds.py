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


def _stick_tip(held: bool | str) -> float:
    """How far (m) the generated stick's tip lands from the source spatula's tip, aligned in the frame
    that turned it end over end (bench_star2 --generated: stir substitute 2, frame k = 1)."""
    from tooluse.core import se3
    from tooluse.core.substitution.skill import substitute_skill
    from tooluse.core.tristar import learn_skill
    from tooluse.plugins.tasks import stir
    from tooluse.plugins.tasks.substitutes import make_task, source_meshes
    from tooluse.plugins.tasks.substitutes.generate import build, generate

    tool0, man = generate("stir", 3, 10_000)[2]
    assert tool0.family == "stick"
    tool = build("stir", "tool", tool0.family, tool0.params, tool0.name, int(np.random.default_rng([0, 2, 1, 99]).integers(2**31)))
    st, sm = source_meshes("stir")
    task = make_task("stir", tool, man).task
    skill = learn_skill(task.demonstrate(8, 0))
    cue = (se3.inv(task.grasps()[0])[:3, 3], se3.inv(tool.grasps[0])[:3, 3]) if held else None
    if held == "other end":  # the substitute said to be held at the mirror point through its centre
        cue = (cue[0], 2.0 * tool.mesh().centroid - cue[1])
    A = substitute_skill(skill, st, tool.mesh(), sm, None, tool.name, held=cue).T_srctool_subtool
    tip = (A @ np.append(tool.to_obj(tool.truth["tip"])[0], 1.0))[:3]
    return float(np.linalg.norm(tip - np.array([0.0, 0.0, stir.TIP_Z])))


@pytest.mark.slow
def test_the_grasp_cue_keeps_a_sticks_held_end_held():
    assert _stick_tip(held=True) < 0.03


@pytest.mark.slow
def test_without_the_grasp_cue_the_stick_turned_end_over_end():  # the check above can fail
    assert _stick_tip(held=False) > 0.06


@pytest.mark.slow
def test_held_at_its_other_end_the_stick_turns_end_over_end():  # the cue decides, not the shape
    """With ``canonical_clouds`` on, the shape alone puts this stick's tip at the source's in every frame
    (the check above then passes by the shape); a cue saying the other end is held still turns it end over end."""
    assert _stick_tip(held="other end") > 0.06


def _hammer_placements(canonical: bool, frames: int) -> tuple[list[np.ndarray], object]:
    """The generated hammer (bench_star2 --generated, knock substitute 12) in ``frames`` frames (k = 0: its
    own; k >= 1: the benchmark's k-th), aligned each time; each placement mapping its convention frame into
    the source hammer's. Before stop 23 (clouds in the frame the mesh came in) it struck with its face in
    frame 2 and not in frames 0 and 1."""
    from tooluse.core import se3
    from tooluse.core.substitution._geometry import DEFAULT
    from tooluse.core.substitution.skill import substitute_skill
    from tooluse.core.tristar import learn_skill
    from tooluse.plugins.tasks.substitutes import make_task, source_meshes
    from tooluse.plugins.tasks.substitutes.generate import build, generate

    pairs = generate("knock", 20, 10_000)
    tool0, man = pairs[12]
    assert tool0.family == "hammer"
    st, sm = source_meshes("knock")
    skill = learn_skill(make_task("knock", *pairs[0]).task.demonstrate(20, 0))
    settings = dataclasses.replace(DEFAULT, canonical_clouds=canonical)
    out = []
    for k in range(frames):
        tool = tool0 if k == 0 else build("knock", "tool", tool0.family, tool0.params, tool0.name,
                                          int(np.random.default_rng([0, 12, k, 99]).integers(2**31)))
        A = substitute_skill(skill, st, tool.mesh(), sm, None, tool.name, settings=settings, seed=k).T_srctool_subtool
        out.append(A @ se3.inv(tool.T_conv_obj))
    return out, tool0


def _strikes_with_a_face(P: np.ndarray, tool) -> bool:
    """bench_star2.right_answer's knock test: the source's face centre within 1 cm of one of the tool's
    striking faces (ground truth, convention frame), that face's normal within 30 degrees of the source's."""
    from tooluse.core import se3
    from tooluse.plugins.tasks import knock

    inv = se3.inv(P)
    n, q = inv[:3, :3] @ np.array([0.0, 0.0, 1.0]), inv[:3, :3] @ np.asarray(knock.FACE, float) + inv[:3, 3]
    return any(np.linalg.norm(q - np.array([x, 0.0, z])) <= 0.01 and s * n[2] >= np.cos(np.deg2rad(30))
               for x, z, s in tool.truth["faces"])


@pytest.mark.slow
def test_a_generated_hammer_aligns_the_same_and_right_in_five_frames():
    Ps, tool = _hammer_placements(True, 5)
    assert all(np.allclose(P, Ps[0], atol=1e-6) for P in Ps[1:])
    assert _strikes_with_a_face(Ps[0], tool)


@pytest.mark.slow
def test_with_clouds_in_the_frame_it_came_in_it_flipped(monkeypatch):
    """The check above can fail: the behaviour before (clouds in the frame the mesh came in, and the
    surface shift's narrow line, ``LINE_SPACINGS = 0``). With the wider line of stop 24 but the old
    clouds, the three placements still differ, and all three strike with a face."""
    from tooluse.core.substitution import align

    monkeypatch.setattr(align, "LINE_SPACINGS", 0.0)
    Ps, tool = _hammer_placements(False, 3)
    assert not all(np.allclose(P, Ps[0], atol=1e-3) for P in Ps[1:])
    assert not all(_strikes_with_a_face(P, tool) for P in Ps)
