"""
ROS messages as JSON, and their JSON Schema, ROS-free (messages are duck-typed).

A ROS message becomes an object of its fields, in declaration order; nested messages become
objects, arrays become lists, and a float that is not finite (``game_reward`` is NaN unless
every drone decided) becomes ``null``, since JSON has no NaN. The schema is built from the
message's field types as rosidl reports them (``get_fields_and_field_types()``).
"""

from __future__ import annotations

import json
import math
import re
from typing import Any, Callable, Mapping

_INTEGERS = {'byte', 'char', 'octet', 'int8', 'uint8', 'int16', 'uint16', 'int32', 'uint32',
             'int64', 'uint64'}
_NUMBERS = {'float', 'double', 'long double', 'float32', 'float64'}
_STRINGS = re.compile(r'w?string(<=\d+)?$')
_SEQUENCE = re.compile(r'sequence<(.+?)(, ?\d+)?>$')
_ARRAY = re.compile(r'(.+)\[\d*\]$')


def jsonify(value: Any) -> Any:  # noqa: ANN401
    """
    Return ``value`` (a ROS message, or one of its fields) as JSON-ready Python data.

    :param value: a message (anything with ``get_fields_and_field_types``), or a field value.
    """
    if hasattr(value, 'get_fields_and_field_types'):
        return {name: jsonify(getattr(value, name))
                for name in value.get_fields_and_field_types()}
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if hasattr(value, 'tolist'):  # array.array, numpy arrays and scalars
        return jsonify(value.tolist())
    if isinstance(value, (list, tuple)):
        return [jsonify(v) for v in value]
    raise TypeError(f'cannot write a {type(value).__name__} as JSON')


def dumps(value: Any) -> bytes:  # noqa: ANN401
    """Return JSON-ready data (:func:`jsonify`) encoded as strict JSON (UTF-8, no NaN)."""
    return json.dumps(value, allow_nan=False, separators=(',', ':')).encode()


def field_schema(type_name: str, fields_of: Callable[[str], Mapping[str, str]]) -> dict:
    """
    Return the JSON Schema of one field type, as rosidl names it.

    :param type_name: e.g. 'uint32', 'double', 'string', 'sequence<int32>',
        'geometry_msgs/Point', 'double[3]'.
    :param fields_of: the fields of a nested message type ('pkg/Type') by name -> type.
    :raises ValueError: for a type name it does not know.
    """
    match = _SEQUENCE.match(type_name) or _ARRAY.match(type_name)
    if match:
        return {'type': 'array', 'items': field_schema(match[1], fields_of)}
    if type_name == 'boolean':
        return {'type': 'boolean'}
    if type_name in _INTEGERS:
        return {'type': 'integer'}
    if type_name in _NUMBERS:
        return {'type': ['number', 'null'], 'description': 'null when not finite (NaN)'}
    if _STRINGS.match(type_name):
        return {'type': 'string'}
    if '/' in type_name:
        return message_schema(type_name, fields_of)
    raise ValueError(f'unknown field type {type_name[:100]!r}')


def message_schema(type_name: str, fields_of: Callable[[str], Mapping[str, str]],
                   title: str = '') -> dict:
    """
    Return the JSON Schema of a message type.

    :param type_name: 'pkg/Type' (or 'pkg/msg/Type').
    :param fields_of: the fields of a message type by name -> type (rosidl's
        ``get_fields_and_field_types()`` of its class).
    :param title: the schema's title (Foxglove's schema name); '' for none.
    """
    fields = fields_of(type_name)
    schema: dict = {'type': 'object',
                    'properties': {name: field_schema(t, fields_of) for name, t in fields.items()},
                    'required': list(fields)}
    return {'title': title, **schema} if title else schema
