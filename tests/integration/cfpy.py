"""
A crazyflie_py-shaped client: only rclpy calls, in the order crazyflie_py makes them.

crazyflie_py (Crazyswarm2's Python API, ``from crazyflie_py import Crazyswarm``) is not on
PyPI, so the tests cannot import it. This client does what its ``CrazyflieServer`` and
``Crazyflie`` constructors and commands do on the wire (IMRCLab/crazyswarm2,
crazyflie_py/crazyflie_py/crazyflie.py), with bounded waits where crazyflie_py waits forever:

1. wait for ``all/emergency``, ``all/takeoff``, ``all/land``, ``all/go_to``,
   ``all/start_trajectory`` and ``/crazyflie_server/set_parameters``;
2. publish ``all/cmd_full_state`` (depth 1);
3. find the robots from the services of type StartTrajectory (``/<name>/start_trajectory``);
4. ``list_parameters`` (recursive) of ``/crazyflie_server``, keep the names with ``.params.``,
   ``describe_parameters`` them;
5. per robot: clients emergency, takeoff, land, go_to, upload_trajectory, start_trajectory,
   notify_setpoints_stop (each waited for), arm; subscriptions ``status`` and ``pose``
   (depth 10); ``get_parameters`` of ``robots.<name>.initial_position`` (an integer or double
   array) and ``robots.<name>.uri`` (a string whose last two characters are hex digits);
   publishers ``cmd_full_state``, ``cmd_position``, ``cmd_hover`` (depth 1).

Commands are fire-and-forget ``call_async`` as in crazyflie_py (upload_trajectory waits for its
answer; the others return their future, so that a test can time a move from the server's
answer), and the time helper sleeps on ROS time (sim time with ``use_sim_time``),
spinning meanwhile.
"""

from __future__ import annotations

import math
import time
from typing import Sequence

from builtin_interfaces.msg import Duration
from crazyflie_interfaces.msg import FullState, Hover, Position, Status, TrajectoryPolynomialPiece
from crazyflie_interfaces.srv import (Arm, GoTo, Land, NotifySetpointsStop, StartTrajectory,
                                      Takeoff, UploadTrajectory)
from geometry_msgs.msg import Point, PoseStamped
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Empty

WAIT = 30.0


def _duration(seconds: float) -> Duration:
    return rclpy.duration.Duration(seconds=seconds).to_msg()


