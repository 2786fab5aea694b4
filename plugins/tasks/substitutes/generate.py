"""Substitutes made from parameters, by the hundred (issue 14): families of tools and manipulanda per task.

Each family is a parametric shape built in the frame convention of its task's source tool (the
same conventions as :mod:`.catalog`, whose grasps are reused), with its ground truth (the striking
region, the tip, the cup, the edge: what the evaluators in :mod:`.adapters` measure, never seen by
the alignment). Tools and manipulanda are stored in a random frame drawn from the generator's seed (an
arbitrary origin within 5 cm and any orientation, as a scanned mesh would arrive; ``T_conv_obj`` in the
manifest is the truth, for tests and evaluators). The task still puts a manipulandum's convention frame
at the configuration's start (upright on the table); the method has to estimate that frame from the
mesh (``tooluse.core.substitution.frame``). ``generate(..., random_manipulanda=False)`` keeps them in the
convention frame (the comparison of ``bench_star2.py --convention-manipulanda``).

Every object is a union of convex solids (each one watertight: boxes, cylinders, ellipsoids and
convex hulls), so it is *decomposed* by construction and physics simulates exactly those parts.
Its mass is the parts' volume (summed; overlaps of a few mm3 counted twice) times the family's
stated density (a tool's handle, its first part, is wood). Families include shapes that break alignments on purpose: symmetric ones (a
double-faced mallet, a chopstick, a round bar, a dagger with two edges, a cup), thin ones (a tack
hammer, a paddle, a spatula, a thin knife) and near-symmetric ones (a sledge whose head sits 5 mm
off the handle, a T-bar pusher).

``generate(task, n, seed)`` returns ``n`` (tool, manipulandum) pairs; the same arguments give the
same objects (every random number comes from ``numpy.random.default_rng([seed, index, role])``).
``write_set(pairs, out)`` writes each object's mesh (``<name>.obj``, the union surface, for the
alignment), its convex parts (``<name>.parts.obj``, one ``o`` group per part, for pybullet) and
``manifest.json`` (:class:`GeneratedSet`); ``load_set(manifest)`` rebuilds the objects from it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Literal

import numpy as np
import trimesh
from pydantic import BaseModel, ConfigDict, Field

from ._objects import Rot, SubObject, Tr, box, container, container_mesh, cyl, ellipsoid, grasp

ALONG_X = Rot("y", 90)
ALONG_Y = Rot("x", 90)
TASKS = ("knock", "stir", "push", "scoop", "cut")

#: densities (kg/m3) the families state
WOOD, STEEL, PLASTIC = 700.0, 7850.0, 1200.0
#: manipulanda of tasks whose source is moved take the source's density (push block 0.2 kg in 4 cm,
#: scoop toy 0.02 kg in about 26 cm3, cut putty 0.2 kg in 8 x 4 x 3 cm; knock and stir ones are static)
PUSH_DENSITY, TOY_DENSITY, PUTTY_DENSITY = 3125.0, 760.0, 2083.0


def _hull(points: list) -> trimesh.Trimesh:
    return trimesh.Trimesh(np.array(points, dtype=float)).convex_hull


def _region(lo: tuple, hi: tuple) -> dict:
    return {"lo": np.array(lo, dtype=float), "hi": np.array(hi, dtype=float)}


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(round(rng.uniform(lo, hi), 4))


# ============================================================================ families
# each family: (params from rng, builder(params) -> (parts, truth, extra kwargs), tags, density)
Family = tuple[Callable[[np.random.Generator], dict], Callable[[dict], tuple[list, dict, dict]], tuple[str, ...], float]


# ----------------------------------------------------------------------------- knock tools
def _knock_handle(p: dict) -> trimesh.Trimesh:
    L = p["handle_m"]
    return cyl(p["handle_r"], L, Tr(L / 2 - 0.03, 0, 0) @ ALONG_X, 12)


def _knock_params(rng: np.random.Generator) -> dict:
    return {"handle_m": _u(rng, 0.12, 0.18), "handle_r": _u(rng, 0.007, 0.011), "head_x": _u(rng, 0.02, 0.035),
            "head_y": _u(rng, 0.02, 0.035), "head_h": _u(rng, 0.05, 0.09), "top": _u(rng, 0.04, 0.06)}


def _head_x(p: dict) -> float:
    return p["handle_m"] - 0.03 + p["head_x"] / 2 - 2 * p["handle_r"]


def _strike(xc: float, half: float, y: float, z: float, up: bool) -> dict:
    return _region((xc - half - 0.004, -y - 0.004, z - 0.006), (xc + half + 0.004, y + 0.004, z + 0.01)) if up else \
        _region((xc - half - 0.004, -y - 0.004, z - 0.01), (xc + half + 0.004, y + 0.004, z + 0.006))


def _hammer(p: dict) -> tuple[list, dict, dict]:
    xc, top = _head_x(p), p["top"]
    head = box((p["head_x"], p["head_y"], p["head_h"]), Tr(xc, 0, top - p["head_h"] / 2))
    return [_knock_handle(p), head], {"strike": [_strike(xc, p["head_x"] / 2, p["head_y"] / 2, top, True)], "faces": [(xc, top, 1)]}, {}


def _mallet(p: dict) -> tuple[list, dict, dict]:
    xc, top, r = _head_x(p), p["top"], p["head_x"] / 2 + 0.005
    head = cyl(r, p["head_h"], Tr(xc, 0, top - p["head_h"] / 2), 24)
    return [_knock_handle(p), head], {"strike": [_strike(xc, r, r, top, True)], "faces": [(xc, top, 1)]}, {}


def _double_mallet(p: dict) -> tuple[list, dict, dict]:
    # symmetric: the head centred on the handle's axis, both faces strike
    xc, h, r = _head_x(p), p["head_h"], p["head_x"] / 2 + 0.005
    head = cyl(r, h, Tr(xc, 0, 0), 24)
    return [_knock_handle(p), head], {"strike": [_strike(xc, r, r, h / 2, True), _strike(xc, r, r, -h / 2, False)],
                                      "faces": [(xc, h / 2, 1), (xc, -h / 2, -1)]}, {}


def _sledge(p: dict) -> tuple[list, dict, dict]:
    # near-symmetric: a box head 5 mm off centre along z, both faces strike
    xc, h = _head_x(p), p["head_h"]
    head = box((p["head_x"], p["head_y"], h), Tr(xc, 0, 0.005))
    hx, hy = p["head_x"] / 2, p["head_y"] / 2
    return [_knock_handle(p), head], {"strike": [_strike(xc, hx, hy, h / 2 + 0.005, True),
                                                 _strike(xc, hx, hy, -h / 2 + 0.005, False)],
                                      "faces": [(xc, h / 2 + 0.005, 1), (xc, -h / 2 + 0.005, -1)]}, {}


def _claw(p: dict) -> tuple[list, dict, dict]:
    xc, top, hx, hy = _head_x(p), p["top"], p["head_x"] / 2, p["head_y"] / 2
    h = 0.6 * p["head_h"]
    head = box((p["head_x"], p["head_y"], h), Tr(xc, 0, top - h / 2))
    claw = _hull([(xc - hx, y, z) for y in (-hy / 2, hy / 2) for z in (top - h, top - h - 0.008)]
                 + [(xc + hx + 0.01, y, top - h - 0.025) for y in (-hy / 3, hy / 3)])
    return [_knock_handle(p), head, claw], {"strike": [_strike(xc, hx, hy, top, True)], "faces": [(xc, top, 1)]}, {}


def _tack(p: dict) -> tuple[list, dict, dict]:
    # thin: a 5 mm handle and a small head
    q = dict(p, handle_r=0.005, head_x=0.016, head_y=0.016, head_h=0.045)
    return _hammer(q)


# ----------------------------------------------------------------------------- stir tools
def _stir_params(rng: np.random.Generator) -> dict:
    return {"handle_m": _u(rng, 0.08, 0.12), "handle_r": _u(rng, 0.004, 0.007), "a": _u(rng, 0.012, 0.024),
            "b": _u(rng, 0.004, 0.008), "c": _u(rng, 0.01, 0.018)}


def _stir_handle(p: dict) -> trimesh.Trimesh:
    return cyl(p["handle_r"], p["handle_m"], Tr(0, 0, p["handle_m"] / 2), 12)


def _spoon(p: dict) -> tuple[list, dict, dict]:
    z = p["handle_m"] + 0.8 * p["c"]
    return [_stir_handle(p), ellipsoid((p["a"], p["b"], p["c"]), Tr(0, 0, z))], {"tip": np.array([0, 0, z + p["c"]])}, {}


def _ladle(p: dict) -> tuple[list, dict, dict]:
    a = max(p["a"], 0.018)
    z = p["handle_m"] + 0.8 * p["c"]
    return [_stir_handle(p), ellipsoid((a, a, p["c"]), Tr(0, 0, z))], {"tip": np.array([0, 0, z + p["c"]])}, {}


def _stick(p: dict) -> tuple[list, dict, dict]:
    # symmetric and thin: a chopstick, either end a tip
    L = p["handle_m"] + 0.04
    return [cyl(p["handle_r"] * 0.8, L, Tr(0, 0, L / 2), 12)], {"tip": np.array([0, 0, L])}, {}


def _whisk(p: dict) -> tuple[list, dict, dict]:
    L, a, c = p["handle_m"], p["a"] + 0.005, 2 * p["c"] + 0.01
    wires = [_hull([(x * np.cos(t), x * np.sin(t), z) + np.array([0, 0, 0]) for x, z in
                    ((0.0, L), (a, L + c / 2), (0.0, L + c), (a - 0.002, L + c / 2))]
                   + [(0.0015 * np.cos(t + np.pi / 2), 0.0015 * np.sin(t + np.pi / 2), L + c / 2)])
             for t in np.deg2rad([0.0, 45.0, 90.0, 135.0])]
    return [_stir_handle(p)] + wires, {"tip": np.array([0, 0, L + c])}, {}


def _stir_spatula(p: dict) -> tuple[list, dict, dict]:
    # thin: a flat blade 3 mm thick
    w, h = 2 * p["a"] + 0.005, 2 * p["c"] + 0.01
    return [_stir_handle(p), box((w, 0.003, h), Tr(0, 0, p["handle_m"] + h / 2))], {"tip": np.array([0, 0, p["handle_m"] + h])}, {}


# ----------------------------------------------------------------------------- push tools
def _push_params(rng: np.random.Generator) -> dict:
    return {"handle_m": _u(rng, 0.09, 0.13), "handle_r": _u(rng, 0.006, 0.01), "depth": _u(rng, 0.008, 0.016),
            "width": _u(rng, 0.06, 0.12), "height": _u(rng, 0.015, 0.03), "tilt_deg": _u(rng, 20.0, 35.0)}


def _push_handle(p: dict) -> trimesh.Trimesh:
    return cyl(p["handle_r"], p["handle_m"], Tr(0, 0, p["handle_m"] / 2), 12)


def _rake(p: dict) -> tuple[list, dict, dict]:
    return [_push_handle(p), box((p["depth"], p["width"], p["height"]), Tr(0, 0, p["handle_m"] + p["height"] / 2))], {}, {}


def _hoe(p: dict) -> tuple[list, dict, dict]:
    T = Tr(0, 0, p["handle_m"] + p["height"] / 2) @ Rot("y", p["tilt_deg"])
    return [_push_handle(p), box((p["depth"], p["width"], p["height"] * 1.5), T)], {}, {}


def _paddle(p: dict) -> tuple[list, dict, dict]:
    h = 2.5 * p["height"]  # thin: a 4 mm plate
    return [_push_handle(p), box((0.004, 0.7 * p["width"], h), Tr(0, 0, p["handle_m"] + h / 2))], {}, {}


def _push_spatula(p: dict) -> tuple[list, dict, dict]:
    w, z0 = 0.6 * p["width"], p["handle_m"] - 0.005
    blade = _hull([(x, y, z) for x in (-0.0015, 0.0015) for y, z in ((-w / 2, z0 + 0.05), (w / 2, z0 + 0.05),
                                                                     (-0.012, z0), (0.012, z0))])
    return [_push_handle(p), blade], {}, {}


def _bar(p: dict) -> tuple[list, dict, dict]:
    # symmetric: a round crossbar
    r = p["height"] / 2 + 0.002
    return [_push_handle(p), cyl(r, p["width"], Tr(0, 0, p["handle_m"] + r * 0.6) @ ALONG_Y, 16)], {}, {}


def _tbar(p: dict) -> tuple[list, dict, dict]:
    # near-symmetric: a box crossbar 4 mm off the handle's axis
    return [_push_handle(p), box((p["depth"], p["width"], p["height"]), Tr(0.004, 0, p["handle_m"] + p["height"] / 2))], {}, {}


# ----------------------------------------------------------------------------- scoop tools
def _scoop_params(rng: np.random.Generator) -> dict:
    return {"fx": _u(rng, 0.07, 0.12), "fy": _u(rng, 0.06, 0.095), "back_h": _u(rng, 0.025, 0.045),
            "side_h": _u(rng, 0.015, 0.04), "handle_m": _u(rng, 0.05, 0.08), "r": _u(rng, 0.028, 0.042),
            "cup_h": _u(rng, 0.06, 0.10), "wall": _u(rng, 0.004, 0.007)}


def _tray(p: dict, side_h: float) -> tuple[list, dict, dict]:
    fx, fy, t, z = p["fx"], p["fy"], 0.004, 0.03  # conv z points down; the floor's top 3 cm below the handle
    x0 = fx / 2 + 0.055
    back_h = p["back_h"]
    parts = [box((fx, fy, t), Tr(x0, 0, z + t / 2)),
             box((t, fy + 2 * t, back_h), Tr(x0 - fx / 2 - t / 2, 0, z - back_h / 2)),
             box((fx, t, side_h), Tr(x0, fy / 2 + t / 2, z - side_h / 2)), box((fx, t, side_h), Tr(x0, -fy / 2 - t / 2, z - side_h / 2)),
             box((p["handle_m"], 0.014, 0.012), Tr(x0 - fx / 2 - p["handle_m"] / 2, 0, 0))]
    return parts, {"cup": {"kind": "tray", "x0": x0, "fx": fx, "fy": fy, "z": z, "back_h": back_h}}, {}


def _scoop_tray(p: dict) -> tuple[list, dict, dict]:
    return _tray(p, p["side_h"])


def _dustpan(p: dict) -> tuple[list, dict, dict]:
    return _tray(dict(p, fy=p["fy"] + 0.02), 0.012)


def _cup(p: dict, round_: bool) -> tuple[list, dict, dict]:
    # a cup lying on its side: its axis along conv +x, the opening in front, the lower inner wall 3 cm
    # below the handle (conv z down), a stick handle behind its base (a measuring scoop); symmetric
    r, h, w = p["r"], p["cup_h"], p["wall"]
    T = Tr(0.0, 0, 0.03 - r) @ Rot("y", 90)  # cup frame (axis z, base at 0) -> conv
    parts = [m.apply_transform(T) for m in container(r, h, w, w, round_, 12)]
    parts.append(box((p["handle_m"], 0.014, 0.012), Tr(-p["handle_m"] / 2, 0, 0.03 - r)))
    return parts, {"cup": {"kind": "cup", "T_conv_cup": T, "r": r + w, "h": h}}, {}


def _round_cup(p: dict) -> tuple[list, dict, dict]:
    return _cup(p, True)


def _square_cup(p: dict) -> tuple[list, dict, dict]:
    return _cup(p, False)


# ----------------------------------------------------------------------------- cut tools
def _cut_params(rng: np.random.Generator) -> dict:
    return {"blade_m": _u(rng, 0.09, 0.14), "blade_h": _u(rng, 0.025, 0.045), "t": _u(rng, 0.0015, 0.003),
            "slope_m": _u(rng, 0.01, 0.03)}


def _cut_handle() -> trimesh.Trimesh:
    return box((0.10, 0.016, 0.02), Tr(0, 0, 0.01))


def _knife(p: dict) -> tuple[list, dict, dict]:
    L, h = p["blade_m"], p["blade_h"]
    a, b = np.array([0.045, 0, h]), np.array([0.045 + L, 0, h])
    return [_cut_handle(), box((L, p["t"], h), Tr(0.045 + L / 2, 0, h / 2))], {"edges": [(a, b)]}, {}


def _cleaver(p: dict) -> tuple[list, dict, dict]:
    return _knife(dict(p, blade_m=0.8 * p["blade_m"], blade_h=p["blade_h"] + 0.02))


def _scraper(p: dict) -> tuple[list, dict, dict]:
    L, h, s, t = p["blade_m"], p["blade_h"], p["slope_m"], p["t"] / 2
    plate = _hull([(x, y, z) for y in (-t, t) for x, z in ((0.04, 0.0), (0.04, h - s), (0.04 + L, h), (0.04 + L, 0.0))])
    return [_cut_handle(), plate], {"edges": [(np.array([0.04, 0, h - s]), np.array([0.04 + L, 0, h]))]}, {}


def _server(p: dict) -> tuple[list, dict, dict]:
    L, h, t = p["blade_m"], p["blade_h"], p["t"] / 2
    plate = _hull([(x, y, z) for y in (-t, t) for x, z in ((0.045, 0.0), (0.045, h), (0.045 + L, h), (0.045 + 0.6 * L, 0.0))])
    return [_cut_handle(), plate], {"edges": [(np.array([0.045, 0, h]), np.array([0.045 + L, 0, h]))]}, {}


def _dagger(p: dict) -> tuple[list, dict, dict]:
    # symmetric: the blade centred on the handle's axis, an edge on each side
    L, h, zc = p["blade_m"], p["blade_h"] + 0.015, 0.01
    blade = box((L, p["t"], h), Tr(0.045 + L / 2, 0, zc))
    top, bot = zc + h / 2, zc - h / 2
    return [_cut_handle(), blade], {"edges": [(np.array([0.045, 0, top]), np.array([0.045 + L, 0, top])),
                                              (np.array([0.045, 0, bot]), np.array([0.045 + L, 0, bot]))]}, {}


def _thin_knife(p: dict) -> tuple[list, dict, dict]:
    return _knife(dict(p, t=0.001))


# ----------------------------------------------------------------------------- manipulanda
def _knock_man_params(rng: np.random.Generator) -> dict:
    return {"r": _u(rng, 0.015, 0.04), "h": _u(rng, 0.03, 0.07), "w": _u(rng, 0.025, 0.06)}


def _bell(p: dict) -> tuple[list, dict, dict]:
    return [cyl(p["r"], p["h"], Tr(0, 0, p["h"] / 2), 32)], {"top": p["h"]}, {}


def _knock_block(p: dict) -> tuple[list, dict, dict]:
    return [box((p["w"], 0.8 * p["w"], p["h"]), Tr(0, 0, p["h"] / 2))], {"top": p["h"]}, {}


def _hex_post(p: dict) -> tuple[list, dict, dict]:
    return [cyl(p["r"], p["h"], Tr(0, 0, p["h"] / 2), 6)], {"top": p["h"]}, {}


def _bowl_params(rng: np.random.Generator) -> dict:
    return {"inner": _u(rng, 0.04, 0.075), "height": _u(rng, 0.04, 0.065), "wall": _u(rng, 0.004, 0.008)}


def _bowl(p: dict, round_: bool) -> tuple[list, dict, dict]:
    i, h, w = p["inner"], p["height"], p["wall"]
    return (container(i, h, w, w, round_), {"inner": i, "height": h, "floor": w, "round": round_},
            {"visual": container_mesh(i, h, w, w, round_)})


def _round_bowl(p: dict) -> tuple[list, dict, dict]:
    return _bowl(p, True)


def _square_box(p: dict) -> tuple[list, dict, dict]:
    return _bowl(p, False)


def _mug_params(rng: np.random.Generator) -> dict:
    return {"inner": _u(rng, 0.04, 0.055), "height": _u(rng, 0.07, 0.095), "wall": _u(rng, 0.004, 0.007),
            "reach": _u(rng, 0.018, 0.03), "grip_w": _u(rng, 0.008, 0.014), "grip_t": _u(rng, 0.006, 0.009)}


def _mug(p: dict) -> tuple[list, dict, dict]:
    # near-symmetric: a round bowl with a handle on its +x side (a loop of three boxes touching the wall)
    parts, truth, extra = _bowl(p, True)
    out, h, reach, w, t = p["inner"] + p["wall"], p["height"], p["reach"], p["grip_w"], p["grip_t"]
    handle = [box((reach, w, t), Tr(out + reach / 2 - 0.002, 0, z)) for z in (0.8 * h, 0.3 * h)]
    handle.append(box((t, w, 0.5 * h + t), Tr(out + reach - 0.002 - t / 2, 0, 0.55 * h)))
    visual = trimesh.util.concatenate([extra["visual"]] + handle)
    return parts + handle, dict(truth, handle=np.array([1.0, 0.0, 0.0])), {"visual": visual}


def _block_params(rng: np.random.Generator) -> dict:
    return {"x": _u(rng, 0.03, 0.06), "y": _u(rng, 0.03, 0.06), "h": _u(rng, 0.03, 0.06), "r": _u(rng, 0.018, 0.03)}


def _push_block(p: dict) -> tuple[list, dict, dict]:
    return [box((p["x"], p["y"], p["h"]), Tr(0, 0, p["h"] / 2 - 0.02))], {}, {}  # bottom 2 cm below the frame


def _prism(p: dict, n: int, turn: float) -> tuple[list, dict, dict]:
    return [cyl(p["r"], p["h"], Tr(0, 0, p["h"] / 2 - 0.02) @ Rot("z", turn), n)], {}, {}


def _hex_prism(p: dict) -> tuple[list, dict, dict]:
    return _prism(p, 6, 30.0)


def _oct_prism(p: dict) -> tuple[list, dict, dict]:
    return _prism(p, 8, 22.5)


def _round_puck(p: dict) -> tuple[list, dict, dict]:
    return _prism(p, 32, 0.0)


def _toy_params(rng: np.random.Generator) -> dict:
    return {"x": _u(rng, 0.02, 0.035), "y": _u(rng, 0.02, 0.035), "h": _u(rng, 0.018, 0.03), "r": _u(rng, 0.01, 0.017)}


def _toy_block(p: dict) -> tuple[list, dict, dict]:
    return [box((p["x"], p["y"], p["h"]), Tr(0, 0, p["h"] / 2 - 0.011))], {}, {}  # bottom 11 mm below the frame


def _toy_can(p: dict) -> tuple[list, dict, dict]:
    return [cyl(p["r"], p["h"], Tr(0, 0, p["h"] / 2 - 0.011), 24)], {}, {}


def _toy_egg(p: dict) -> tuple[list, dict, dict]:
    rz = p["h"] / 2
    return [ellipsoid((p["r"] + 0.004, p["r"], rz), Tr(0, 0, rz - 0.011))], {}, {}


def _putty_params(rng: np.random.Generator) -> dict:
    return {"x": _u(rng, 0.06, 0.11), "y": _u(rng, 0.03, 0.06), "h": _u(rng, 0.025, 0.04), "r": _u(rng, 0.012, 0.02)}


def _putty_block(p: dict) -> tuple[list, dict, dict]:
    return [box((p["x"], p["y"], p["h"]), Tr(0, 0, p["h"] / 2 - 0.015))], {}, {}  # bottom 15 mm below the frame


def _putty_roll(p: dict) -> tuple[list, dict, dict]:
    return [cyl(p["r"], p["x"], Tr(0, 0, p["r"] - 0.015) @ ALONG_X, 32)], {}, {}


def _putty_hex(p: dict) -> tuple[list, dict, dict]:
    return [cyl(p["r"] + 0.003, p["x"], Tr(0, 0, p["r"] - 0.015) @ ALONG_X @ Rot("z", 30.0), 6)], {}, {}


S, T_, N = ("symmetric",), ("thin",), ("near-symmetric",)
FAMILIES: dict[str, dict[str, dict[str, Family]]] = {
    "knock": {"tool": {"hammer": (_knock_params, _hammer, (), STEEL), "mallet": (_knock_params, _mallet, (), WOOD),
                       "double mallet": (_knock_params, _double_mallet, S, WOOD), "sledge": (_knock_params, _sledge, N, STEEL),
                       "claw hammer": (_knock_params, _claw, (), STEEL), "tack hammer": (_knock_params, _tack, T_, STEEL)},
              "manipulandum": {"bell": (_knock_man_params, _bell, S, 0.0), "block": (_knock_man_params, _knock_block, (), 0.0),
                               "hex post": (_knock_man_params, _hex_post, S, 0.0)}},
    "stir": {"tool": {"spoon": (_stir_params, _spoon, (), WOOD), "ladle": (_stir_params, _ladle, (), PLASTIC),
                      "stick": (_stir_params, _stick, S + T_, WOOD), "whisk": (_stir_params, _whisk, S, STEEL),
                      "spatula": (_stir_params, _stir_spatula, T_, WOOD)},
             "manipulandum": {"bowl": (_bowl_params, _round_bowl, S, 0.0), "square box": (_bowl_params, _square_box, S, 0.0),
                              "mug": (_mug_params, _mug, N, 0.0)}},
    "push": {"tool": {"rake": (_push_params, _rake, (), WOOD), "hoe": (_push_params, _hoe, (), STEEL),
                      "paddle": (_push_params, _paddle, T_, WOOD), "spatula": (_push_params, _push_spatula, T_, STEEL),
                      "bar": (_push_params, _bar, S, WOOD), "t-bar": (_push_params, _tbar, N, WOOD)},
             "manipulandum": {"block": (_block_params, _push_block, (), PUSH_DENSITY),
                              "hex prism": (_block_params, _hex_prism, S, PUSH_DENSITY),
                              "octagonal prism": (_block_params, _oct_prism, S, PUSH_DENSITY),
                              "round puck": (_block_params, _round_puck, S, PUSH_DENSITY)}},
    "scoop": {"tool": {"scoop": (_scoop_params, _scoop_tray, (), PLASTIC), "dustpan": (_scoop_params, _dustpan, (), PLASTIC),
                       "cup": (_scoop_params, _round_cup, S, PLASTIC), "square cup": (_scoop_params, _square_cup, N, PLASTIC)},
              "manipulandum": {"toy block": (_toy_params, _toy_block, (), TOY_DENSITY), "toy can": (_toy_params, _toy_can, S, TOY_DENSITY),
                               "toy egg": (_toy_params, _toy_egg, S, TOY_DENSITY)}},
    "cut": {"tool": {"knife": (_cut_params, _knife, (), STEEL), "cleaver": (_cut_params, _cleaver, (), STEEL),
                     "scraper": (_cut_params, _scraper, (), STEEL), "server": (_cut_params, _server, (), STEEL),
                     "dagger": (_cut_params, _dagger, S, STEEL), "thin knife": (_cut_params, _thin_knife, T_, STEEL)},
            "manipulandum": {"putty block": (_putty_params, _putty_block, (), PUTTY_DENSITY),
                             "putty roll": (_putty_params, _putty_roll, S, PUTTY_DENSITY),
                             "putty hex": (_putty_params, _putty_hex, S, PUTTY_DENSITY)}},
}

#: the catalogue's grasps per task (conv frame), reused: the families share its conventions
GRASPS = {"knock": lambda: [grasp(0.02, 0.0), grasp(0.02, 90.0) @ Tr(-0.03, 0, 0), grasp(0.012, -60.0) @ Tr(0.02, 0, 0)],
          "stir": lambda: [grasp(0.0, 0.0), grasp(0.02, 90.0, 0.005), grasp(-0.015, -120.0, -0.005)],
          "push": lambda: [grasp(0.0, 0.0), grasp(-0.03, 90.0, 0.01), grasp(0.015, -45.0, -0.01)],
          "scoop": lambda: [grasp(0.0, 0.0), grasp(0.015, 90.0), grasp(0.0, 0.0, -0.03)],
          "cut": lambda: [grasp(0.0, 0.0), grasp(0.01, 180.0, 0.02), grasp(0.02, 90.0, -0.015)]}


def _inside(cup: dict) -> Callable[[np.ndarray], np.ndarray]:
    """The cup's inside as a test on conv points (K, 3)."""
    if cup["kind"] == "tray":
        x0, fx, fy, z, bh = cup["x0"], cup["fx"], cup["fy"], cup["z"], cup["back_h"]
        return lambda P: ((np.abs(P[:, 0] - x0) <= fx / 2) & (np.abs(P[:, 1]) <= fy / 2) & (P[:, 2] <= z + 0.002)
                          & (P[:, 2] >= z - bh - 0.02))
    T, r, h = np.asarray(cup["T_conv_cup"]), cup["r"], cup["h"]

    def inside(P: np.ndarray) -> np.ndarray:
        o = (P - T[:3, 3]) @ T[:3, :3]
        return (np.max(np.abs(o[:, :2]), axis=1) < r) & (o[:, 2] > 0.0) & (o[:, 2] < h + 0.005)

    return inside


