"""
The launch file trials.launch.py (native ROS 2 installs).

Launching needs ros2/launch, launch_ros and ros2launch (``ros2 launch``), which the PyPI ROS 2
wheels do not have: on such a setup the launch test is skipped, saying so. On a native or
Docker install (ros:jazzy-ros-base) it launches a one-trial-per-pairing fig3 session and checks
its results.
"""

import importlib.util
import json
import os
import pathlib
import py_compile
import subprocess

import pytest

LAUNCH_FILE = (pathlib.Path(__file__).resolve().parents[3] / 'src' / 'astop_sim' / 'launch'
               / 'trials.launch.py')


def _launch_missing() -> str:
    # launch.actions, not launch: a folder named launch on the path imports as a namespace.
    for module in ('launch.actions', 'launch_ros.actions', 'ros2launch'):
        try:
            if importlib.util.find_spec(module) is None:
                raise ImportError(module)
        except ImportError:
            return (f'{module} is not installed (the PyPI ROS 2 wheels have no launch; a '
                    'native or Docker ROS 2 install has it)')
    return ''


def test_the_launch_file_compiles(tmp_path):
    py_compile.compile(str(LAUNCH_FILE), cfile=str(tmp_path / 'trials.pyc'), doraise=True)


@pytest.mark.integration
@pytest.mark.skipif(bool(_launch_missing()), reason=_launch_missing() or 'launch is installed')
def test_ros2_launch_runs_a_pybullet_session(tmp_path, domain_id):
    out = tmp_path / 'out'
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    result = subprocess.run(['ros2', 'launch', 'astop_sim', 'trials.launch.py', 'graph:=fig3',
                             'trials:=1', f'out:={out}'], env=env, capture_output=True,
                            text=True, timeout=300)
    rows = [json.loads(line) for line in (out / 'fig3' / 'results.jsonl').read_text()
            .splitlines()]
    assert len(rows) == 3, result.stdout[-3000:] + result.stderr[-3000:]
