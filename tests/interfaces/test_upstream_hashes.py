"""
Wire compatibility with Crazyswarm2: the interface types of the field have upstream's hashes.

A type's RIHS01 hash depends only on its package, name and fields, so equal hashes mean the
same type on the wire. The expected values are the ones rosidl generates for the upstream
packages (IMRCLab/crazyswarm2 crazyflie_interfaces 1.0.x, IMRCLab/motion_capture_tracking,
ros2/geometry2 tf2_msgs, Jazzy), as listed in shared/crazyswarm2-interfaces.md. Each is read
from the ``share/<package>/<msg|srv>/<Type>.json`` that rosidl generated for the package in use
here (this workspace's copy, or the real package of an underlay).
"""

import json
import os
import pathlib

import pytest

UPSTREAM = {
    'crazyflie_interfaces/msg/Position':
        'a4bf0f7d2b21c142b07ce860e4d2192ad831125c65aee6f12fad6f628b329e55',
    'crazyflie_interfaces/msg/FullState':
        'bd2e17994c6bec891c6ea8232010a47ecd291bc282ef452814229fd9297ba56f',
    'crazyflie_interfaces/msg/Hover':
        '25174c75e2d9b9cce22d06151519f4797623067832701966ff555b861546db7b',
    'crazyflie_interfaces/msg/Status':
        'ff5d15767a9840ce663a6d80e7e9eb187929cb7e0ce597f9eaead0402c3f44b9',
    'crazyflie_interfaces/msg/TrajectoryPolynomialPiece':
        '112b80edc3006000cdf0af680f732916bba8d8a01683cb0a10d7340f1e56bc4f',
    'crazyflie_interfaces/srv/Takeoff':
        'c993cbf6ab9f668c9b3f85bf401956a80de5db48243ceedd5e25fdda027cb714',
    'crazyflie_interfaces/srv/Land':
        '4e9791ea19b8d15570029738e86cccc3825f87b6e60854be62d8d38a9875b208',
    'crazyflie_interfaces/srv/GoTo':
        '5ef2b5ac82f34a16abf356c3092a7d27006a9ab0dd0b88921c2f457ca293d9dc',
    'crazyflie_interfaces/srv/NotifySetpointsStop':
        '3bc115f23a897d7733ea1f5a99ffb482466dacb693835f854d51ded802503e83',
    'crazyflie_interfaces/srv/Arm':
        'febf413d9815e02c35f3bf5d5348e79139731cac23475c26c911ef22e768d88a',
    'crazyflie_interfaces/srv/UploadTrajectory':
        'f9b4bccd8481713cd55a3d6f3869ce54f88d22cef0e6bedf9f0c2b216af0028e',
    'crazyflie_interfaces/srv/StartTrajectory':
        '34dd2282618c276f18fffcfcea689a966f2f78626b5d025c32218ca55c8345f7',
    'motion_capture_tracking_interfaces/msg/NamedPose':
        '4cf25ae0f0e85da6b57344b4e95ffd3856c24b20655c53b786c6e87a7cb67157',
    'motion_capture_tracking_interfaces/msg/NamedPoseArray':
        'd4c89ff7e0670d5f83b0322513e1c8dc2c3b279a68495daa026c352f0027e5f2',
    'tf2_msgs/msg/TFMessage':
        'e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087',
}


def generated_json(type_name: str) -> pathlib.Path:
    """Return the rosidl-generated JSON of a type from the first prefix that provides it."""
    package, kind, name = type_name.split('/')
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        path = pathlib.Path(prefix) / 'share' / package / kind / f'{name}.json'
        if prefix and path.is_file():
            return path
    raise AssertionError(f'{type_name}: no share/{package}/{kind}/{name}.json under '
                         'AMENT_PREFIX_PATH (is the workspace built and sourced?)')


@pytest.mark.parametrize('type_name', sorted(UPSTREAM))
def test_generated_hash_is_upstreams(type_name):
    path = generated_json(type_name)
    hashes = {h['type_name']: h['hash_string']
              for h in json.loads(path.read_text())['type_hashes']}
    assert hashes[type_name] == 'RIHS01_' + UPSTREAM[type_name], path


def test_generated_python_types_import():
    """The generated Python classes are importable (the nodes use them)."""
    from crazyflie_interfaces.msg import FullState, Position, Status
    from crazyflie_interfaces.srv import GoTo, StartTrajectory
    from motion_capture_tracking_interfaces.msg import NamedPoseArray
    from tf2_msgs.msg import TFMessage

    assert Status.SUPERVISOR_INFO_IS_TUMBLED == 32
    assert list(FullState.get_fields_and_field_types()) == ['header', 'pose', 'twist', 'acc']
    assert list(Position.get_fields_and_field_types()) == ['header', 'x', 'y', 'z', 'yaw']
    assert list(NamedPoseArray.get_fields_and_field_types()) == ['header', 'poses']
    assert list(TFMessage.get_fields_and_field_types()) == ['transforms']
    assert 'relative' in GoTo.Request.get_fields_and_field_types()
    assert 'timescale' in StartTrajectory.Request.get_fields_and_field_types()
