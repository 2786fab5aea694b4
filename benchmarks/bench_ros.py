"""Figures of the ROS back-ends against stand-in drivers on loopback (covers the slow ROS tests).

    python benchmarks/bench_ros.py [--seeds 3] [--out bench-ros.json] [--skip-push] [--ros2]
    python benchmarks/bench_ros.py --perceive [--tf] [--grasp] [--seeds 3] [--only ros1:youbot,...] [--camera-noise M] [--skip-faults]
    python benchmarks/bench_ros.py --contract

``--contract``: the robot contract tests of tests/test_robot_*.py through ros1:baxter, ros1:youbot,
ros1:ur5e and ros2:ur5e (their slow cases, each back-end connected to its own stand-in).

``--perceive``: the pushes with the block's start perceived from the stand-in's depth camera topics
(the run's configuration has it 3 cm across the push and 20 degrees off; ``tooluse run --camera``): perception
error (mm) and push error (cm) per back-end and seed, then the same push broken on purpose on seed
0 (camera pose 3 cm off; principal point 15 px off; no camera), each of which must miss. With ``--tf``
the run reads the camera's pose from the stand-in's /tf_static (``--camera /camera``); the broken
variants publish its mount turned 0.5 and 3 degrees. With ``--grasp`` the run also perceives the grasp
(``--perceive-grasp``: wrist views, each move checked) given one 15 mm off the held one: the
perceived grasp's error against the stand-in's held grasp.

* end-to-end learned push per back-end (ros1:baxter, ros1:youbot; ros2:ur5e with --ros2): the
  block's final distance to the goal in the stand-in's physics, over ``--seeds`` configurations;
* latency from the trajectory sent (client clock) to the first motion in the stand-in;
* time from a tracking fault (the stand-in knocks joint 1 by 0.2 rad) to the stop command;
* time from the driver's death (SIGKILL) to the stop command;
* for ROS 2, the CDR byte comparison against rosbags.
Prints a markdown table and writes the raw numbers as JSON.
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


def _stats(xs: list[float]) -> str:
    if not xs:
        return "n/a"
    if len(xs) == 1:
        return f"{xs[0]:.3g}"
    return f"{statistics.mean(xs):.3g} ± {statistics.stdev(xs):.2g} (min {min(xs):.3g}, max {max(xs):.3g}, n={len(xs)})"


def faults(middleware: str, env: dict, master_uri: str | None, repeats: int, workdir: Path) -> dict:
    """Tracking-fault-to-stop and death-to-stop times on the youBot (ROS 1) or UR5e (ROS 2)."""
    from tooluse.plugins.robots.ros.backend import MotionStopped, RobotConnectionError
    from tooluse.plugins.robots.ros.motion import time_trajectory
    from tooluse.plugins.robots.ros.profiles import resolve
    from tooluse.plugins.robots.ros.testing import StandIn

    robot = "youbot" if middleware == "ros1" else "ur5e"
    params = {"master_uri": master_uri} if master_uri else {}
    out: dict = {"fault_to_stop_s": [], "death_to_stop_s": []}
    for k in range(repeats):
        for kind in ("jolt", "kill"):
            ns = {"joint_states": f"/b{kind}{k}/joint_states", "action": f"/b{kind}{k}/ctrl/follow_joint_trajectory"}
            with StandIn(middleware, robot, env=env, workdir=workdir, jolt_at=0.8 if kind == "jolt" else None, **ns) as s:
                r = resolve(f"{middleware}:{robot}", **params, **ns).connect(15)
                try:
                    q0 = r.joint_state()
                    q = np.repeat(q0[None], 30, axis=0)
                    q[:, 0] = np.linspace(q0[0], q0[0] + 0.3, 30)
                    stops: list[float] = []
                    killed: list[float] = []
                    if kind == "kill":
                        def killer() -> None:
                            s.wait_for("first_motion", 30)
                            time.sleep(0.5)
                            killed.append(time.time())
                            s.kill()
                        threading.Thread(target=killer, daemon=True).start()
                    try:
                        r.follow(time_trajectory(q, r.limits, 0.1), on_stop=lambda reason, at: stops.append(at))
                    except (MotionStopped, RobotConnectionError):
                        pass
                    else:
                        print(f"  {kind} {k}: the motion was not stopped", file=sys.stderr)
                    ev = s.events()
                    if kind == "jolt":
                        jolt = next((e for e in ev if e["event"] == "jolt"), None)
                        if jolt and stops:
                            out["fault_to_stop_s"].append(stops[0] - jolt["time"])
                    elif killed and stops:
                        out["death_to_stop_s"].append(stops[0] - killed[0])
                finally:
                    r.disconnect()
    return out


BACKENDS = (("ros1", "baxter", "left"), ("ros1", "youbot", None), ("ros2", "ur5e", None))
BREAKS = {"camera pose 3 cm off": {"pose_error_m": 0.03}, "principal point 15 px off": {"principal_error_px": 15.0},
          "no camera (start 3 cm across, 20 deg off)": {"camera": False}}
#: with --tf: the camera pose read from the stand-in's /tf_static, broken by publishing its mount turned
GIVEN_GRASP_OFFSET_M = -0.015  # --grasp: the grasp given to the run, this far along the tool's z from the held one
TF_BREAKS = {"tf mount turned 0.5 deg": {"tf_error_deg": 0.5}, "tf mount turned 3 deg": {"tf_error_deg": 3.0}}


def perceived_pushes(seeds: int, only: str | None, work: Path, noise_m: float = 0.001, breaks: bool = True,
                     tf: bool = False, grasp: bool = False) -> dict:
    """The push with the start perceived through the stand-in's camera, and its broken variants;
    ``tf``: the camera's pose from the stand-in's /tf_static instead of a file; ``grasp``: the grasp
    perceived on the robot too (``--perceive-grasp``), the run given one 15 mm off the held one."""
    extra = {"grasp": True, "grasp_offset_m": GIVEN_GRASP_OFFSET_M} if grasp else {}
    from tooluse.plugins.robots.ros import _ros2
    from tooluse.plugins.robots.ros.testing import Perceive, Roscore, push_trial

    out: dict = {"perceived": [], "broken": []}
    wanted = [b for b in BACKENDS if not only or f"{b[0]}:{b[1]}" in only.split(",")]

    def trial(mw: str, robot: str, arm: str | None, seed: int, env: dict, perceive: Perceive, tag: str) -> dict:
        r = push_trial(mw, robot, seed, work / tag, env, arm=arm, perceive=perceive)
        r.pop("stdout", None)
        print(f"  {mw}:{robot} seed {seed} [{tag}]: rc {r['returncode']} camera pose (tf) "
              f"{r.get('camera_pose_error_m', float('nan')):.1e}, perception "
              f"{r.get('perception_error_mm', float('nan')):.2f} mm, grasp {r.get('grasp_error_mm', float('nan')):.2f} mm "
              f"{r.get('grasp_error_deg', float('nan')):.2f} deg {r.get('grasp_views', '')}, push {r.get('error_cm', float('nan')):.2f} cm "
              f"{r['stderr'].strip()[-160:]}", flush=True)
        return r

    def run(mw: str, env: dict) -> None:
        for _, robot, arm in [b for b in wanted if b[0] == mw]:
            for seed in range(seeds):
                out["perceived"].append(trial(mw, robot, arm, seed, env, Perceive(noise_m=noise_m, tf=tf, **extra),
                                              f"perceived-{robot}-{seed}"))
            for k, (name, kw) in enumerate((TF_BREAKS if tf else BREAKS).items() if breaks else ()):
                r = trial(mw, robot, arm, 0, env, Perceive(noise_m=noise_m, tf=tf, **extra, **kw), f"broken{k}-{robot}")
                r["fault"] = name
                out["broken"].append(r)

    if any(b[0] == "ros1" for b in wanted):
        with Roscore() as core:
            os.environ.update(ROS_IP="127.0.0.1", ROS_HOME=core.env["ROS_HOME"], ROS_MASTER_URI=core.uri)
            run("ros1", core.env)
    if any(b[0] == "ros2" for b in wanted):
        run("ros2", _ros2.loopback_env(dict(os.environ)))
    return out


def print_perceived(res: dict) -> None:
    print("\n| back-end | camera pose from tf: max error vs true | perception error of the start (mm) | push error (cm) "
          "| < 1 cm | perception time (s) |")
    print("|---|---|---|---|---|---|")
    for name in sorted({r["robot"] for r in res["perceived"]}):
        rs = [r for r in res["perceived"] if r["robot"] == name]
        perr = [r["perception_error_mm"] for r in rs if "perception_error_mm" in r]
        errs = [r["error_cm"] for r in rs if r["returncode"] == 0 and "error_cm" in r]
        pt = [r["perception_s"] for r in rs if "perception_s" in r]
        tfe = [r["camera_pose_error_m"] for r in rs if "camera_pose_error_m" in r]
        tfs = f"{max(tfe):.1e} (n={len(tfe)})" if tfe else "n/a (pose from a file)"
        print(f"| {name} | {tfs} | {_stats(perr)} | {_stats(errs)} | {sum(e < 1.0 for e in errs)}/{len(rs)} | {_stats(pt)} |")
    if any("grasp_error_mm" in r for r in res["perceived"]):
        print("\n| back-end | grasp given: error (mm) | grasp perceived: error (mm) | (deg) | views seen | push error (cm) | < 1 cm |")
        print("|---|---|---|---|---|---|---|")
        for name in sorted({r["robot"] for r in res["perceived"]}):
            rs = [r for r in res["perceived"] if r["robot"] == name]
            g = [r["grasp_error_mm"] for r in rs if "grasp_error_mm" in r]
            gd = [r["grasp_error_deg"] for r in rs if "grasp_error_deg" in r]
            given = [r["given_grasp_error_mm"] for r in rs if "given_grasp_error_mm" in r]
            seen = [sum(v == "seen" for v in r.get("grasp_views", [])) for r in rs]
            errs = [r["error_cm"] for r in rs if r["returncode"] == 0 and "error_cm" in r]
            print(f"| {name} | {_stats(given)} | {_stats(g)} | {_stats(gd)} | {seen} | {_stats(errs)} | "
                  f"{sum(e < 1.0 for e in errs)}/{len(rs)} |")
    print("\n| back-end | broken on purpose (seed 0) | exit | perception error (mm) | push error (cm) | missed (>= 1 cm) |")
    print("|---|---|---|---|---|---|")
    for r in res["broken"]:
        e = r.get("error_cm", float("nan"))
        print(f"| {r['robot']} | {r['fault']} | {r['returncode']} | {r.get('perception_error_mm', float('nan')):.2f} | "
              f"{e:.2f} | {'yes' if e >= 1.0 else 'NO'} |")


CONTRACT_FILES = ("tests/test_robot_ik.py", "tests/test_robot_execution.py", "tests/test_robot_plugins.py")


def contract() -> dict:
    """The robot contract tests (tests/test_robot_*.py on the ``contract_robot`` fixture) through each
    ROS back-end and its stand-in (their slow cases): passed / failed per back-end, with the time."""
    import subprocess
    import xml.etree.ElementTree as ET

    root = Path(__file__).resolve().parents[1]
    xml = Path(tempfile.mkdtemp(prefix="bench-ros-contract-")) / "junit.xml"
    t0 = time.time()
    subprocess.run([sys.executable, "-m", "pytest", *CONTRACT_FILES, "-m", "slow", "-q", "-p", "no:cacheprovider",
                    "-p", "no:warnings", f"--junitxml={xml}"], cwd=root)
    out: dict = {"wall_s": time.time() - t0, "backends": {}}
    for case in ET.parse(xml).getroot().iter("testcase"):
        name = case.get("name", "")
        backend = name[name.find("[") + 1:-1] if "[" in name else "?"
        b = out["backends"].setdefault(backend, {"passed": 0, "failed": [], "skipped": 0, "time_s": 0.0})
        b["time_s"] += float(case.get("time", 0.0))
        if case.find("failure") is not None or case.find("error") is not None:
            b["failed"].append(name)
        elif case.find("skipped") is not None:
            b["skipped"] += 1
        else:
            b["passed"] += 1
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--out", type=Path, default=Path("bench-ros.json"))
    ap.add_argument("--skip-push", action="store_true")
    ap.add_argument("--ros2", action="store_true", help="also the ROS 2 back-end (ros2:ur5e) and the CDR check")
    ap.add_argument("--speed", type=float, default=0.2)
    ap.add_argument("--only", default=None, help="comma-separated back-ends for the pushes (e.g. ros2:ur5e)")
    ap.add_argument("--skip-faults", action="store_true")
    ap.add_argument("--perceive", action="store_true", help="the pushes with the start perceived from camera topics")
    ap.add_argument("--contract", action="store_true", help="the robot contract tests through each ROS back-end")
    ap.add_argument("--camera-noise", type=float, default=0.001, help="--perceive: the stand-in camera's depth noise (m)")
    ap.add_argument("--tf", action="store_true", help="--perceive: the camera's pose from the stand-in's /tf_static")
    ap.add_argument("--grasp", action="store_true", help="--perceive: the grasp perceived on the robot too (--perceive-grasp)")
    args = ap.parse_args()
    import signal

    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # so the roscore and stand-ins are stopped
    if args.contract:
        res = contract()
        args.out.write_text(json.dumps(res, indent=1))
        print("\n| back-end | contract tests passed | failed | skipped | time (s) |\n|---|---|---|---|---|")
        for name, b in sorted(res["backends"].items()):
            print(f"| {name} | {b['passed']} | {len(b['failed'])} {' '.join(b['failed'])} | {b['skipped']} | {b['time_s']:.0f} |")
        print(f"\n{res['wall_s']:.0f} s; raw numbers -> {args.out}")
        sys.exit(0 if all(not b["failed"] for b in res["backends"].values()) else 1)
    if args.perceive:
        t0 = time.time()
        res = perceived_pushes(args.seeds, args.only, Path(tempfile.mkdtemp(prefix="bench-ros-perceive-")),
                               args.camera_noise, not args.skip_faults, args.tf, args.grasp)
        res["camera_noise_m"] = args.camera_noise
        res["wall_s"] = time.time() - t0
        args.out.write_text(json.dumps(res, indent=1, default=float))
        print_perceived(res)
        print(f"\n{res['wall_s']:.0f} s; raw numbers -> {args.out}")
        return

    from tooluse.plugins.robots.ros._ros1_env import available
    from tooluse.plugins.robots.ros.testing import Roscore, push_trial

    why = available()
    if why:
        sys.exit(f"ROS 1 middleware absent: {why}")
    work = Path(tempfile.mkdtemp(prefix="bench-ros-"))
    results: dict = {"push": [], "faults": {}}
    t0 = time.time()
    with Roscore() as core:
        os.environ.update(ROS_IP="127.0.0.1", ROS_HOME=core.env["ROS_HOME"], ROS_MASTER_URI=core.uri)
        if not args.skip_push:
            for robot, arm in (("baxter", "left"), ("youbot", None)):
                if args.only and f"ros1:{robot}" not in args.only.split(","):
                    continue
                for seed in range(args.seeds):
                    r = push_trial("ros1", robot, seed, work, core.env, speed=args.speed, start_speed=args.speed, arm=arm)
                    r.pop("stdout", None)
                    print(f"  ros1:{robot} seed {seed}: rc {r['returncode']} error {r.get('error_cm', float('nan')):.2f} cm, "
                          f"latency {r.get('latency_s', float('nan')) * 1000:.0f} ms {r['stderr'].strip()[-200:]}")
                    results["push"].append(r)
        if not args.skip_faults:
            results["faults"]["ros1"] = faults("ros1", core.env, core.uri, args.seeds, work)
    if args.ros2:
        from tooluse.plugins.robots.ros import _ros2

        env = _ros2.loopback_env(dict(os.environ))
        if not args.skip_push and (not args.only or "ros2:ur5e" in args.only.split(",")):
            for seed in range(args.seeds):
                r = push_trial("ros2", "ur5e", seed, work, env, speed=args.speed, start_speed=args.speed)
                r.pop("stdout", None)
                print(f"  ros2:ur5e seed {seed}: rc {r['returncode']} error {r.get('error_cm', float('nan')):.2f} cm "
                      f"{r['stderr'].strip()[-200:]}")
                results["push"].append(r)
        os.environ.update(env)
        if not args.skip_faults:
            results["faults"]["ros2"] = faults("ros2", env, None, args.seeds, work)
        results["cdr"] = _ros2.compare_with_rosbags()
    results["wall_s"] = time.time() - t0
    args.out.write_text(json.dumps(results, indent=1, default=float))

    print("\n| back-end | push error (cm) | success (< 1 cm) | latency sent -> first motion (s) |")
    print("|---|---|---|---|")
    for name in sorted({r["robot"] for r in results["push"]}):
        rs = [r for r in results["push"] if r["robot"] == name]
        errs = [r["error_cm"] for r in rs if r["returncode"] == 0 and "error_cm" in r]
        lat = [r["latency_s"] for r in rs if "latency_s" in r]
        print(f"| {name} | {_stats(errs)} | {sum(e < 1.0 for e in errs)}/{len(rs)} | {_stats(lat)} |")
    for mw, f in results["faults"].items():
        print(f"\n{mw}: tracking fault -> stop command {_stats(f['fault_to_stop_s'])} s; "
              f"driver killed -> stop command {_stats(f['death_to_stop_s'])} s")
    if "cdr" in results:
        print(f"\nCDR vs rosbags: {results['cdr']}")
    print(f"\n{results['wall_s']:.0f} s; raw numbers -> {args.out}")


if __name__ == "__main__":
    main()
