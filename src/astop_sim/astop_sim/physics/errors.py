"""
Exceptions raised at the public boundaries of the ROS-free physics core.

Every message names the argument or field at fault and what is wrong with it, so a command
line or a node can report it in one line instead of a traceback.
"""


class PhysicsError(ValueError):
    """A bad argument or configuration value was given to the physics core."""


class CommandRefused(PhysicsError):
    """A command the simulated firmware cannot honour now (e.g. go_to before takeoff)."""
