"""
``ros2 run astop_sim world``: the PyBullet Crazyflie world standing in for Crazyswarm and VICON.

It steps the physics core (:mod:`astop_sim.physics`) at the physics rate, feeds each drone's
latest valid setpoint to its simulated onboard controller, and publishes, at the pose rate of
sim time: ``/clock`` (rosgraph_msgs/Clock, so every node runs on sim time), ``/poses``
(motion_capture_tracking_interfaces/NamedPoseArray, sensor-data QoS, the motion-capture
stream, with optional noise) and every ``/<drone>/pose`` (geometry_msgs/PoseStamped).
Drone-drone contacts that begin are published on ``/contacts``; the graph, the drones and
their flown paths on ``/markers`` (visualization_msgs/MarkerArray). ``/reset_world`` puts
drones back on their starts.

Bad setpoints (NaN, infinite, outside the geofence) are rejected with a warning; the drone
keeps its last valid setpoint. Unknown or duplicate drone names, start nodes that are not
start nodes of the graph, duplicate start nodes, or a graph file that fails validation stop
the node at start-up with one clear message (exit code 2).
"""

from __future__ import annotations

import math
import sys
import threading
import time
from typing import Any

from astop_interfaces.msg import Contact
from astop_interfaces.srv import ResetWorld
from astop_policy.core.errors import ConfigError
from astop_policy.core.graph import Graph, load_graph
from astop_policy.rosutil import (CONTACTS_TOPIC, declare_parameters, DRONE_MARKERS_TOPIC,
                                  drone_topic, EVENT_QOS, FRAME_ID, is_shutdown_race,
                                  LATCHED_QOS, MARKERS_TOPIC, node_main, Param, POSE_QOS,
                                  POSES_TOPIC, RCLError, RESET_SERVICE, ROBOT_POSE_QOS,
                                  SETPOINT_QOS)
from astop_sim.physics.errors import PhysicsError
from astop_sim.physics.geofence import check_setpoint, Geofence
from astop_sim.physics.world import DroneSpec, EdgeMarker, LocationMarker, World, WorldConfig
from builtin_interfaces.msg import Time
from crazyflie_interfaces.msg import Position
from geometry_msgs.msg import Point, PoseStamped
from motion_capture_tracking_interfaces.msg import NamedPose, NamedPoseArray
import numpy as np
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import Marker, MarkerArray

PARAMS = (
    Param('graph', 'fig3', 'Graph file or shipped graph name', read_only=True),
    Param('drones', [], 'Drone names (default: cf0..cf<n-1> for the n seats of the graph)',
          read_only=True),
    Param('starts', [], 'Start node id of each drone (default: the graph agents in order)',
          read_only=True, item=int),
    Param('physics_rate', 240.0, 'Physics rate, Hz', read_only=True, low=60.0, high=2000.0),
    Param('position_rate', 100.0, 'Onboard position-control rate, Hz', read_only=True,
          low=10.0, high=2000.0),
    Param('pose_rate', 100.0, 'Rate of /clock, /poses and /<drone>/pose, Hz of sim time',
          read_only=True, low=1.0, high=1000.0),
    Param('real_time_factor', 1.0, 'Sim seconds per wall second; 0 runs as fast as possible',
          low=0.0, high=1000.0),
    Param('mocap_noise', 0.0005, 'Std of the position noise of the mocap stream, m', low=0.0,
          high=0.1),
    Param('mocap_noise_rot', 0.001, 'Std of the rotation noise of the mocap stream, rad',
          low=0.0, high=0.5),
    Param('seed', 0, 'Seed of the mocap noise', read_only=True, low=0),
    Param('geofence_margin', 1.0, 'Geofence: the graph bounding box grown by this, m',
          read_only=True, low=0.1, high=100.0),
    Param('geofence_height', 2.5, 'Geofence ceiling, m', read_only=True, low=0.5, high=100.0),
    Param('marker_rate', 5.0, 'Rate of /drone_markers (drones, trails), Hz of sim time; 0: off',
          low=0.0, high=100.0),
)

