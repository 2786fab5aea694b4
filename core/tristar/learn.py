"""Star 1 learning: a skill from keyframe demonstrations (section 3.2.3).

1. Task type from the effects: all demonstrations leave the manipulandum in place ->
   non-pose-based; else the effects (screws in the manipulandum start frame, turns read from the
   tool's functional path) are clustered: one cluster -> finite effects, more -> infinite effects.
2. Grouping: body screws between consecutive keyframes, neighbours with similar axes merged; the
   first segment is the preparation, the last the finishing. Pose-based tasks: the functional part
   starts at ``T_man_start @ inv(T_man_goal) @ T_tool_functional_end`` (the tool is rigid with the
   manipulandum while it acts), the contact component runs from the end of the preparation to
   there, and the keyframes after it up to the finishing are functional.
3. Parametrisation relative to the functional start and end, and a template averaged over the
   demonstrations whose functional segment count is the majority's (infinite effects keep none).
4. The class of contact poses, and the possible affordances.

Everything runs on arrays over all keyframes of all demonstrations at once (one batched SE(3)
logarithm per step of the method); only the sequential grouping scan loops, on Python floats.
tests/test_tristar_equivalence.py holds the result to the per-demonstration reference.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from itertools import chain
from operator import attrgetter
from datetime import datetime, timezone

import numpy as np

from .. import se3
from ..documents import (
    ContactClass,
    Demonstrations,
    Effect,
    LearningReport,
    Pose,
    PossibleAffordances,
    Provenance,
    ScrewSegment,
    Skill,
    TrajectoryTemplate,
)
from ..errors import LearningError
from .affordance import learn_affordances
from .contact import learn_contact_class
from .frames import goal_directed_frames
from .grouping import KIND_CODES, Segment, classify_steps, group_keyframes, group_steps_many, similar_rows
from .settings import DEFAULT, LearnSettings
from .taxonomy import complete_linkage_count, effects_from_step_sums, in_place_many, screw_distance_matrix


_POSITION, _QUATERNION = attrgetter("position"), attrgetter("quaternion")


@dataclass
class ParsedDemo:
    """One demonstration cut into its components (all poses 4x4, world frame)."""

    T_start: np.ndarray
    T_goal: np.ndarray
    prep_start: np.ndarray
    prep_end: np.ndarray
    fs: np.ndarray
    fe: np.ndarray
    fin_end: np.ndarray
    functional: list[Segment] = field(default_factory=list)
    effect: tuple[np.ndarray, float] | None = None
    #: the functional keyframes as rows of a stack: (stack (M, 4, 4), row indices); read through
    #: :attr:`functional_keys` (taken only when asked for: learning itself never reads them)
    functional_rows: tuple[np.ndarray, list[int]] | None = None

    @property
    def functional_keys(self) -> list[np.ndarray]:
        """The functional part's keyframes (4x4, world frame): its start ``fs``, then the
        demonstrated keyframes up to the functional end."""
        if self.functional_rows is None:
            return []
        E, rows = self.functional_rows
        return list(E[rows])


def _steps(A: np.ndarray, B: np.ndarray, s: LearnSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body steps from poses A (M, 4, 4) to B (M, 4, 4), classified (see grouping.classify_steps;
    kinds as KIND_CODES)."""
    if len(A) == 0:
        return np.zeros((0, 6)), np.zeros(0), np.zeros(0, dtype=np.int8)
    return classify_steps(se3.inv_many(A) @ B, s, codes=True)


def _contact_reach(th: list[float], th_c: float) -> int:
    """How many steps of a segment (angles ``th``) the contact component (angle ``th_c``) covers:
    a step counts when the contact goes past its middle."""
    travelled, j = 0.0, 0
    for t in th:
        if travelled + t > th_c + 0.5 * t:
            break
        travelled += t
        j += 1
    return j


def _spatial(T_a: np.ndarray, xi_body: np.ndarray) -> np.ndarray:
    """``Ad(T_a) xi``: body twists (N, 6) of steps from poses T_a (N, 4, 4) as spatial twists
    ``(R w, p x R w + R v)``."""
    R, p = T_a[:, :3, :3], T_a[:, :3, 3]
    w = np.einsum("nij,nj->ni", R, xi_body[:, :3])
    return np.concatenate([w, se3.cross(p, w) + np.einsum("nij,nj->ni", R, xi_body[:, 3:])], axis=1)


