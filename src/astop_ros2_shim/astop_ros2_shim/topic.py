"""``ros2 topic list|echo|hz``, following ros2topic's options, output and messages."""

import argparse
import copy
import math
import sys
import time
from typing import Any, Optional

from astop_ros2_shim.cli import add_sub_verbs, ArgumentParser, Result, run_sub_verb, SubVerb
from astop_ros2_shim.graph import (
    add_spin_time_argument, ANNOUNCEMENT_PERIOD, DirectNode, domain_description, expand_topic,
    get_message_class, get_topic_names_and_types, LIST_SPIN_TIME, non_negative_float,
    WAIT_SPIN_TIME)
from astop_ros2_shim.message_format import message_to_csv, message_to_yaml
import rclpy
from rclpy.qos import (
    DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSPresetProfiles, QoSProfile,
    ReliabilityPolicy)

DEFAULT_TRUNCATE_LENGTH = 128
DEFAULT_WINDOW_SIZE = 10000
QUIET_WAIT = ANNOUNCEMENT_PERIOD + 0.5
"""Seconds of discovery before echo and hz warn that the topic is not published yet."""


# ---------------------------------------------------------------------------------------------
# ros2 topic list

def _add_list_arguments(parser: ArgumentParser) -> None:
    add_spin_time_argument(parser, LIST_SPIN_TIME, 'Seconds to collect the graph')
    parser.add_argument(
        '-t', '--show-types', action='store_true', help='Additionally show the topic type')
    parser.add_argument(
        '-c', '--count-topics', '--count', action='store_true',
        help='Only display the number of topics discovered')
    parser.add_argument(
        '--include-hidden-topics', '-a', '--all', action='store_true',
        help='Consider hidden topics as well')
    parser.add_argument(
        '-v', '--verbose', action='store_true', help='List full details about each topic')


def _list_main(args: argparse.Namespace) -> Result:
    with DirectNode(args.spin_time) as direct:
        node = direct.node
        topics = get_topic_names_and_types(node, args.include_hidden_topics)
        counts = {name: (node.count_publishers(name), node.count_subscribers(name))
                  for name, _ in topics} if args.verbose else {}
    if args.count_topics:
        print(len(topics))
    elif args.verbose:
        for index, label in enumerate(('publisher', 'subscriber')):
            print(('Published' if index == 0 else 'Subscribed') + ' topics:')
            for name, types in topics:
                count = counts[name][index]
                if count:
                    plural = 's' if count > 1 else ''
                    print(f" * {name} [{', '.join(types)}] {count} {label}{plural}")
            print()
    else:
        for name, types in topics:
            print(f"{name} [{', '.join(types)}]" if args.show_types else name)
    return 0


# ---------------------------------------------------------------------------------------------
# Shared by echo and hz: QoS options and the bounded wait for the topic's type

def _add_qos_arguments(parser: ArgumentParser, default_profile: str) -> None:
    parser.add_argument(
        '--qos-profile', choices=QoSPresetProfiles.short_keys(), default=default_profile,
        help=f'Quality of service preset profile to subscribe with (default: {default_profile})')
    parser.add_argument(
        '--qos-depth', metavar='N', type=int,
        help='Queue size setting to subscribe with (overrides depth value of --qos-profile)')
    parser.add_argument(
        '--qos-history', choices=HistoryPolicy.short_keys(),
        help='History of samples setting to subscribe with (overrides --qos-profile)')
    parser.add_argument(
        '--qos-reliability', choices=ReliabilityPolicy.short_keys(),
        help='Reliability setting to subscribe with (overrides --qos-profile; default: '
             'compatible with the running publishers)')
    parser.add_argument(
        '--qos-durability', choices=DurabilityPolicy.short_keys(),
        help='Durability setting to subscribe with (overrides --qos-profile; default: '
             'compatible with the running publishers)')
    parser.add_argument(
        '--qos-liveliness', choices=LivelinessPolicy.short_keys(),
        help='Liveliness setting to subscribe with (overrides --qos-profile)')
    parser.add_argument(
        '--qos-liveliness-lease-duration-seconds', type=float, metavar='SECONDS',
        help='Liveliness lease duration to subscribe with (overrides --qos-profile)')


