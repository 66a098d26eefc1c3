"""
The rosbags typestore of the bag tools: ROS 2 Jazzy's types plus the stack's interface packages.

The messages of astop_interfaces, crazyflie_interfaces and motion_capture_tracking_interfaces
are registered from their ``.msg`` files as installed under ``share/<package>/msg`` (by this
workspace or by an underlay that provides the real packages; ``get_types_from_msg``), so
their RIHS01 type hashes are the ones rosidl generated for the live graph. Any other message
type that the rosbags Jazzy store lacks is looked up the same way (``share/<package>/msg/
<Type>.msg`` of every prefix of AMENT_PREFIX_PATH), with the types it uses.
"""

from __future__ import annotations

import functools
import importlib
import os
import pathlib
from typing import Any, Iterable

from astop_sim.bag.errors import BagError
from rosbags.interfaces import Connection, MessageDefinitionFormat, Nodetype
from rosbags.typesys import (get_types_from_idl, get_types_from_msg, get_typestore, Stores,
                             TypesysError)
from rosbags.typesys.store import Typestore

#: The project's own message package.
INTERFACES = 'astop_interfaces'
#: Message packages registered in every typestore: the project's and the two of the field
#: that the rosbags Jazzy store lacks (tf2_msgs is in it).
INTERFACE_PACKAGES = (INTERFACES, 'crazyflie_interfaces', 'motion_capture_tracking_interfaces')

_SOURCE_DIR = pathlib.Path(__file__).resolve().parents[3]


def split_type(msgtype: str) -> tuple[str, str]:
    """
    Split 'pkg/msg/Name' into ('pkg', 'Name').

    :param msgtype: a ROS 2 message type name.
    :raises BagError: when it is not of the form pkg/msg/Name.
    """
    parts = msgtype.split('/')
    if len(parts) != 3 or parts[1] != 'msg' or not all(parts):
        raise BagError(f'{msgtype!r} is not a ROS 2 message type name (pkg/msg/Name)')
    return parts[0], parts[2]


def find_msg_file(msgtype: str) -> pathlib.Path | None:
    """
    Return the installed ``.msg`` file of a message type, or None.

    :param msgtype: 'pkg/msg/Name'.
    """
    package, name = split_type(msgtype)
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidate = pathlib.Path(prefix) / 'share' / package / 'msg' / f'{name}.msg'
            if candidate.is_file():
                return candidate
    source = _SOURCE_DIR / package / 'msg' / f'{name}.msg'
    if package in INTERFACE_PACKAGES and source.is_file():
        return source
    return None


