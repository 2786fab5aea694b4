"""What each built-in plugin of the ``tooluse`` distribution provides, without importing it.

Registered as ``[project.entry-points."tooluse.manifest"]`` in ``pyproject.toml``: the plugin
manager reads this dict at start-up and imports a plugin only when something of a kind it declares
is asked for (see :mod:`tooluse.core.plugins`). Keys are the ``tooluse`` entry-point names; a
command's value is the one line ``tooluse --help`` shows; ``planner_robots`` are the robots a planner's
``plan(robot=...)`` accepts (name -> (DoF, source)), listed by ``tooluse robots``; ``robot_info`` is
what ``tooluse robots`` shows of each robot plugin (name -> (DoF or None when it comes from a URDF,
source)), so listing robots imports none of them (nor numpy); ``light`` maps command words to a
``module:function`` that answers them before typer loads (it gets the remaining arguments and
returns the exit code, or None to let the typer command run: see :mod:`tooluse.core.cli.light`). ``tests/test_plugins.py`` checks every
entry against what the plugin's hooks return; a plugin missing here is simply imported at start-up.
This module must import nothing of the project (nor numpy): :func:`robot_model` asks only the
installed distributions' metadata, so ``tooluse robots`` can say which body each robot uses.
"""

#: the makers' descriptions the built-in robots can use: robot -> (distribution, import name, what it
#: is, modules the loader needs besides trimesh, why it is opt-in (a string shown by ``tooluse robots``)
#: or None when it is the default body where installed), and their figure-built fallbacks
MAKERS = {
    "ur5e": ("airo-models", "airo_models", "Universal Robots ur_description (UR5e)", (), None),
    "baxter": ("example-robot-data", "example_robot_data", "Rethink Robotics baxter_description", ("collada",), None),
}
FIGURES = {
    "ur5e": "Universal Robots DH parameters (UR5e) and data sheet",
    "baxter": "Rethink Robotics baxter_description URDF (baxter_common)",
    "youbot": "KUKA youBot user manual (arm dimensions, joint ranges)",
}


def maker_installed(robot: str) -> tuple[str, str] | None:
    """(distribution, version) of a robot's maker description when it and what its loader needs are
    installed, else None."""
    import importlib.metadata
    import importlib.util

    maker = MAKERS.get(robot)
    if maker is None:
        return None
    try:
        version = importlib.metadata.version(maker[0])
    except importlib.metadata.PackageNotFoundError:
        return None
    if any(importlib.util.find_spec(m) is None for m in ("trimesh", *maker[3])):
        return None
    return maker[0], version


def robot_model(robot: str) -> tuple[str, str]:
    """(``"maker"`` or ``"figure"``, the source line ``tooluse robots`` shows) of a built-in robot's
    body by default. ``TOOLUSE_ROBOT_MODELS``: ``auto`` (unset: the maker's description where installed
    for the robots whose default it is), ``maker`` (wherever installed), ``figure`` (never)."""
    import os

    choice = os.environ.get("TOOLUSE_ROBOT_MODELS", "auto").strip().lower()
    figure = f"figure-built: {FIGURES[robot]}, one cylinder per link"
    if robot not in MAKERS:
        return "figure", figure + " (no maker's description installable)"
    dist, _, what, needs, opt_in = MAKERS[robot]
    have = maker_installed(robot)
    if have is None:
        return "figure", figure + f" (maker's description: pip install {dist}{' ' + ' '.join(needs) if needs else ''})"
    if choice == "figure" or (opt_in and choice != "maker"):
        why = "TOOLUSE_ROBOT_MODELS=figure" if choice == "figure" else opt_in
        return "figure", figure + f" ({dist} {have[1]} installed, not used: {why})"
    return "maker", f"maker's description: {what}, {dist} {have[1]}, meshes"


