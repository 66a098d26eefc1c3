"""The bag typestore: astop_interfaces registered from .msg files, hashes as rosidl's."""

import json
import os
import pathlib

from astop_sim.bag.errors import BagError
from astop_sim.bag.qos import DRONE_TOPICS, TRIAL_TOPICS
from astop_sim.bag.typestore import (ensure_type, find_msg_file, interface_msg_files,
                                     INTERFACE_PACKAGES, make_typestore, message_class, rihs01,
                                     split_type)
import pytest


def _rosidl_hash(msgtype: str) -> str:
    """Return the RIHS01 hash rosidl generated (share/<pkg>/msg/<Name>.json)."""
    path = find_msg_file(msgtype).with_suffix('.json')
    hashes = json.loads(path.read_text())['type_hashes']
    return next(h['hash_string'] for h in hashes if h['type_name'] == msgtype)


def test_every_interface_message_is_registered_from_its_msg_file():
    store = make_typestore()
    names = [f'{package}/msg/{p.stem}' for package in INTERFACE_PACKAGES
             for p in interface_msg_files(package)]
    assert {'astop_interfaces/msg/Trial', 'astop_interfaces/msg/TrialResult',
            'crazyflie_interfaces/msg/Position', 'crazyflie_interfaces/msg/FullState',
            'motion_capture_tracking_interfaces/msg/NamedPoseArray'} <= set(names)
    assert 'astop_interfaces/msg/Position' not in names
    for name in names:
        assert name in store.fielddefs
    assert 'tf2_msgs/msg/TFMessage' in store.fielddefs
    consts, _ = store.fielddefs['astop_interfaces/msg/TrialResult']
    assert ('OUTCOME_CRASHED', 'uint8', 1) in consts


@pytest.mark.parametrize('msgtype', sorted({s.msgtype for s in TRIAL_TOPICS.values()}
                                           | {s.msgtype for s in DRONE_TOPICS.values()}))
def test_type_hashes_of_recorded_types_match_rosidl(msgtype):
    """The hash written into bags is the one the live graph announces (rosidl's)."""
    assert rihs01(make_typestore(), msgtype) == _rosidl_hash(msgtype)


def test_a_type_missing_from_the_store_is_registered_from_share_with_its_dependencies(
        tmp_path, monkeypatch):
    msg = tmp_path / 'share' / 'fake_msgs' / 'msg'
    msg.mkdir(parents=True)
    (msg / 'Outer.msg').write_text('std_msgs/Header header\nfake_msgs/Inner[] items\n')
    (msg / 'Inner.msg').write_text('# a comment\nfloat64 value\nstring label\n')
    monkeypatch.setenv('AMENT_PREFIX_PATH',
                       f'{tmp_path}{os.pathsep}' + os.environ.get('AMENT_PREFIX_PATH', ''))
    store = make_typestore()
    assert 'fake_msgs/msg/Outer' not in store.fielddefs
    ensure_type(store, 'fake_msgs/msg/Outer')
    assert {'fake_msgs/msg/Outer', 'fake_msgs/msg/Inner'} <= set(store.fielddefs)
    assert rihs01(store, 'fake_msgs/msg/Outer').startswith('RIHS01_')


def test_unknown_and_malformed_types_give_clear_errors():
    store = make_typestore()
    with pytest.raises(BagError, match='no_such_pkg/msg/Thing.*no definition'):
        ensure_type(store, 'no_such_pkg/msg/Thing')
    with pytest.raises(BagError, match='not a ROS 2 message type name'):
        split_type('std_msgs/String')
    with pytest.raises(BagError, match='not available in this environment'):
        message_class('no_such_pkg/msg/Thing')
    assert message_class('astop_interfaces/msg/Trial').__name__ == 'Trial'


def test_interface_files_are_the_installed_ones():
    files = interface_msg_files()
    assert all(isinstance(f, pathlib.Path) and f.suffix == '.msg' for f in files)
