"""The closed forms and batches Star 1's learning uses in place of library calls, each against the
call it replaces: complete-linkage cluster counts against scipy's linkage/fcluster, batched pose and
screw averages against one call per stack."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial.distance import squareform

from tooluse.core import se3
from tooluse.core.tristar import learn as learn_mod
from tooluse.core.tristar.contact import ks_uniform_keeps, ks_uniform_pvalue
from tooluse.core.tristar.grouping import KIND_CODES, group_steps, group_steps_many
from tooluse.core.tristar.taxonomy import cluster_count, cluster_screws, complete_linkage_count, screw_distance_matrix


def _scipy(screws):
    D = screw_distance_matrix(screws)
    return fcluster(linkage(squareform(D, checks=False), method="complete"), t=1.0, criterion="distance") - 1


@st.composite
def screw_sets(draw):
    """Screws around a few centres (rotations and translations), spread so that clusters chain,
    split and merge near the cut; sometimes exact duplicates (ties)."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n = draw(st.integers(2, 24))
    k = draw(st.integers(1, 5))
    spread = draw(st.sampled_from([0.01, 0.03, 0.06, 0.1, 0.3]))
    centres = []
    for _ in range(k):
        if rng.random() < 0.5:  # rotation: unit omega, v (m) small
            w = rng.normal(size=3)
            centres.append(np.concatenate([w / np.linalg.norm(w), rng.normal(scale=0.01, size=3)]))
        else:
            v = rng.normal(size=3)
            centres.append(np.concatenate([np.zeros(3), v / np.linalg.norm(v)]))
    out = []
    for i in range(n):
        c = centres[rng.integers(k)]
        rot = np.linalg.norm(c[:3]) > 0.5
        x = c.copy()
        if rot:
            x[:3] += rng.normal(scale=spread, size=3)
            x[:3] /= np.linalg.norm(x[:3])
            x[3:] += rng.normal(scale=spread * 0.1, size=3)
        else:
            x[3:] += rng.normal(scale=spread, size=3)
            x[3:] /= np.linalg.norm(x[3:])
        out.append(x)
    if draw(st.booleans()) and n > 2:
        out[1] = out[0].copy()  # a tie at distance 0
    return out


@settings(max_examples=300, deadline=None)
@given(screw_sets())
def test_cluster_count_is_scipys(screws):
    ref = _scipy(screws)
    assert cluster_count(screws) == int(ref.max()) + 1
    assert np.array_equal(cluster_screws(screws), ref)