def build(task: str, role: str, family: str, params: dict, name: str, frame_seed: int | None = None,
          random_frame: bool | None = None) -> SubObject:
    """One object of ``family`` from ``params`` (see :data:`FAMILIES`); a tool (or, with
    ``random_frame``, any object) stored in the frame drawn from ``frame_seed``."""
    _, builder, tags, density = FAMILIES[task][role][family]
    parts, truth, extra = builder(params)
    if "edges" in truth:
        truth["edge"] = truth["edges"][0]
    if "cup" in truth:
        truth["inside"] = _inside(truth["cup"])
    # a tool's first part is its handle, wooden; the rest is of the family's material
    volume = float(sum(m.volume for m in parts))
    mass = (parts[0].volume * WOOD + sum(m.volume for m in parts[1:]) * density) if role == "tool" else volume * density
    kw: dict[str, Any] = {"grasps": GRASPS[task]()} if role == "tool" else {}
    obj = SubObject(name, task, role, parts, family in ("hammer", "mallet", "spoon", "rake", "scoop", "knife", "bell", "bowl", "block"),
                    f"generated: {family}", mass=float(mass), truth=truth, frame_seed=frame_seed, random_frame=random_frame,
                    **extra, **kw)
    obj.family, obj.tags, obj.params, obj.density = family, tags, dict(params), density  # type: ignore[attr-defined]
    return obj


