"""The live view's scene without ROS: the graph, trails, decided goals, the latest messages."""

from types import SimpleNamespace as NS

from astop_policy.core.graph import load_graph
from astop_sim.viz.scene import (CYLINDER, LINE_LIST, LINE_STRIP, natural_key, pose_sample_of,
                                 Scene, SPHERE, TEXT, Transform, transforms_of)
from astop_sim.world.colours import DRONE_COLOURS, value_colour
import pytest


@pytest.fixture
def scene():
    return Scene(load_graph('fig3'))


def _tf(child, t, x, y=0.0, z=0.0, parent='world'):
    return Transform(parent, child, t, (x, y, z), (0.0, 0.0, 0.0, 1.0))


def _trial(trial_id, drones=('cf0', 'cf1'), t=1.0):
    return {'header': {'stamp': {'sec': int(t), 'nanosec': int(round(t % 1 * 1e9))}},
            'trial_id': trial_id, 'drones': list(drones)}


def _decision(drone, trial_id, location, algorithm='SP'):
    return {'header': {'stamp': {'sec': 2, 'nanosec': 0}}, 'trial_id': trial_id, 'drone': drone,
            'algorithm': algorithm, 'policy_id': 'p', 'seat': 0, 'location': location,
            'waypoints': [{'x': 0.0, 'y': 0.0, 'z': 0.5}, {'x': 1.0, 'y': 0.0, 'z': 0.5}]}


def _by_id(entities):
    return {e.id: e for e in entities}


def test_graph_entities_are_every_edge_and_node_coloured_by_value(scene):
    graph = scene.graph
    entities = _by_id(scene.graph_entities())
    assert sorted(entities) == sorted(['graph/edges'] + [f'graph/node/{n.id}'
                                                         for n in graph.nodes])
    [edges] = entities['graph/edges'].primitives
    assert edges.kind == LINE_LIST and len(edges.points) == 2 * len(graph.edges)
    disc, label = entities['graph/node/3'].primitives
    assert disc.kind == CYLINDER and disc.position[:2] == (1.75, 0.75)
    assert disc.colour == value_colour(3.0, 1.4, 3.0) and label.kind == TEXT
    assert label.text == '3: L=3'
    assert entities['graph/node/0'].primitives[1].text == '0'
    assert ('value', '3') in entities['graph/node/3'].metadata
    assert entities['graph/node/0'].primitives[0].colour != disc.colour


def test_the_highest_and_lowest_values_get_the_ends_of_the_colour_scale(scene):
    entities = _by_id(scene.graph_entities())
    assert entities['graph/node/3'].primitives[0].colour == value_colour(1.0, 0.0, 1.0)
    assert entities['graph/node/4'].primitives[0].colour == value_colour(0.0, 0.0, 1.0)


def test_a_trail_gets_a_point_per_2_cm_and_keeps_the_newest(scene):
    scene.trail_points = 5
    scene.on_transforms([_tf('cf0', 0.01 * k, 0.005 * k) for k in range(100)])
    trail = scene.trails['cf0']
    assert len(trail) == 5
    assert all(b[0] - a[0] > 0.02 for a, b in zip(trail, trail[1:]))
    assert trail[-1][0] == pytest.approx(0.495, abs=0.025)


def test_an_older_transform_that_arrives_late_is_not_the_newest(scene):
    scene.on_transforms([_tf('cf0', 2.0, 1.0), _tf('cf0', 1.0, 0.0)])
    assert scene.transforms['cf0'].translation[0] == 1.0 and scene.now == 2.0


def test_only_frames_of_world_are_drones_with_trails(scene):
    scene.on_transforms([_tf('cf0', 1.0, 0.0), _tf('cf0/cam', 1.0, 0.1, parent='cf0')])
    assert scene.drones == ['cf0'] and 'cf0/cam' not in scene.trails
    assert [t.child for t in scene.newest_transforms()] == ['cf0', 'cf0/cam']


def test_drones_are_in_their_own_frames_and_fleet_colours(scene):
    scene.on_transforms([_tf(n, 1.0, 0.0) for n in ('cf10', 'cf2', 'cf0')])
    assert scene.drones == ['cf0', 'cf2', 'cf10']
    entities, deleted = scene.drone_entities()
    body = _by_id(entities)['drone/cf10']
    assert body.frame_id == 'cf10' and body.frame_locked
    assert body.primitives[0].kind == SPHERE
    assert body.primitives[0].colour == (*DRONE_COLOURS[2], 1.0)
    assert deleted == ['goal/cf0', 'goal/cf2', 'goal/cf10']