def test_cluster_count_on_chains():
    """A chain (each neighbour within the cut, the ends beyond it): complete linkage splits it,
    single linkage would not; and unequal gaps so the greedy order matters."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        gaps = rng.uniform(0.02, 0.09, size=12)
        x = np.concatenate([[0.0], np.cumsum(gaps)])
        screws = [np.array([0, 0, 0, np.cos(a), np.sin(a), 0.0]) for a in x]
        assert cluster_count(screws) == int(_scipy(screws).max()) + 1 > 1


@pytest.mark.parametrize("n", [1, 2, 20])
def test_average_poses_many_is_average_poses(n):
    rng = np.random.default_rng(n)
    Ts = se3.exp6_many(rng.normal(size=(3 * n, 6))).reshape(3, n, 4, 4)
    assert np.array_equal(se3.average_poses_many(Ts), np.stack([se3.average_poses(T) for T in Ts]))


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 20), st.integers(1, 6))
def test_average_screws_many_is_average_screws(seed, u, k):
    rng = np.random.default_rng(seed)
    Ss = rng.normal(size=(u, k, 6))
    Ss[..., :3] /= np.linalg.norm(Ss[..., :3], axis=2, keepdims=True)
    ths = rng.normal(size=(u, k))
    if seed % 3 == 0:
        ths[:, 0] = 0.0  # every angle zero: the sign rule's fallback
    S, total = learn_mod._average_screws_many(Ss, ths)
    for j in range(k):
        S1, t1 = se3.average_screws(Ss[:, j], ths[:, j])
        assert np.allclose(S[j], S1, atol=1e-12) and abs(total[j] - t1) <= 1e-12 * max(1.0, abs(t1))


@settings(max_examples=300, deadline=None)
@given(st.integers(2, 9).flatmap(lambda n: st.lists(st.sampled_from([0.0, 0.5, 1.0, 1.5, 2.0, 1e6]),
                                                     min_size=n * (n - 1) // 2, max_size=n * (n - 1) // 2)))
def test_complete_linkage_count_with_ties_is_scipys(y):
    """Distances from a few values: ties everywhere, where the merge order (scipy's tie-breaking)
    decides the clusters (0, 1, 2, 3 on a line, gaps at the cut: 2 or 3 clusters)."""
    D = squareform(np.array(y))
    ref = fcluster(linkage(np.array(y), method="complete"), t=1.0, criterion="distance")
    assert complete_linkage_count(D) == int(ref.max())


def test_a_tie_decides_the_count():
    x = np.arange(4.0)
    D = np.abs(x[:, None] - x[None, :])
    ref = fcluster(linkage(squareform(D), method="complete"), t=1.0, criterion="distance")
    assert complete_linkage_count(D) == int(ref.max())


@st.composite
def step_blocks(draw):
    """Step sequences as the grouping sees them: runs of rotations and translations about drifting
    or jumping screws, pauses anywhere (leading too), some sequences all pauses or empty."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    blocks = []
    for _ in range(draw(st.integers(1, 6))):
        steps = []
        for _ in range(rng.integers(0, 5)):  # runs
            rot = rng.random() < 0.5
            c = rng.normal(size=6)
            c[:3] /= np.linalg.norm(c[:3])
            c[3:] = rng.normal(scale=0.01, size=3) if rot else c[3:] / np.linalg.norm(c[3:])
            drift = rng.choice([0.0, 0.02, 0.08, 0.2])
            for _ in range(rng.integers(1, 12)):
                if rng.random() < 0.15:
                    steps.append((np.zeros(6), 0.0, "pause"))
                    continue
                c = c + rng.normal(scale=drift, size=6) * np.r_[1, 1, 1, 0.05, 0.05, 0.05] if rot else c + rng.normal(scale=drift, size=6)
                x = c.copy()
                if rot:
                    x[:3] /= np.linalg.norm(x[:3])
                    steps.append((x, float(rng.uniform(0.1, 0.5)), "rotation"))
                else:
                    x[:3] = 0.0
                    x[3:] /= np.linalg.norm(x[3:])
                    steps.append((x, float(rng.uniform(0.01, 0.05)), "translation"))
        blocks.append(steps)
    return blocks


@settings(max_examples=300, deadline=None)
@given(step_blocks())
def test_group_steps_many_is_the_scan(blocks):
    S = np.array([x for b in blocks for x, _, _ in b]).reshape(-1, 6)
    th = np.array([t for b in blocks for _, t, _ in b], dtype=float)
    kind = np.array([k for b in blocks for _, _, k in b], dtype="<U11")
    lens = [len(b) for b in blocks]
    off = np.cumsum(lens) - lens
    rows = [np.arange(o, o + n) for o, n in zip(off, lens)]
    got = group_steps_many(S, th, kind, rows)
    codes = np.array([KIND_CODES[k] for k in kind], dtype=np.int8)
    got_codes = group_steps_many(S, th, codes, rows)
    assert [[(g.start, g.end, g.theta) for g in x] for x in got] == [[(g.start, g.end, g.theta) for g in x] for x in got_codes]
    for r, segs in zip(rows, got):
        ref = group_steps(S[r], th[r], kind[r])
        assert [(g.start, g.end, g.theta) for g in segs] == [(g.start, g.end, g.theta) for g in ref]
        assert all(np.array_equal(a.screw, b.screw) for a, b in zip(segs, ref))


@settings(max_examples=400, deadline=None)
@given(st.integers(5, 80), st.floats(0.0, 1.0), st.sampled_from([0.01, 0.05, 0.1]))
def test_ks_bound_never_decides_against_the_exact_pvalue(n, D, alpha):
    """Where the DKW-Massart bound rejects, scipy's exact p-value is below alpha too."""
    from scipy import stats

    if 2.0 * np.exp(-2.0 * n * D * D) < 0.5 * alpha:
        assert stats.kstwo.sf(D, n) < alpha


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(5, 40), st.sampled_from(["uniform", "two", "clustered"]))
def test_ks_uniform_keeps_is_the_pvalue_test(seed, n, shape):
    rng = np.random.default_rng(seed)
    if shape == "uniform":
        x = rng.uniform(0, 2, size=n)
    elif shape == "two":
        x = np.where(rng.random(n) < 0.5, 0.0, np.pi) + rng.normal(scale=0.01, size=n)
    else:
        x = rng.normal(scale=0.3, size=n) + rng.integers(0, 3, size=n)
    x = np.sort(x)
    for alpha in (0.01, 0.05):
        assert ks_uniform_keeps(x, float(x[0]), float(x[-1] - x[0]), alpha) == (
            ks_uniform_pvalue(x, float(x[0]), float(x[-1] - x[0])) > alpha)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([1e-7, 1e-3, 0.3, 3.0, np.pi]))