class Robot:
    """One robot, as crazyflie_py's ``Crazyflie``."""

    def __init__(self, api: 'CrazyflieAPI', name: str) -> None:
        node = api.node
        self.api, self.name = api, name
        prefix = f'/{name}/'
        self.clients = {}
        for kind, srv in (('emergency', Empty), ('takeoff', Takeoff), ('land', Land),
                          ('go_to', GoTo), ('upload_trajectory', UploadTrajectory),
                          ('start_trajectory', StartTrajectory),
                          ('notify_setpoints_stop', NotifySetpointsStop)):
            self.clients[kind] = node.create_client(srv, prefix + kind)
            api.wait_service(self.clients[kind])
        self.clients['arm'] = node.create_client(Arm, prefix + 'arm')
        api.wait_service(api.set_params)
        self.status: Status | None = None
        self.pose: PoseStamped | None = None
        node.create_subscription(Status, prefix + 'status', self._on_status, 10)
        node.create_subscription(PoseStamped, prefix + 'pose', self._on_pose, 10)
        get = node.create_client(GetParameters, '/crazyflie_server/get_parameters')
        api.wait_service(get)
        reply = api.call(get, GetParameters.Request(
            names=[f'robots.{name}.initial_position', f'robots.{name}.uri']))
        position, uri = reply.values
        if position.type == ParameterType.PARAMETER_INTEGER_ARRAY:
            self.initial_position = [float(v) for v in position.integer_array_value]
        elif position.type == ParameterType.PARAMETER_DOUBLE_ARRAY:
            self.initial_position = list(position.double_array_value)
        else:
            raise AssertionError(f'robots.{name}.initial_position is not a number array')
        self.uri = uri.string_value
        self.id = int(self.uri[-2:], 16)
        self.cmd_full_state = node.create_publisher(FullState, prefix + 'cmd_full_state', 1)
        self.cmd_position_pub = node.create_publisher(Position, prefix + 'cmd_position', 1)
        self.cmd_hover = node.create_publisher(Hover, prefix + 'cmd_hover', 1)

    def _on_status(self, msg: Status) -> None:
        self.status = msg

    def _on_pose(self, msg: PoseStamped) -> None:
        self.pose = msg

    def pose_time(self) -> float:
        """Return the stamp of the latest pose, s (-inf before the first)."""
        if self.pose is None:
            return -math.inf
        return self.pose.header.stamp.sec + self.pose.header.stamp.nanosec * 1e-9

    def status_time(self) -> float:
        """Return the stamp of the latest status, s (-inf before the first)."""
        if self.status is None:
            return -math.inf
        return self.status.header.stamp.sec + self.status.header.stamp.nanosec * 1e-9

    @property
    def position(self) -> tuple[float, float, float] | None:
        """Return the latest pose's position, m."""
        if self.pose is None:
            return None
        p = self.pose.pose.position
        return (p.x, p.y, p.z)

    def takeoff(self, height: float, duration: float, group_mask: int = 0):  # noqa: ANN201
        """Take off, as crazyflie_py's ``takeoff`` (targetHeight, duration, groupMask)."""
        return self.clients['takeoff'].call_async(Takeoff.Request(
            group_mask=group_mask, height=float(height), duration=_duration(duration)))

    def land(self, height: float, duration: float, group_mask: int = 0):  # noqa: ANN201
        """Land, as crazyflie_py's ``land`` (targetHeight, duration, groupMask)."""
        return self.clients['land'].call_async(Land.Request(
            group_mask=group_mask, height=float(height), duration=_duration(duration)))

    def go_to(self, goal: Sequence[float], yaw: float, duration: float, relative: bool = False,
              group_mask: int = 0):  # noqa: ANN201
        """As crazyflie_py's ``goTo(goal, yaw, duration, relative, groupMask)``."""
        return self.clients['go_to'].call_async(GoTo.Request(
            group_mask=group_mask, relative=relative,
            goal=Point(x=float(goal[0]), y=float(goal[1]), z=float(goal[2])), yaw=float(yaw),
            duration=_duration(duration)))

    def notify_setpoints_stop(self, remain_valid_millisecs: int = 100,
                              group_mask: int = 0):  # noqa: ANN201
        """As crazyflie_py's ``notifySetpointsStop``."""
        return self.clients['notify_setpoints_stop'].call_async(NotifySetpointsStop.Request(
            group_mask=group_mask, remain_valid_millisecs=remain_valid_millisecs))

    def emergency(self):  # noqa: ANN201
        """Stop the motors, as crazyflie_py's ``emergency``."""
        return self.clients['emergency'].call_async(Empty.Request())

    def arm(self, on: bool = True) -> None:
        """Arm or disarm, as crazyflie_py's ``arm``."""
        self.clients['arm'].call_async(Arm.Request(arm=on))

    def upload_trajectory(self, trajectory_id: int, piece_offset: int,
                          pieces: Sequence[tuple[float, list, list, list, list]]) -> None:
        """As crazyflie_py's ``uploadTrajectory``: (duration, x8, y8, z8, yaw8) per piece."""
        request = UploadTrajectory.Request(trajectory_id=trajectory_id,
                                           piece_offset=piece_offset)
        for duration, px, py, pz, pyaw in pieces:
            request.pieces.append(TrajectoryPolynomialPiece(
                poly_x=list(map(float, px)), poly_y=list(map(float, py)),
                poly_z=list(map(float, pz)), poly_yaw=list(map(float, pyaw)),
                duration=_duration(duration)))
        self.api.call(self.clients['upload_trajectory'], request)

    def start_trajectory(self, trajectory_id: int, timescale: float = 1.0,
                         reverse: bool = False, relative: bool = True,
                         group_mask: int = 0) -> None:
        """As crazyflie_py's ``startTrajectory``."""
        self.clients['start_trajectory'].call_async(StartTrajectory.Request(
            group_mask=group_mask, trajectory_id=trajectory_id, timescale=float(timescale),
            reversed=reverse, relative=relative))

    def cmd_position(self, pos: Sequence[float], yaw: float = 0.0) -> None:
        """As crazyflie_py's ``cmdPosition``."""
        msg = Position(x=float(pos[0]), y=float(pos[1]), z=float(pos[2]), yaw=float(yaw))
        msg.header.stamp = self.api.node.get_clock().now().to_msg()
        msg.header.frame_id = '/world'
        self.cmd_position_pub.publish(msg)

    def set_group_mask(self, mask: int) -> None:
        """As crazyflie_py's ``setGroupMask``: set ``<name>.params.hlCommander.groupmask``."""
        self.api.set_param(f'{self.name}.params.hlCommander.groupmask', mask)


