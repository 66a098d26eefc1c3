"""Fixtures of the learning-core tests (no ROS needed)."""

import pathlib

from astop_policy.core.game import LocationGame
from astop_policy.core.graph import graph_from_dict, load_graph
import pytest
import yaml


@pytest.fixture(scope='session')
def fig3():
    """Return the location game of graphs/fig3.yaml."""
    return LocationGame(load_graph('fig3'))


@pytest.fixture(scope='session')
def fig5():
    """Return the location game of graphs/fig5.yaml."""
    return LocationGame(load_graph('fig5'))


@pytest.fixture(scope='session')
def swap_game() -> LocationGame:
    """
    Two robots; <2,3> and <3,2> tie for the best reward but are not symmetric.

    Utilities (value - cost): seat 0: 2 -> 2.0, 3 -> 1.0, 4 -> 0.5; seat 1: 2 -> 2.0, 3 -> 1.0,
    4 -> 0.2. R(<2,3>) = R(<3,2>) = 1.5, R(<4,2>) = 1.25, R(<2,4>) = 1.1, R(<4,3>) = 0.75,
    R(<3,4>) = 0.6, collisions 0. Locations 2 and 3 have equal values but different costs.
    """
    return LocationGame(graph_from_dict({
        'name': 'swap',
        'nodes': [{'id': 0, 'x': 0.0, 'y': 0.0, 'start': True},
                  {'id': 1, 'x': 4.0, 'y': 0.0, 'start': True},
                  {'id': 2, 'x': 2.0, 'y': 1.0, 'value': 3.0},
                  {'id': 3, 'x': 2.0, 'y': -1.0, 'value': 3.0},
                  {'id': 4, 'x': 2.0, 'y': 3.0, 'value': 2.0}],
        'edges': [{'from': 0, 'to': 2, 'cost': 1.0}, {'from': 1, 'to': 2, 'cost': 1.0},
                  {'from': 0, 'to': 3, 'cost': 2.0}, {'from': 1, 'to': 3, 'cost': 2.0},
                  {'from': 0, 'to': 4, 'cost': 1.5}, {'from': 1, 'to': 4, 'cost': 1.8}],
        'agents': [0, 1]}))


@pytest.fixture
def tiny_graph() -> dict:
    """Return a valid two-robot graph as plain data, for tests to break one field at a time."""
    return {
        'name': 'tiny',
        'nodes': [
            {'id': 0, 'x': 0.0, 'y': 0.0, 'start': True},
            {'id': 1, 'x': 3.0, 'y': 0.0, 'start': True},
            {'id': 2, 'x': 1.0, 'y': 0.0, 'value': 4.0},
            {'id': 3, 'x': 2.0, 'y': 0.0, 'value': 4.0},
        ],
        'edges': [{'from': 0, 'to': 2}, {'from': 2, 'to': 3}, {'from': 3, 'to': 1}],
        'agents': [0, 1],
    }


@pytest.fixture
def write_yaml(tmp_path: pathlib.Path):
    """Write plain data as a YAML file under tmp_path and return its path."""
    def write(data, name='graph.yaml') -> pathlib.Path:
        path = tmp_path / name
        path.write_text(yaml.safe_dump(data))
        return path
    return write
