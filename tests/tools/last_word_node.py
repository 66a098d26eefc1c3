"""
A publisher that speaks last: a burst on a new topic, then SIGINT to a recorder (test helper).

Usage: ``python last_word_node.py PID TOPIC COUNT``. Waits (bounded, 30 s) until TOPIC has a
subscriber, publishes COUNT std_msgs/String messages (reliable), waits until the subscriber
acknowledged them all, and at once sends SIGINT to PID: the recorder gets the signal while
those messages are still in its reorder window. Prints 'published COUNT' and exits 0.
"""

import os
import signal
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import String


def main() -> int:
    """Publish the burst and send the signal."""
    pid, topic, count = int(sys.argv[1]), sys.argv[2], int(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node('last_word')
    try:
        pub = node.create_publisher(String, topic, QoSProfile(
            depth=count, reliability=ReliabilityPolicy.RELIABLE))
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0:
            if time.monotonic() > deadline:
                print(f'no subscriber on {topic} within 30 s', file=sys.stderr)
                return 1
            time.sleep(0.01)
        for i in range(count):
            pub.publish(String(data=f'last word {i}'))
        if not pub.wait_for_all_acked(Duration(seconds=10.0)):
            print('not acknowledged within 10 s', file=sys.stderr)
            return 1
        os.kill(pid, signal.SIGINT)
        print(f'published {count}', flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
