"""A pybullet world for tool use, in DIRECT mode (no GUI), several worlds side by side.

>>> from tooluse.core.sim import World
>>> world = World(kinematic=True)                 # no physics: poses are set, not simulated
>>> world.add_table()                             # top at z = 0, in front of the robot (+x)
>>> world.add_box("block", (0.03, 0.03, 0.03), T_world_block)
>>> arm = world.add_robot(robot)                  # a tooluse.core.robot.Robot with a URDF
>>> world.add_mesh("stick", trimesh_mesh, T_world_stick)
>>> arm.attach_tool("stick", T_flange_tool)       # fixed constraint (physics) or rigid follow
>>> arm.attach_tool("stick", T_flange_tool, ROBOTIQ_2F85)  # held by friction: slips past its limits
>>> result = arm.execute(joints)                  # limits, velocity limits, collision checks
>>> world.render_png("scene.png")                 # TinyRenderer

Frames follow the project convention (``T_world_body`` is the body's frame in the world). A
body's frame is its mesh/primitive's own origin (not pybullet's centre of mass frame).
"""

from ._gripper import ROBOTIQ_2F85, GripHold, Gripper
from ._robot import Collision, SimExecution, SimRobot
from ._world import FLOOR_Z, SimError, World

__all__ = ["FLOOR_Z", "ROBOTIQ_2F85", "Collision", "GripHold", "Gripper", "SimError", "SimExecution", "SimRobot", "World"]