def make(task: str, role: str, family: str, seed: int, random_frame: bool | None = None) -> SubObject:
    """One object of ``family``, its parameters and frame from ``default_rng([seed, role, family])``
    (a single object, e.g. a random-frame mug for perception, outside :func:`generate`'s sets)."""
    rng = np.random.default_rng([seed, 0 if role == "tool" else 1, sum(family.encode())])
    params = FAMILIES[task][role][family][0](rng)
    return build(task, role, family, params, f"gen-{task}-{family.replace(' ', '-')}-s{seed}", int(rng.integers(2**31)),
                 random_frame)


def generate(task: str, n: int, seed: int = 0, random_manipulanda: bool = True) -> list[tuple[SubObject, SubObject]]:
    """``n`` (tool, manipulandum) pairs of ``task``: object ``i`` of each role takes family ``i mod``
    the family count (so every family appears), parameters and frame from ``default_rng([seed, i, role])``;
    both in a random frame (the manipulandum in the task's convention frame with ``random_manipulanda=False``)."""
    if task not in FAMILIES:
        raise KeyError(f"no substitute families for task {task!r} (have: {', '.join(FAMILIES)})")
    out = []
    for i in range(n):
        pair = []
        for r, role in enumerate(("tool", "manipulandum")):
            fams = list(FAMILIES[task][role])
            family = fams[i % len(fams)]
            rng = np.random.default_rng([seed, i, r])
            params = FAMILIES[task][role][family][0](rng)
            pair.append(build(task, role, family, params, f"gen-{task}-s{seed}-{i:03d}-{family.replace(' ', '-')}",
                              int(rng.integers(2**31)), True if role == "tool" else random_manipulanda))
        out.append((pair[0], pair[1]))
    return out