class CrazyflieAPI:
    """The client node, as crazyflie_py's ``CrazyflieServer`` (``Crazyswarm().allcfs``)."""

    def __init__(self, domain_id: int, use_sim_time: bool = True) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node('CrazyflieAPI', context=self.context, parameter_overrides=[
            Parameter('use_sim_time', Parameter.Type.BOOL, use_sim_time)])
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        node = self.node
        self.all = {}
        for kind, srv in (('emergency', Empty), ('takeoff', Takeoff), ('land', Land),
                          ('go_to', GoTo), ('start_trajectory', StartTrajectory)):
            self.all[kind] = node.create_client(srv, f'all/{kind}')
            self.wait_service(self.all[kind])
        self.all['arm'] = node.create_client(Arm, 'all/arm')
        self.set_params = node.create_client(SetParameters, '/crazyflie_server/set_parameters')
        self.wait_service(self.set_params)
        self.cmd_full_state = node.create_publisher(FullState, 'all/cmd_full_state', 1)
        names = sorted(srv[1:-17] for srv, types in node.get_service_names_and_types()
                       if 'crazyflie_interfaces/srv/StartTrajectory' in types
                       and srv != '/all/start_trajectory')
        listing = node.create_client(ListParameters, '/crazyflie_server/list_parameters')
        self.wait_service(listing)
        listed = self.call(listing, ListParameters.Request(depth=ListParameters.Request.
                                                           DEPTH_RECURSIVE, prefixes=[]))
        self.param_names = [n for n in listed.result.names if '.params.' in n]
        describe = node.create_client(DescribeParameters,
                                      '/crazyflie_server/describe_parameters')
        self.wait_service(describe)
        described = self.call(describe, DescribeParameters.Request(names=self.param_names))
        self.param_types = {d.name: d.type for d in described.descriptors}
        self.robots = {name: Robot(self, name) for name in names}

    def wait_service(self, client) -> None:  # noqa: ANN001
        """Wait (bounded, unlike crazyflie_py) for a service."""
        if not client.wait_for_service(timeout_sec=WAIT):
            raise AssertionError(f'{client.srv_name} not served within {WAIT:g} s')

    def call(self, client, request):  # noqa: ANN001, ANN201
        """Call a service and spin until its answer (bounded)."""
        future = client.call_async(request)
        deadline = time.monotonic() + WAIT
        while not future.done():
            if time.monotonic() > deadline:
                raise AssertionError(f'{client.srv_name}: no answer within {WAIT:g} s')
            self.executor.spin_once(timeout_sec=0.05)
        return future.result()

    def set_param(self, name: str, value: int) -> list:
        """As crazyflie_py's ``setParam``: through /crazyflie_server/set_parameters."""
        kind = self.param_types[name]
        msg = ParameterMsg(name=name, value=ParameterValue(type=kind, integer_value=int(value)))
        return self.call(self.set_params, SetParameters.Request(parameters=[msg])).results

    def all_takeoff(self, height: float, duration: float, group_mask: int = 0):  # noqa: ANN201
        """As ``CrazyflieServer.takeoff``."""
        return self.all['takeoff'].call_async(Takeoff.Request(
            group_mask=group_mask, height=float(height), duration=_duration(duration)))

    def all_go_to(self, goal: Sequence[float], yaw: float, duration: float,
                  group_mask: int = 0) -> None:
        """As ``CrazyflieServer.goTo``: always relative."""
        self.all['go_to'].call_async(GoTo.Request(
            group_mask=group_mask, relative=True,
            goal=Point(x=float(goal[0]), y=float(goal[1]), z=float(goal[2])), yaw=float(yaw),
            duration=_duration(duration)))

    # --------------------------------------------------------------------- time helper
    def time(self) -> float:
        """Return the ROS time now (sim time with use_sim_time), s."""
        return self.node.get_clock().now().nanoseconds * 1e-9

    def sleep(self, duration: float, wall_limit: float = 120.0) -> None:
        """Sleep on ROS time, spinning, as crazyflie_py's TimeHelper (bounded in wall time)."""
        deadline = time.monotonic() + wall_limit
        while self.time() <= 0.0 and time.monotonic() < deadline:  # no /clock yet
            self.executor.spin_once(timeout_sec=0.05)
        end = self.time() + duration
        while self.time() < end:
            if time.monotonic() > deadline:
                raise AssertionError(f'{duration:g} s of ROS time did not pass within '
                                     f'{wall_limit:g} s of wall time')
            self.executor.spin_once(timeout_sec=0.01)

    def wait_until(self, predicate, sim_limit: float, what: str,  # noqa: ANN001
                   observed=None) -> float:  # noqa: ANN001
        """
        Spin until ``predicate()`` holds; return the ROS time it took (bounded).

        :param observed: returns the stamp (ROS time, s) of the state ``predicate`` looks at,
            e.g. the latest pose's: then the time is the server's, and a client that reads its
            topics late on a loaded machine does not miss a deadline the server met.
        """
        start = self.time()
        now = observed if observed is not None else self.time
        deadline = time.monotonic() + 120.0
        while not predicate():
            if now() - start > sim_limit or time.monotonic() > deadline:
                raise AssertionError(f'{what}: not within {sim_limit:g} s of ROS time')
            self.executor.spin_once(timeout_sec=0.01)
        return now() - start

    def close(self) -> None:
        """Destroy the node and shut its context down."""
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def near(robot: Robot, point: Sequence[float], tolerance: float = 0.05) -> bool:
    """Return whether the robot's latest pose is within ``tolerance`` of ``point``."""
    p = robot.position
    return p is not None and math.dist(p, point) <= tolerance
