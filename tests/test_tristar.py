"""Star 1 on synthetic demonstrations whose true template and contact class are known.

20 demonstrations, 1 mm / 0.5 degree noise on every pose, seeded; several seeds per task.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tooluse.core import se3
from tooluse.core.synthetic import make_config, make_task, score_candidate
from tooluse.core.tristar import apply_skill, learn_skill
from tooluse.core.tristar.contact import learn_contact_class, sample_angles
from tooluse.core.tristar.grouping import group_keyframes

SEEDS = [0, 1, 2]


@pytest.fixture(scope="module")
def learned():
    out = {}
    for task in ("push", "screw", "stir", "write"):
        for seed in SEEDS:
            demos, truth = make_task(task, n=20, seed=seed)
            out[task, seed] = (learn_skill(demos), truth, demos)
    return out


@pytest.mark.parametrize("task", ["push", "screw", "stir", "write"])
@pytest.mark.parametrize("seed", SEEDS)
def test_task_type_and_contact_kind(learned, task, seed):
    skill, truth, _ = learned[task, seed]
    assert skill.task_type == truth.task_type
    assert skill.contact.kind == truth.contact_kind
    assert skill.report.dropped == 0


@pytest.mark.parametrize("seed", SEEDS)
def test_two_valued_contact_class_is_half_a_turn_apart(learned, seed):
    skill, truth, _ = learned["screw", seed]
    a, b = skill.contact.angles
    assert abs(abs(np.rad2deg(b - a)) - 180.0) < 2.0
    # the learned members match the true contact poses within 1 mm and 1 degree
    C = [skill.contact.origin.matrix() @ se3.se3_exp(skill.contact.axis, t) for t in skill.contact.angles]
    for T_true in truth.contact_poses:
        d, ang = min((se3.pose_distance(T_true, c) for c in C), key=lambda x: x[0] + x[1])
        assert d < 1e-3 and ang < np.deg2rad(1.0)


@pytest.mark.parametrize("seed", SEEDS)
def test_full_range_contact_class(learned, seed):
    skill, truth, _ = learned["stir", seed]
    assert skill.contact.angles == [0.0, 2 * np.pi]
    assert len(sample_angles("range", skill.contact.angles)) == 360
    # every true contact pose is a member of the learned class (some angle reproduces it)
    for T_true in truth.contact_poses:
        Cs = [skill.contact.origin.matrix() @ se3.se3_exp(skill.contact.axis, t) for t in np.deg2rad(np.arange(0, 360, 0.5))]
        d, ang = min((se3.pose_distance(T_true, c) for c in Cs), key=lambda x: x[0] + x[1])
        assert d < 1.5e-3 and ang < np.deg2rad(1.0)


@pytest.mark.parametrize("seed", SEEDS)
def test_unique_contact_class_matches_truth(learned, seed):
    for task in ("push", "write"):
        skill, truth, _ = learned[task, seed]
        d, ang = se3.pose_distance(skill.contact.origin.matrix(), truth.contact_poses[0])
        assert d < 1e-3 and ang < np.deg2rad(0.5), task


@pytest.mark.parametrize("seed", SEEDS)
def test_infinite_effects_reaches_goal(learned, seed):
    skill, _, _ = learned["push", seed]
    for k in range(5):
        cfg = make_config("push", seed=100 + k)
        res = apply_skill(skill, cfg)
        c = res.candidates[0]
        sc = score_candidate("push", cfg, c.poses, c.components)
        assert sc["goal_error_m"] < 1e-3
        assert sc["path_error_m"] < 2e-3


@pytest.mark.parametrize("seed", SEEDS)
def test_finite_effects_drive_deeper_along_true_axis(learned, seed):
    skill, truth, _ = learned["screw", seed]
    deepest = max(truth.effect_thetas) / (2 * np.pi) * 0.0025
    w = np.array(skill.effect.screw[:3])
    assert np.degrees(np.arccos(np.clip(w @ truth.effect_screw[:3], -1, 1))) < 0.5
    cfg = make_config("screw", seed=7, turns=6.0)
    res = apply_skill(skill, cfg)
    assert len(res.candidates) == 2
    for c in res.candidates:
        sc = score_candidate("screw", cfg, c.poses, c.components)
        assert sc["depth_m"] > deepest
        assert sc["axis_error_rad"] < np.deg2rad(0.5)
        assert sc["goal_error_m"] < 1e-3
        assert sc["path_error_m"] < 2e-3


@pytest.mark.parametrize("seed", SEEDS)
def test_stir_three_circles(learned, seed):
    skill, _, _ = learned["stir", seed]
    assert skill.trajectory.periodic
    cfg = make_config("stir", seed=3, circles=3)
    res = apply_skill(skill, cfg)
    assert len(res.candidates) == 360
    for c in res.candidates[::45]:
        sc = score_candidate("stir", cfg, c.poses, c.components)
        assert abs(sc["circles"] - 3.0) < 0.02
        assert sc["circle_error_m"] < 2e-3


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("scale, rot", [(1.5, 30.0), (0.7, -45.0), (1.0, 0.0)])
def test_letter_scaled_and_rotated_matches_true_shape(learned, seed, scale, rot):
    skill, _, _ = learned["write", seed]
    cfg = make_config("write", seed=5, scale=scale, rotation_deg=rot)
    c = apply_skill(skill, cfg).candidates[0]
    sc = score_candidate("write", cfg, c.poses, c.components)
    assert sc["shape_mean_m"] < 1e-3


def test_scoring_can_fail():
    """The scores used above see a wrong trajectory: they are not vacuous."""
    demos, _ = make_task("write", n=20, seed=0)
    skill = learn_skill(demos)
    cfg = make_config("write", seed=5, scale=1.5, rotation_deg=30.0)
    wrong = make_config("write", seed=5, scale=1.0, rotation_deg=30.0)
    c = apply_skill(skill, wrong).candidates[0]
    assert score_candidate("write", cfg, c.poses, c.components)["shape_mean_m"] > 2e-3
    push, _ = make_task("push", n=20, seed=0)
    sk = learn_skill(push)
    cfg = make_config("push", seed=1)
    other = make_config("push", seed=2)
    c = apply_skill(sk, other).candidates[0]
    assert score_candidate("push", cfg, c.poses, c.components)["goal_error_m"] > 0.01


def test_trajectories_are_dense():
    for task, prm in (("push", {}), ("screw", {}), ("stir", {"circles": 2}), ("write", {"scale": 2.0})):
        demos, _ = make_task(task, n=12, seed=4)
        skill = learn_skill(demos)
        c = apply_skill(skill, make_config(task, seed=2, **prm)).candidates[0]
        for P, Q in zip(c.poses[:-1], c.poses[1:]):
            d, a = se3.pose_distance(P, Q)
            assert d <= 0.01 and a <= np.deg2rad(5.0), task
        order = ["preparation", "contact", "functional", "finishing"]
        idx = [order.index(x) for x in c.components]
        assert idx == sorted(idx)


def test_noise_free_demonstrations_learn_the_same():
    demos, truth = make_task("screw", n=20, seed=0, noise_m=0.0, noise_deg=0.0)
    skill = learn_skill(demos)
    assert skill.task_type == "finite_effects" and skill.contact.kind == "discrete"
    assert np.allclose(skill.effect.screw, truth.effect_screw, atol=1e-9)


def test_inconsistent_demonstrations_are_dropped_and_counted():
    demos, _ = make_task("write", n=20, seed=0)
    # cut the leg off three demonstrations: their functional part has one segment fewer
    for d in demos.demonstrations[:3]:
        keys = d.tool_keyframes
        d.tool_keyframes = keys[:-4] + [keys[-1].model_copy()]
    skill = learn_skill(demos)
    assert skill.report.dropped == 3 and skill.report.used == 17
    assert skill.report.functional_segments == 4


def test_grouping_merges_collinear_keyframes():
    keys = [se3.transform_from(p=[0.01 * i, 0, 0]) for i in range(10)]
    keys += [se3.transform_from(p=[0.09, 0.01 * i, 0]) for i in range(1, 6)]
    segs = group_keyframes(keys)
    assert [(s.start, s.end) for s in segs] == [(0, 9), (9, 14)]
    assert segs[0].theta == pytest.approx(0.09) and segs[1].theta == pytest.approx(0.05)


def test_contact_outliers_dropped():
    rng = np.random.default_rng(0)
    axis = np.array([0, 0, 1.0, 0, 0, 0])
    base = se3.transform_from(p=[0.1, 0, 0.2])
    poses = [base @ se3.se3_exp(axis, a) for a in rng.uniform(0, 2 * np.pi, 18)]
    poses += [base @ se3.se3_exp([1.0, 0, 0, 0, 0, 0], 1.0), base @ se3.se3_exp([0, 1.0, 0, 0, 0, 0], 2.0)]
    cc = learn_contact_class(poses)
    assert cc.dropped == 2 and cc.kind == "range"
    assert abs(abs(cc.axis[2]) - 1) < 1e-6


def test_a_contact_class_turns_about_a_line_without_sliding_along_it():
    """The members of a class are turns about one line (no pitch), so a member at 2 pi - 0.05 rad is the
    one at -0.05 rad. Noisy contacts give the pairwise average a pitch; kept, it slid the members far from
    the origin's angle along the axis (the push of seed 2 at paper realism: 6 cm up, the rake over the block)."""
    rng = np.random.default_rng(3)
    line = np.array([0.0, 0.0, 1.0, 0.05, 0.0, 0.0])  # the vertical through (0, 0.05, *)
    base = se3.transform_from(p=[0.02, 0.0, 0.11])
    poses = [base @ se3.se3_exp(line, a) @ se3.se3_exp(np.r_[rng.normal(0, 0.01, 3), rng.normal(0, 0.002, 3)], 1.0)
             for a in rng.uniform(-0.06, 0.06, 20)]
    cc = learn_contact_class(poses)
    assert cc.kind in ("range", "discrete")
    w, v = cc.axis[:3], cc.axis[3:]
    assert abs(w @ v) < 1e-12  # a line, no pitch
    near = cc.origin @ se3.se3_exp(cc.axis, -0.05)
    far = cc.origin @ se3.se3_exp(cc.axis, 2 * np.pi - 0.05)
    assert np.linalg.norm(near[:3, 3] - far[:3, 3]) < 1e-9