def _parse_all(raw: list[tuple[np.ndarray, np.ndarray, np.ndarray]], pose_based: bool,
               s: LearnSettings) -> list[ParsedDemo | None]:
    """Every demonstration cut into its components; None for one that cannot be cut.

    All body steps of all demonstrations are computed in one batch (one ``log6_many``), the
    contact steps and the first functional steps in one more each, the functional paths' spatial
    steps (for the effect) in one; only the grouping scan runs per demonstration (see
    :func:`parse_demo`, which gives the same for one demonstration).
    """
    keys = [np.asarray(k, dtype=float) for k, _, _ in raw]
    lens = np.array([len(k) for k in keys])
    K = np.concatenate(keys)
    off = np.cumsum(lens) - lens
    rel_all = se3.inv_many(K[:-1]) @ K[1:]  # pairs across demonstrations are never used
    xi_all = se3.log6_many(rel_all)  # body twists of every step (kept for the effects below)
    S_all, th_all, kind_all = classify_steps(rel_all, s, xis=xi_all, codes=True)
    segs_all = group_steps_many(S_all, th_all, kind_all,
                                [np.arange(o, o + n - 1) if n > 1 else np.zeros(0, dtype=int) for o, n in zip(off, lens)], s)
    need = 2 if pose_based else 3
    ok = [len(g) >= need for g in segs_all]
    out: list[ParsedDemo | None] = [None] * len(raw)
    idx = [i for i in range(len(raw)) if ok[i]]
    if not idx:
        return out
    o_idx = off[idx]
    prep_end = K[o_idx + np.array([segs_all[i][0].end for i in idx])]
    fe = K[o_idx + np.array([segs_all[i][-1].start for i in idx])]
    if not pose_based:
        for n, i in enumerate(idx):
            k, (_, Ts, Tg), g = keys[i], raw[i], segs_all[i]
            out[i] = ParsedDemo(Ts, Tg, k[0], prep_end[n], prep_end[n], fe[n], k[-1], functional=g[1:-1])
        return out
    T_start = np.stack([raw[i][1] for i in idx])
    T_goal = np.stack([raw[i][2] for i in idx])
    fs = T_start @ se3.inv_many(T_goal) @ fe
    C, th_c, kind_c = _steps(prep_end, fs, s)
    # the functional keyframes: fs, then the keyframes after what the contact component covers
    # (when the contact step moves like the first middle segment: tested for all at once)
    mid = [n for n, i in enumerate(idx) if len(segs_all[i]) > 2]
    reach = np.zeros(len(idx), dtype=bool)
    if mid:
        F1 = np.array([segs_all[idx[n]][1].screw for n in mid])
        rot1 = np.sqrt(np.add.reduce(F1[:, :3] * F1[:, :3], axis=1)) > 0.5  # Segment.rotational
        kc = kind_c[mid]
        same_kind = np.where(rot1, kc == KIND_CODES["rotation"], kc == KIND_CODES["translation"])
        reach[mid] = same_kind & similar_rows(F1, C[mid], rot1, s)
    # per demonstration, as indices: its functional keyframes into E = [K; fs] (fs, then the
    # keyframes after what the contact component covers) and its functional steps into [steps;
    # first steps] (the first step fs -> next keyframe, then keyframe steps): one pass
    n_K, n_all = len(K), len(th_all)
    fidx, func_rows, has_next = [], [], np.zeros(len(idx), dtype=bool)
    r = 0  # the first steps' row (fs -> next keyframe), counted over demonstrations that have one
    for n, i in enumerate(idx):
        g, o = segs_all[i], int(off[i])
        fe_idx = g[-1].start
        if len(g) > 2:
            first = g[1]
            if reach[n]:
                st = first.start + _contact_reach(th_all[o + first.start:o + first.end].tolist(), float(th_c[n])) + 1
            else:
                st = first.start + 1
            fidx.append([n_K + n, *range(o + st, o + fe_idx + 1)])
            rows = [n_all + r, *range(o + st, o + fe_idx)]
        else:  # fs and the functional end, unless they coincide (se3.pose_distance's translation)
            far = float(np.linalg.norm(fs[n][:3, 3] - K[o + fe_idx][:3, 3])) > 1e-9
            fidx.append([n_K + n, o + fe_idx] if far else [n_K + n])
            rows = [n_all + r]
        if len(fidx[-1]) > 1:
            has_next[n] = True
            r += 1
            func_rows.append(rows)
        else:
            func_rows.append([])
    E = np.concatenate([K, fs])
    # the first functional step of each, body frame, in one batch
    rel1 = se3.inv_many(fs[has_next]) @ E[[f[1] for f in fidx if len(f) > 1]] if has_next.any() else np.zeros((0, 4, 4))
    xi1 = se3.log6_many(rel1)
    S1, th1, k1 = classify_steps(rel1, s, xis=xi1, codes=True) if len(rel1) else (np.zeros((0, 6)), np.zeros(0), np.zeros(0, dtype=np.int8))
    # effects: the spatial twists of every functional path's steps, summed; each is its body
    # twist (from xi1 or xi_all, by the same rows as the grouping's) moved by Ad(T_a):
    # log(T_b inv(T_a)) = Ad(T_a) log(inv(T_a) T_b)
    flat_rows = np.fromiter(chain.from_iterable(func_rows), int)
    xis = _spatial(E[np.fromiter(chain.from_iterable(f[:-1] for f in fidx), int)], np.concatenate([xi_all, xi1])[flat_rows])
    sums = np.zeros((len(idx), 6))
    np.add.at(sums, np.repeat(np.arange(len(idx)), [len(f) for f in func_rows]), xis)
    effects = effects_from_step_sums(T_start, T_goal, sums, s)
    # the functional steps of every demonstration, grouped in one batch
    S_cat, th_cat, k_cat = np.concatenate([S_all, S1]), np.concatenate([th_all, th1]), np.concatenate([kind_all, k1])
    func_rows = [np.array(f, dtype=int) for f in func_rows]
    func_segs_all = group_steps_many(S_cat, th_cat, k_cat, func_rows, s)
    for n, i in enumerate(idx):
        k = keys[i]
        d = ParsedDemo(raw[i][1], raw[i][2], k[0], prep_end[n], fs[n], fe[n], k[-1], functional=func_segs_all[n],
                       functional_rows=(E, fidx[n]))
        d.effect = effects[n]
        out[i] = d
    return out


