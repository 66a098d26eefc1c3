"""
``ros2 run astop_policy drone``: one drone flying the choice of its offline policy.

The node loads its policy file(s) at start-up, validated against the graph, and refuses to
start on a graph whose fingerprint differs from a policy's. It subscribes to the trial
announcements (/trial) and to its own pose (/<drone>/pose), and publishes only its own
setpoints (/<drone>/cmd_position) and decision (/<drone>/decision). It never reads another
drone's topics: it coordinates with nobody, by design (zero-shot coordination).

On a Trial that lists it, it publishes its Decision (the location its policy chose for its
seat and the graph path to it), takes off to its cruise height, flies the path's waypoints
within its speed limit, and lands (or hovers) on the goal.
"""

from __future__ import annotations

import math
import sys

from astop_interfaces.msg import Decision, Trial
from astop_policy.core.errors import AstopError
from astop_policy.core.game import LocationGame
from astop_policy.core.graph import load_graph
from astop_policy.core.policy import load_policy, Policy
from astop_policy.flight import FlightConfig, FlightPlan, ON_GOAL
from astop_policy.rosutil import (declare_parameters, drone_topic, FRAME_ID, LATCHED_QOS,
                                  node_main, Param, ROBOT_POSE_QOS, SETPOINT_QOS,
                                  TRIAL_TOPIC)
from crazyflie_interfaces.msg import Position
from geometry_msgs.msg import Point, PoseStamped
from rclpy.node import Node


def _name_ok(value: str) -> str | None:
    if value and not all(c.isalnum() or c == '_' for c in value):
        return f'{value!r} is not a valid topic name component (letters, digits, _)'
    return None


PARAMS = (
    Param('drone', '', 'Drone name; its topics are /<drone>/... (default: the last part of the '
          'node namespace, else the node name)',
          read_only=True, check=_name_ok),
    Param('seat', 0, 'Seat of the joint action this drone plays (index into the graph '
          'agents list; it starts at that start node)', read_only=True, low=0, high=63),
    Param('policy_file', '', 'Policy file (JSON) to fly', read_only=True),
    Param('policy_files', [], 'More policy files; a Trial picks one by policy id',
          read_only=True),
    Param('graph', '', "Graph file or shipped graph name (default: the policies' graph)",
          read_only=True),
    Param('height', 1.0, 'Cruise height, m', low=0.2, high=3.0),
    Param('speed', 0.8, 'Setpoint speed along the path, m/s', low=0.05, high=1.0),
    Param('vertical_speed', 0.5, 'Setpoint speed of take-off and landing, m/s', low=0.05,
          high=1.0),
    Param('on_goal', 'land', "On the goal: 'land' or 'hover'",
          check=lambda v: None if v in ON_GOAL else f'must be one of {ON_GOAL}, got {v!r}'),
    Param('setpoint_rate', 20.0, 'Setpoint stream rate, Hz of sim time', low=1.0, high=200.0),
)


