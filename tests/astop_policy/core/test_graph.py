"""Graph files: loading, the path rule, fingerprints, and every validation error."""

import copy
import math

from astop_policy.core.errors import GraphError
from astop_policy.core.graph import graph_from_dict, load_graph
import pytest


def test_fig3_locations_costs_and_paths():
    graph = load_graph('fig3')
    assert graph.agents == (0, 1)
    assert graph.locations == (2, 3, 4, 5)
    assert graph.costs.tolist() == [[1, 2, 3, 2], [3, 2, 1, 2]]
    assert graph.paths[0][1].nodes == (0, 2, 3)
    assert graph.paths[1][0].nodes == (1, 4, 3, 2)
    assert graph.utilities[0].tolist() == pytest.approx([0.6, 1.0, -1.6, 1.0])


def test_default_cost_is_euclidean(tiny_graph):
    tiny_graph['nodes'][2]['y'] = 1.0
    graph = graph_from_dict(tiny_graph)
    assert graph.edges[0].cost == pytest.approx(math.hypot(1.0, 1.0))


def test_path_never_passes_through_another_start(tiny_graph):
    # A cheap shortcut through robot 1's start must not be used by robot 0.
    tiny_graph['nodes'].append({'id': 4, 'x': 9.0, 'y': 9.0, 'value': 5.0})
    tiny_graph['edges'] += [{'from': 1, 'to': 4, 'cost': 0.1}, {'from': 0, 'to': 1, 'cost': 0.1},
                            {'from': 3, 'to': 4, 'cost': 5.0}]
    graph = graph_from_dict(tiny_graph)
    path = graph.paths[0][graph.location_index[4]]
    assert path.nodes == (0, 2, 3, 4)
    assert path.cost == pytest.approx(7.0)


def test_path_may_pass_through_locations(tiny_graph):
    graph = graph_from_dict(tiny_graph)
    assert graph.paths[0][1].nodes == (0, 2, 3)


def test_fingerprint_ignores_names_but_not_values(tiny_graph):
    base = graph_from_dict(tiny_graph).fingerprint
    renamed = copy.deepcopy(tiny_graph)
    renamed['name'] = 'other'
    assert graph_from_dict(renamed).fingerprint == base
    revalued = copy.deepcopy(tiny_graph)
    revalued['nodes'][2]['value'] = 4.5
    assert graph_from_dict(revalued).fingerprint != base


def test_round_trip_through_to_dict(tiny_graph):
    graph = graph_from_dict(tiny_graph)
    again = graph_from_dict(graph.to_dict())
    assert again.fingerprint == graph.fingerprint


def test_load_missing_file_names_it(tmp_path):
    with pytest.raises(GraphError, match='nope.yaml: no such graph file'):
        load_graph(tmp_path / 'nope.yaml')


