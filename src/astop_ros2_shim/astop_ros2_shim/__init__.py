"""
A small ``ros2`` command for the PyPI-wheel setup, which has no ros2cli.

It implements ``ros2 run``, ``ros2 topic list|echo|hz`` and ``ros2 node list`` with ros2cli's
resolution rules, output formats and messages (see docs/ros2-shim.md). Verbs live in one
table, :data:`astop_ros2_shim.cli.VERBS`; each verb is a module with ``add_arguments`` and
``main``, imported only when its verb is used, so ``ros2 run`` never loads rclpy.

With a native ROS 2 install (/opt/ros/jazzy) the real ros2cli is used instead and this
package is not involved.
"""
