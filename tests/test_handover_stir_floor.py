"""The receiver's stir with the shell spoon (issue 15, stop 22): the held spoon is kept off the bowl's floor.

The spatula's skill keeps its blade 2.8 mm over the bowl's floor. Star 2's alignment seats the spoon's tip
where the blade's is, but the spoon's lowest point (its rounded bowl, the tool a little tilted) came 0.8 mm
lower: in physics it dragged on the floor in every step of the stir (6.5 N on average, peaks of 52 N), the
hand's torque limit was reached and the grip slipped (3 degrees, measured). The receiver now raises such a
candidate as it does over the table (``next_task.floor_lift``, the table's ``table_lift``). Geometry only.
"""

from __future__ import annotations

import numpy as np
import pytest

from tooluse.core import se3
from tooluse.core.tristar import apply_skill
from tooluse.plugins.tasks.handover import next_task as nt
from tooluse.plugins.tasks.handover.run import plan_handover


@pytest.fixture(scope="module")
def stir_plan():
    return plan_handover("stir", "spoon", "ur5e")


def _held_points(plan) -> np.ndarray:
    A = plan.alignment.T_srctool_subtool
    return np.asarray(plan.tool.mesh.vertices) @ A[:3, :3].T + A[:3, 3]


def _nearest_floor_mm(poses: np.ndarray, points: np.ndarray, T_world_man: np.ndarray, inside) -> float:
    """The points' least height (mm) over the container's floor along ``poses``, of those over its inside."""
    M = se3.inv(T_world_man) @ poses
    w = np.einsum("nij,pj->npi", M[:, :3, :3], points) + M[:, None, :3, 3]
    over = inside.inside(w.reshape(-1, 3), np.inf).reshape(w.shape[:2])
    return 1000.0 * float(np.where(over, w[..., 2], np.inf).min() - inside.floor)


def test_the_held_spoon_is_raised_to_the_spatulas_height_over_the_bowls_floor(stir_plan) -> None:
    """Unraised, the spoon comes 0.5-1.2 mm nearer the floor than the spatula at the same poses; raised by
    ``floor_lift`` it comes as near as the spatula does (0.2 mm), and never nearer than 2 mm."""
    plan, cfg = stir_plan, stir_plan.config
    T_man, inside = nt.container_of(plan.source.task, cfg)
    pts, src = _held_points(plan), np.asarray(plan.source.tool_mesh.vertices)
    cands = apply_skill(plan.source.skill, cfg).candidates
    for c in cands[:: max(1, len(cands) // 6)]:
        P = np.asarray(c.poses, dtype=float)
        held, spatula = _nearest_floor_mm(P, pts, T_man, inside), _nearest_floor_mm(P, src, T_man, inside)
        assert 0.5 < spatula - held < 1.2, (held, spatula)
        dz = nt.floor_lift(P, pts, src, T_man, inside)
        assert 0.5e-3 < dz < 1.2e-3
        P2 = P.copy()
        P2[:, 2, 3] += dz
        assert _nearest_floor_mm(P2, pts, T_man, inside) == pytest.approx(spatula, abs=0.2)
        assert _nearest_floor_mm(P2, pts, T_man, inside) > 2.0


def test_the_receivers_stir_candidates_are_the_raised_ones(stir_plan, monkeypatch) -> None:
    """The poses the receiver's candidate choice gets (``_plan_use``) keep the held spoon as high over the
    floor as the spatula at the skill's own poses (before stop 22: 0.8 mm lower)."""
    import tooluse.core.robot as robot_mod

    plan, cfg = stir_plan, stir_plan.config
    seen = {}

    class Stop(Exception):
        pass

    def capture(arm, cands, T_grip, q_start=None):  # noqa: ANN001
        seen["poses"] = [P for P, _ in cands]
        raise Stop

    monkeypatch.setattr(robot_mod, "choose_candidate", capture)
    pts = _held_points(plan)
    with pytest.raises(Stop):
        nt._plan_use(plan, None, cfg, np.eye(4), None, pts, nt.table_box(plan.source.task, cfg))
    T_man, inside = nt.container_of(plan.source.task, cfg)
    src = np.asarray(plan.source.tool_mesh.vertices)
    raw = [np.asarray(c.poses, dtype=float) for c in apply_skill(plan.source.skill, cfg).candidates]
    held = min(_nearest_floor_mm(P, pts, T_man, inside) for P in seen["poses"])
    spatula = min(_nearest_floor_mm(P, src, T_man, inside) for P in raw)
    assert held >= spatula - 0.2 and held > 2.0, (held, spatula)


def test_a_task_without_an_inside_has_no_floor_to_keep_off() -> None:
    """The push judges no container: ``container_of`` gives None (its tool is raised over the table only)."""
    from tooluse.plugins.tasks.handover.source import source_skill

    src = source_skill("push")
    assert nt.container_of(src.task, src.task.sample_config(np.random.default_rng(0))) is None


def test_the_receivers_tool_collides_with_its_true_surface(stir_plan) -> None:
    """In the receiver's physics the spoon's convex pieces collide at their shape (0.2 mm): pybullet's default
    margin (1 mm a piece) made its 1.5 mm sheet 3.5 mm thick against the beads (before stop 22)."""
    import pybullet as p

    from tooluse.core.sim import World
    from tooluse.plugins.tasks.stir import TRACER_R

    task = nt.receiver_task(stir_plan, np.eye(4))
    A = stir_plan.alignment.T_srctool_subtool
    with World(kinematic=False) as world:
        task.add_tool(world, np.eye(4), "tool")
        bead = world.client.createMultiBody(0.0, world.client.createCollisionShape(p.GEOM_SPHERE, radius=TRACER_R),
                                            -1, [0.0, 0.0, 1.0])
        # a bead 2 mm under the bowl's lowest outer point, along the tool's lowest direction there
        pts = np.asarray(stir_plan.tool.mesh.vertices) @ A[:3, :3].T + A[:3, 3]
        bottom = pts[np.argmax(pts @ A[:3, :3] @ np.array([0.0, 0.0, -1.0]))]   # the bowl's bottom (spoon -z)
        n = A[:3, :3] @ np.array([0.0, 0.0, -1.0])
        world.client.resetBasePositionAndOrientation(bead, (bottom + n * (0.002 + TRACER_R)).tolist(), [0, 0, 0, 1])
        d = min(q[8] for q in world.client.getClosestPoints(world.body("tool"), bead, 0.01))
    assert d == pytest.approx(0.002, abs=2e-4), d
