"""The world rejects NaN and out-of-geofence setpoints and holds the last valid one."""

import math
import threading
import time

from astop_policy.rosutil import ROBOT_POSE_QOS, SETPOINT_QOS
from crazyflie_interfaces.msg import Position
from geometry_msgs.msg import PoseStamped
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor

pytestmark = pytest.mark.integration


class _Pilot:
    """A test-side node that streams setpoints to cf0 and watches its pose."""

    def __init__(self, domain_id: int) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('pilot', context=self.context)
        self.pub = self.node.create_publisher(Position, '/cf0/cmd_position', SETPOINT_QOS)
        self.pose = None
        self.node.create_subscription(PoseStamped, '/cf0/pose', self._on_pose, ROBOT_POSE_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _on_pose(self, msg: PoseStamped) -> None:
        self.pose = msg.pose.position

    def send(self, x: float, y: float, z: float, seconds: float) -> None:
        """Stream one setpoint at 20 Hz (wall) for ``seconds``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.pub.publish(Position(x=x, y=y, z=z, yaw=0.0))
            time.sleep(0.05)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self.thread.join(timeout=2.0)


def test_nan_and_out_of_geofence_setpoints_are_rejected(session):
    # Without the commander watchdog: rejected setpoints are no setpoints, and with it the
    # drone would level off after 0.5 s of them (tests/integration/test_server.py).
    session.world('fig3', rtf=1.0, commander_watchdog=False)
    pilot = _Pilot(session.domain_id)
    try:
        deadline = time.monotonic() + 30
        while pilot.pose is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert pilot.pose is not None, 'no /cf0/pose within 30 s\n' + session.logs()
        # cf0 starts at node 0, (0, 0): climb to 0.6 m there.
        pilot.send(0.0, 0.0, 0.6, 4.0)
        assert pilot.pose.z == pytest.approx(0.6, abs=0.05), session.logs()
        pilot.send(math.nan, 0.0, 0.6, 1.0)
        pilot.send(0.0, 0.0, 50.0, 1.0)
        pilot.send(40.0, 0.0, 0.6, 1.0)
        p = pilot.pose
        assert (p.x, p.y) == pytest.approx((0.0, 0.0), abs=0.05)
        assert p.z == pytest.approx(0.6, abs=0.05)
        log = session.group.log('world')
        assert '/cf0/cmd_position: setpoint rejected, not finite' in log
        assert 'outside the geofence: z = 50 not in' in log
        assert 'holding the last valid setpoint' in log
    finally:
        pilot.close()