def test_log6_many_is_log6(seed, scale):
    """The batched logarithm (cross products in place of G^-1 as a matrix) against log6 pose by
    pose, near the identity, at moderate angles and at half a turn."""
    rng = np.random.default_rng(seed)
    xi = rng.normal(size=(30, 6))
    xi[:, :3] *= scale / np.linalg.norm(xi[:, :3], axis=1, keepdims=True) * rng.uniform(0.9, 1.0, size=(30, 1))
    T = se3.exp6_many(xi)
    got = se3.log6_many(T)
    ref = np.stack([se3.log6(t) for t in T])
    assert np.allclose(got, ref, rtol=0, atol=1e-10)
    assert np.allclose(se3.exp6_many(got), T, atol=1e-10)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from([(1, 3), (20, 3), (7, 9, 3), (3,)]))
def test_norms_and_cross_are_numpys(seed, shape):
    """se3.norms and se3.cross give numpy's floats exactly (they only skip its call overhead)."""
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=shape) * 10.0 ** rng.integers(-8, 8), rng.normal(size=shape)
    assert np.array_equal(se3.norms(a), np.linalg.norm(a, axis=-1))
    assert np.array_equal(se3.norms(a, keepdims=True), np.linalg.norm(a, axis=-1, keepdims=True))
    assert np.array_equal(se3.cross(a, b), np.cross(a, b))
    assert np.array_equal(se3.cross(np.array([0.0, 0.0, -1.0]), b), np.cross(np.array([0.0, 0.0, -1.0]), b))


@settings(max_examples=200, deadline=None)
@given(st.floats(1e-6, 1.0), st.integers(-40, 40), st.floats(-3.0, 3.0))
def test_sqrt_below_is_the_sqrt_test(t, ulps, x):
    """``x < _sqrt_below(t)`` is ``sqrt(max(0, x)) < t``: on floats a few ulps either side of the
    crossing and on any x."""
    from tooluse.core.tristar.contact import _sqrt_below

    y = _sqrt_below(t)
    z = y
    for _ in range(abs(ulps)):
        z = float(np.nextafter(z, np.inf if ulps > 0 else 0.0))
    for v in (z, x):
        assert (v < y) == bool(np.sqrt(max(0.0, v)) < t)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 30), st.booleans())
def test_quaternion_scatter_is_the_sum_of_outer_products(seed, n, weighted):
    """The scatter built from summed rotation matrices is the weighted sum of ``q q^T`` of the
    quaternions themselves (what scipy's ``Rotation.mean`` decomposes)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    R = Rotation.random(n, random_state=seed % 2**31)
    w = rng.uniform(0.1, 2.0, n) if weighted else np.ones(n)
    q = R.as_quat()
    ref = (w[:, None, None] * (q[:, :, None] * q[:, None, :])).sum(axis=0)
    got = se3._quaternion_scatter((w[:, None, None] * R.as_matrix()).sum(axis=0), w.sum())
    assert np.allclose(got, ref, atol=1e-12)


def test_parsed_functional_keyframes_are_the_references():
    """The functional keyframes a parsed demonstration gives on demand are the reference's list."""
    import sys
    from pathlib import Path

    from tooluse.core.synthetic import make_task

    sys.path.insert(0, str(Path(__file__).parent))
    from tristar_reference import learn as ref_learn

    demos, _ = make_task("screw", n=3, seed=0)
    for d in demos.demonstrations:
        keys = [se3.transform_from_pq(p.position, p.quaternion) for p in d.tool_keyframes]
        Ts = se3.transform_from_pq(d.manipulandum_start.position, d.manipulandum_start.quaternion)
        Tg = se3.transform_from_pq(d.manipulandum_goal.position, d.manipulandum_goal.quaternion)
        new = learn_mod.parse_demo(keys, Ts, Tg, pose_based=True)
        old = ref_learn.parse_demo(keys, Ts, Tg, pose_based=True)
        assert len(new.functional_keys) == len(old.functional_keys) > 1
        assert np.allclose(np.array(new.functional_keys), np.array(old.functional_keys), atol=1e-12)


@pytest.mark.parametrize("n", [1, 2, 20])
def test_average_pq_many_is_average_poses_many_as_pq(n):
    rng = np.random.default_rng(10 + n)
    Ts = se3.exp6_many(rng.normal(size=(4 * n, 6))).reshape(4, n, 4, 4)
    M = se3.average_poses_many(Ts)
    p, q = se3.average_pq_many(Ts)
    assert np.array_equal(p, M[:, :3, 3])
    assert np.allclose(q, se3.quaternions_from_matrices(M[:, :3, :3]), atol=1e-12) and (q[:, 3] >= 0).all()
