"""PoE kinematics against an independent DH implementation, finite differences and se3."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tooluse.core import kinematics as kin
from tooluse.core import se3
from tooluse.core.errors import DocumentError
from tooluse.plugins.robots import ur5e
from tooluse.plugins.robots._common import urdf

# Universal Robots' UR5e DH table
D = [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996]
A = [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0]
ALPHA = [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]


def dh_fk(q: np.ndarray) -> np.ndarray:
    """Standard DH: T = prod Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), written out by hand."""
    T = np.eye(4)
    for th, d, a, al in zip(q, D, A, ALPHA):
        ct, st_, ca, sa = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
        T = T @ np.array([[ct, -st_ * ca, st_ * sa, a * ct], [st_, ct * ca, -ct * sa, a * st_], [0, sa, ca, d], [0, 0, 0, 1]])
    return T


def test_ur5e_fk_matches_dh_table_at_1000_random_joint_vectors():
    robot = ur5e.create()
    rng = np.random.default_rng(42)
    qs = rng.uniform(robot.lower, robot.upper, size=(1000, 6))
    T = robot.fk(qs)
    worst_p, worst_r = 0.0, 0.0
    for q, Tq in zip(qs, T):
        dp, dr = se3.pose_distance(Tq, dh_fk(q))
        worst_p, worst_r = max(worst_p, dp), max(worst_r, dr)
    assert worst_p < 1e-3 and np.rad2deg(worst_r) < 0.1, (worst_p, worst_r)
    assert worst_p < 1e-9  # in fact exact


def test_dh_check_can_fail():
    q = np.zeros(6)
    wrong = dh_fk(q)
    wrong[0, 3] += 0.002
    assert se3.pose_distance(ur5e.create().fk(q), wrong)[0] > 1e-3


@settings(max_examples=30, deadline=None)
@given(st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6))
def test_space_jacobian_matches_finite_differences(qlist):
    chain = ur5e.create().chain
    q = np.array(qlist)
    T, J = kin.fk_jacobian(chain, q)
    h = 1e-6
    for i in range(6):
        dq = np.zeros(6)
        dq[i] = h
        Tn = kin.fk(chain, q + dq)
        # space twist: [V] = dT T^-1
        V = se3.unskew(((Tn - T) / h @ se3.inv(T))[:3, :3])
        v = ((Tn - T) / h @ se3.inv(T))[:3, 3]
        assert np.allclose(J[:3, i], V, atol=1e-4)
        assert np.allclose(J[3:, i], v, atol=1e-4)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-10, 10), min_size=6, max_size=6), st.lists(st.floats(-10, 10), min_size=6, max_size=6))
def test_cross_matches_numpy(a, b):
    a, b = np.reshape(a, (2, 3)), np.reshape(b, (2, 3))
    assert np.allclose(kin._cross(a, b), np.cross(a, b))


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=3, max_size=3), st.lists(st.floats(-1, 1), min_size=3, max_size=3),
       st.floats(-4, 4))
def test_batched_screw_exponential_matches_se3(w, v, theta):
    w = np.array(w)
    if np.linalg.norm(w) < 1e-3:
        w = np.array([0.0, 0.0, 1.0])
    S = np.concatenate([w / np.linalg.norm(w), v])
    R, p = kin._exp_batch(S, np.array([theta]))
    T = se3.se3_exp(S, theta)
    assert np.allclose(R[0], T[:3, :3], atol=1e-9) and np.allclose(p[0], T[:3, 3], atol=1e-9)


def test_batch_shapes_and_single_agree():
    chain = ur5e.create().chain
    qs = np.random.default_rng(0).uniform(-1, 1, (5, 6))
    Tb = kin.fk(chain, qs)
    assert Tb.shape == (5, 4, 4)
    assert np.allclose(Tb[3], kin.fk(chain, qs[3]))
    with pytest.raises(ValueError, match=r"expected shape \(\.\.\., 6\)"):
        kin.fk(chain, np.zeros(5))


def test_prismatic_and_fixed_joints():
    text = """<robot name="r"><link name="a"/><link name="b"/><link name="c"/><link name="d"/>
    <joint name="j1" type="prismatic"><parent link="a"/><child link="b"/><axis xyz="1 0 0"/>
      <limit lower="-1" upper="1" velocity="0.5"/></joint>
    <joint name="f" type="fixed"><parent link="b"/><child link="c"/><origin xyz="0 0 0.5"/></joint>
    <joint name="j2" type="continuous"><parent link="c"/><child link="d"/><axis xyz="0 0 1"/><origin xyz="0.2 0 0"/></joint>
    </robot>"""
    chain = kin.Chain.from_urdf(text, "d")
    assert chain.joint_names == ("j1", "j2") and chain.lower[1] == -2 * np.pi
    T = kin.fk(chain, np.array([0.3, np.pi / 2]))
    assert np.allclose(T[:3, 3], [0.5, 0.0, 0.5])
    assert np.allclose(T[:3, :3], se3.so3_exp([0, 0, np.pi / 2]))


@pytest.mark.parametrize("text, match", [
    ("<robot><joint", "not valid URDF XML"),
    ("<robot><link name='a'/></robot>", "expected one root link"),
    ("""<robot><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/>
        <child link="b"/><origin xyz="0 0"/></joint></robot>""", "bad joint 'j'"),
])
def test_bad_urdf_is_a_document_error(text, match):
    with pytest.raises(DocumentError, match=match):
        joints = kin.parse_urdf(text)
        kin.Chain.from_joints(kin.chain_joints(joints, kin.root_link(joints), "b"))


def test_missing_tip_link_lists_links():
    with pytest.raises(DocumentError, match="no chain from link 'base_link' to 'nope'"):
        kin.Chain.from_urdf(urdf("ur5e"), "nope", "base_link")


# what a ROS description adds around the kinematic tree (ur_description's ros_control and
# ros2_control macros, a gazebo plugin): each holds <joint name=...> elements without links
ROS_CONTROL_BLOCKS = """
  <transmission name="{j}_trans"><type>transmission_interface/SimpleTransmission</type>
    <joint name="{j}"><hardwareInterface>hardware_interface/PositionJointInterface</hardwareInterface></joint>
    <actuator name="{j}_motor"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>"""
ROS2_CONTROL = """
  <ros2_control name="ur" type="system"><hardware><plugin>ur_robot_driver/URPositionHardwareInterface</plugin></hardware>
    {joints}</ros2_control>
  <gazebo><plugin name="gazebo_ros_control" filename="libgazebo_ros_control.so"><robotNamespace>/</robotNamespace></plugin>
    <plugin name="mimic" filename="libmimic.so"><joint>wrist_3_joint</joint></plugin></gazebo>
