"""
Our MCAP bags read by the reference MCAP readers, independently of rosbags.

Foxglove and ROS 2 Jazzy's rosbag2_storage_mcap read a bag's MCAP file with its embedded
ros2msg schemas, its CDR channels, its summary and chunk indexes and the channel metadata
``offered_qos_profiles``. The ``mcap`` and ``mcap-ros2-support`` libraries (the MCAP project's
own Python readers, which decode ROS 2 messages from the embedded schema alone, without ROS)
check exactly that here.
"""

import pathlib

from astop_sim.bag.sample import SampleTrial, write_sample_bag
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest


@pytest.fixture
def mcap_file(tmp_path) -> pathlib.Path:
    """Return the MCAP file of a sample trial bag (fig3, a contact, trial 2)."""
    bag = tmp_path / 'sample'
    write_sample_bag(bag, SampleTrial(locations=(5, 3), contact=True, trial_id=2))
    [path] = bag.glob('*.mcap')
    return path


def test_summary_indexes_schemas_and_qos_metadata(mcap_file):
    with mcap_file.open('rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        header = reader.get_header()
    assert header.profile == 'ros2'
    assert summary is not None and summary.statistics.message_count > 0
    assert summary.chunk_indexes, 'no chunk indexes (rosbag2_storage_mcap needs them)'
    assert all(ci.message_index_offsets for ci in summary.chunk_indexes)
    for schema in summary.schemas.values():
        assert schema.encoding == 'ros2msg' and schema.data
    topics = {}
    for channel in summary.channels.values():
        assert channel.message_encoding == 'cdr'
        assert 'offered_qos_profiles' in channel.metadata
        topics[channel.topic] = summary.schemas[channel.schema_id].name
    assert topics['/poses'] == 'motion_capture_tracking_interfaces/msg/NamedPoseArray'
    assert topics['/trial_result'] == 'astop_interfaces/msg/TrialResult'
    assert topics['/cf0/pose'] == 'geometry_msgs/msg/PoseStamped'


def test_every_message_decodes_from_its_embedded_schema(mcap_file):
    seen = {}
    with mcap_file.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            seen.setdefault(channel.topic, []).append((message.log_time, decoded))
    poses = seen['/poses'][-1][1]
    assert [p.name for p in poses.poses] == ['cf0', 'cf1']
    assert poses.header.frame_id == 'world'
    [(_, trial)] = seen['/trial']
    assert trial.trial_id == 2 and list(trial.drones) == ['cf0', 'cf1']
    [(_, result)] = seen['/trial_result']
    assert list(result.reached_locations) == [5, 3]
    assert seen['/contacts'][0][1].body_a in ('cf0', 'cf1')
    times = [t for items in seen.values() for t, _ in items]
    assert min(times) > 0