def parse_demo(demo_keys: list[np.ndarray], T_start: np.ndarray, T_goal: np.ndarray, pose_based: bool,
               s: LearnSettings = DEFAULT) -> ParsedDemo:
    """Cut one demonstration into preparation, contact, functional and finishing."""
    parsed = _parse_all([(np.asarray(demo_keys, dtype=float), T_start, T_goal)], pose_based, s)[0]
    if parsed is None:
        n = len(group_keyframes(demo_keys, s))
        raise LearningError(
            f"found {n} motion segment(s); a demonstration needs a preparation, "
            f"{'' if pose_based else 'a functional part, '}and a finishing"
        )
    return parsed


def _template(parsed: list[ParsedDemo], keep_functional: bool) -> tuple[TrajectoryTemplate, int]:
    """Average the parametrised demonstrations; drop those whose functional segment count is not
    the majority's. Returns the template and how many were dropped.

    The functional segments' screws are averaged for all segments at once (``se3.average_screws``
    in one batch), and the three pose averages in one call (``se3.average_pq_many``: positions and
    quaternions, each Pose still validated as a document)."""
    used = parsed
    func: list[ScrewSegment] = []
    twists = np.zeros((0, 6))
    if keep_functional:
        counts = Counter(len(p.functional) for p in parsed)
        majority = counts.most_common(1)[0][0]
        used = [p for p in parsed if len(p.functional) == majority]
        if majority:
            Ss = np.array([[seg.screw for seg in p.functional] for p in used])  # (U, K, 6)
            ths = np.array([[seg.theta for seg in p.functional] for p in used])  # (U, K)
            S, total = _average_screws_many(Ss, ths)
            theta = total / len(used)
            func = [ScrewSegment(screw=a, theta=t) for a, t in zip(S.tolist(), theta.tolist())]
            twists = S * theta[:, None]
    P = np.array([(p.fs, p.prep_start, p.prep_end, p.fe, p.fin_end) for p in used])  # (U, 5, 4, 4)
    inv_fs, inv_fe = se3.inv_many(P[:, 0]), se3.inv_many(P[:, 3])
    rel = np.stack([inv_fs @ P[:, 1], inv_fs @ P[:, 2], inv_fe @ P[:, 4]])
    pos, quat = se3.average_pq_many(rel)
    prep_start, prep_end, fin_end = (Pose(position=p, quaternion=q) for p, q in zip(pos.tolist(), quat.tolist()))
    tpl = TrajectoryTemplate(T_fs_prep_start=prep_start, T_fs_prep_end=prep_end, functional=func, T_fe_fin_end=fin_end)
    if func:
        T = np.eye(4)
        for E in se3.exp6_many(twists):
            T = T @ E
        # se3.pose_distance(T, I): the translation's length and the rotation's angle (from its trace:
        # accurate enough for a 5 degree threshold)
        p = T[:3, 3]
        d = float(np.sqrt(p @ p))
        a = float(np.arccos(min(1.0, max(-1.0, (T[0, 0] + T[1, 1] + T[2, 2] - 1.0) / 2.0))))
        tpl.periodic = bool(d < 0.005 and a < np.deg2rad(5.0))
    return tpl, len(parsed) - len(used)