def _qos_overridden(args: argparse.Namespace) -> bool:
    return any(getattr(args, key) is not None for key in (
        'qos_reliability', 'qos_durability', 'qos_depth', 'qos_history', 'qos_liveliness',
        'qos_liveliness_lease_duration_seconds'))


def _qos_from_args(args: argparse.Namespace) -> QoSProfile:
    """Return the preset profile with the command line's overrides (ros2topic's rules)."""
    from rclpy.duration import Duration
    profile = copy.copy(QoSPresetProfiles.get_from_short_key(args.qos_profile))
    if args.qos_history:
        profile.history = HistoryPolicy.get_from_short_key(args.qos_history)
    if args.qos_durability:
        profile.durability = DurabilityPolicy.get_from_short_key(args.qos_durability)
    if args.qos_reliability:
        profile.reliability = ReliabilityPolicy.get_from_short_key(args.qos_reliability)
    if args.qos_liveliness:
        profile.liveliness = LivelinessPolicy.get_from_short_key(args.qos_liveliness)
    lease = args.qos_liveliness_lease_duration_seconds
    if lease is not None and lease >= 0:
        profile.liveliness_lease_duration = Duration(seconds=lease)
    if args.qos_depth is not None and args.qos_depth >= 0:
        profile.depth = args.qos_depth
    elif profile.durability == DurabilityPolicy.TRANSIENT_LOCAL and profile.depth == 0:
        profile.depth = 1
    return profile


def _choose_qos(direct: DirectNode, topic: str, args: argparse.Namespace) -> QoSProfile:
    """Return the subscription QoS: the overrides, or one compatible with all publishers."""
    if _qos_overridden(args):
        return _qos_from_args(args)
    profile = copy.copy(QoSPresetProfiles.get_from_short_key(args.qos_profile))
    publishers = direct.node.get_publishers_info_by_topic(topic)
    if not publishers:
        return profile
    reliable = sum(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers)
    if reliable == len(publishers):
        profile.reliability = ReliabilityPolicy.RELIABLE
    else:
        if reliable:
            print('Some, but not all, publishers are offering QoSReliabilityPolicy.RELIABLE. '
                  'Falling back to QoSReliabilityPolicy.BEST_EFFORT as it will connect to all '
                  'publishers')
        profile.reliability = ReliabilityPolicy.BEST_EFFORT
    latched = sum(
        p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publishers)
    if latched == len(publishers):
        profile.durability = DurabilityPolicy.TRANSIENT_LOCAL
    else:
        if latched:
            print('Some, but not all, publishers are offering '
                  'QoSDurabilityPolicy.TRANSIENT_LOCAL. Falling back to '
                  'QoSDurabilityPolicy.VOLATILE as it will connect to all publishers')
        profile.durability = DurabilityPolicy.VOLATILE
    return profile


def _resolve_topic(direct: DirectNode, topic_name: str, message_type: Optional[str],
                   wait: float) -> tuple[str, Any]:
    """
    Wait (bounded) for the topic to be published; return its full name and message class.

    The wait ends as soon as a publisher is discovered. With ``message_type`` given, a
    missing publisher is no error: the subscription then waits for one, as ros2cli's does.

    :param direct: the shim's node
    :param topic_name: topic from the command line
    :param message_type: type from the command line, or None to take it from the graph
    :param wait: seconds to wait for a publisher to be discovered
    :returns: (expanded topic name, message class)
    :raises RuntimeError: naming the topic and what was waited for
    """
    topic = expand_topic(direct.node, topic_name)

    def types_on_graph() -> Optional[list[str]]:
        if direct.node.count_publishers(topic) == 0:
            return None
        for name, types in direct.node.get_topic_names_and_types():
            if name == topic:
                return types
        return None

    message_class = None
    if message_type is not None:
        try:
            message_class = get_message_class(message_type)
        except ValueError as error:
            raise RuntimeError(f'The passed message type is invalid: {error}')
    # Discovery takes a moment (graph.ANNOUNCEMENT_PERIOD): warn only when it takes longer.
    # With the type given, a publisher is awaited only to match its QoS.
    types = direct.wait_for(types_on_graph, min(wait, QUIET_WAIT))
    if types is None and wait > QUIET_WAIT:
        if message_class is None:
            print(f'WARNING: topic [{topic_name}] does not appear to be published yet; '
                  f'waiting up to {wait:g} s for a publisher to be discovered', file=sys.stderr)
        types = direct.wait_for(types_on_graph, wait - QUIET_WAIT)
    if message_class is not None:
        return topic, message_class
    if types is None:
        raise RuntimeError(
            f"Could not determine the type for the passed topic '{topic}': no publisher was "
            f'discovered within {wait:g} s ({domain_description()}); pass the type, or a '
            'longer --spin-time')
    if len(types) > 1:
        raise RuntimeError(
            f"Cannot echo topic '{topic_name}', as it contains more than one type: "
            f"[{', '.join(types)}]")
    try:
        return topic, get_message_class(types[0])
    except ValueError as error:
        raise RuntimeError(f"The message type '{types[0]}' is invalid: {error}")


