"""Pick, place, push and pull as skills learned by TRI-STAR from demonstrations (section 4.2.1).

For pick and place the gripper is the tool, represented by its bounding box's frame (fingertip
centre, z down, the flange's orientation); the manipulandum is the grasped frame of the thing.
Push (T-tool) and pull (L-tool) demonstrations move a block over the table in random directions.
Every demonstration is a ``tooluse.demonstrations/1`` document with keyframes of the tool and the
block's start and goal; :func:`learn` turns them into skills with their possible affordances.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from tooluse.core import se3
from tooluse.core.documents import Demonstration, Demonstrations, ObjectRef, Pose, Skill
from tooluse.core.synthetic import add_noise
from tooluse.core.tristar import learn_skill

from .scenes import BLOCK, GAP_M, l_contact, t_contact

ACTIONS = ("pick", "place", "push", "pull")
#: the gripper's frame at the grasped frame: z down
T_GRASP_GRIPPER = se3.transform_from(np.diag([1.0, -1.0, -1.0]))


def _T(x: float, y: float, z: float) -> np.ndarray:
    return se3.transform_from(p=[x, y, z])


def _Rz(a: float) -> np.ndarray:
    return se3.transform_from(se3.so3_exp([0.0, 0.0, a]))


def _start(rng: np.random.Generator, s: float, block: float = BLOCK) -> np.ndarray:
    return _T(rng.uniform(0.4, 0.7), rng.uniform(-0.2, 0.2), block * s + GAP_M) @ _Rz(rng.uniform(-np.pi, np.pi))


def _pick_demo(rng: np.random.Generator, s: float) -> tuple:
    S = _start(rng, s)
    h = rng.uniform(0.08, 0.2) * s
    G = _T(0, 0, h) @ S
    g = S @ T_GRASP_GRIPPER
    keys = [_T(0, 0, 0.12 * s) @ g, _T(0, 0, 0.05 * s) @ g, g]
    keys += [_T(0, 0, h * k / 3) @ g for k in (1, 2, 3)]
    keys += [_T(-0.03 * s, 0, 0) @ keys[-1]]
    return S, G, keys


def _place_demo(rng: np.random.Generator, s: float) -> tuple:
    G = _start(rng, s)
    h = rng.uniform(0.05, 0.15) * s
    S = _T(0, 0, h) @ G
    g = S @ T_GRASP_GRIPPER
    keys = [_T(-0.04 * s, 0, 0) @ g, g]
    keys += [_T(0, 0, -h * k / 3) @ g for k in (1, 2, 3)]
    keys += [_T(0, 0, 0.06 * s) @ keys[-1]]
    return S, G, keys


def _planar_frame(S: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Frame at the block's position with x along ``m`` (unit, horizontal) and z up."""
    z = np.array([0.0, 0.0, 1.0])
    return se3.transform_from(np.column_stack([m, np.cross(z, m), z]), S[:3, 3])


def _slide_demo(rng: np.random.Generator, s: float, pull: bool, block: float = BLOCK,
                contact: tuple[float, float, float] | None = None) -> tuple:
    S = _start(rng, s, block)
    T_contact = None if contact is None else _T(*contact)
    a = rng.uniform(-np.pi, np.pi)
    m = np.array([np.cos(a), np.sin(a), 0.0])
    d = rng.uniform(0.05, 0.32) * s
    G = _T(*(d * m)) @ S
    if pull:  # frame x against the motion: the hook trails behind the block
        F = _planar_frame(S, -m)
        fs = F @ se3.inv(l_contact(s, block) if T_contact is None else T_contact)
        prep = [_T(0, 0, 0.08 * s) @ fs, _T(0, 0, 0.03 * s) @ fs]
        fin = [_T(0, 0, 0.06 * s) @ _T(*(d * m)) @ fs]
    else:
        F = _planar_frame(S, m)
        fs = F @ se3.inv(t_contact(s, block) if T_contact is None else T_contact)
        prep = [_T(*(-0.2 * s * m + [0, 0, 0.03 * s])) @ fs, _T(*(-0.12 * s * m)) @ fs]
        fin = [_T(*((d - 0.3 * s) * m)) @ fs]  # back out along the line: out of a tunnel before lifting
    n = max(2, int(np.ceil(d / (0.05 * s))))
    func = [_T(*(d * k / n * m)) @ fs for k in range(n + 1)]
    if not pull:
        func = func[1:]  # the contact slides up to fs along the same line
        func = [fs] + func
    return S, G, prep + func + fin


_MAKERS = {"pick": lambda r, s, b, c: _pick_demo(r, s), "place": lambda r, s, b, c: _place_demo(r, s),
           "push": lambda r, s, b, c: _slide_demo(r, s, False, b, c), "pull": lambda r, s, b, c: _slide_demo(r, s, True, b, c)}
_TOOLS = {"pick": "gripper", "place": "gripper", "push": "ttool", "pull": "ltool"}


def demonstrations(action: str, scale: float = 1.0, n: int = 20, seed: int = 0, block: float = BLOCK,
                   contact: tuple[float, float, float] | None = None) -> Demonstrations:
    """``n`` demonstrations of ``action`` at ``scale`` (scene units to metres), with 0.3 mm / 0.2 degree
    noise; push and pull move a block of half size ``block`` (scene units), touched by the tool at
    ``contact`` (the block's position in the tool frame, metres: another tool's shape) or, when None,
    as the project's T- and L-tools touch it (:func:`.scenes.t_contact`, :func:`.scenes.l_contact`)."""
    rng = np.random.default_rng(seed)
    demos = []
    for _ in range(n):
        S, G, keys = _MAKERS[action](rng, scale, block, contact)
        keys = [add_noise(K, rng, 0.0003, 0.2) for K in keys]
        demos.append(Demonstration(manipulandum_start=Pose.from_matrix(S), manipulandum_goal=Pose.from_matrix(G),
                                   tool_keyframes=[Pose.from_matrix(K) for K in keys]))
    return Demonstrations(task=action, tool=ObjectRef(name=_TOOLS[action]), manipulandum=ObjectRef(name="block"),
                          demonstrations=demos)


@lru_cache(maxsize=16)
def learn(action: str, scale: float = 1.0, seed: int = 0, block: float = BLOCK,
          contact: tuple[float, float, float] | None = None) -> Skill:
    """The skill of ``action`` learned with TRI-STAR from :func:`demonstrations` (cached); push and
    pull for a block of half size ``block``, touched at ``contact`` (None: the project's tools)."""
    if action not in ACTIONS:
        raise ValueError(f"action: expected one of {', '.join(ACTIONS)}, got {action!r}")
    return learn_skill(demonstrations(action, scale, seed=seed, block=block, contact=contact), name=action)