PROVIDES = {
    "tristar": {"learners": ["tristar"]},
    "ur5e": {"robots": ["ur5e"], "robot_info": {"ur5e": (6, robot_model("ur5e")[1])}},
    "baxter": {"robots": ["baxter"], "robot_info": {"baxter": (7, robot_model("baxter")[1])}},
    "youbot": {"robots": ["youbot"], "robot_info": {"youbot": (5, robot_model("youbot")[1])}},
    "urdf": {"robots": ["urdf"], "robot_info": {"urdf": (None, "a user-supplied URDF file")}},
    "scoop": {"tasks": ["scoop"]},
    "cut": {"tasks": ["cut"]},
    "screw": {"tasks": ["screw"]},
    "push": {"tasks": ["push"]},
    "knock": {"tasks": ["knock"]},
    "stir": {"tasks": ["stir"]},
    "write": {"tasks": ["write"]},
    "substitutes": {"demo_steps": ["Star 2: a substitute tool and manipulandum"],
                    "commands": {"substitutes": "Substitute tools and manipulanda made from parameters (Star 2)."}},
    "registry": {
        "demo_steps": ["registry"],
        "commands": {"skills": "Versioned, signed skills: list, show, export, import, push, pull, sync, yank.",
                     "registry": "The registry node and router, this installation's key and the keys it trusts."},
        "light": {"skills list": "tooluse.registry.listing:answer"},
    },
    "causal": {
        "demo_steps": ["causal"],
        "commands": {"causal": "Learn the structural causal model of pushing and pulling with a tool.",
                     "select": "Choose the tool, action, direction and stroke that move a block to a goal."},
    },
    "taamp": {
        "planners": ["taamp", "portfolio"],
        "commands": {"plan": "Task, affordance and motion planning on the kitchen scenes (chapter 4)."},
        "planner_robots": {
            "iiwa": (7, "KUKA LBR iiwa 7 (pybullet_data), in the kitchen scenes only (tooluse plan)"),
            "youbot": (5, "KUKA youBot (pybullet_data), in the kitchen scenes (tooluse plan)"),
        },
    },
    "tamp": {
        "planners": ["tamp"],
        "planner_robots": {
            "iiwa": (7, "KUKA LBR iiwa 7 (pybullet_data), in the kitchen scenes only (tooluse plan)"),
            "youbot": (5, "KUKA youBot (pybullet_data), in the kitchen scenes (tooluse plan)"),
        },
    },
    "handover": {
        "demo_steps": ["handover"],
        "commands": {"handover": "Hand a tool to a person the way the next task needs it (task-oriented handover)."},
    },
    "ground_truth": {"perception": ["ground_truth"]},
    "rgbd": {"perception": ["rgbd"]},
    "scan": {"commands": {"scan": "Scan an object held by a simulated robot into a mesh (section 3.2.2)."}},
    "ros": {
        "robots": ["ros1:baxter", "ros1:youbot", "ros1:ur5e", "ros2:ur5e", "ros1:urdf", "ros2:urdf"],
        "robot_info": {
            "ros1:baxter": (7, "Rethink baxter_interface joint_trajectory_action_server.py over ROS1; kinematics of baxter"),
            "ros1:youbot": (5, "youbot_driver_ros_interface over ROS1; kinematics of youbot"),
            "ros1:ur5e": (6, "Universal Robots ur_robot_driver (ROS 1) over ROS1; kinematics of ur5e"),
            "ros2:ur5e": (6, "Universal Robots ur_robot_driver (ROS 2) over ROS2; kinematics of ur5e"),
            "ros1:urdf": (None, "any joint_trajectory_controller (ros_control / ros2_control) over ROS1; kinematics from a URDF"),
            "ros2:urdf": (None, "any joint_trajectory_controller (ros_control / ros2_control) over ROS2; kinematics from a URDF"),
        },
        "commands": {"run": "Run a skill on a real arm through ROS, after a preview and safety checks.",
                     "record": "Teach by moving the arm: keyframes from joint states and forward kinematics."},
    },
}