def test_the_push_skill_taught_at_paper_realism_keeps_the_rake_at_the_block():
    """Seed 2's push demonstrations with the paper profile's teaching noise learn a 5.6 degree range of
    contacts whose angles lie near 2 pi; every candidate's rake stays at the ideal skill's height."""
    from tooluse.core.evaluation import trial_rng
    from tooluse.core.evaluation.realism import PAPER, teach
    from tooluse.plugins.robots import ur5e
    from tooluse.plugins.tasks.push import TASK

    demos = TASK.demonstrate(20, seed=2)
    ideal, paper = learn_skill(demos), learn_skill(teach(demos, PAPER, 2))
    assert paper.contact.kind == "range" and min(paper.contact.angles) > np.pi  # the case this guards
    cfg = TASK.sample_config(trial_rng(2, "push", 0), ur5e.create().workspace)
    c0 = apply_skill(ideal, cfg).candidates[0]
    z0 = np.asarray(c0.poses)[c0.functional_slice(), 2, 3].mean()
    for c in apply_skill(paper, cfg).candidates:
        z = np.asarray(c.poses)[c.functional_slice(), 2, 3]
        assert np.all(np.abs(z - z0) < 0.003), (c.contact_angle, z.min() - z0, z.max() - z0)


@pytest.mark.parametrize("task, frame", [("push", "any"), ("screw", "manipulandum"), ("stir", "none")])
def test_possible_affordances_frame(learned, task, frame):
    skill, _, _ = learned[task, 0]
    aff = skill.affordances
    assert aff.frame == frame
    if frame == "manipulandum":
        assert len(aff.axes) == 1 and aff.axes[0].theta_max > aff.axes[0].theta_min > 0
    if frame == "any":
        # pushes on a table: translations in the table plane, two directions
        assert len(aff.span) == 2
        for row in aff.span:
            assert abs(row[5]) < 0.05 and np.linalg.norm(row[:3]) < 0.05