# ---------------------------------------------------------------------------------------------
# ros2 topic echo

def _add_echo_arguments(parser: ArgumentParser) -> None:
    add_spin_time_argument(
        parser, WAIT_SPIN_TIME,
        'Longest wait, seconds, for a publisher of the topic to be discovered')
    parser.add_argument(
        'topic_name', help="Name of the ROS topic to listen to (e.g. '/chatter')")
    parser.add_argument(
        'message_type', nargs='?',
        help="Type of the ROS message (e.g. 'std_msgs/msg/String'); default: from the graph")
    _add_qos_arguments(parser, 'sensor_data')
    parser.add_argument(
        '--csv', action='store_true',
        help='Output all recursive fields separated by commas (e.g. for plotting)')
    parser.add_argument(
        '--field', help="Echo a selected field of a message; use '.' to select sub-fields "
                        "(e.g. 'pose.position')")
    parser.add_argument(
        '--full-length', '-f', action='store_true',
        help='Output all elements for arrays, bytes, and strings longer than '
             "'--truncate-length' (by default they are cut there with '...')")
    parser.add_argument(
        '--truncate-length', '-l', type=int, default=DEFAULT_TRUNCATE_LENGTH, metavar='N',
        help=f'The length to truncate arrays, bytes, and string to '
             f'(default: {DEFAULT_TRUNCATE_LENGTH})')
    parser.add_argument(
        '--no-arr', action='store_true', help="Don't print array fields of messages")
    parser.add_argument(
        '--no-str', action='store_true', help="Don't print string fields of messages")
    parser.add_argument(
        '--flow-style', action='store_true', help='Print sequences in flow style')
    parser.add_argument(
        '--no-lost-messages', action='store_true', help="Don't report when a message is lost")
    parser.add_argument(
        '--raw', action='store_true', help='Echo the raw binary representation')
    parser.add_argument(
        '--once', action='store_true', help='Print the first message received and then exit.')
    parser.add_argument(
        '--timeout', type=non_negative_float, metavar='SECONDS',
        help='Stop after this many seconds of listening (exit code 0)')


def _select_field(msg: Any, field: Optional[list[str]], spelled: str) -> Any:
    for name in field or []:
        try:
            msg = getattr(msg, name)
        except AttributeError as error:
            raise RuntimeError(f"Invalid field '{spelled}': {error}")
    return msg


def _echo_main(args: argparse.Namespace) -> Result:
    if args.truncate_length < 0:
        return 'The truncate length must be a non-negative integer'
    field = None
    if args.field is not None:
        field = [part for part in args.field.split('.') if part]
        if not field:
            return f"Invalid field value '{args.field}'"
    truncate_length = None if args.full_length else args.truncate_length
    received = 0

    def on_message(msg: Any) -> None:
        nonlocal received
        if args.once and received:
            return
        received += 1
        value = _select_field(msg, field, args.field)
        if isinstance(value, bytes) or not hasattr(value, 'get_fields_and_field_types'):
            print(value, end='\n---\n', flush=True)
        elif args.csv:
            print(message_to_csv(value, truncate_length=truncate_length, no_arr=args.no_arr,
                                 no_str=args.no_str), flush=True)
        else:
            print(message_to_yaml(value, truncate_length=truncate_length, no_arr=args.no_arr,
                                  no_str=args.no_str, flow_style=args.flow_style),
                  end='---\n', flush=True)

    with DirectNode() as direct:
        topic, message_class = _resolve_topic(
            direct, args.topic_name, args.message_type, args.spin_time)
        qos = _choose_qos(direct, topic, args)
        _subscribe(direct, topic, message_class, on_message, qos, not args.no_lost_messages,
                   args.raw)
        direct.spin_until(lambda: args.once and received > 0, args.timeout)
    return 0