def _average_screws_many(Ss: np.ndarray, ths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``se3.average_screws(Ss[:, k], ths[:, k])`` for every k at once: screws (K, 6), sums (K,)."""
    X = (Ss * ths[:, :, None]).sum(axis=0)
    S, total = se3.screws_from_twists(X)
    big = np.abs(ths).argmax(axis=0)
    k = np.arange(ths.shape[1])
    sign = np.sign(ths[big, k])
    ref = Ss[big, k] * np.where(sign == 0, 1.0, sign)[:, None]
    flip = np.einsum("ki,ki->k", S, ref) < 0
    return np.where(flip[:, None], -S, S), np.where(flip, -total, total)


def learn_skill(
    demos: Demonstrations, name: str | None = None, version: str = "1.0.0", settings: LearnSettings = DEFAULT,
    robot: str | None = None,
) -> Skill:
    """Learn a skill from demonstrations (see the module docstring); :class:`LearningError` if impossible."""
    s = settings
    # every pose of every demonstration converted in one call
    ds = demos.demonstrations
    poses = [p for d in ds for p in (d.manipulandum_start, d.manipulandum_goal, *d.tool_keyframes)]
    n_p = len(poses)
    P = np.fromiter(chain.from_iterable(map(_POSITION, poses)), float, count=3 * n_p).reshape(-1, 3)
    Q = np.fromiter(chain.from_iterable(map(_QUATERNION, poses)), float, count=4 * n_p).reshape(-1, 4)
    T_all = se3.transforms_from_pq(P, Q)  # documents.pose_matrices, one list per pose
    sizes = np.array([2 + len(d.tool_keyframes) for d in ds])
    first = np.cumsum(sizes) - sizes
    raw = [(T_all[o + 2:o + n], T_all[o], T_all[o + 1]) for o, n in zip(first.tolist(), sizes.tolist())]
    pose_based = not bool(np.all(in_place_many(T_all[first], T_all[first + 1], s)))
    parsed = [p for p in _parse_all(raw, pose_based, s) if p is not None]
    unparsed = len(raw) - len(parsed)
    if not parsed:
        raise LearningError("no demonstration could be cut into preparation, function and finishing", task=demos.task)

    effect_clusters = 0
    effect: Effect | None = None
    D_effects = None
    if not pose_based:
        task_type = "non_pose_based"
    else:
        screws = np.array([p.effect[0] for p in parsed])
        # the effects' distances, once: for the clusters here and the affordances' manipulandum frame
        D_effects = screw_distance_matrix(screws, s)
        effect_clusters = complete_linkage_count(D_effects)
        task_type = "finite_effects" if effect_clusters == 1 else "infinite_effects"
        if task_type == "finite_effects":
            th_e = np.array([p.effect[1] for p in parsed])
            S, total = se3.average_screws(screws, th_e)
            sign = np.sign(screws @ S)
            ths = th_e * np.where(sign == 0, 1.0, sign)  # each angle along the mean axis
            effect = Effect(screw=S.tolist(), theta_min=float(ths.min()), theta_max=float(ths.max()),
                            theta_mean=float(np.mean(ths)))

    tpl, dropped = _template(parsed, keep_functional=task_type != "infinite_effects")
    inv_fs = se3.inv_many(np.stack([p.fs for p in parsed]))
    T_starts = np.stack([p.T_start for p in parsed])
    if task_type == "infinite_effects":
        contacts = inv_fs @ goal_directed_frames(T_starts, np.stack([p.T_goal for p in parsed]))
        frame = "goal_directed"
    else:
        contacts = inv_fs @ T_starts
        frame = "manipulandum"
    cc = learn_contact_class(contacts, s)
    affordances = (
        learn_affordances([p.T_start for p in parsed], [p.effect for p in parsed], s, D_manipulandum=D_effects) if pose_based
        else PossibleAffordances(frame="none")
    )
    n = len(demos.demonstrations)
    skill = Skill(
        name=name or demos.task,
        version=version,
        task=demos.task,
        task_type=task_type,
        tool=demos.tool,
        manipulandum=demos.manipulandum,
        trajectory=tpl,
        contact=ContactClass(
            origin=Pose(position=cc.origin[:3, 3].tolist(), quaternion=cc.origin_quaternion.tolist()),
            axis=cc.axis.tolist(), kind=cc.kind, angles=cc.angles,
            frame=frame, used=cc.used, dropped=cc.dropped,
        ),
        effect=effect,
        affordances=affordances,
        report=LearningReport(
            demonstrations=n, used=n - unparsed - dropped, dropped=unparsed + dropped,
            effect_clusters=effect_clusters, functional_segments=len(tpl.functional),
        ),
        provenance=Provenance(
            robot=robot, tool=demos.tool.name, manipulandum=demos.manipulandum.name, demonstrations=n,
            created=datetime.now(timezone.utc).isoformat(timespec="seconds"),
        ),
    )
    return skill.with_hash()
