"""rosutil's start-up checks accept good input (the bad cases are in test_bad_input_nodes)."""

from astop_policy.rosutil import _params_files, Param
import pytest
from rclpy.parameter import Parameter

PARAMS = [Param('rate', 1.0, 'Hz', low=0.0, high=10.0), Param('seed', 0, 'seed', low=0),
          Param('name', 'a', 'name'), Param('on', True, 'flag'), Param('drones', [], 'names'),
          Param('starts', [], 'ids', item=int)]


@pytest.mark.parametrize('name, value', [('rate', 10.0), ('seed', 2**62), ('name', ''),
                                         ('on', False), ('drones', ['cf0']), ('starts', [0, 1]),
                                         ('drones', None)])
def test_overrides_of_the_declared_type_are_accepted(name, value):
    spec = next(p for p in PARAMS if p.name == name)
    override = (Parameter(name, Parameter.Type.NOT_SET) if value is None
                else Parameter(name, value=value))
    assert spec.override_problem(override) is None


def test_the_shipped_parameters_file_is_accepted(repo_root):
    path = str(repo_root / 'src/astop_sim/config/world.yaml')
    files = _params_files(['world', '--ros-args', '--params-file', path])
    assert files[path]['crazyflie_server']['ros__parameters']['graph'] == 'fig5'


def test_params_files_outside_the_ros_arguments_are_not_read():
    assert _params_files(['world', '--params-file', '/nonexistent.yaml']) == {}