def _on_message_lost(status: Any) -> None:
    print(f'A message was lost!!!\n\ttotal count change:{status.total_count_change}'
          f'\n\ttotal count: {status.total_count}', end='---\n', flush=True)


def _subscribe(direct: DirectNode, topic: str, message_class: Any, callback: Any,
               qos: QoSProfile, report_lost: bool, raw: bool) -> None:
    from rclpy.event_handler import SubscriptionEventCallbacks, UnsupportedEventTypeError
    events = SubscriptionEventCallbacks(message_lost=_on_message_lost) if report_lost else None
    try:
        direct.node.create_subscription(
            message_class, topic, callback, qos, event_callbacks=events, raw=raw)
    except UnsupportedEventTypeError:
        direct.node.create_subscription(message_class, topic, callback, qos, raw=raw)


# ---------------------------------------------------------------------------------------------
# ros2 topic hz

def _add_hz_arguments(parser: ArgumentParser) -> None:
    add_spin_time_argument(
        parser, WAIT_SPIN_TIME,
        'Longest wait, seconds, for a publisher of the topic to be discovered')
    parser.add_argument(
        'topic_name', help="Name of the ROS topic to listen to (e.g. '/chatter')")
    parser.add_argument(
        '--window', '-w', type=int, default=DEFAULT_WINDOW_SIZE, metavar='WINDOW',
        help=f'Window size, in # of messages, for calculating rate '
             f'(default: {DEFAULT_WINDOW_SIZE})')
    parser.add_argument(
        '--wall-time', action='store_true',
        help='Accepted for compatibility: the shim always uses the steady wall clock')


def _hz_main(args: argparse.Namespace) -> Result:
    if args.window < 1:
        return 'The window size must be a positive integer'
    deltas: list[float] = []
    last: Optional[float] = None
    received = 0
    printed = 0

    def on_message(_: bytes) -> None:
        nonlocal last, received
        now = time.monotonic()
        if last is not None:
            deltas.append(now - last)
            if len(deltas) > args.window:
                del deltas[0]
        last = now
        received += 1

    def print_rate() -> None:
        nonlocal printed
        if not deltas or received == printed:
            return
        printed = received
        mean = sum(deltas) / len(deltas)
        std_dev = math.sqrt(sum((d - mean) ** 2 for d in deltas) / len(deltas))
        rate = 1.0 / mean if mean > 0.0 else 0.0
        print(f'average rate: {rate:.3f}\n\tmin: {min(deltas):.3f}s max: {max(deltas):.3f}s '
              f'std dev: {std_dev:.5f}s window: {len(deltas)}', flush=True)

    with DirectNode() as direct:
        topic, message_class = _resolve_topic(direct, args.topic_name, None, args.spin_time)
        direct.node.create_subscription(
            message_class, topic, on_message, QoSPresetProfiles.SENSOR_DATA.value, raw=True)
        direct.node.create_timer(1.0, print_rate)
        direct.spin_until(lambda: not rclpy.ok(), None)
    return 0


SUB_VERBS = {
    'echo': SubVerb('Output messages from a topic', _add_echo_arguments, _echo_main),
    'hz': SubVerb('Print the average publishing rate to screen', _add_hz_arguments, _hz_main),
    'list': SubVerb('Output a list of available topics', _add_list_arguments, _list_main),
}


def add_arguments(parser: ArgumentParser) -> None:
    """
    Add the topic sub-verbs.

    :param parser: the ``ros2 topic`` parser
    """
    add_sub_verbs(parser, SUB_VERBS)


def main(*, parser: ArgumentParser, args: argparse.Namespace) -> Result:
    """
    Run the selected topic sub-verb.

    :param parser: the ``ros2 topic`` parser
    :param args: the parsed arguments
    :returns: the sub-verb's result
    """
    return run_sub_verb(parser, args)
