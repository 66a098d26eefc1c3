"""
Bad start-up input to the nodes, as a table: ROS parameters, parameters files, data files.

Each case starts the real node with its ROS arguments; it must exit with code 2, print no
traceback, and log exactly the expected line: ``[node]: message`` for the node's logger
(after the '[ERROR] [stamp] ' prefix) or ``node: error: message`` before rclpy is up.
``{d}`` is a scratch directory with the files below.
"""

import re

from astop_sim.trials.processes import executable
import pytest

pytestmark = pytest.mark.integration

FILES = {
    'nonutf8.yaml': b'referee:\n  ros__parameters:\n    trials: 2\xff\n',
    'alias.yaml': b'referee:\n  ros__parameters:\n    trial_timeout: &t 9.0\n    watchdog: *t\n',
    'dup.yaml': b'referee:\n  ros__parameters:\n    trials: 2\n    trials: 3\n',
    'typo.yaml': b'referee:\n  ros__parameters:\n    trial_timout: 9.0\n',
    'scalar.yaml': b'trials\n',
    'schedule.yaml': b'- {drones: [cf0, cf1], seats: [0, 1], seats: [1, 0]}\n',
    'dup.json': b'{"schema": "astop-policy", "schema": "x"}',
}
NO_FILE = "no such graph file (a shipped graph is named without directory or suffix, e.g. 'fig3')"


def p(rule: str) -> list[str]:
    """Return ``--ros-args -p rule``."""
    return ['--ros-args', '-p', rule]


def params_file(name: str) -> list[str]:
    """Return ``--ros-args --params-file {d}/name``."""
    return ['--ros-args', '--params-file', '{d}/' + name]


#: (case, package, executable, arguments, the expected line).
CASES = [
    ('double out of range', 'astop_sim', 'referee', p('trial_timeout:=-5.0'),
     '[referee]: parameter trial_timeout must be >= 1.0, got -5.0'),
    ('string for a double', 'astop_sim', 'referee', p('trial_timeout:=abc'),
     "[referee]: parameter trial_timeout must be a floating-point number, got string 'abc'"),
    ('integer for a double', 'astop_sim', 'referee', p('trial_timeout:=5'),
     '[referee]: parameter trial_timeout must be a floating-point number (write 5.0, not 5), '
     'got integer 5'),
    ('double for an integer', 'astop_sim', 'referee', p('trials:=1.5'),
     '[referee]: parameter trials must be an integer, got floating-point number 1.5'),
    ('integer beyond 64 bits', 'astop_sim', 'referee', p('trials:=99999999999999999999999'),
     '[referee]: parameter trials must be an integer, got floating-point number 1e+23'),
    ('integer out of range', 'astop_sim', 'referee', p('trials:=2000000'),
     '[referee]: parameter trials must be <= 1000000, got 2000000'),
    ('integer for a string', 'astop_sim', 'referee', p('graph:=5'),
     '[referee]: parameter graph must be a string, got integer 5'),
    ('integers for a string list', 'astop_sim', 'referee', p('drones:=[1,2]'),
     '[referee]: parameter drones must be a list of strings, got list of integers [1, 2]'),
    ('string for a boolean', 'astop_sim', 'referee', p('reset:=maybe'),
     "[referee]: parameter reset must be true or false, got string 'maybe'"),
    ('empty value for a double', 'astop_sim', 'referee', p('trial_timeout:=[]'),
     '[referee]: parameter trial_timeout must be a floating-point number, got an empty value'),
    ('undeclared parameter', 'astop_sim', 'referee', p('trial_timout:=9.0'),
     '[referee]: parameter trial_timout: referee has no such parameter (see docs/nodes.md)'),
    ('unparsable parameter rule', 'astop_sim', 'referee', p('trial_timeout:='),
     "referee: error: Couldn't parse parameter override rule: '-p trial_timeout:='"),
    ('missing graph path named like a shipped graph', 'astop_sim', 'referee',
     p('graph:={d}/fig3.yaml'), f'[referee]: {{d}}/fig3.yaml: {NO_FILE}'),
    ('schedule file with a duplicate key', 'astop_sim', 'referee',
     p('schedule_file:={d}/schedule.yaml'),
     "[referee]: {d}/schedule.yaml: line 1, column 39: duplicate key 'seats'"),
    ('parameters file not UTF-8', 'astop_sim', 'referee', params_file('nonutf8.yaml'),
     'referee: error: {d}/nonutf8.yaml: parameters file is not UTF-8 text (byte 0xff at '
     'offset 41)'),
    ('parameters file with an alias', 'astop_sim', 'referee', params_file('alias.yaml'),
     'referee: error: {d}/alias.yaml: line 3, column 20: YAML anchors (&t) are not allowed'),
    ('parameters file with a duplicate key', 'astop_sim', 'referee', params_file('dup.yaml'),
     "referee: error: {d}/dup.yaml: line 4, column 5: duplicate key 'trials'"),
    ('parameters file naming an undeclared parameter', 'astop_sim', 'referee',
     params_file('typo.yaml'),
     '[referee]: parameter trial_timout: referee has no such parameter (see docs/nodes.md)'),
    ('parameters file that is not a mapping', 'astop_sim', 'referee', params_file('scalar.yaml'),
     'referee: error: {d}/scalar.yaml: a parameters file maps node names to '
     '{{ros__parameters: {{name: value}}}}'),
    ('missing parameters file', 'astop_sim', 'referee', params_file('nope.yaml'),
     'referee: error: {d}/nope.yaml: cannot read parameters file (No such file or directory)'),
    ('world: integer for a double', 'astop_sim', 'world', p('real_time_factor:=5'),
     '[crazyflie_server]: parameter real_time_factor must be a floating-point number (write '
     '5.0, not 5), got integer 5'),
    ('drone: seat out of range', 'astop_policy', 'drone', p('seat:=-1'),
     '[drone]: parameter seat must be >= 0, got -1'),
    ('drone: policy file with a duplicate key', 'astop_policy', 'drone',
     p('policy_file:={d}/dup.json'), "[drone]: {d}/dup.json: duplicate key 'schema'"),
    ('viz: port out of range', 'astop_sim', 'viz', p('port:=70000'),
     '[viz]: parameter port must be <= 65535, got 70000'),
    ('viz: host that is not an address', 'astop_sim', 'viz', p('host:=bad_host'),
     "[viz]: parameter host: 'bad_host' is not an IP address or host name"),
    ('viz: drone that is not a name', 'astop_sim', 'viz', p('drones:=[cf0,cf-1]'),
     "[viz]: parameter drones: 'cf-1' is not a drone name (a letter, then letters, digits or _)"),
]
_STAMP = re.compile(r'^\[ERROR\] \[[0-9.]+\] ')


@pytest.mark.parametrize('package, name, args, line', [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_node_start_up(session, tmp_path, package, name, args, line):
    for file, data in FILES.items():
        (tmp_path / file).write_bytes(data)
    session.group.start(name, [executable(package, name)]
                        + [a.format(d=tmp_path) for a in args])
    code = session.group.wait(name, 60)
    log = session.group.log(name)
    assert 'Traceback' not in log, log
    assert code == 2, log
    lines = [_STAMP.sub('', x) for x in log.splitlines()]
    assert line.format(d=tmp_path) in lines, log
