"""``ros2 node list``, following ros2node's options and output."""

import argparse
import sys

from astop_ros2_shim.cli import add_sub_verbs, ArgumentParser, Result, run_sub_verb, SubVerb
from astop_ros2_shim.graph import (
    add_spin_time_argument, DirectNode, HIDDEN_NODE_PREFIX, LIST_SPIN_TIME)


def get_node_names(direct: DirectNode, include_hidden_nodes: bool = False) -> list[str]:
    """
    Return the fully qualified names of the graph's nodes, sorted, duplicates kept.

    :param direct: the shim's node
    :param include_hidden_nodes: keep nodes whose name starts with '_' (like the shim's own)
    :returns: names such as '/world' or '/cf1/drone'
    """
    names = []
    for name, namespace in direct.node.get_node_names_and_namespaces():
        if not name or (name.startswith(HIDDEN_NODE_PREFIX) and not include_hidden_nodes):
            continue
        names.append(namespace + ('' if namespace.endswith('/') else '/') + name)
    return sorted(names)


def _add_list_arguments(parser: ArgumentParser) -> None:
    add_spin_time_argument(parser, LIST_SPIN_TIME, 'Seconds to collect the graph')
    parser.add_argument(
        '-a', '--all', action='store_true', help='Display all nodes even hidden ones')
    parser.add_argument(
        '-c', '--count-nodes', action='store_true',
        help='Only display the number of nodes discovered')


def _list_main(args: argparse.Namespace) -> Result:
    with DirectNode(args.spin_time) as direct:
        names = get_node_names(direct, include_hidden_nodes=args.all)
    if args.count_nodes:
        print(len(names))
    elif names:
        print(*names, sep='\n')
    if len(set(names)) != len(names):
        print('WARNING: Be aware that there are nodes in the graph that share an exact name, '
              'which can have unintended side effects.', file=sys.stderr)
    return 0


SUB_VERBS = {
    'list': SubVerb('Output a list of available nodes', _add_list_arguments, _list_main),
}


def add_arguments(parser: ArgumentParser) -> None:
    """
    Add the node sub-verbs.

    :param parser: the ``ros2 node`` parser
    """
    add_sub_verbs(parser, SUB_VERBS)


def main(*, parser: ArgumentParser, args: argparse.Namespace) -> Result:
    """
    Run the selected node sub-verb.

    :param parser: the ``ros2 node`` parser
    :param args: the parsed arguments
    :returns: the sub-verb's result
    """
    return run_sub_verb(parser, args)