#: A pair touching again sooner than this after its last touch is the same contact, s.
CONTACT_GAP = 0.25

#: Colours of the drones' markers (cycled).
DRONE_COLOURS = ((0.85, 0.37, 0.01), (0.11, 0.62, 0.47), (0.46, 0.44, 0.70),
                 (0.91, 0.16, 0.54), (0.40, 0.65, 0.12), (0.90, 0.67, 0.01))


def value_colour(value: float, low: float, high: float) -> tuple[float, float, float, float]:
    """Location colour by value: dark blue (lowest) to yellow (highest)."""
    t = 0.5 if high <= low else (value - low) / (high - low)
    return (0.2 + 0.75 * t, 0.25 + 0.6 * t, 0.6 - 0.5 * t, 1.0)


def world_setup(graph: Graph, names: list[str], starts: list[int], margin: float,
                ceiling: float) -> tuple[list[DroneSpec], Geofence]:
    """
    Drone specs and geofence of a world, validated against the graph.

    :raises ConfigError: for a bad drone list or start list.
    """
    where = f"graph '{graph.name}' ({graph.source})"
    if not starts:
        starts = list(graph.agents[:len(names)] if names else graph.agents)
    if not names:
        names = [f'cf{i}' for i in range(len(starts))]
    if len(names) != len(starts):
        raise ConfigError(f'parameters drones ({len(names)}) and starts ({len(starts)}) must '
                          'have the same length')
    for name in names:
        if not name or not (name[0].isalpha() and all(c.isalnum() or c == '_' for c in name)):
            raise ConfigError(f'parameter drones: {name!r} is not a valid drone name (a letter, '
                              'then letters, digits or _)')
    if len(set(names)) != len(names):
        raise ConfigError(f'parameter drones: duplicate drone names in {names}')
    if len(set(starts)) != len(starts):
        dup = sorted({s for s in starts if starts.count(s) > 1})
        raise ConfigError(f'parameter starts: duplicate start node(s) {dup}')
    for name, start in zip(names, starts):
        if start not in graph.node:
            raise ConfigError(f'drone {name}: start node {start} is not a node of {where}')
        if not graph.node[start].start:
            raise ConfigError(f'drone {name}: node {start} of {where} is a location, not a '
                              f'start node (start nodes: {list(graph.agents)})')
    xs = [n.x for n in graph.nodes]
    ys = [n.y for n in graph.nodes]
    fence = Geofence((min(xs) - margin, max(xs) + margin), (min(ys) - margin, max(ys) + margin),
                     (0.0, ceiling))
    specs = [DroneSpec(name, graph.node[s].x, graph.node[s].y) for name, s in zip(names, starts)]
    return specs, fence


def _stamp(seconds: float) -> Time:
    sec = int(math.floor(seconds))
    return Time(sec=sec, nanosec=int(round((seconds - sec) * 1e9)) % 1_000_000_000)