def interface_msg_files(package: str = INTERFACES) -> list[pathlib.Path]:
    """
    Return the ``.msg`` files of one of the stack's message packages (installed, else source).

    :param package: one of :data:`INTERFACE_PACKAGES`.
    :raises BagError: when neither is found.
    """
    dirs = [pathlib.Path(p) / 'share' / package / 'msg'
            for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for d in dirs + [_SOURCE_DIR / package / 'msg']:
        files = sorted(f for f in d.glob('*.msg') if f.is_file())
        if files:
            return files
    raise BagError(f'no {package} .msg files under share/{package}/msg of '
                   'AMENT_PREFIX_PATH (is the workspace built and sourced?)')


def _dependencies(store: Typestore, msgtype: str) -> set[str]:
    out = set()

    def walk(node: Any) -> None:  # noqa: ANN401
        kind, rest = node
        if kind == Nodetype.NAME:
            out.add(rest)
        elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            walk(rest[0])

    for _, node in store.fielddefs[msgtype][1]:
        walk(node)
    return out


def ensure_type(store: Typestore, msgtype: str) -> None:
    """
    Register ``msgtype`` (and the types it uses) in ``store`` unless it is known.

    :param store: the typestore to extend.
    :param msgtype: 'pkg/msg/Name'.
    :raises BagError: when a needed definition is not installed or does not parse.
    """
    pending = [msgtype]
    while pending:
        name = pending.pop()
        if name not in store.fielddefs:
            path = find_msg_file(name)
            if path is None:
                raise BagError(f'message type {name}: no definition in the typestore and no '
                               f'share/{split_type(name)[0]}/msg/{split_type(name)[1]}.msg '
                               'under AMENT_PREFIX_PATH')
            try:
                store.register(get_types_from_msg(path.read_text(), name))
            except (OSError, TypesysError) as exc:
                raise BagError(f'{path}: cannot register {name} ({exc})') from None
        pending += [d for d in _dependencies(store, name) if d not in store.fielddefs]


@functools.lru_cache(maxsize=1)
def _base_store() -> Typestore:
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for package in INTERFACE_PACKAGES:
        for path in interface_msg_files(package):
            name = f'{package}/msg/{path.stem}'
            try:
                types.update(get_types_from_msg(path.read_text(), name))
            except (OSError, TypesysError) as exc:
                raise BagError(f'{path}: cannot register {name} ({exc})') from None
    store.register(types)
    return store


def make_typestore(msgtypes: Iterable[str] = ()) -> Typestore:
    """
    Return a typestore with Jazzy's types, the stack's packages and ``msgtypes`` registered.

    :param msgtypes: further message types to look up in the installed share directories.
    :raises BagError: when a definition is missing or does not parse.
    """
    store = get_typestore(Stores.EMPTY)
    store.register(_base_store().fielddefs)
    for msgtype in msgtypes:
        ensure_type(store, msgtype)
    return store


def rihs01(store: Typestore, msgtype: str) -> str:
    """
    Return the RIHS01 type hash of ``msgtype`` ('RIHS01_<64 hex>').

    :raises BagError: when the type or one it uses is unknown.
    """
    try:
        return store.hash_rihs01(msgtype)
    except (KeyError, TypesysError) as exc:
        raise BagError(f'message type {msgtype}: cannot compute its type hash ({exc})') from None


def decoder_store(connections: Iterable[Connection], where: str) -> Typestore:
    """
    Return a typestore that decodes a bag's messages with the definitions stored in it.

    The bag's definitions take precedence; types it does not define come from
    :func:`make_typestore`'s.

    :param connections: the bag's connections.
    :param where: the bag path, for messages.
    :raises BagError: when a stored definition does not parse.
    """
    types: dict = {}
    for conn in connections:
        fmt, data = conn.msgdef.format, conn.msgdef.data
        try:
            if fmt == MessageDefinitionFormat.MSG and data:
                types.update(get_types_from_msg(data, conn.msgtype))
            elif fmt == MessageDefinitionFormat.IDL and data:
                sep = '=' * 80 + '\n'
                for part in (data.split(sep)[1:] if data.startswith(sep + 'IDL: ') else [data]):
                    types.update(get_types_from_idl(part.split('\n', 1)[1]
                                                    if part.startswith('IDL: ') else part))
        except (TypesysError, IndexError, ValueError) as exc:
            raise BagError(f'{where}: topic {conn.topic}: the stored definition of '
                           f'{conn.msgtype} does not parse ({exc})') from None
    store = get_typestore(Stores.EMPTY)
    try:
        store.register(types)
    except TypesysError as exc:
        raise BagError(f'{where}: conflicting stored message definitions ({exc})') from None
    store.register({k: v for k, v in _base_store().fielddefs.items()
                    if k not in store.fielddefs})
    return store


def message_class(msgtype: str) -> type:
    """
    Return the generated Python class of a message type (imports ``pkg.msg``).

    :param msgtype: 'pkg/msg/Name'.
    :raises BagError: when the package or the class is not importable here.
    """
    package, name = split_type(msgtype)
    try:
        module = importlib.import_module(f'{package}.msg')
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise BagError(f'message type {msgtype} is not available in this environment (no '
                       f'Python module {package}.msg with {name}; is its package built and '
                       'sourced?)') from None
