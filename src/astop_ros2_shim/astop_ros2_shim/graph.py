"""
ROS graph access for the shim's topic and node verbs.

There is no ros2 daemon here: every command starts its own hidden node (``_ros2cli_<pid>``,
filtered out of ``ros2 node list`` like ros2cli's) and learns the graph through DDS
discovery, which takes a moment. Every wait for discovery is bounded (``--spin-time``).
"""

import argparse
import importlib
import os
import signal
import time
from types import TracebackType
from typing import Any, Callable, Optional, TypeVar

from astop_ros2_shim.cli import raise_terminated
import rclpy
from rclpy.exceptions import InvalidTopicNameException
from rclpy.executors import SingleThreadedExecutor
from rclpy.expand_topic_name import expand_topic_name
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
from rclpy.validate_full_topic_name import validate_full_topic_name

HIDDEN_NODE_PREFIX = '_'
ANNOUNCEMENT_PERIOD = 3.0
"""Fast DDS's default period, seconds, of participant announcements. A new participant (this
command's) learns of a running one only from that one's next announcement, so a complete view
of the graph can take this long plus endpoint discovery (measured: 0.05 to 2.7 s)."""
LIST_SPIN_TIME = ANNOUNCEMENT_PERIOD + 0.5
"""Seconds a list command collects the graph. ros2cli's direct node spins 0.5 s, but relies
on its daemon's long-lived view of the graph; without a daemon 0.5 s misses most nodes."""
WAIT_SPIN_TIME = 5.0
"""Upper bound, seconds, of a wait for one topic to be discovered (stops as soon as it is)."""
POLL_INTERVAL = 0.05

T = TypeVar('T')


def add_spin_time_argument(parser: argparse.ArgumentParser, default: float, what: str) -> None:
    """
    Add ``--spin-time`` and the accepted-but-unused ``--no-daemon`` of ros2cli.

    :param parser: the sub-verb's parser
    :param default: default seconds
    :param what: what the spin time bounds, for the help text
    """
    parser.add_argument(
        '--spin-time', type=non_negative_float, default=default, metavar='SECONDS',
        help=f'{what} (default: {default:g}; there is no daemon in this shim)')
    parser.add_argument('--no-daemon', action='store_true', help='Accepted for compatibility')


def non_negative_float(text: str) -> float:
    """
    Parse a command-line float that must be >= 0.

    :param text: the argument
    :returns: its value
    :raises argparse.ArgumentTypeError: for anything else
    """
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"'{text}' is not a non-negative number")
    return value


def domain_description() -> str:
    """Describe the discovery scope for messages, e.g. ``ROS_DOMAIN_ID=42``."""
    text = f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID') or '0'}"
    scope = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')
    return f'{text}, ROS_AUTOMATIC_DISCOVERY_RANGE={scope}' if scope else text