def test_a_drone_without_a_transform_has_no_body(scene):
    scene.on_trial(_trial(0))
    entities, _ = scene.drone_entities()
    assert sorted(e.id for e in entities) == ['trail/cf0', 'trail/cf1']
    assert all(not e.primitives for e in entities), 'a trail needs two points'


def test_a_decision_of_the_current_trial_is_a_goal(scene):
    scene.on_trial(_trial(4))
    assert scene.on_decision(_decision('cf1', 4, 5, 'ASTOP')) is None
    entities, deleted = scene.drone_entities()
    goal = _by_id(entities)['goal/cf1']
    ring, label, path = goal.primitives
    assert ring.kind == CYLINDER and ring.position[:2] == (1.75, -0.75)
    assert label.text == 'cf1 -> 5 (ASTOP)' and path.kind == LINE_STRIP
    assert path.points == ((0.0, 0.0, 0.5), (1.0, 0.0, 0.5))
    assert ('trial_id', '4') in goal.metadata
    assert deleted == ['goal/cf0']


def test_a_decision_of_another_trial_is_not_drawn(scene):
    scene.on_trial(_trial(4))
    reason = scene.on_decision(_decision('cf0', 3, 5))
    assert reason == 'decision of trial 3, not of the current trial 4'
    assert scene.decisions == {}


def test_a_decision_for_a_location_not_on_the_graph_is_not_drawn(scene):
    assert scene.on_decision(_decision('cf0', 0, 42)) == (
        "decided location 42 is not a node of graph 'fig3'")


def test_decisions_that_come_before_their_announcement_are_kept(scene):
    scene.on_decision(_decision('cf0', 2, 3))
    scene.on_decision(_decision('cf1', 1, 5))
    scene.on_trial(_trial(2))
    assert list(scene.decisions) == ['cf0']


def test_a_new_trial_clears_the_trails_and_the_old_goals(scene):
    scene.on_trial(_trial(0))
    scene.on_decision(_decision('cf0', 0, 2))
    scene.on_transforms([_tf('cf0', 1.0, 0.0), _tf('cf0', 2.0, 0.5)])
    scene.on_trial(_trial(0))  # the same announcement again: nothing cleared
    assert len(scene.trails['cf0']) == 2 and 'cf0' in scene.decisions
    scene.on_trial(_trial(1))
    assert scene.trails['cf0'] == [] and scene.decisions == {}


def test_latched_messages_are_the_latest_trial_and_result_and_current_decisions(scene):
    assert scene.latched() == {'trial': [], 'trial_result': [], 'decisions': []}
    scene.on_trial(_trial(0))
    scene.on_trial(_trial(1, t=5.0))
    scene.on_result({'trial_id': 0})
    scene.on_decision(_decision('cf1', 1, 5))
    scene.on_decision(_decision('cf0', 1, 3))
    latched = scene.latched()
    assert [t['trial_id'] for t in latched['trial']] == [1]
    assert latched['trial_result'] == [{'trial_id': 0}]
    assert [d['drone'] for d in latched['decisions']] == ['cf0', 'cf1']
    assert scene.now == 5.0


def test_natural_key_orders_numbered_names():
    assert sorted(['cf10', 'cf2', 'a', 'cf1'], key=natural_key) == ['a', 'cf1', 'cf2', 'cf10']


def _stamp(t):
    return NS(sec=int(t), nanosec=int(round(t % 1 * 1e9)))


def test_transforms_and_poses_of_ros_shaped_messages():
    vec = NS(x=1.0, y=2.0, z=0.5)
    quat = NS(x=0.0, y=0.0, z=0.0, w=1.0)
    t = NS(header=NS(stamp=_stamp(3.25), frame_id='world'), child_frame_id='cf0',
           transform=NS(translation=vec, rotation=quat))
    assert transforms_of([t]) == [Transform('world', 'cf0', 3.25, (1.0, 2.0, 0.5),
                                            (0.0, 0.0, 0.0, 1.0))]
    msg = NS(header=NS(stamp=_stamp(1.5), frame_id='world'),
             poses=[NS(name='cf1', pose=NS(position=vec, orientation=quat))])
    sample = pose_sample_of(msg)
    assert (sample.stamp, sample.names, sample.positions) == (1.5, ('cf1',), ((1.0, 2.0, 0.5),))