# ============================================================================ the manifest
class GeneratedObject(BaseModel):
    """One generated object in ``manifest.json``."""

    model_config = ConfigDict(extra="forbid")
    name: str
    role: Literal["tool", "manipulandum"]
    family: str
    tags: list[str] = Field(default_factory=list)
    params: dict[str, float]
    mesh: str = Field(description="the union surface (object frame), for the alignment")
    parts: str = Field(description="the convex parts, one o group each (object frame), for physics")
    n_parts: int = Field(ge=1)
    watertight_parts: bool
    volume_m3: float = Field(gt=0.0)
    density_kg_m3: float = Field(ge=0.0)
    mass_kg: float = Field(ge=0.0)
    frame_seed: int | None = None
    T_conv_obj: list[list[float]] = Field(description="the stored frame in the task's convention frame (4x4)")


class GeneratedPair(BaseModel):
    """A tool and a manipulandum generated together."""

    model_config = ConfigDict(extra="forbid")
    index: int = Field(ge=0)
    tool: GeneratedObject
    manipulandum: GeneratedObject


class GeneratedSet(BaseModel):
    """``manifest.json`` of ``tooluse substitutes generate``: what was made, from which seed."""

    model_config = ConfigDict(extra="forbid")
    format: Literal["tooluse.substitutes/1"] = "tooluse.substitutes/1"
    task: str
    n: int = Field(ge=1)
    seed: int
    pairs: list[GeneratedPair]