"""


def _with_ros_control(text: str, names) -> str:
    blocks = "".join(ROS_CONTROL_BLOCKS.format(j=j) for j in names)
    joints = "".join(f'<joint name="{j}"><command_interface name="position"/><state_interface name="position"/></joint>'
                     for j in names)
    return text.replace("</robot>", blocks + ROS2_CONTROL.format(joints=joints) + "</robot>")


def test_a_ros_description_with_transmissions_parses_to_the_same_chain():
    """A stock ROS description (ros_control <transmission>s, a <ros2_control> block, gazebo plugins,
    all holding <joint> elements of their own): only the robot's own joints are read, the chain is
    the one of the file without those blocks."""
    from pathlib import Path

    plain = Path(urdf("ur5e")).read_text()
    names = [j.name for j in kin.parse_urdf(plain).values() if j.type != "fixed"]
    stock = _with_ros_control(plain, names)
    assert stock.count("<joint ") == 2 * len(names) + plain.count("<joint ")
    a, b = kin.parse_urdf(plain), kin.parse_urdf(stock)
    assert a.keys() == b.keys()
    ca = kin.Chain.from_joints(kin.chain_joints(a, "base_link", "flange"))
    cb = kin.Chain.from_joints(kin.chain_joints(b, "base_link", "flange"))
    q = np.random.default_rng(3).uniform(ca.lower, ca.upper, size=(20, ca.dof))
    assert cb.joint_names == ca.joint_names and np.array_equal(kin.fk(cb, q), kin.fk(ca, q))


def test_a_vendors_ros_description_loads_and_matches_pybullets_kinematics():
    """UFactory's xArm 6 description as pybullet_data ships it (package:// meshes, six
    <transmission>s): the `urdf` robot loads it, and its FK equals pybullet's for the same file
    within 1e-6 m / 1e-6 at 30 random joint vectors."""
    import os

    import pybullet
    import pybullet_data

    from tooluse.core.plugins import get_plugin_manager

    path = os.path.join(pybullet_data.getDataPath(), "xarm", "xarm6_robot.urdf")
    if not os.path.exists(path):
        pytest.skip("pybullet_data without xarm/xarm6_robot.urdf")
    assert open(path).read().count("<transmission") == 6
    robot = get_plugin_manager().get("robots", "urdf").create(path=path, flange_link="link6")
    assert robot.joint_names == tuple(f"joint{i}" for i in range(1, 7))
    c = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(path, useFixedBase=True, physicsClientId=c)
        index = {pybullet.getJointInfo(body, i, physicsClientId=c)[1].decode(): i
                 for i in range(pybullet.getNumJoints(body, physicsClientId=c))}
        for q in np.random.default_rng(7).uniform(robot.lower, robot.upper, size=(30, robot.dof)):
            for name, v in zip(robot.joint_names, q):
                pybullet.resetJointState(body, index[name], float(v), physicsClientId=c)
            st_ = pybullet.getLinkState(body, index["joint6"], computeForwardKinematics=True, physicsClientId=c)
            T = se3.transform_from(np.reshape(pybullet.getMatrixFromQuaternion(st_[5]), (3, 3)), st_[4])
            assert np.abs(T - robot.fk(q)).max() < 1e-6
    finally:
        pybullet.disconnect(c)


def test_unreadable_urdf_file():
    with pytest.raises(DocumentError, match="cannot read URDF"):
        kin.parse_urdf("/nonexistent/robot.urdf")


# ----------------------------------------------------------------------------- closed forms, pinocchio

from tooluse.core import ik  # noqa: E402
from tooluse.plugins.robots import baxter, youbot  # noqa: E402


def _same_angles(a, b, tol=1e-6):
    d = (np.asarray(a) - np.asarray(b) + np.pi) % (2 * np.pi) - np.pi
    return np.all(np.abs(d) < tol)


def test_ur5e_closed_form_gives_every_branch_the_library_gives():
    import ur_analytic_ik

    robot = ur5e.create()
    q = kin.random_configurations(robot.chain, 200, np.random.default_rng(5))
    T = robot.fk(q)
    qb, valid = ur5e.DH.branches(T)
    assert qb.shape == (200, 8, 6)
    # every branch that exists reaches the pose exactly (FK-checked)
    Tb = robot.fk(qb.reshape(-1, 6)).reshape(200, 8, 4, 4)
    err = np.abs(Tb - T[:, None]).max(axis=(2, 3))
    assert np.all(err[valid] < 1e-8)
    assert valid.sum(axis=1).min() >= 2 and (valid.sum(axis=1) == 8).mean() > 0.5
    for t, branches, ok in zip(T, qb, valid):
        lib = ur_analytic_ik.ur5e.inverse_kinematics(np.ascontiguousarray(t))
        assert len(lib) == ok.sum()
        for sol in lib:
            assert any(_same_angles(sol, b, 1e-5) for b in branches[ok]), sol


def test_closed_form_matches_the_urdf_it_was_written_for():
    # the DH numbers in the plugin must be those of data/ur5e.urdf: change one and the round trip breaks
    robot = ur5e.create()
    q = kin.random_configurations(robot.chain, 50, np.random.default_rng(2))
    T = robot.fk(q)
    wrong = ik.URClosedForm(0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0990)
    qb, valid = wrong.branches(T)
    Tb = robot.fk(qb.reshape(-1, 6)).reshape(50, 8, 4, 4)
    assert np.abs(Tb - T[:, None]).max(axis=(2, 3))[valid].min() > 1e-4


def test_youbot_closed_form_four_branches_and_no_branch_off_its_plane():
    robot = youbot.create()
    q = kin.random_configurations(robot.chain, 300, np.random.default_rng(4))
    T = robot.fk(q)
    qb, valid = robot.analytic.branches(T)
    assert qb.shape == (300, 4, 5) and valid.all(axis=1).mean() > 0.5 and valid.any(axis=1).all()
    Tb = robot.fk(qb.reshape(-1, 5)).reshape(300, 4, 4, 4)
    assert np.abs(Tb - T[:, None]).max(axis=(2, 3))[valid].max() < 1e-9
    off = T[:5].copy()
    off[:, :3, :3] = se3.so3_exp([0.3, 0.0, 0.0]) @ off[:, :3, :3]
    _, valid_off = robot.analytic.branches(off)
    assert not valid_off.any()


def test_select_branch_prefers_the_reference_and_respects_limits():
    lower, upper = np.array([-np.pi, -2 * np.pi]), np.array([np.pi, 2 * np.pi])
    qb = np.array([[[0.5, 3.0], [-2.0, 0.1]]])
    valid = np.array([[True, True]])
    q, found, pick = ik.select_branch(qb, valid, np.array([[0.4, -3.2]]), lower, upper)
    assert found[0] and pick[0] == 0 and np.allclose(q[0], [0.5, 3.0 - 2 * np.pi])
    q, found, pick = ik.select_branch(qb, np.array([[False, False]]), np.array([[0.4, 0.0]]), lower, upper)
    assert not found[0] and np.allclose(q[0], [0.4, 0.0])


def test_branch_paths_stop_a_branch_at_a_jump():
    P, n = 6, 2
    path = np.zeros((1, P, 1, n))
    path[0, :, 0, 0] = [0.0, 0.1, 0.2, 2.0, 2.1, 2.2]  # leaves and comes back elsewhere
    q, ok = ik.branch_paths(path, np.ones((1, P, 1), bool), np.zeros((1, n)), np.full(n, -np.pi),
                            np.full(n, np.pi), max_step_rad=1.0)
    assert ok[0, 0].tolist() == [True, True, True, False, False, False]
    # unwrapping: a branch crossing +-pi stays continuous and shifts into the limits when it can
    path[0, :, 0, 0] = [3.0, 3.1, -3.1, -3.0, -2.9, -2.8]
    q, ok = ik.branch_paths(path, np.ones((1, P, 1), bool), np.zeros((1, n)), np.full(n, -2 * np.pi),
                            np.full(n, 2 * np.pi), max_step_rad=1.0)
    assert ok.all() and np.all(np.diff(q[0, 0, :, 0]) > 0)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 40), st.floats(0.1, 4.0))
def test_branch_paths_unwrap_as_numpy_does(seed, P, spread):
    """branch_paths' own unwrapping (whole turns out of each step) equals ``np.unwrap`` along the
    path; limits wide enough that no shift or clip intervenes."""
    rng = np.random.default_rng(seed)
    qb = rng.uniform(-np.pi, np.pi, (3, P, 2, 4)) * spread
    q, ok = ik.branch_paths(qb, np.ones((3, P, 2), bool), np.zeros((3, 4)),
                            np.full(4, -1e3), np.full(4, 1e3), max_step_rad=np.inf)
    ref = np.moveaxis(np.unwrap(qb, axis=1), 2, 1)  # (K, B, P, n)
    shift = q - ref  # one whole number of turns per (path, branch, joint)
    assert ok.all() and np.allclose(shift, shift[:, :, :1], atol=1e-9)
    assert np.allclose(shift / (2 * np.pi), np.round(shift / (2 * np.pi)), atol=1e-9)


@pytest.mark.parametrize("make", [ur5e.create, baxter.create, youbot.create])
def test_pinocchio_fk_and_jacobian_agree_with_the_product_of_exponentials(make):
    robot = make()
    arm = robot._pinocchio()
    assert arm is not None
    for q in kin.random_configurations(robot.chain, 20, np.random.default_rng(9)):
        T, J = kin.fk_jacobian(robot.chain, q)
        assert np.allclose(arm.fk(q), T, atol=1e-12)
        assert np.allclose(arm.jacobian(q), J, atol=1e-12)


def test_baxter_unreachable_pose_reports_failure_with_its_residual():
    robot = baxter.create()
    T = se3.transform_from(p=[1.6, 0.4, 0.3])
    res = robot.ik(T)
    assert not res.success and res.position_error_m > 0.3
    dp, dr = se3.pose_distance(robot.fk(res.q), T)
    assert dp == pytest.approx(res.position_error_m, abs=1e-9) and dr == pytest.approx(res.rotation_error_rad, abs=1e-6)
    assert robot.within_limits(res.q)


def test_the_library_solves_the_same_arm_as_our_urdf():
    import ur_analytic_ik

    robot = ur5e.create()
    for q in kin.random_configurations(robot.chain, 50, np.random.default_rng(12)):
        assert np.allclose(ur_analytic_ik.ur5e.forward_kinematics(*q), robot.fk(q), atol=1e-12)
    T = robot.fk(robot.home + 0.2)
    q1, v1 = ur5e.DH.branches_one(T)
    q8, v8 = ur5e.DH.branches(T[None])
    assert v1.sum() == v8.sum() == 8
    for a in q1[0]:
        assert any(_same_angles(a, b, 1e-7) for b in q8[0])