class DroneNode(Node):
    """A drone that plays one seat with a policy loaded offline."""

    def __init__(self, **kwargs) -> None:  # noqa: ANN003
        super().__init__('drone', **kwargs)
        p = declare_parameters(self, PARAMS)
        namespace = self.get_namespace().strip('/').split('/')[-1]
        self.drone = p['drone'] or namespace or self.get_name()
        self.seat = int(p['seat'])
        files = ([p['policy_file']] if p['policy_file'] else []) + list(p['policy_files'])
        if not files:
            raise AstopError('parameter policy_file: no policy file given')
        first = load_policy(files[0])
        self.graph = load_graph(p['graph'] or first.game_name)
        game = LocationGame(self.graph)
        self.policies: dict[str, Policy] = {}
        for f in files:
            policy = load_policy(f, game)
            if policy.n_seats <= self.seat:
                raise AstopError(f'{f}: policy {policy.policy_id} has {policy.n_seats} seats; '
                                 f'this drone plays seat {self.seat}')
            self.policies[policy.policy_id] = policy
        self.setpoints = self.create_publisher(Position, drone_topic(self.drone, 'cmd_position'),
                                               SETPOINT_QOS)
        self.decisions = self.create_publisher(Decision, drone_topic(self.drone, 'decision'),
                                               LATCHED_QOS)
        self.create_subscription(Trial, TRIAL_TOPIC, self.on_trial, LATCHED_QOS)
        self.create_subscription(PoseStamped, drone_topic(self.drone, 'pose'), self.on_pose,
                                 ROBOT_POSE_QOS)
        self.position: tuple[float, float, float] | None = None
        self.plan: FlightPlan | None = None
        self.trial_id: int | None = None
        self.last_tick: float | None = None
        self.deadline = 0.0
        self.timer = self.create_timer(1.0 / p['setpoint_rate'], self.on_tick)
        self.get_logger().info(
            f"drone {self.drone}, seat {self.seat}, graph '{self.graph.name}' "
            f'({self.graph.fingerprint[:12]}), policies: {", ".join(self.policies)}')

    def _param(self, name: str):  # noqa: ANN202
        return self.get_parameter(name).value

    def on_pose(self, msg: PoseStamped) -> None:
        """Keep the latest measured position (world frame, m)."""
        p = msg.pose.position
        self.position = (p.x, p.y, p.z)

    def on_trial(self, msg: Trial) -> None:
        """Decide and start flying when a new trial lists this drone."""
        if msg.trial_id == self.trial_id:
            return
        self.trial_id = msg.trial_id
        self.plan = None
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.deadline = stamp + msg.timeout if msg.timeout > 0 else math.inf
        if self.drone not in msg.drones:
            self.get_logger().info(f'trial {msg.trial_id}: not taking part')
            return
        i = list(msg.drones).index(self.drone)
        log = self.get_logger()
        if msg.graph_fingerprint != self.graph.fingerprint:
            log.error(f'trial {msg.trial_id} is on graph {msg.graph_fingerprint[:12]}, but this '
                      f'drone flies {self.graph.name} ({self.graph.fingerprint[:12]}); not '
                      'flying')
            return
        if i >= len(msg.seats) or msg.seats[i] != self.seat:
            log.error(f'trial {msg.trial_id} puts {self.drone} in seat '
                      f'{msg.seats[i] if i < len(msg.seats) else "?"}, but it starts in seat '
                      f'{self.seat}; not flying')
            return
        wanted = msg.policy_ids[i] if i < len(msg.policy_ids) else ''
        if not wanted and len(self.policies) == 1:
            wanted = next(iter(self.policies))
        policy = self.policies.get(wanted)
        if policy is None:
            log.error(f'trial {msg.trial_id} asks for policy {wanted!r}, which this drone has '
                      f'not loaded ({", ".join(self.policies)}); not flying')
            return
        choice = policy.choice(self.seat)
        height = float(self._param('height'))
        decision = Decision()
        decision.header.stamp = self.get_clock().now().to_msg()
        decision.header.frame_id = FRAME_ID
        decision.trial_id = msg.trial_id
        decision.drone = self.drone
        decision.algorithm = policy.algorithm
        decision.policy_id = policy.policy_id
        decision.seat = self.seat
        decision.location = choice.location
        decision.path = list(choice.path)
        decision.waypoints = [Point(x=self.graph.node[v].x, y=self.graph.node[v].y, z=height)
                              for v in choice.path]
        self.decisions.publish(decision)
        config = FlightConfig(height=height, speed=float(self._param('speed')),
                              vertical_speed=float(self._param('vertical_speed')),
                              on_goal=str(self._param('on_goal')))
        # Fly from the seat's start node, where the world put the drone for the trial: the
        # latest pose may still be where the previous trial ended.
        start = self.graph.node[choice.path[0]]
        waypoints = [(self.graph.node[v].x, self.graph.node[v].y) for v in choice.path[1:]]
        self.plan = FlightPlan((start.x, start.y), waypoints, config)
        self.position = None
        self.last_tick = None
        log.info(f'trial {msg.trial_id}: {policy.algorithm} policy {policy.policy_id} picks '
                 f'location {choice.location} for seat {self.seat}, path {list(choice.path)}')

    def on_tick(self) -> None:
        """Stream the next setpoint of the plan (stops once the plan is done)."""
        if self.plan is None:
            return
        now = self.get_clock().now().nanoseconds * 1e-9
        if now > self.deadline:
            self.get_logger().warning(f'trial {self.trial_id}: timed out in phase '
                                      f'{self.plan.phase()}; holding the last setpoint')
            self.plan = None
            return
        dt = 0.0 if self.last_tick is None else now - self.last_tick
        self.last_tick = now
        x, y, z = self.plan.advance(dt, self.position)
        msg = Position()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = FRAME_ID
        msg.x, msg.y, msg.z, msg.yaw = float(x), float(y), float(z), 0.0
        self.setpoints.publish(msg)
        if self.plan.done:
            self.get_logger().info(f'trial {self.trial_id}: {self.plan.config.on_goal} on goal')
            self.plan = None


def main(args: list[str] | None = None) -> int:
    """Entry point: run one drone node until shut down."""
    return node_main('drone', DroneNode, args=args)


if __name__ == '__main__':
    sys.exit(main())