def _entry(obj: SubObject, out: Path) -> GeneratedObject:
    stem = obj.name
    obj.export(str(out / f"{stem}.obj"))
    from tooluse.core.substitution.evaluate import write_compound_obj

    write_compound_obj(obj.parts, out / f"{stem}.parts.obj")
    vol = float(sum(m.volume for m in obj.parts))
    return GeneratedObject(name=obj.name, role=obj.role, family=obj.family, tags=list(obj.tags),  # type: ignore[attr-defined]
                           params=obj.params, mesh=f"{stem}.obj", parts=f"{stem}.parts.obj", n_parts=len(obj.parts),  # type: ignore[attr-defined]
                           watertight_parts=all(m.is_watertight for m in obj.parts), volume_m3=vol,
                           density_kg_m3=obj.density, mass_kg=obj.mass, frame_seed=obj.frame_seed,  # type: ignore[attr-defined]
                           T_conv_obj=np.asarray(obj.T_conv_obj).tolist())


def write_set(task: str, n: int, seed: int, out: str | Path) -> GeneratedSet:
    """Generate ``n`` pairs of ``task`` from ``seed`` and write meshes, parts and ``manifest.json`` under ``out``
    (every object in its random frame)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pairs = generate(task, n, seed)
    doc = GeneratedSet(task=task, n=n, seed=seed,
                       pairs=[GeneratedPair(index=i, tool=_entry(t, out), manipulandum=_entry(m, out)) for i, (t, m) in enumerate(pairs)])
    (out / "manifest.json").write_text(doc.model_dump_json(indent=1) + "\n")
    return doc


def load_set(manifest: str | Path) -> list[tuple[SubObject, SubObject]]:
    """The objects of a written set, rebuilt from the manifest's families and parameters."""
    doc = GeneratedSet.model_validate(json.loads(Path(manifest).read_text()))
    return [tuple(build(doc.task, o.role, o.family, o.params, o.name, o.frame_seed,  # type: ignore[misc]
                        not np.allclose(o.T_conv_obj, np.eye(4))) for o in (p.tool, p.manipulandum))
            for p in doc.pairs]


__all__ = ["FAMILIES", "GeneratedObject", "GeneratedPair", "GeneratedSet", "TASKS", "build", "generate", "load_set", "make",
           "write_set"]