class DirectNode:
    """rclpy initialised with one hidden node; the context manager shuts both down."""

    def __init__(self, spin_time: float = 0.0) -> None:
        """
        Prepare the node.

        :param spin_time: seconds to let discovery run before ``__enter__`` returns
        """
        self.spin_time = spin_time
        self.node: Optional[Node] = None
        self.executor: Optional[SingleThreadedExecutor] = None

    def __enter__(self) -> 'DirectNode':
        """Initialise rclpy, create the node, wait ``spin_time``; return self."""
        # No rclpy signal handlers: they would shut the context down under the executor
        # (ExternalShutdownException). SIGINT raises KeyboardInterrupt, and SIGTERM
        # cli.Terminated, within 0.1 s (the executor's wait step), so that __exit__ destroys
        # the node; SIGINT also when a non-interactive shell started this command in the
        # background with SIGINT ignored. cli.main turns both into ros2cli's outcomes.
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, raise_terminated)
        rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(
            f'{HIDDEN_NODE_PREFIX}ros2cli_{os.getpid()}', namespace='/',
            start_parameter_services=False, enable_rosout=False)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        if self.spin_time > 0.0:
            self.spin_for(self.spin_time)
        return self

    def __exit__(self, exc_type: Optional[type], exc: Optional[BaseException],
                 traceback: Optional[TracebackType]) -> None:
        """Destroy the node and shut rclpy down (also after an error or Ctrl-C)."""
        if self.executor is not None:
            self.executor.shutdown(timeout_sec=0.0)
        if self.node is not None:
            self.node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()

    def spin_for(self, seconds: float) -> None:
        """
        Process callbacks for this long (or until rclpy shuts down).

        :param seconds: how long
        """
        deadline = time.monotonic() + seconds
        while rclpy.ok():
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                return
            self.executor.spin_once(timeout_sec=min(remaining, 0.1))

    def spin_until(self, done: Callable[[], bool], timeout: Optional[float]) -> None:
        """
        Process callbacks until ``done()`` is true, the timeout passes or rclpy shuts down.

        :param done: checked after every callback
        :param timeout: seconds, or None for no limit
        """
        deadline = None if timeout is None else time.monotonic() + timeout
        while rclpy.ok() and not done():
            step = 0.1
            if deadline is not None:
                step = min(step, deadline - time.monotonic())
                if step <= 0.0:
                    return
            self.executor.spin_once(timeout_sec=step)

    def wait_for(self, probe: Callable[[], Optional[T]], timeout: float) -> Optional[T]:
        """
        Poll the graph until ``probe()`` returns something other than None, bounded.

        :param probe: returns the awaited value, or None while it is not there yet
        :param timeout: seconds to wait at most
        :returns: the probe's first non-None value, or None after the timeout
        """
        deadline = time.monotonic() + timeout
        while rclpy.ok():
            value = probe()
            if value is not None or time.monotonic() >= deadline:
                return value
            self.spin_for(min(POLL_INTERVAL, max(0.0, deadline - time.monotonic())))
        return None


def get_topic_names_and_types(
        node: Node, include_hidden_topics: bool = False) -> list[tuple[str, list[str]]]:
    """
    Return the graph's topics and their types, sorted by name.

    :param node: a node of the graph
    :param include_hidden_topics: keep topics with a path segment starting with '_'
    :returns: (name, [type, ...]) pairs
    """
    return sorted(
        (name, types) for name, types in node.get_topic_names_and_types()
        if include_hidden_topics or not topic_or_service_is_hidden(name))


def expand_topic(node: Node, topic_name: str) -> str:
    """
    Return the fully qualified form of a topic name, as ros2cli resolves it.

    :param node: the shim's node (namespace '/')
    :param topic_name: name from the command line
    :returns: the expanded, validated name
    :raises RuntimeError: for an invalid topic name
    """
    try:
        expanded = expand_topic_name(topic_name, node.get_name(), node.get_namespace())
        validate_full_topic_name(expanded)
    except (ValueError, InvalidTopicNameException) as error:
        raise RuntimeError(f"Invalid topic name '{topic_name}': {error}")
    return expanded


def get_message_class(type_name: str) -> Any:
    """
    Import a message class from its type string, without rosidl_runtime_py.

    :param type_name: 'pkg/msg/Name' (or the short 'pkg/Name')
    :returns: the Python message class
    :raises ValueError: naming the type and what is wrong
    """
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts) or parts[1] != 'msg':
        raise ValueError(f"'{type_name}' is not a message type of the form 'pkg/msg/Name'")
    package, _, name = parts
    try:
        module = importlib.import_module(f'{package}.msg')
    except ImportError as error:
        raise ValueError(
            f"cannot import '{package}.msg' for '{type_name}' ({error}); is the package "
            'built and the workspace sourced?')
    message_class = getattr(module, name, None)
    if message_class is None or not hasattr(message_class, 'get_fields_and_field_types'):
        raise ValueError(f"'{package}.msg' has no message '{name}' (for '{type_name}')")
    return message_class
