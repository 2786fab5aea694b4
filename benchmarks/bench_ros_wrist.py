"""A wrist camera on a moving arm through ROS (issue 16): the block's start perceived from a frame
taken while the arm swings, with the camera's pose from tf at the image's stamp (the buffer) and,
broken on purpose, the newest transform when the frame arrived (what tf.py did before).

    nice -n 10 python benchmarks/bench_ros_wrist.py [--seeds 3] [--only ros1:youbot,ros2:ur5e] [--out FILE]
    nice -n 10 python benchmarks/bench_ros_wrist.py --push [--seeds 3] [--only ...]

``--push``: the learned push end to end (testing.push_trial) with the start perceived through the
wrist camera (testing.wrist_view; the run's configuration 3 cm and 20 degrees off, the pose from
tf at the image's stamp, ``tooluse run --camera /camera``): perception and push errors per seed.

Per back-end and seed: the push scene of ``sample_config(default_rng(seed))`` in a stand-in holding
the rake above the block (testing.clear_start), a 320 x 240 depth camera (1 mm noise) on the wrist
link (testing.wrist_camera_args, moved to 20 cm across the arm and 25 cm above the flange on a
bracket, looking at the block: of five views tried in-process at rest this one saw the block best
on both arms, 0.03-0.12 mm; 12 cm back and 10 cm up gave 14 mm on the youBot's seed 0), joint 1 swung 0.15 rad out and back at ``--speed`` of the limits; one frame taken, the first
stamped after joint 1 has been seen 30 % of the way out. Reported: the camera pose error of each lookup against the stand-in's true
pose of that frame (its ``frame`` event), the perceived start's error (mm) against the true start,
the lag from the image's stamp to the newest lookup, and whether the block stayed put (the swing
must not touch it). Controls: the start perceived with the arm still before the swing, and from
the swing's frame with the stand-in's true camera pose (what perception itself costs). The arm model for the self-filter is at the joints received nearest the
image's stamp (image time) or the newest joints (newest), each consistent with its own lookup.
Covers the wrist tests of tests/test_ros_tf.py (they run in the default suite too).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np


def _stats(xs: list[float], unit: str = "") -> str:
    failed = sum(1 for x in xs if x is not None and not np.isfinite(x))
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    if failed:
        return (_stats(xs, unit) + "; " if xs else "") + f"{failed} not found"
    if not xs:
        return "n/a"
    if len(xs) == 1:
        return f"{xs[0]:.3g}{unit}"
    return f"{statistics.mean(xs):.3g} ± {statistics.stdev(xs):.2g}{unit} ({', '.join(f'{x:.3g}' for x in xs)})"


def trial(mw: str, robot: str, seed: int, env: dict, params: dict, extra: list[str], work: Path, speed: float,
          swing: float) -> dict:
    from tooluse.core.documents import Pose
    from tooluse.core.plugins import get_plugin_manager
    from tooluse.plugins.robots.ros.motion import concatenate, joint_move
    from tooluse.plugins.robots.ros.perceive import (CameraSpec, PerceptionFailed, camera_poses, frames_with_poses,
                                                      perceive_config, take_frames)
    from tooluse.plugins.robots.ros.profiles import resolve
    from tooluse.plugins.robots.ros.testing import StandIn, clear_start, pose_error, wrist_camera_args
    from tooluse.plugins.robots.ros.tf import listen

    pm = get_plugin_manager()
    task, model = pm.get("tasks", "push"), pm.get("robots", robot).create()
    cfg = task.sample_config(np.random.default_rng(seed), workspace=model.workspace)
    G = task.training_grasp()
    q0 = clear_start(model, cfg.manipulandum_start.position)
    block = np.asarray(cfg.manipulandum_start.position, float)
    p = model.fk_world(q0)[:3, 3]
    radial = p[:2] / max(float(np.linalg.norm(p[:2])), 1e-9)
    side = np.array([-radial[1], radial[0]]) * 0.20  # across the arm, horizontally
    cam = wrist_camera_args(model, q0, period=0.1, size=(320, 240), look=block)
    eye = p + np.array([side[0], side[1], 0.25])
    cam[cam.index("--camera-eye") + 1] = ",".join(f"{v:.6f}" for v in eye)
    scene = {"task": "push", "config": cfg.model_dump(mode="json"), "grasp": Pose.from_matrix(G).model_dump(mode="json"),
             "q0": q0}
    ns = {"joint_states": f"/wristbench_{robot}/joint_states", "action": f"/wristbench_{robot}/ctrl/follow_joint_trajectory"}
    out: dict = {"robot": f"{mw}:{robot}", "seed": seed}
    with StandIn(mw, robot, env=env, scene=scene, workdir=work, extra=cam + ["--camera-noise", "0.001"] + extra, **ns) as s:
        r = resolve(f"{mw}:{robot}", **params, **ns).connect(20)
        tree = listen(r)
        try:
            cams = [CameraSpec("/camera", None)]
            rest, rest_cams, _ = frames_with_poses(r, cams, tree, 20)  # the camera streams, the arm still
            qa = r.joint_state()
            try:  # the control: the arm still, where both lookups agree
                seen, _ = perceive_config(r, task, cfg, G, rest_cams, rest, qa)
                out["rest_start_mm"] = 1000 * float(np.linalg.norm(np.subtract(seen.manipulandum_start.position, block)))
            except PerceptionFailed as exc:
                out["rest_start_mm"], out["rest_failed"] = float("inf"), str(exc)
            qb = qa.copy()
            qb[0] += swing
            lim = r.limits
            out_move = joint_move(qa, qb, lim, speed)
            traj = concatenate(out_move, joint_move(qb, qa, lim, speed))
            rep: dict = {}
            mover = threading.Thread(target=lambda: rep.setdefault("r", r.follow(traj, state_timeout=1.0)), daemon=True)
            mover.start()
            deadline = time.monotonic() + 10.0  # the frame is taken once the arm is seen moving
            while abs(r.joint_state()[0] - qa[0]) < 0.3 * swing and time.monotonic() < deadline:
                time.sleep(0.005)
            frames = take_frames(r, cams, 5, after=time.time())
            newest, _ = camera_poses(r, cams, frames, tree, 5, at_image_time=False)  # the old lookup, at arrival
            lag = time.time() - frames[0].stamp
            q_newest = r.joint_state()
            at_stamp, rec = camera_poses(r, cams, frames, tree, 5)
            mover.join(30)
            fr = rep.get("r")
            # the joints received nearest the image's stamp (arrival times: a few ms after the stand-in's step)
            q_img = (min(fr.samples, key=lambda x: abs(fr.sent_at + x[0] - frames[0].stamp))[1]
                     if fr is not None and fr.samples else q_newest)
            truth = {round(e["stamp"], 6): np.array(e["T_world_cam"]) for e in s.events() if e["event"] == "frame"}
            T_true = truth[round(frames[0].stamp, 6)]
            out["lag_s"] = lag
            oracle = [CameraSpec("/camera", T_true)]  # the control: the stand-in's true pose of that frame
            for tag, cs, q in (("image", at_stamp, q_img), ("newest", newest, q_newest), ("true", oracle, q_img)):
                e_m, e_deg = pose_error(cs[0].T_world_cam, T_true)
                out[f"{tag}_camera_mm"], out[f"{tag}_camera_deg"] = 1000 * e_m, e_deg
                try:
                    seen, _ = perceive_config(r, task, cfg, G, cs, frames, q)
                    out[f"{tag}_start_mm"] = 1000 * float(np.linalg.norm(np.subtract(seen.manipulandum_start.position, block)))
                except PerceptionFailed as exc:
                    out[f"{tag}_start_mm"], out[f"{tag}_failed"] = float("inf"), str(exc)
        finally:
            tree.close()
            r.disconnect()
        final = s.stop()
    if final and final.get("manipulandum"):
        out["block_moved_mm"] = 1000 * float(np.linalg.norm(np.subtract(final["manipulandum"]["position"][:2], block[:2])))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--only", default="ros1:youbot,ros2:ur5e")
    ap.add_argument("--speed", type=float, default=0.3)
    ap.add_argument("--swing", type=float, default=0.15, help="rad of joint 1")
    ap.add_argument("--out", type=Path, default=Path("bench-ros-wrist.json"))
    ap.add_argument("--push", action="store_true", help="the push end to end through the wrist camera")
    args = ap.parse_args()
    from tooluse.plugins.robots.ros import _ros2
    from tooluse.plugins.robots.ros.testing import shared_roscore

    work = Path(tempfile.mkdtemp(prefix="bench-ros-wrist-"))
    res: list[dict] = []
    t0, c0 = time.time(), time.process_time()
    for name in args.only.split(","):
        mw, _, robot = name.partition(":")
        if mw == "ros1":
            core = shared_roscore()
            env, params, extra = core.env, {"master_uri": core.uri}, []
        else:
            env = _ros2.loopback_env(dict(os.environ))
            os.environ.update({k: v for k, v in env.items() if k == "CYCLONEDDS_URI"})
            domain = 170 + os.getpid() % 30
            params, extra = {"domain_id": domain}, ["--domain-id", str(domain)]
        for seed in range(args.seeds):
            try:
                if args.push:
                    from tooluse.plugins.robots.ros.testing import Perceive, push_trial

                    r = push_trial(mw, robot, seed, work / f"push-{robot}", env, perceive=Perceive(wrist=True),
                                   domain_id=params.get("domain_id"))
                    r = {k: v for k, v in r.items() if k not in ("stdout",)} | {"stderr": r["stderr"][-300:]}
                else:
                    r = trial(mw, robot, seed, env, params, extra, work / f"{robot}-{seed}", args.speed, args.swing)
            except Exception as exc:  # a failure is a figure
                r = {"robot": name, "seed": seed, "error": f"{type(exc).__name__}: {exc}"}
            print(json.dumps(r), flush=True)
            res.append(r)
    print(f"\nwall {time.time() - t0:.0f} s, this process's CPU {time.process_time() - c0:.0f} s")
    if args.push:
        print("\n| back-end | camera pose from tf vs true (max entry) | perception error of the start (mm) | push error (cm) | < 1 cm |")
        print("|---|---|---|---|---|")
        for name in args.only.split(","):
            rs = [r for r in res if r["robot"] == name]
            ok = [r for r in rs if r.get("returncode") == 0 and r.get("error_cm", 99) < 1.0]
            print(f"| {name} (n={len(rs)}) | {_stats([r.get('camera_pose_error_m') for r in rs])} | "
                  f"{_stats([r.get('perception_error_mm') for r in rs])} | {_stats([r.get('error_cm') for r in rs])} | "
                  f"{len(ok)}/{len(rs)} |")
        args.out.write_text(json.dumps(res, indent=1))
        return
    print("\n| back-end | lag image -> newest lookup (ms) | camera pose error, image time (mm / deg) | newest (mm / deg) "
          "| perceived start error, arm still (mm) | swinging, true pose (mm) | image time (mm) | newest (mm) "
          "| block moved by the swing (mm) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.only.split(","):
        rs = [r for r in res if r["robot"] == name and "error" not in r]
        g = lambda k: [r.get(k) for r in rs]  # noqa: E731
        print(f"| {name} (n={len(rs)}) | {_stats([1000 * x for x in g('lag_s')])} | {_stats(g('image_camera_mm'))} / "
              f"{_stats(g('image_camera_deg'))} | {_stats(g('newest_camera_mm'))} / {_stats(g('newest_camera_deg'))} | "
              f"{_stats(g('rest_start_mm'))} | {_stats(g('true_start_mm'))} | {_stats(g('image_start_mm'))} | {_stats(g('newest_start_mm'))} | {_stats(g('block_moved_mm'))} |")
    args.out.write_text(json.dumps(res, indent=1))
    sys.exit(0)


if __name__ == "__main__":
    main()
