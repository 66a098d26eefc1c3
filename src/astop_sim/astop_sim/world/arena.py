"""The arena of a graph, ROS-free: where the robots start, the geofence."""

from __future__ import annotations

from typing import Sequence

from astop_policy.core.errors import ConfigError
from astop_policy.core.graph import Graph
from astop_sim.physics.geofence import Geofence
from astop_sim.physics.world import DroneSpec
from astop_sim.world.fleet import Robot, seats_of


def geofence_of(graph: Graph, margin: float, ceiling: float) -> Geofence:
    """
    Return the geofence of a graph: its bounding box grown by ``margin``, up to ``ceiling``.

    :param margin: horizontal margin, m.
    :param ceiling: top of the box, m.
    """
    xs = [n.x for n in graph.nodes]
    ys = [n.y for n in graph.nodes]
    return Geofence((min(xs) - margin, max(xs) + margin), (min(ys) - margin, max(ys) + margin),
                    (0.0, ceiling))


def world_setup(graph: Graph, robots: Sequence[Robot], margin: float,
                ceiling: float) -> tuple[list[DroneSpec], Geofence, dict[str, int]]:
    """
    Drone specs, geofence and seats of a world serving ``robots`` on ``graph``.

    Every enabled robot must start on a start node of the graph (its initial position within
    5 cm of it, on the ground), no two on the same one; it plays that node's seat.

    :returns: the specs (enabled robots, by name), the geofence, robot name -> seat.
    :raises ConfigError: naming the robot and both positions on a mismatch, or when no robot
        is enabled.
    """
    enabled = [r for r in robots if r.enabled]
    if not enabled:
        raise ConfigError('the fleet has no enabled robot')
    seats = seats_of(enabled, graph, every_seat=False)
    fence = geofence_of(graph, margin, ceiling)
    specs = []
    for robot in enabled:
        node = graph.node[graph.agents[seats[robot.name]]]
        specs.append(DroneSpec(robot.name, node.x, node.y))
    return specs, fence, seats
