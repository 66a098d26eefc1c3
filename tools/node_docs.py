"""
Write docs/nodes.md: the parameters of every node, from their declarations.

Run after changing a node's parameters: ``./run exec python tools/node_docs.py``.
``tests/test_docs.py`` fails when docs/nodes.md is out of date.
"""

import importlib
import pathlib
import sys

NODES = (
    ('astop_sim', 'world', 'astop_sim.world.node'),
    ('astop_policy', 'drone', 'astop_policy.drone_node'),
    ('astop_sim', 'referee', 'astop_sim.referee.node'),
    ('astop_sim', 'recorder', 'astop_sim.bag.recorder'),
    ('astop_sim', 'viz', 'astop_sim.viz.node'),
)

HEADER = """# Nodes and their parameters

Generated from the parameter declarations by `tools/node_docs.py`; do not edit by hand.
Every parameter is declared with a typed default and a descriptor; values are validated at
start-up (a bad one stops the node with one line, exit code 2) and when set later (a bad one
is rejected with the reason). Read-only parameters are only read at start-up. Parameters can
also come from a YAML file: `--ros-args --params-file FILE` (see
`src/astop_sim/config/world.yaml`). Every node also has ROS's `use_sim_time`: the drones and the
referee follow sim time by themselves as soon as a `/clock` is published (the PyBullet world,
Crazyswarm2's simulator), unless it is given; the recorder takes it as given (the cross-play
runner sets it from the backend).

At start-up these are bad input too (one line, exit code 2), before rclpy's own checks
would raise: a value of the wrong type (a double is written `5.0`, not `5`; a string that
looks like a number is quoted, `graph:="'5'"`), `:=[]` for a parameter that is not a list, a
parameter the node does not have (from `-p`, or from the node's own section of a parameters
file; a wildcard section such as `/**` may hold other nodes' parameters), and a parameters
file that is not safe YAML as graph files are (see docs/graph-format.md: UTF-8, no anchors or
aliases, no duplicate keys).
"""


def _value(default: object) -> str:
    if isinstance(default, str):
        return f"`'{default}'`" if default else "`''`"
    if isinstance(default, bool):
        return '`true`' if default else '`false`'
    return f'`{default}`'


def render() -> str:
    """Return the Markdown text of docs/nodes.md."""
    out = [HEADER]
    for package, executable, module in NODES:
        try:
            mod = importlib.import_module(module)
        except ImportError:
            continue
        doc = (mod.__doc__ or '').strip().split('\n\n')[0].replace('\n', ' ')
        if doc.startswith('``') and ': ' in doc:
            doc = doc.split(': ', 1)[1]
            doc = doc[0].upper() + doc[1:]
        out.append(f'## `ros2 run {package} {executable}`\n\n{doc}\n')
        out.append('| parameter | default | range | read-only | description |')
        out.append('|---|---|---|---|---|')
        for p in mod.PARAMS:
            rng = ''
            if p.low is not None or p.high is not None:
                low = p.low if p.low is not None else ''
                high = p.high if p.high is not None else ''
                rng = f'{low}..{high}'
            out.append(f'| `{p.name}` | {_value(p.default)} | {rng} | '
                       f'{"yes" if p.read_only else ""} | {p.description} |')
        out.append('')
    from astop_sim.trials.crossplay import build_parser

    out.append('## `ros2 run astop_sim crossplay`\n')
    out.append('```\n' + build_parser().format_help().strip() + '\n```\n')
    return '\n'.join(out)


def main() -> int:
    """Write docs/nodes.md next to this script's parent."""
    path = pathlib.Path(__file__).resolve().parent.parent / 'docs' / 'nodes.md'
    path.write_text(render())
    print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