class WorldNode(Node):
    """ROS wiring of a :class:`~astop_sim.physics.world.World`."""

    def __init__(self, **kwargs: Any) -> None:  # noqa: ANN401
        super().__init__('world', **kwargs)
        self.p = p = declare_parameters(self, PARAMS)
        self.graph = load_graph(p['graph'])
        specs, fence = world_setup(self.graph, list(p['drones']), list(p['starts']),
                                   p['geofence_margin'], p['geofence_height'])
        self.fence = fence
        config = WorldConfig(physics_rate_hz=p['physics_rate'],
                             position_rate_hz=p['position_rate'], geofence=fence)
        try:
            self.world = World(config, specs)
        except PhysicsError as exc:
            raise ConfigError(str(exc)) from None
        self.names = list(self.world.names)
        self.rng = np.random.default_rng(p['seed'])
        self.lock = threading.Lock()
        self.pending: dict[int, tuple[tuple[float, float, float], float]] = {}
        self.pending_reset: list[list[int]] = []
        self.reset_done = threading.Condition(self.lock)
        self.rejected = [0] * len(self.names)
        self.pose_period = 1.0 / p['pose_rate']
        self.physics_dt = 1.0 / p['physics_rate']
        self.trails: list[list[Point]] = [[] for _ in self.names]
        self.last_touch: dict[tuple[str, ...], float] = {}

        self.clock_pub = self.create_publisher(Clock, '/clock', 10)
        self.poses_pub = self.create_publisher(NamedPoseArray, POSES_TOPIC, POSE_QOS)
        self.pose_pubs = [self.create_publisher(PoseStamped, drone_topic(n, 'pose'),
                                                ROBOT_POSE_QOS)
                          for n in self.names]
        self.contact_pub = self.create_publisher(Contact, CONTACTS_TOPIC, EVENT_QOS)
        self.marker_pub = self.create_publisher(MarkerArray, MARKERS_TOPIC, LATCHED_QOS)
        self.drone_marker_pub = self.create_publisher(MarkerArray, DRONE_MARKERS_TOPIC,
                                                      LATCHED_QOS)
        self.drone_markers = self._drone_markers()
        for i, name in enumerate(self.names):
            self.create_subscription(Position, drone_topic(name, 'cmd_position'),
                                     lambda msg, i=i: self.on_setpoint(i, msg), SETPOINT_QOS)
        self.create_service(ResetWorld, RESET_SERVICE, self.on_reset)
        self._add_scene_markers()
        self._pose_msgs = [PoseStamped() for _ in self.names]
        for m in self._pose_msgs:
            m.header.frame_id = FRAME_ID
        self._array = NamedPoseArray()
        self._array.header.frame_id = FRAME_ID
        self._array.poses = [NamedPose(name=n) for n in self.names]
        self.get_logger().info(
            f"world: graph '{self.graph.name}', drones "
            + ', '.join(f'{s.name}@({s.x:g}, {s.y:g})' for s in specs)
            + f", {p['physics_rate']:g} Hz physics, {p['pose_rate']:g} Hz poses, real-time "
            f"factor {p['real_time_factor']:g}")

    def destroy_node(self) -> None:
        """Close the physics client, then destroy the node."""
        self.world.close()
        super().destroy_node()

    # ------------------------------------------------------------------ callbacks (executor)
    def on_setpoint(self, index: int, msg: Position) -> None:
        """Store a drone's setpoint for the physics loop; reject bad ones with a warning."""
        position = (msg.x, msg.y, msg.z)
        reason = check_setpoint(position, msg.yaw, self.fence)
        if reason is not None:
            self.rejected[index] += 1
            self.get_logger().warning(
                f'{drone_topic(self.names[index], "cmd_position")}: setpoint rejected, '
                f'{reason}; holding the last valid setpoint', throttle_duration_sec=1.0)
            return
        with self.lock:
            self.pending[index] = (position, float(msg.yaw))

    def on_reset(self, request: ResetWorld.Request,
                 response: ResetWorld.Response) -> ResetWorld.Response:
        """Queue a reset for the physics loop and wait (bounded) until it is done."""
        names = list(request.drones) or self.names
        unknown = [n for n in names if n not in self.names]
        if unknown:
            response.success = False
            response.message = f'unknown drone(s) {unknown}; drones are {self.names}'
            return response
        indices = [self.names.index(n) for n in names]
        with self.lock:
            self.pending_reset.append(indices)
            for i in indices:
                self.pending.pop(i, None)
            done = self.reset_done.wait_for(lambda: indices not in self.pending_reset,
                                            timeout=5.0)
        response.success = bool(done)
        response.message = '' if done else 'the physics loop did not run within 5 s (wall)'
        return response

    # ------------------------------------------------------------------ physics loop (main)
    def _apply_commands(self) -> None:
        with self.lock:
            for indices in self.pending_reset:
                self.world.reset(indices)
                for i in indices:
                    self.trails[i] = []
            if self.pending_reset:
                self.pending_reset.clear()
                self.reset_done.notify_all()
            pending, self.pending = self.pending, {}
        for i, (position, yaw) in pending.items():
            self.world.set_setpoint(i, position, yaw)

    def _publish_frame(self) -> None:
        now = self.world.time
        stamp = _stamp(now)
        self.clock_pub.publish(Clock(clock=stamp))
        noise = self.p['mocap_noise']
        noise_rot = self.p['mocap_noise_rot']
        positions, quats = self.world.poses(noise, noise_rot, self.rng)
        self._array.header.stamp = stamp
        for i, (pos, q) in enumerate(zip(positions.tolist(), quats.tolist())):
            msg = self._pose_msgs[i]
            msg.header.stamp = stamp
            pose = msg.pose
            pose.position.x, pose.position.y, pose.position.z = pos
            o = pose.orientation
            o.x, o.y, o.z, o.w = q
            self._array.poses[i].pose = pose
            self.pose_pubs[i].publish(msg)
        self.poses_pub.publish(self._array)
        for event in self.world.pop_contacts():
            # One event per contact episode: a pair touching again within CONTACT_GAP of its
            # last touch (resting drones jitter in and out of contact) is the same contact.
            pair = tuple(sorted(event.names))
            last = self.last_touch.get(pair)
            self.last_touch[pair] = event.time
            if last is not None and event.time - last < CONTACT_GAP:
                continue
            contact = Contact()
            contact.header.stamp = _stamp(event.time)
            contact.header.frame_id = FRAME_ID
            contact.body_a, contact.body_b = event.names
            contact.position = Point(x=event.position[0], y=event.position[1],
                                     z=event.position[2])
            contact.normal_force = float(event.normal_force)
            self.contact_pub.publish(contact)

    def run(self) -> None:
        """Step physics and publish frames until ROS shuts down."""
        next_frame = 0.0
        next_marker = 0.0
        wall0, sim0 = time.monotonic(), self.world.time
        rtf_seen = None
        while rclpy.ok():
            rtf = float(self.p['real_time_factor'])
            if rtf != rtf_seen:
                wall0, sim0, rtf_seen = time.monotonic(), self.world.time, rtf
            self._apply_commands()
            steps = max(1, int(math.ceil((next_frame - self.world.time) / self.physics_dt
                                         - 1e-9)))
            self.world.step(steps)
            if self.world.time + 1e-12 >= next_frame:
                self._publish_frame()
                next_frame += self.pose_period
            rate = self.p['marker_rate']
            if rate > 0 and self.world.time >= next_marker:
                self._publish_drone_markers()
                next_marker = self.world.time + 1.0 / rate
            if rtf > 0:
                ahead = (self.world.time - sim0) / rtf - (time.monotonic() - wall0)
                if ahead > 0:
                    time.sleep(ahead)

    # ------------------------------------------------------------------ markers
    def _add_scene_markers(self) -> None:
        graph = self.graph
        values = graph.values
        low, high = float(values.min()), float(values.max())
        markers = []
        for e in graph.edges:
            a, b = graph.node[e.a], graph.node[e.b]
            markers.append(EdgeMarker((a.x, a.y), (b.x, b.y)))
        for v, value in zip(graph.locations, values):
            markers.append(LocationMarker(graph.node[v].x, graph.node[v].y,
                                          value_colour(float(value), low, high)))
        self.world.add_markers(markers)
        self.scene = MarkerArray()
        edges = Marker(ns='edges', id=0, type=Marker.LINE_LIST, action=Marker.ADD)
        edges.header.frame_id = FRAME_ID
        edges.scale.x = 0.02
        edges.color.r = edges.color.g = edges.color.b = 0.5
        edges.color.a = 1.0
        edges.pose.orientation.w = 1.0
        for e in graph.edges:
            for end in (e.a, e.b):
                edges.points.append(Point(x=graph.node[end].x, y=graph.node[end].y, z=0.0))
        self.scene.markers.append(edges)
        for node in graph.nodes:
            disc = Marker(ns='locations' if not node.start else 'starts', id=node.id,
                          type=Marker.CYLINDER, action=Marker.ADD)
            disc.header.frame_id = FRAME_ID
            disc.pose.position = Point(x=node.x, y=node.y, z=0.002)
            disc.pose.orientation.w = 1.0
            disc.scale.x = disc.scale.y = 0.2286
            disc.scale.z = 0.004
            r, g, b, a = (value_colour(node.value, low, high) if not node.start
                          else (0.3, 0.3, 0.3, 0.6))
            disc.color.r, disc.color.g, disc.color.b, disc.color.a = r, g, b, a
            label = Marker(ns='labels', id=node.id, type=Marker.TEXT_VIEW_FACING,
                           action=Marker.ADD)
            label.header.frame_id = FRAME_ID
            label.pose.position = Point(x=node.x, y=node.y, z=0.15)
            label.pose.orientation.w = 1.0
            label.scale.z = 0.1
            label.color.r = label.color.g = label.color.b = label.color.a = 1.0
            label.text = (f'{node.id}' if node.start else f'{node.id}: L={node.value:g}')
            self.scene.markers += [disc, label]
        self.marker_pub.publish(self.scene)

    def _drone_markers(self) -> MarkerArray:
        """Build the drone and trail markers once; frames only move them."""
        out = MarkerArray()
        for i in range(len(self.names)):
            r, g, b = DRONE_COLOURS[i % len(DRONE_COLOURS)]
            body = Marker(ns='drones', id=i, type=Marker.SPHERE, action=Marker.ADD)
            body.header.frame_id = FRAME_ID
            body.pose.orientation.w = 1.0
            body.scale.x = body.scale.y = 0.12
            body.scale.z = 0.04
            body.color.r, body.color.g, body.color.b, body.color.a = r, g, b, 1.0
            path = Marker(ns='trails', id=i, type=Marker.LINE_STRIP, action=Marker.ADD)
            path.header.frame_id = FRAME_ID
            path.pose.orientation.w = 1.0
            path.scale.x = 0.01
            path.color.r, path.color.g, path.color.b, path.color.a = r, g, b, 0.8
            out.markers += [body, path]
        return out

    def _publish_drone_markers(self) -> None:
        stamp = _stamp(self.world.time)
        for i, pos in enumerate(self.world.states().positions.tolist()):
            body, path = self.drone_markers.markers[2 * i:2 * i + 2]
            body.header.stamp = path.header.stamp = stamp
            p = body.pose.position
            p.x, p.y, p.z = pos
            trail = self.trails[i]
            if not trail or math.dist((trail[-1].x, trail[-1].y, trail[-1].z), pos) > 0.02:
                trail.append(Point(x=pos[0], y=pos[1], z=pos[2]))
                del trail[:-500]
            path.points = trail if len(trail) > 1 else trail * 2
        self.drone_marker_pub.publish(self.drone_markers)


def _spin(node: WorldNode) -> None:
    """Callbacks in a background executor thread; physics in this one."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def spin() -> None:
        try:
            executor.spin()
        except (ExternalShutdownException, RCLError, RuntimeError) as exc:
            if not is_shutdown_race(exc) and not isinstance(exc, ExternalShutdownException):
                raise

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    try:
        node.run()
    finally:
        executor.shutdown(timeout_sec=1.0)
        spinner.join(timeout=2.0)


def main(args: list[str] | None = None) -> int:
    """Entry point: run the world until shut down."""
    return node_main('world', WorldNode, _spin, args)


if __name__ == '__main__':
    sys.exit(main())
