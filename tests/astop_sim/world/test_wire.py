"""Pre-serialized messages: the bytes a template writes decode to the values given."""

from astop_sim.world.wire import CdrTemplate
from geometry_msgs.msg import PoseStamped, TransformStamped
import pytest
from rclpy.serialization import deserialize_message
from tf2_msgs.msg import TFMessage


def test_a_pose_template_writes_what_rclpy_would_serialize():
    msg = PoseStamped()
    msg.header.frame_id = 'world'
    paths = [f'pose.position.{a}' for a in 'xyz'] + [f'pose.orientation.{a}' for a in 'xyzw']
    template = CdrTemplate(msg, paths, ['header.stamp'])
    out = deserialize_message(template.write([1.0, 2.0, 3.0, 0.0, 0.0, 0.6, 0.8], 12, 34),
                              PoseStamped)
    assert out.header.frame_id == 'world'
    assert (out.header.stamp.sec, out.header.stamp.nanosec) == (12, 34)
    assert (out.pose.position.x, out.pose.position.y, out.pose.position.z) == (1.0, 2.0, 3.0)
    assert out.pose.orientation.w == 0.8


def test_a_tf_template_of_several_transforms():
    msg = TFMessage(transforms=[TransformStamped(child_frame_id=n) for n in ('cf0', 'cf1')])
    for t in msg.transforms:
        t.header.frame_id = 'world'
    paths = [f'transforms.{i}.transform.translation.{a}' for i in range(2) for a in 'xyz']
    template = CdrTemplate(msg, paths, ['transforms.0.header.stamp', 'transforms.1.header.stamp'])
    out = deserialize_message(template.write([float(v) for v in range(6)], 5, 6), TFMessage)
    assert [t.child_frame_id for t in out.transforms] == ['cf0', 'cf1']
    assert out.transforms[1].transform.translation.z == 5.0
    assert out.transforms[1].header.stamp.sec == 5


def test_a_field_that_is_not_there_is_refused():
    with pytest.raises(AttributeError):
        CdrTemplate(PoseStamped(), ['pose.position.q'])