def test_load_bad_yaml_names_the_file(tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('nodes: [\n')
    with pytest.raises(GraphError, match='bad.yaml: not valid YAML'):
        load_graph(path)


def test_error_message_names_the_file(tiny_graph, write_yaml):
    tiny_graph['edges'][0]['to'] = 42
    path = write_yaml(tiny_graph)
    with pytest.raises(GraphError, match=r'graph\.yaml: edges\[0\] refers to unknown node id 42'):
        load_graph(path)


def test_empty_graph(tiny_graph):
    tiny_graph['nodes'] = []
    with pytest.raises(GraphError, match='the graph is empty'):
        graph_from_dict(tiny_graph)


def test_not_a_mapping():
    with pytest.raises(GraphError, match='must be a mapping'):
        graph_from_dict(['nodes'])


def test_unknown_top_level_field(tiny_graph):
    tiny_graph['edgez'] = []
    with pytest.raises(GraphError, match=r"unknown top-level field\(s\) \['edgez'\]"):
        graph_from_dict(tiny_graph)


def test_missing_agents(tiny_graph):
    del tiny_graph['agents']
    with pytest.raises(GraphError, match="missing 'agents'"):
        graph_from_dict(tiny_graph)


def test_duplicate_node_id(tiny_graph):
    tiny_graph['nodes'][3]['id'] = 2
    with pytest.raises(GraphError, match='duplicate node id 2'):
        graph_from_dict(tiny_graph)


def test_unknown_node_field(tiny_graph):
    tiny_graph['nodes'][2]['valu'] = 1
    with pytest.raises(GraphError, match=r"nodes\[2\]: unknown field\(s\) \['valu'\]"):
        graph_from_dict(tiny_graph)


def test_negative_node_id(tiny_graph):
    tiny_graph['nodes'][2]['id'] = -1
    with pytest.raises(GraphError,
                       match=r'nodes\[2\]\.id must be an integer node id in 0\.\.2147483647'):
        graph_from_dict(tiny_graph)


def test_location_without_value(tiny_graph):
    del tiny_graph['nodes'][2]['value']
    with pytest.raises(GraphError, match="node 2: a location needs a 'value'"):
        graph_from_dict(tiny_graph)


def test_start_with_value(tiny_graph):
    tiny_graph['nodes'][0]['value'] = 1.0
    with pytest.raises(GraphError, match='node 0: a start node has no value'):
        graph_from_dict(tiny_graph)


def test_negative_value(tiny_graph):
    tiny_graph['nodes'][2]['value'] = -1.0
    with pytest.raises(GraphError, match=r'node 2\.value must be >= 0'):
        graph_from_dict(tiny_graph)


def test_non_finite_value(tiny_graph):
    tiny_graph['nodes'][2]['value'] = float('nan')
    with pytest.raises(GraphError, match=r'node 2\.value must be finite'):
        graph_from_dict(tiny_graph)


def test_non_numeric_position(tiny_graph):
    tiny_graph['nodes'][2]['x'] = 'left'
    with pytest.raises(GraphError, match=r"node 2\.x must be a number, got 'left'"):
        graph_from_dict(tiny_graph)


def test_infinite_position(tiny_graph):
    tiny_graph['nodes'][2]['y'] = float('inf')
    with pytest.raises(GraphError, match=r'node 2\.y must be finite'):
        graph_from_dict(tiny_graph)


def test_unknown_node_in_edge(tiny_graph):
    tiny_graph['edges'][1]['from'] = 7
    with pytest.raises(GraphError, match=r'edges\[1\] refers to unknown node id 7'):
        graph_from_dict(tiny_graph)


def test_negative_cost(tiny_graph):
    tiny_graph['edges'][1]['cost'] = -0.5
    with pytest.raises(GraphError, match=r'edges\[1\]\.cost must be >= 0'):
        graph_from_dict(tiny_graph)


def test_non_finite_cost(tiny_graph):
    tiny_graph['edges'][1]['cost'] = float('inf')
    with pytest.raises(GraphError, match=r'edges\[1\]\.cost must be finite'):
        graph_from_dict(tiny_graph)


def test_self_loop(tiny_graph):
    tiny_graph['edges'][1]['to'] = 2
    with pytest.raises(GraphError, match=r'edges\[1\] is a self-loop on node 2'):
        graph_from_dict(tiny_graph)


def test_duplicate_edge(tiny_graph):
    tiny_graph['edges'].append({'from': 3, 'to': 2})
    with pytest.raises(GraphError, match='duplicate edge between nodes 3 and 2'):
        graph_from_dict(tiny_graph)


def test_start_without_edge_to_a_location(tiny_graph):
    tiny_graph['edges'][2] = {'from': 0, 'to': 1}
    with pytest.raises(GraphError, match=r'start node 1 \(seat 1\) has no edge to a location'):
        graph_from_dict(tiny_graph)


def test_unreachable_location(tiny_graph):
    tiny_graph['nodes'].append({'id': 9, 'x': 5.0, 'y': 5.0, 'value': 1.0})
    with pytest.raises(GraphError, match=r'location\(s\) \[9\] are unreachable from start node 0'):
        graph_from_dict(tiny_graph)


def test_location_reachable_only_through_a_start(tiny_graph):
    tiny_graph['nodes'].append({'id': 9, 'x': 5.0, 'y': 5.0, 'value': 1.0})
    tiny_graph['edges'].append({'from': 1, 'to': 9})
    with pytest.raises(GraphError, match='unreachable from start node 0'):
        graph_from_dict(tiny_graph)


def test_agent_that_is_a_location(tiny_graph):
    tiny_graph['agents'] = [0, 2]
    with pytest.raises(GraphError, match=r'agents\[1\]: node 2 is a location'):
        graph_from_dict(tiny_graph)


def test_agent_listed_twice(tiny_graph):
    tiny_graph['agents'] = [0, 0]
    with pytest.raises(GraphError, match=r'agents\[1\]: start node 0 is listed twice'):
        graph_from_dict(tiny_graph)


def test_start_not_in_agents(tiny_graph):
    tiny_graph['agents'] = [0]
    with pytest.raises(GraphError, match=r'start node\(s\) \[1\] are not listed in agents'):
        graph_from_dict(tiny_graph)


def test_more_agents_than_locations(tiny_graph):
    tiny_graph['nodes'].append({'id': 5, 'x': 0.0, 'y': 1.0, 'start': True})
    tiny_graph['edges'].append({'from': 5, 'to': 2})
    tiny_graph['agents'].append(5)
    with pytest.raises(GraphError, match='3 agents but only 2 locations'):
        graph_from_dict(tiny_graph)


def test_no_locations():
    data = {'nodes': [{'id': 0, 'x': 0, 'y': 0, 'start': True}], 'edges': [], 'agents': [0]}
    with pytest.raises(GraphError, match='the graph has no locations'):
        graph_from_dict(data)


def test_symmetry_that_is_not_a_permutation(tiny_graph):
    tiny_graph['symmetries'] = [{2: 3}]
    with pytest.raises(GraphError, match=r'symmetries\[0\] .* is not a permutation'):
        graph_from_dict(tiny_graph)


def test_symmetry_moving_a_start(tiny_graph):
    tiny_graph['symmetries'] = [{0: 2, 2: 0}]
    with pytest.raises(GraphError, match=r'symmetries\[0\] maps start node 0'):
        graph_from_dict(tiny_graph)


def test_symmetry_with_unknown_node(tiny_graph):
    tiny_graph['symmetries'] = [{2: 8, 8: 2}]
    with pytest.raises(GraphError, match=r'symmetries\[0\] refers to unknown node id 8'):
        graph_from_dict(tiny_graph)
