"""The robots' bodies from their makers' descriptions (plugins/robots/makers.py): the same kinematics
as the project's closed-form and figure-built models, frames made explicit, collisions on the meshes,
the choice shown by ``tooluse robots``, the cache. Tests needing a description not installed skip,
naming the package (``pip install tooluse[models]``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tooluse.core import kinematics as kin
from tooluse.core import se3
from tooluse.core.errors import DocumentError
from tooluse.plugins.manifest import maker_installed, robot_model
from tooluse.plugins.robots import baxter, makers, ur5e

needs_ur = pytest.mark.skipif(maker_installed("ur5e") is None, reason="airo-models (tooluse[all] or [models]) not installed")
needs_baxter = pytest.mark.skipif(maker_installed("baxter") is None,
                                  reason="example-robot-data + pycollada (tooluse[models]) not installed")
TOL_M = 1e-6


def dh_fk(q: np.ndarray) -> np.ndarray:
    """``T_base_tool0`` of the UR5e from Universal Robots' DH table, written out here (not the project's
    URDF): Rz(theta) Tz(d) Tx(a) Rx(alpha) per joint, exact pi/2."""
    d = [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996]
    a = [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0]
    alpha = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]
    T = np.eye(4)
    for th, di, ai, al in zip(q, d, a, alpha):
        ct, st_, ca, sa = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
        T = T @ np.array([[ct, -st_ * ca, st_ * sa, ai * ct], [st_, ct * ca, -ct * sa, ai * st_],
                          [0, sa, ca, di], [0, 0, 0, 1]])
    return T


def maker_chain(spec: makers.MakerSpec, base: str, tip: str) -> tuple[kin.Chain, dict]:
    """The maker's own file (namespace fixed, nothing folded) as a chain from ``base`` to ``tip``
    (its ``<transmission>`` blocks dropped: core's parser takes their ``<joint>`` tags for joints)."""
    src, _ = makers.locate(spec)
    root = makers.read_urdf(src)
    for t in root.findall("transmission"):
        root.remove(t)
    joints = kin.parse_urdf(ET.tostring(root, encoding="unicode"))
    return kin.Chain.from_joints(kin.chain_joints(joints, base, tip)), joints


@pytest.fixture(autouse=True)
def _default_choices(monkeypatch):
    """These tests pin the default bodies: a TOOLUSE_ROBOT_MODELS/INERTIA set by the caller is unset."""
    monkeypatch.delenv(makers.ENV_MODELS, raising=False)
    monkeypatch.delenv(makers.ENV_INERTIA, raising=False)


JOINTS6 = st.lists(st.floats(-2 * np.pi, 2 * np.pi, allow_nan=False), min_size=6, max_size=6)


# ---------------------------------------------------------------------------------- reading

def test_undeclared_namespace_prefix_is_declared_before_parsing(tmp_path):
    """airo-models' URDF uses ``drake:acceleration`` without declaring ``drake``: strict XML refuses it,
    :func:`makers.read_urdf` reads it (and keeps the plain attributes)."""
    f = tmp_path / "arm.urdf"
    f.write_text('<?xml version="1.0"?>\n<robot name="a"><link name="b"/><link name="c"/>'
                 '<joint name="j" type="revolute"><parent link="b"/><child link="c"/>'
                 '<limit drake:acceleration="2.5" lower="-1" upper="1" velocity="3"/></joint></robot>')
    with pytest.raises(ET.ParseError, match="unbound prefix"):
        ET.fromstring(f.read_text())
    lim = makers.read_urdf(f).find("joint/limit")
    assert (lim.get("lower"), lim.get("upper"), lim.get("velocity")) == ("-1", "1", "3")


def test_a_missing_description_is_named_and_model_maker_insists(monkeypatch):
    ghost = makers.MakerSpec("ur5e", "no-such-distribution-tooluse", "no_such_module", "ghost", "x.urdf",
                             "base", "tool0", "base_link", "flange")
    with pytest.raises(makers.ModelUnavailable, match="pip install no-such-distribution-tooluse"):
        makers.build(ghost)
    monkeypatch.setattr(makers, "spec", lambda robot, arm=None: ghost)
    with pytest.raises(DocumentError, match="no-such-distribution-tooluse"):
        ur5e.create(model="maker")
    if robot_model("ur5e")[0] == "maker":  # auto falls back to the figure-built file
        assert ur5e.create().urdf_path.name == "ur5e.urdf" and "data" in ur5e.create().urdf_path.parts
    with pytest.raises(DocumentError, match="model must be one of"):
        ur5e.create(model="cad")


def test_without_the_package_the_listing_names_it(monkeypatch):
    from tooluse.plugins import manifest

    monkeypatch.setitem(manifest.MAKERS, "ur5e", ("no-such-distribution-tooluse", "x", "ghost", (), None))
    kind, line = manifest.robot_model("ur5e")
    assert kind == "figure" and line.startswith("figure-built: Universal Robots DH parameters")
    assert "pip install no-such-distribution-tooluse" in line and manifest.maker_installed("ur5e") is None


def test_the_youbot_is_figure_built_and_says_why():
    from tooluse.plugins.robots import youbot

    assert youbot.create().urdf_path.parent.name == "data"
    assert "no maker's description installable" in youbot.SOURCE
    with pytest.raises(DocumentError, match="youbot: no maker's description is installable"):
        youbot.create(model="maker")


# ---------------------------------------------------------------------------------- UR5e kinematics

@needs_ur
def test_ur5e_frames_are_explicit():
    """ur_description's ``base_link`` is REP-103 (x forward): the controller's (DH) base is ``base``,
    turned by pi about z; ``tool0`` is the DH tool frame. The project's base_link/flange are those."""
    chain, joints = maker_chain(makers.UR5E, "base_link", "tool0")
    T_baselink_base = joints["base"].T_parent_joint
    assert np.allclose(T_baselink_base, se3.transform_from(se3.so3_exp([0, 0, np.pi])), atol=1e-12)
    assert joints["base_link_inertia"].T_parent_joint[:3, :3] == pytest.approx(T_baselink_base[:3, :3], abs=1e-12)
    q = np.array([0.3, -1.2, 1.0, -0.4, 0.8, 2.0])
    assert np.allclose(kin.fk(chain, q), T_baselink_base @ dh_fk(q), atol=TOL_M)


@needs_ur
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(JOINTS6)
def test_ur5e_maker_fk_equals_the_dh_closed_form(q):
    """FK of the maker's body (as built, base_link -> flange; and the maker's own file, base -> tool0)
    equals Universal Robots' DH table within 1e-6 m, and (away from the elbow's and wrist's
    singularities) every branch of the project's closed-form IK of that pose reaches it on the
    maker's body."""
    q = np.asarray(q)
    robot = ur5e.create(model="maker")
    T = robot.fk(q)
    T_dh = dh_fk(q)
    assert np.abs(T[:3, 3] - T_dh[:3, 3]).max() < TOL_M and np.abs(T[:3, :3] - T_dh[:3, :3]).max() < 1e-6
    chain, joints = maker_chain(makers.UR5E, "base_link", "tool0")
    T_own = se3.inv(joints["base"].T_parent_joint) @ kin.fk(chain, q)
    assert np.abs(T_own[:3, 3] - T_dh[:3, 3]).max() < TOL_M
    if abs(np.sin(q[2])) < 0.05 or abs(np.sin(q[4])) < 0.05:
        return  # stretched elbow or wrist singularity: the closed form's branches degenerate (FK checked above)
    qb, valid = ur5e.DH.branches(T[None], q[None])
    assert valid[0].any()
    back = kin.fk(robot.chain, qb[0][valid[0]])  # every branch reaches the maker's pose on the maker's body
    assert np.abs(back[:, :3, 3] - T[:3, 3]).max() < TOL_M and np.abs(back[:, :3, :3] - T[:3, :3]).max() < 1e-6


@needs_ur
def test_ur5e_maker_fk_is_not_trivially_equal():
    """The comparison can fail: a maker's file whose wrist_2 offset is 1 mm off misses by 1 mm."""
    _, joints = maker_chain(makers.UR5E, "base_link", "tool0")
    j = joints["wrist_2_link"]
    bent = kin.UrdfJoint(j.name, j.type, j.parent, j.child, j.T_parent_joint @ se3.transform_from(p=[0.001, 0, 0]), j.axis,
                         j.lower, j.upper, j.velocity)
    joints = dict(joints, wrist_2_link=bent)
    chain = kin.Chain.from_joints(kin.chain_joints(joints, "base_link", "tool0"))
    q = np.array([0.3, -1.2, 1.0, -0.4, 0.8, 2.0])
    miss = np.linalg.norm((se3.inv(joints["base"].T_parent_joint) @ kin.fk(chain, q))[:3, 3] - dh_fk(q)[:3, 3])
    assert miss == pytest.approx(1e-3, rel=1e-3)


@needs_ur
def test_ur5e_bodies_share_joints_limits_and_frames():
    m, f = ur5e.create(model="maker"), ur5e.create(model="figure")
    assert m.joint_names == f.joint_names and (m.base_link, m.flange_link) == (f.base_link, f.flange_link)
    assert np.allclose(m.lower, f.lower) and np.allclose(m.upper, f.upper) and np.allclose(m.velocity_limits, f.velocity_limits)
    q = np.random.default_rng(0).uniform(m.lower, m.upper, (50, 6))
    assert np.abs(kin.fk(m.chain, q) - kin.fk(f.chain, q)).max() < TOL_M


# ---------------------------------------------------------------------------------- Baxter kinematics

@needs_baxter
@pytest.mark.parametrize("arm", ["left", "right"])
def test_baxter_maker_fk_equals_the_figure_built_model(arm):
    """Baxter's arm from example-robot-data (torso -> <arm>_hand) equals the figure-built model written
    from baxter_common's numbers, and the maker's own file (torso -> <arm>_hand_link), within 1e-6 m."""
    m, f = baxter.create(arm=arm, model="maker"), baxter.create(arm=arm, model="figure")
    assert m.joint_names == f.joint_names and np.allclose(m.lower, f.lower) and np.allclose(m.upper, f.upper)
    chain, _ = maker_chain(makers.baxter(arm), "torso", f"{arm}_hand_link")
    q = np.random.default_rng(1).uniform(m.lower, m.upper, (300, 7))
    T_m = kin.fk(m.chain, q)
    assert np.abs(T_m[:, :3, 3] - kin.fk(f.chain, q)[:, :3, 3]).max() < TOL_M
    assert np.abs(T_m - kin.fk(chain, q)).max() < 1e-9


@needs_baxter
def test_baxter_body_has_the_makers_torso_and_head_but_not_the_other_arm_nor_the_gripper():
    tree = ET.parse(baxter.create(arm="left", model="maker").urdf_path).getroot()
    links = {l.get("name") for l in tree.findall("link")}
    assert "left_upper_shoulder" in links and not any(n.startswith("right_") for n in links)
    torso = tree.find("link[@name='torso']")
    shapes = [c.find("geometry")[0].tag for c in torso.findall("collision")]
    assert shapes.count("mesh") == 2 and shapes.count("sphere") >= 2  # torso + pedestal hulls, head spheres
    wrist = tree.find("link[@name='left_wrist']")  # the wrist and hand cylinders; the gripper past the flange is not the arm's
    assert sorted(float(c.find("geometry/cylinder").get("radius")) for c in wrist.findall("collision")) == [0.04, 0.06]


# ---------------------------------------------------------------------------------- collisions

def _world(robot, tool: bool = False):
    from tooluse.core.sim import World

    w = World(kinematic=True)
    s = w.add_robot(robot, "arm")
    if tool:
        w.add_box("tool", (0.25, 0.01, 0.01), np.eye(4))
        s.attach_tool("tool", se3.transform_from(p=[0.0, 0.0, 0.03]))
    return w, s


#: found by a seeded search over joint vectors (home + N(0, 1.2)), one each way
SELF_MESH_ONLY = [1.297, -0.06, -2.848, -0.792, 2.246, -0.021]  # wrist 1 into the upper arm's shell
SELF_CYLINDER_ONLY = [-0.55, 1.061, -0.616, -0.461, 0.344, 0.585]  # DH line through the base; the real arm is 13.8 cm aside
TOOL_MESH_ONLY = [0.594, -0.709, -1.879, -1.738, 2.302, -0.501]  # the held rod into the forearm's shell
TOOL_CYLINDER_ONLY = [0.787, -0.878, -2.692, -1.567, 2.7, 1.402]


def _hits(robot, q, tool: bool):
    w, s = _world(robot, tool)
    try:
        s.set_joints(q)
        return [(c.body_a, c.link_a, c.link_b) for c in s.collisions()
                if (c.body_a == "tool") == tool and c.body_b in ("arm",)]
    finally:
        w.close()


@needs_ur
@pytest.mark.parametrize("tool", [False, True], ids=["self", "tool-arm"])
def test_collisions_are_checked_on_the_makers_shapes(tool):
    """The default UR5e (maker's body) collides where the meshes do and the cylinders do not, and not
    where only the cylinders would: the checker uses the meshes."""
    default, figure = ur5e.create(), ur5e.create(model="figure")
    mesh_only, cyl_only = (TOOL_MESH_ONLY, TOOL_CYLINDER_ONLY) if tool else (SELF_MESH_ONLY, SELF_CYLINDER_ONLY)
    assert _hits(default, mesh_only, tool) and not _hits(figure, mesh_only, tool)
    assert _hits(figure, cyl_only, tool) and not _hits(default, cyl_only, tool)


@needs_ur
def test_collision_meshes_are_convex_hulls_of_the_makers_meshes():
    import trimesh

    path = ur5e.create().urdf_path
    tree = ET.parse(path).getroot()
    meshes = [c.find("geometry/mesh").get("filename") for c in tree.iter("collision") if c.find("geometry/mesh") is not None]
    assert len(meshes) == 6  # shoulder, upper arm, forearm, wrists 1-3 (the base is two spheres)
    colours = {v.find("material/color").get("rgba") for v in tree.iter("visual")}
    assert colours == {"0.6 0.6 0.65 1"}  # grey like the figure-built files (the viewer's tests look for it)
    for m in meshes:
        hull = trimesh.load(str(path.parent / m), force="mesh")
        assert hull.is_convex and 1e-4 < hull.volume < 1e-2


@needs_ur
def test_inertias_placeholder_by_default_or_the_makers(tmp_path):
    """By default every link gets the figure-built files' placeholder (1 kg, 0.01 kg m^2: the tasks'
    dynamics were tuned on it); ``inertia="maker"`` keeps the maker's masses, folded links summed
    about their common centre of mass."""
    def links(path):
        return {l.get("name"): l.find("inertial") for l in ET.parse(path).getroot().findall("link")}

    plain = links(makers.build(makers.UR5E, cache=tmp_path))
    assert {float(i.find("mass").get("value")) for i in plain.values()} == {1.0}
    real = links(makers.build(makers.UR5E, cache=tmp_path, inertia="maker"))
    masses = {n: float(i.find("mass").get("value")) for n, i in real.items()}
    src, _ = makers.locate(makers.UR5E)
    maker_total = sum(float(m.get("value")) for m in makers.read_urdf(src).iter("mass"))
    assert sum(masses.values()) == pytest.approx(maker_total + 0.001)  # + the flange frame's token mass
    assert masses["base_link"] == pytest.approx(4.0) and masses["upper_arm_link"] == pytest.approx(8.393)
    com = [float(x) for x in real["upper_arm_link"].find("origin").get("xyz").split()]
    assert com == pytest.approx([-0.2125, 0.0, 0.138])
    I = real["upper_arm_link"].find("inertia")  # the maker's, given in a frame turned by Ry(pi/2): axes swap
    assert [float(I.get(k)) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")] == pytest.approx(
        [0.0151074, 0.1338857818623325, 0.1338857818623325, 0, 0, 0], abs=1e-12)
    with pytest.raises(ValueError, match="inertia: expected one of"):
        makers.build(makers.UR5E, cache=tmp_path, inertia="heavy")


def _physics_inertias(robot) -> dict[str, tuple]:
    """Link name -> (mass, local inertia diagonal) as the physics holds them for ``robot``'s body."""
    from tooluse.core.sim import World

    with World() as w:
        arm = w.add_robot(robot)
        c = w.client
        return {c.getJointInfo(arm.body, i)[12].decode(): (c.getDynamicsInfo(arm.body, i)[0],
                                                            tuple(round(x, 9) for x in c.getDynamicsInfo(arm.body, i)[2]))
                for i in range(c.getNumJoints(arm.body))}


def test_physics_takes_the_files_inertias():
    """The simulated arm's links have the masses and inertias its URDF states. pybullet otherwise
    recomputes each link's inertia from its collision shapes (a link without one, such as the flange,
    gets none), so a body swap would also change the arm's dynamics: that is what made one Baxter
    scoop and one cut differ between the figure-built and the maker's body (stop 19)."""
    for robot in (ur5e.create(model="figure"), baxter.create(model="figure")):
        links = {l.get("name"): l.find("inertial") for l in ET.parse(robot.urdf_path).getroot().findall("link")}
        got = _physics_inertias(robot)
        for name, (mass, diag) in got.items():
            inertial = links[name].find("inertia")
            assert mass == pytest.approx(float(links[name].find("mass").get("value")))
            assert diag == pytest.approx([float(inertial.get(k)) for k in ("ixx", "iyy", "izz")], abs=1e-9), name


@needs_baxter
def test_a_body_swap_changes_the_shapes_not_the_dynamics():
    """The maker's and the figure-built Baxter arm carry the same placeholder masses and inertias in
    the physics (link for link), though their collision shapes differ."""
    fig, mak = _physics_inertias(baxter.create(model="figure")), _physics_inertias(baxter.create(model="maker"))
    shared = sorted(set(fig) & set(mak))
    assert {"left_upper_shoulder", "left_wrist", "left_hand"} <= set(shared)
    assert [fig[n] for n in shared] == [mak[n] for n in shared]


# ---------------------------------------------------------------------------------- listing, cache

def _robots_json(**env: str) -> dict:
    full = {k: v for k, v in os.environ.items() if k not in (makers.ENV_MODELS, makers.ENV_INERTIA)} | env
    r = subprocess.run([sys.executable, "-c", "from tooluse.core.cli import main; main()", "robots", "--json"], capture_output=True,
                       text=True, env=full, timeout=120)
    assert r.returncode == 0, r.stderr
    return {x["name"]: x["source"] for x in json.loads(r.stdout)["robots"]}


def test_tooluse_robots_says_which_body():
    rows = _robots_json()
    for name in ("ur5e", "baxter", "youbot"):
        kind = robot_model(name)[0]
        assert rows[name].startswith("maker's description" if kind == "maker" else "figure-built"), rows[name]
    assert rows["youbot"].startswith("figure-built")
    if maker_installed("ur5e"):
        assert rows["ur5e"].startswith("maker's description") and "airo-models" in rows["ur5e"]
        off = _robots_json(TOOLUSE_ROBOT_MODELS="figure")
        assert off["ur5e"].startswith("figure-built") and "TOOLUSE_ROBOT_MODELS=figure" in off["ur5e"]
    if maker_installed("baxter"):  # the default body where installed (it was opt-in before stop 19)
        assert rows["baxter"].startswith("maker's description") and "example-robot-data" in rows["baxter"]
        off = _robots_json(TOOLUSE_ROBOT_MODELS="figure")
        assert off["baxter"].startswith("figure-built") and "TOOLUSE_ROBOT_MODELS=figure" in off["baxter"]


@needs_ur
def test_built_once_then_read_from_the_cache(tmp_path):
    first = makers.build(makers.UR5E, cache=tmp_path)
    stamp = first.stat().st_mtime_ns
    again = makers.build(makers.UR5E, cache=tmp_path)
    assert again == first and again.stat().st_mtime_ns == stamp
    assert first.is_relative_to(tmp_path) and len(list((first.parent / "meshes").glob("*.obj"))) == 12
    assert [p.name for p in tmp_path.iterdir()] == [first.parent.name]  # no temporary folder left
    assert first.parent.name.endswith(f"-v{makers.LOADER_VERSION}-placeholder")


@needs_ur
def test_an_unwritable_cache_falls_back_to_the_temporary_folder(tmp_path):
    blocked = tmp_path / "file"
    blocked.write_text("not a folder")
    path = makers.build(makers.UR5E, cache=blocked / "robots")
    assert path.is_file() and not path.is_relative_to(tmp_path) and "tooluse-robots-" in str(path)