def test_one_dimensional_dbscan_labels_as_scikit_learn():
    from sklearn.cluster import DBSCAN

    from tooluse.core.tristar.contact import dbscan_sorted_1d

    rng = np.random.default_rng(0)
    for _ in range(300):
        centres = rng.uniform(-3, 3, rng.integers(1, 4))
        x = np.sort(np.concatenate([rng.normal(c, rng.uniform(0.01, 0.3), rng.integers(1, 30)) for c in centres]))
        eps, ms = rng.uniform(0.02, 0.5), int(rng.integers(2, 6))
        assert np.array_equal(dbscan_sorted_1d(x, eps, ms), DBSCAN(eps=eps, min_samples=ms).fit_predict(x[:, None]))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(5, 60), st.floats(0.3, 3.0))
def test_ks_uniform_pvalue_is_scipys_kstest(seed, n, power):
    """The contact class's range test gives scipy's two-sided one-sample KS p-value, uniform or not."""
    from scipy import stats

    from tooluse.core.tristar.contact import ks_uniform_pvalue

    x = np.sort(np.random.default_rng(seed).uniform(0.0, 2.0, n) ** power)
    lo, spread = float(x[0]), float(x[-1] - x[0])
    ref = stats.kstest(x, stats.uniform(loc=lo, scale=spread).cdf).pvalue
    assert ks_uniform_pvalue(x, lo, spread) == pytest.approx(ref, abs=1e-12)
