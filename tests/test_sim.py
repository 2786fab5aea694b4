"""The pybullet world: bodies, robots, tool constraint, limits, collisions, physics, rendering."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tooluse.core import se3
from tooluse.core.robot import top_down
from tooluse.core.sim import SimError, World
from tooluse.plugins.robots import baxter, ur5e, youbot


@pytest.mark.parametrize("make", [ur5e.create, baxter.create, youbot.create])
def test_pybullet_loads_the_urdf_with_our_kinematics(make):
    robot = make()
    rng = np.random.default_rng(5)
    with World(kinematic=True) as world:
        arm = world.add_robot(robot)
        assert arm.collisions() == []  # nothing touches at home
        for q in rng.uniform(np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi), (20, robot.dof)):
            arm.set_joints(q)
            assert np.allclose(arm.joints(), q)
            assert se3.pose_distance(arm.flange_pose(), robot.fk_world(q))[0] < 1e-6


def test_two_worlds_coexist():
    a, b = World(kinematic=True), World(kinematic=True)
    a.add_box("x", (0.1, 0.1, 0.1), se3.transform_from(p=[1, 0, 0]))
    b.add_box("x", (0.1, 0.1, 0.1), se3.transform_from(p=[0, 2, 0]))
    assert np.allclose(a.pose("x")[:3, 3], [1, 0, 0]) and np.allclose(b.pose("x")[:3, 3], [0, 2, 0])
    a.close()
    b.close()


def test_mesh_body_frame_is_its_own_not_the_centre_of_mass():
    mesh = trimesh.creation.box((0.02, 0.02, 0.2))
    mesh.apply_translation([0, 0, 0.1])  # origin at one end
    T = se3.transform_from(se3.so3_exp([0.3, 0.2, 0.1]), [0.4, 0.1, 0.3])
    with World(kinematic=True) as world:
        world.add_mesh("stick", mesh, T)
        assert se3.pose_distance(world.pose("stick"), T)[0] < 1e-6
        with pytest.raises(SimError, match="already exists"):
            world.add_mesh("stick", mesh, T)
        with pytest.raises(SimError, match="no body named 'nope'"):
            world.pose("nope")
        with pytest.raises(SimError, match="cannot load mesh"):
            world.add_mesh("bad", "/nonexistent.obj", T)


def test_joint_limits_are_enforced():
    robot = ur5e.create()
    with World(kinematic=True) as world:
        arm = world.add_robot(robot)
        bad = robot.home.copy()
        bad[2] = 4.0
        with pytest.raises(SimError, match="elbow_joint = 4.0000 rad outside"):
            arm.set_joints(bad)
        res = arm.execute([robot.home, bad])
        assert not res.ok and "waypoint 1" in res.reason and res.waypoints_done == 1
        with pytest.raises(SimError, match="finite"):
            arm.set_joints(np.full(6, np.nan))


def test_velocity_limits_slow_fast_segments_down():
    robot = youbot.create()  # 90 deg/s
    with World(kinematic=True) as world:
        arm = world.add_robot(robot)
        target = robot.home + np.array([1.0, 0, 0, 0, 0])
        res = arm.execute([target], dt=0.05)
        assert res.ok and res.steps == int(np.ceil(1.0 / (np.pi / 2 * 0.05)))


def test_collision_with_the_table_stops_execution():
    robot = ur5e.create()
    with World(kinematic=True) as world:
        world.add_table()
        arm = world.add_robot(robot)
        down = robot.ik_world(top_down([0.5, 0.0, -0.05]), robot.home)  # flange below the table top
        assert down.success
        res = arm.execute([down.q])
        assert not res.ok and "collision" in res.reason and res.collisions[0].body_b == "table"


def test_self_collision_is_detected():
    robot = ur5e.create()
    with World(kinematic=True) as world:
        arm = world.add_robot(robot)
        q = robot.home.copy()
        q[2] = np.pi  # forearm folded back onto the upper arm
        arm.set_joints(q)
        hits = arm.collisions()
        assert any(h.body_a == h.body_b == "ur5e" for h in hits)


def test_tool_is_carried_and_checked_against_other_bodies():
    robot = ur5e.create()
    T_flange_tool = se3.transform_from(p=[0, 0, 0.1])
    with World(kinematic=True) as world:
        world.add_table()
        world.add_mesh("stick", trimesh.creation.box((0.02, 0.02, 0.16)), np.eye(4))
        world.add_box("block", (0.03, 0.03, 0.03), se3.transform_from(p=[0.5, 0.0, 0.03]))
        arm = world.add_robot(robot)
        arm.attach_tool("stick", T_flange_tool)
        q = robot.ik_world(top_down([0.5, 0.0, 0.15]), robot.home).q  # stick tip at z = 0.07 - 0.08 < block top
        arm.set_joints(q)
        assert se3.pose_distance(arm.tool_pose(), robot.fk_world(q) @ T_flange_tool)[0] < 1e-6
        hits = arm.collisions()
        assert any(h.body_a == "stick" and h.body_b == "block" for h in hits)
        assert not any(h.body_b == "block" for h in arm.collisions(allowed={"block"}))


def test_physics_push_moves_the_block_and_the_constraint_holds_the_tool():
    robot = ur5e.create()
    T_flange_tool = se3.transform_from(p=[0, 0, 0.1])
    with World(kinematic=False) as world:
        world.add_table()
        world.add_mesh("stick", trimesh.creation.box((0.02, 0.02, 0.16)), np.eye(4), mass=0.05)
        world.add_box("block", (0.03, 0.03, 0.03), se3.transform_from(p=[0.45, 0.0, 0.03]), mass=0.2)
        arm = world.add_robot(robot)
        start = robot.ik_world(top_down([0.38, 0.0, 0.2], np.pi / 2), robot.home).q
        arm.set_joints(start)
        arm.attach_tool("stick", T_flange_tool)
        world.step(30)
        assert se3.pose_distance(arm.tool_pose(), arm.flange_pose() @ T_flange_tool)[0] < 2e-3
        path = [start]
        for x in np.linspace(0.38, 0.5, 13)[1:]:
            path.append(robot.ik_world(top_down([x, 0.0, 0.2], np.pi / 2), path[-1]).q)
        res = arm.execute(path, dt=0.05, check_collisions=False, settle_steps=10)
        assert res.ok
        world.step(60)
        assert world.pose("block")[0, 3] > 0.47  # pushed forward by about 3 cm or more
        assert se3.pose_distance(arm.tool_pose(), arm.flange_pose() @ T_flange_tool)[0] < 5e-3


def test_render_png(tmp_path):
    with World(kinematic=True) as world:
        world.add_table()
        world.add_robot(ur5e.create())
        img = world.render(width=96, height=64)
        assert img.shape == (64, 96, 3) and img.dtype == np.uint8 and img.std() > 5
        out = world.render_png(tmp_path / "scene.png", width=96, height=64)
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_self_collisions_pair_by_pair_are_the_whole_body_query_without_the_ignored_pairs():
    """collisions() asks pybullet link pair by link pair; the pairs it reports are those of one
    whole-body query minus the pairs touching at home or adjacent."""
    robot = ur5e.create()
    rng = np.random.default_rng(4)
    with World(kinematic=True) as world:
        arm = world.add_robot(robot)
        seen = 0
        for _ in range(60):
            arm.set_joints(np.clip(robot.home + rng.normal(0, 1.2, robot.dof), robot.lower, robot.upper))
            whole = {tuple(sorted((pt[3], pt[4]))) for pt in world.client.getClosestPoints(arm.body, arm.body, 0.01)}
            want = {(arm.link_names[a], arm.link_names[b]) for a, b in whole if a != b and (a, b) not in arm._ignored_pairs}
            got = {(h.link_a, h.link_b) for h in arm.collisions(margin=0.01) if h.body_a == h.body_b == robot.name}
            assert got == want
            seen += bool(want)
        assert seen >= 5  # the configurations did fold the arm onto itself


def test_a_links_pose_is_pybullets_and_the_base_is_where_it_was_loaded():
    """``SimRobot.link_pose``: the flange's is ``flange_pose``, a link inside the arm follows the joints
    as our kinematics say (the chain to that link), the base is ``T_world_base``, a missing link is named."""
    from tooluse.core import kinematics as kin

    robot = ur5e.create(model="figure", T_world_base=se3.transform_from(p=[0.1, -0.2, 0.05]))
    with World(kinematic=True) as w:
        arm = w.add_robot(robot)
        q = robot.home + 0.3
        arm.set_joints(q)
        assert np.allclose(arm.link_pose(robot.flange_link), arm.flange_pose())
        assert np.allclose(arm.link_pose(robot.base_link), robot.T_world_base)
        third = robot.chain.joint_names[2]  # its child link, by the URDF
        child = {j.name: j.child for j in kin.parse_urdf(robot.urdf_path).values()}[third]
        sub = kin.Chain.from_urdf(robot.urdf_path, tip_link=child, base_link=robot.base_link)
        assert np.allclose(arm.link_pose(child), robot.T_world_base @ kin.fk(sub, q[:3]), atol=1e-6)
        assert not np.allclose(arm.link_pose(child), arm.flange_pose(), atol=1e-3)
        with pytest.raises(ValueError, match="no link 'nowhere'"):
            arm.link_pose("nowhere")


def _every_pair(arm, margin: float = 0.0, allowed=frozenset()) -> list:
    """What ``SimRobot.collisions`` answers, by asking pybullet about every pair (no broad phase)."""
    from tooluse.core.sim._robot import Collision

    c, out = arm.world.client, []
    for a, b in arm._self_pairs:
        for pt in c.getClosestPoints(arm.body, arm.body, margin, linkIndexA=a, linkIndexB=b):
            out.append(Collision(arm.name, arm.link_names[a], arm.name, arm.link_names[b], pt[8]))
    mine = {arm.name} | ({arm.tool} if arm.tool else set())
    for other, ob in arm.world.bodies.items():
        if other in mine or other in allowed:
            continue
        for pt in c.getClosestPoints(arm.body, ob, margin):
            if pt[3] >= 0 or other != "table":
                out.append(Collision(arm.name, arm.link_names[pt[3]], other, "", pt[8]))
        if arm.tool:
            for pt in c.getClosestPoints(arm.world.bodies[arm.tool], ob, margin):
                out.append(Collision(arm.tool, "", other, "", pt[8]))
    if arm.tool:
        for pt in c.getClosestPoints(arm.world.bodies[arm.tool], arm.body, margin):
            if pt[4] != arm.flange_index and arm.parents.get(arm.flange_index) != pt[4]:
                out.append(Collision(arm.tool, "", arm.name, arm.link_names[pt[4]], pt[8]))
    return out


@pytest.mark.parametrize("margin", [0.0, 0.02])
def test_the_broad_phase_answers_as_every_pair_does(margin):
    """collisions() asks only the pairs whose boxes meet; over random configurations of an arm holding
    a tool among boxes and beside another arm (many in contact, self contacts too) its answer is the
    every-pair answer."""
    robot = ur5e.create()
    rng = np.random.default_rng(11)
    with World(kinematic=True) as world:
        world.add_table()
        for k in range(6):
            world.add_box(f"b{k}", (0.05, 0.05, 0.05), se3.transform_from(p=[rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6), rng.uniform(0.05, 0.6)]), mass=0.0)
        world.add_box("tool", (0.15, 0.02, 0.02), se3.transform_from(p=[0, 0, 1.5]), mass=0.0)
        world.add_robot(ur5e.create(T_world_base=se3.transform_from(p=[0.5, 0.0, 0.0])), name="other")  # a body with links
        arm = world.add_robot(robot)
        hit = 0
        for k in range(150):
            if k == 75:
                arm.attach_tool("tool", se3.transform_from(p=[0.0, 0.0, 0.12]))
            arm.set_joints(np.clip(robot.home + rng.normal(0, 1.3, robot.dof), robot.lower, robot.upper))
            want = _every_pair(arm, margin, allowed={"b0"})
            assert arm.collisions(margin, allowed={"b0"}) == want
            hit += bool(want)
        assert hit >= 30  # many configurations touch something: the broad phase has pairs to keep
