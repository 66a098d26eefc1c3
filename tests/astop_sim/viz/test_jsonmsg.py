"""ROS messages as JSON and JSON Schema (the view's JSON channels), with the project's types."""

import array
import json
import math

from astop_interfaces.msg import Decision, TrialResult
from astop_sim.viz.jsonmsg import dumps, field_schema, jsonify, message_schema
from geometry_msgs.msg import Point
import numpy as np
import pytest


def _fields_of(name):
    package, kind = name.split('/')[0], name.split('/')[-1]
    module = __import__(f'{package}.msg', fromlist=[kind])
    return getattr(module, kind).get_fields_and_field_types()


def test_a_result_is_its_fields_with_nan_as_null():
    msg = TrialResult(trial_id=3, drones=['cf0', 'cf1'], seats=[0, 1], outcomes=[0, 2],
                      normalized_reward=0.8, game_reward=math.nan)
    msg.header.stamp.sec = 12
    data = jsonify(msg)
    assert list(data) == list(TrialResult.get_fields_and_field_types())
    assert data['header'] == {'stamp': {'sec': 12, 'nanosec': 0}, 'frame_id': ''}
    assert data['seats'] == [0, 1] and data['outcomes'] == [0, 2]
    assert data['game_reward'] is None and data['normalized_reward'] == 0.8
    assert json.loads(dumps(data)) == data


def test_nested_messages_and_arrays_become_objects_and_lists():
    msg = Decision(drone='cf0', path=[0, 2, 3], waypoints=[Point(x=1.0, y=2.0, z=0.5)])
    data = jsonify(msg)
    assert data['path'] == [0, 2, 3]
    assert data['waypoints'] == [{'x': 1.0, 'y': 2.0, 'z': 0.5}]
    assert jsonify(np.array([1.5, math.inf])) == [1.5, None]
    assert jsonify(array.array('B', [1, 2])) == [1, 2] and jsonify(b'\x01') == [1]


def test_dumps_refuses_nan():
    with pytest.raises(ValueError, match='Out of range float values'):
        dumps({'x': math.nan})


def test_jsonify_refuses_what_json_cannot_hold():
    with pytest.raises(TypeError, match='cannot write a set as JSON'):
        jsonify({1, 2})


def test_schema_of_a_decision_names_every_field_with_its_json_type():
    schema = message_schema('astop_interfaces/msg/Decision', _fields_of,
                            title='astop_interfaces/msg/Decision')
    assert schema['title'] == 'astop_interfaces/msg/Decision' and schema['type'] == 'object'
    props = schema['properties']
    assert schema['required'] == list(Decision.get_fields_and_field_types())
    assert props['trial_id'] == {'type': 'integer'} and props['drone'] == {'type': 'string'}
    assert props['path'] == {'type': 'array', 'items': {'type': 'integer'}}
    point = props['waypoints']['items']
    assert point['properties']['x']['type'] == ['number', 'null']
    stamp = props['header']['properties']['stamp']
    assert stamp['properties'] == {'sec': {'type': 'integer'}, 'nanosec': {'type': 'integer'}}


def test_field_schema_knows_rosidl_type_names():
    assert field_schema('boolean', _fields_of) == {'type': 'boolean'}
    assert field_schema('string<=8', _fields_of) == {'type': 'string'}
    assert field_schema('double[3]', _fields_of)['items']['type'] == ['number', 'null']
    assert field_schema('sequence<uint8, 4>', _fields_of) == {'type': 'array',
                                                              'items': {'type': 'integer'}}


def test_field_schema_refuses_an_unknown_type():
    with pytest.raises(ValueError, match="unknown field type 'quaternion128'"):
        field_schema('quaternion128', _fields_of)
