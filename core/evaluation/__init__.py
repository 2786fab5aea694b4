"""Trials of task plugins in physics: the method (TRI-STAR) against the baseline (section 3.3.1).

One trial, either condition:

1. the task samples a configuration inside the robot's workspace and the trial takes one of the
   task's grasps (trial ``i`` uses grasp ``i % len(grasps)``, so ten trials see at least three);
2. **method**: the skill is applied to the configuration, :func:`~tooluse.core.robot.choose_candidate`
   picks the candidate the robot can execute with that grasp (none: the trial is *unreachable*);
   **baseline**: the robot repeats, in task space, the end-effector path of a randomly chosen
   training demonstration (``T_world_flange = T_world_tool_demo @ inv(training_grasp)``) while it
   holds the tool with the trial's grasp, so a different grasp shifts the tool; **retargeted**: the
   same path moved rigidly with the object from the demonstration's start to the trial's;
3. a physics world is built (the task's scene, the robot, the tool held by a gripper's friction),
   the joints are driven by position motors waypoint by waypoint, and the task's evaluator
   measures the outcome.

The package's modules, each importing only those below it in this list:

* :mod:`.trials` the trial runner (:func:`evaluate_task`, :func:`trial_rng`);
* :mod:`.baselines` the plans a trial runs (:func:`plan_method`, :func:`plan_baseline`);
* :mod:`.perception` what the method plans with when a perception back-end supplies the poses;
* :mod:`.physics` one trial's physics (:func:`run_trajectory`, for tests that feed an evaluator a
  wrong trajectory, too), the tool held by a gripper (:class:`~tooluse.core.sim.Gripper`);
* :mod:`.media` the trial's strip of four frames with the goal drawn;
* :mod:`.records` the records (:class:`Trial`, :class:`RunResult`).

:mod:`tooluse.core.cli_eval` writes the files (results.json, table, charts, images).
"""

from .baselines import MAX_CANDIDATES, baseline_tool_path, densify, plan_baseline, plan_method, retarget_keys
from .media import MOMENTS, goal_polylines, strip_moments, write_strip
from .perception import (GRASP_AGREE, GRASP_VIEWS, PERCEPTION_DETAILS, canonical_pose, manipulandum_body, perceive_trial,
                         pose_errors, symmetries, unflip_by_grasps)
from .physics import SLIP_DETAILS, run_trajectory, sim_params
from .records import RunResult, Trial, perception_summary
from .trials import CONDITIONS, NOT_PERCEIVED, evaluate_task, trial_rng

__all__ = ["CONDITIONS", "NOT_PERCEIVED", "GRASP_AGREE", "GRASP_VIEWS", "MAX_CANDIDATES", "MOMENTS", "PERCEPTION_DETAILS", "SLIP_DETAILS",
           "RunResult", "Trial", "baseline_tool_path", "canonical_pose", "densify", "evaluate_task", "goal_polylines",
           "manipulandum_body", "perceive_trial", "perception_summary", "plan_baseline", "plan_method", "pose_errors",
           "retarget_keys", "run_trajectory", "sim_params", "strip_moments", "symmetries", "trial_rng", "unflip_by_grasps", "write_strip"]
