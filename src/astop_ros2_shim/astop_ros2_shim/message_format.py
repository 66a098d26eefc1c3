"""
ROS messages as YAML or CSV text, the way ``ros2 topic echo`` prints them.

The wheels have no rosidl_runtime_py; this follows its ``message_to_yaml`` and
``message_to_csv`` rules: fields in .msg order, nested messages as mappings, sequences and
arrays as lists (``array.array`` and ``numpy.ndarray`` included), ``bytes`` as characters,
strings, bytes and sequences longer than ``truncate_length`` cut with a trailing '...'.
"""

import array
import sys
from typing import Any, Optional

import numpy
import yaml


class _Fields(dict):
    """The fields of one message, in .msg order."""


class _Dumper(yaml.Dumper):
    """PyYAML dumper that writes message fields as plain mappings in field order."""


def _represent_fields(dumper: yaml.Dumper, data: _Fields) -> yaml.MappingNode:
    items = [(dumper.represent_data(k), dumper.represent_data(v)) for k, v in data.items()]
    return yaml.MappingNode('tag:yaml.org,2002:map', items)


_Dumper.add_representer(_Fields, _represent_fields)


def _type_name(value_type: Any) -> str:
    from rosidl_parser import definition
    if isinstance(value_type, definition.BasicType):
        return value_type.typename
    if isinstance(value_type, definition.AbstractString):
        return 'string'
    if isinstance(value_type, definition.AbstractWString):
        return 'wstring'
    if isinstance(value_type, definition.NamedType):
        return value_type.name
    if isinstance(value_type, definition.NamespacedType):
        return '/'.join(value_type.namespaced_name())
    return 'unknown'


def _abbreviate_array(value: Any, field_type: Any) -> str:
    from rosidl_parser import definition
    name = _type_name(field_type.value_type)
    if isinstance(field_type, definition.Array):
        return f'<array type: {name}[{field_type.size}]>'
    if isinstance(field_type, definition.BoundedSequence):
        return f'<sequence type: {name}[{field_type.maximum_size}], length: {len(value)}>'
    if isinstance(field_type, definition.UnboundedSequence):
        return f'<sequence type: {name}, length: {len(value)}>'
    return 'unknown'


def message_to_fields(msg: Any, *, truncate_length: Optional[int] = None,
                      no_arr: bool = False, no_str: bool = False) -> dict:
    """
    Convert a message to a dict of plain Python values, fields in .msg order.

    :param msg: a ROS message instance
    :param truncate_length: cut strings, bytes and sequences longer than this, or None
    :param no_arr: replace array and sequence fields by a '<sequence type: ...>' summary
    :param no_str: replace string fields by '<string length: <N>>'
    :returns: the fields (nested messages as dicts, sequences as lists)
    """
    fields = _Fields()
    for name, field_type in zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES):
        fields[name] = _convert(
            getattr(msg, name, None), field_type, truncate_length, no_arr, no_str)
    return fields


def _convert(value: Any, field_type: Any, truncate_length: Optional[int], no_arr: bool,
             no_str: bool) -> Any:
    cut = truncate_length is not None and hasattr(value, '__len__') and \
        len(value) > truncate_length
    if isinstance(value, bytes):
        text = ''.join(chr(c) for c in (value[:truncate_length] if cut else value))
        return text + '...' if cut else text
    if isinstance(value, str):
        if no_str:
            return f'<string length: <{len(value)}>>'
        return value[:truncate_length] + '...' if cut else value
    if isinstance(value, (list, tuple, array.array, numpy.ndarray)):
        if no_arr and field_type is not None:
            return _abbreviate_array(value, field_type)
        kind = tuple if isinstance(value, tuple) else list
        items = [_convert(v, None, truncate_length, no_arr, no_str)
                 for v in (value[:truncate_length] if cut else value)]
        return kind(items + ['...'] if cut else items)
    if isinstance(value, dict):
        return {_convert(k, None, None, False, False):
                _convert(v, None, truncate_length, no_arr, no_str) for k, v in value.items()}
    if isinstance(value, numpy.generic):
        return value.item()
    if value is None or isinstance(value, (bool, float, int)):
        return value
    return message_to_fields(value, truncate_length=truncate_length, no_arr=no_arr,
                             no_str=no_str)


def message_to_yaml(msg: Any, *, truncate_length: Optional[int] = None, no_arr: bool = False,
                    no_str: bool = False, flow_style: bool = False) -> str:
    """
    Return a message as the YAML text ros2 topic echo prints (before its '---').

    :param msg: a ROS message instance
    :param truncate_length: cut strings, bytes and sequences longer than this, or None
    :param no_arr: summarise array and sequence fields
    :param no_str: summarise string fields
    :param flow_style: write sequences in flow style ('[1, 2]'), as ``--flow-style`` does
    :returns: the YAML text, ending in a newline
    """
    return yaml.dump(
        message_to_fields(msg, truncate_length=truncate_length, no_arr=no_arr, no_str=no_str),
        Dumper=_Dumper, allow_unicode=True, width=sys.maxsize, default_flow_style=flow_style)


def message_to_csv(msg: Any, *, truncate_length: Optional[int] = None, no_arr: bool = False,
                   no_str: bool = False) -> str:
    """
    Return all (recursive) fields of a message separated by commas, as ``--csv`` prints.

    :param msg: a ROS message instance
    :param truncate_length: cut strings, bytes and sequences longer than this, or None
    :param no_arr: summarise array and sequence fields
    :param no_str: summarise string fields
    :returns: one line of text
    """
    def to_text(value: Any, field_type: Any = None) -> str:
        if isinstance(value, (list, tuple, array.array, numpy.ndarray)):
            if no_arr and field_type is not None:
                return _abbreviate_array(value, field_type)
            parts = []
            for index, item in enumerate(value):
                if truncate_length is not None and index >= truncate_length:
                    parts.append('...')
                    break
                parts.append(to_text(item))
            return ','.join(parts)
        if isinstance(value, (bool, bytes, float, int, str, numpy.generic)):
            if no_str and isinstance(value, str):
                return f'<string length: <{len(value)}>>'
            if isinstance(value, (bytes, str)) and truncate_length is not None and \
                    len(value) > truncate_length:
                value = value[:truncate_length] + (b'...' if isinstance(value, bytes) else '...')
            return str(value)
        return message_to_csv(value, truncate_length=truncate_length, no_arr=no_arr,
                              no_str=no_str)

    return ','.join(
        to_text(getattr(msg, name), field_type)
        for name, field_type in zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES))
