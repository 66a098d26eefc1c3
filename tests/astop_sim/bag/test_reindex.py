"""
``ros2 bag reindex``: a bag left unfinished by a killed writer becomes readable again.

A writer that is killed leaves on disk what it had flushed. The tests write bags with
:class:`BagWriter`, flush part way, go on writing, and copy the storage file as it is on disk
at that moment: exactly what a SIGKILL would leave (the integration tests kill a real
recorder). The reindexed bag must hold every flushed message, open in the project's reader
and in the MCAP project's reader, carry the same metadata as the finished bag would, and keep
the original file unchanged.
"""

import shutil

from astop_interfaces.msg import Trial
from astop_sim.bag.cli import main as bag_main
from astop_sim.bag.errors import BagError
from astop_sim.bag.reindex import format_report, reindex
from astop_sim.bag.storage import BagWriter, open_bag, read_messages
from mcap.reader import make_reader
from motion_capture_tracking_interfaces.msg import NamedPose, NamedPoseArray
import pytest
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from std_msgs.msg import String
import yaml

TOPICS = {'/chatter': ('std_msgs/msg/String', String(data='hello' * 20)),
          '/poses': ('motion_capture_tracking_interfaces/msg/NamedPoseArray',
                     NamedPoseArray(poses=[NamedPose(name='cf0'), NamedPose(name='cf1')])),
          '/trial': ('astop_interfaces/msg/Trial', Trial(trial_id=3, drones=['cf0', 'cf1']))}


def _killed_bag(tmp_path, storage, flushed=3000, after=700):
    """
    Write ``flushed`` messages and flush, write ``after`` more, copy what is on disk.

    :returns: (the copy: a bag as a SIGKILL leaves it, the finished bag's metadata).
    """
    live, killed = tmp_path / 'live', tmp_path / 'killed'
    data = {t: serialize_message(m) for t, (_, m) in TOPICS.items()}
    with BagWriter(live, storage) as bag:
        conns = {t: bag.add_topic(t, msgtype, [QoSProfile(depth=7)])
                 for t, (msgtype, _) in TOPICS.items()}
        names = list(TOPICS)
        for i in range(flushed + after):
            topic = names[i % len(names)]
            bag.write(conns[topic], 1_000_000 * (i + 1), data[topic])
            if i + 1 == flushed:
                bag.flush()
            if i + 1 == flushed + after:
                shutil.copytree(live, killed)  # the files as they are on disk now
    finished = yaml.safe_load((live / 'metadata.yaml').read_text())
    assert not (killed / 'metadata.yaml').exists()
    return killed, finished['rosbag2_bagfile_information']


def _project_count(bag):
    with open_bag(bag) as reader:
        return sum(1 for _ in read_messages(reader, bag))


def _topics(meta):
    return {t['topic_metadata']['name']: t['topic_metadata']
            for t in meta['topics_with_message_count']}


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_killed_bag_is_recovered_up_to_its_last_flush(tmp_path, storage):
    bag, finished = _killed_bag(tmp_path, storage)
    if storage == 'mcap':
        with pytest.raises(BagError, match='truncated or corrupt .*recover it with: ros2 bag '
                           f'reindex {bag}'):
            _project_count(bag)
    originals = {f.name: f.read_bytes() for f in bag.iterdir()}
    report = reindex(bag)
    assert report.messages == 3000 and report.topics == 3
    assert _project_count(bag) == 3000
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == storage
    assert meta['message_count'] == 3000
    assert meta['relative_file_paths'] == finished['relative_file_paths']
    assert meta['starting_time'] == finished['starting_time']
    for name, topic in _topics(finished).items():  # types, hashes, QoS as the finished bag's
        assert _topics(meta)[name] == topic
    for name, content in originals.items():  # the originals are kept, unchanged
        kept = bag / (name + '.orig')
        if kept.exists():
            assert kept.read_bytes() == content
    assert (bag / f'live{".mcap" if storage == "mcap" else ".db3"}.orig').exists()


def test_the_mcap_projects_reader_opens_the_recovered_file(tmp_path):
    bag, _ = _killed_bag(tmp_path, 'mcap')
    reindex(bag)
    with open(bag / 'live.mcap', 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary.statistics.message_count == 3000
        assert {c.topic for c in summary.channels.values()} == set(TOPICS)
        assert sum(1 for _ in reader.iter_messages()) == 3000


def test_a_file_cut_inside_a_chunk_keeps_the_chunks_before_it(tmp_path):
    bag, _ = _killed_bag(tmp_path, 'mcap', flushed=3000, after=0)
    f = bag / 'live.mcap'
    whole = f.read_bytes()
    f.write_bytes(whole[:-200])  # into the last chunk's message index
    report = reindex(bag)
    [file] = report.files
    assert file.used < file.size == len(whole) - 200
    assert 0 < report.messages <= 3000 and _project_count(bag) == report.messages
    assert 'bytes, a record cut short, are lost' in format_report(report)


def test_a_complete_bag_without_metadata_gets_it_back_and_is_left_alone(tmp_path):
    live = tmp_path / 'live'
    with BagWriter(live) as bag:
        conn = bag.add_topic('/chatter', 'std_msgs/msg/String', [QoSProfile(depth=7)])
        for i in range(50):
            bag.write(conn, i + 1, serialize_message(String(data=str(i))))
    finished = yaml.safe_load((live / 'metadata.yaml').read_text())
    (live / 'metadata.yaml').unlink()
    content = (live / 'live.mcap').read_bytes()
    report = reindex(live, 'mcap')
    assert report.files[0].intact and report.messages == 50
    assert (live / 'live.mcap').read_bytes() == content and not (live / 'live.mcap.orig').exists()
    meta = yaml.safe_load((live / 'metadata.yaml').read_text())
    assert _topics(meta['rosbag2_bagfile_information']) == _topics(
        finished['rosbag2_bagfile_information'])
    assert format_report(report).startswith(f'{live / "live.mcap"}: complete, 50 messages')


def test_an_existing_metadata_is_kept_as_orig(tmp_path):
    bag, _ = _killed_bag(tmp_path, 'mcap')
    (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: {ros_distro: jazzy}\n')
    report = reindex(bag)
    assert report.kept_metadata == bag / 'metadata.yaml.orig'
    assert 'ros_distro: jazzy' in (bag / 'metadata.yaml.orig').read_text()
    assert yaml.safe_load((bag / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['ros_distro'] == 'jazzy'


def test_reindex_again_leaves_the_recovered_file_and_never_overwrites_a_kept_one(tmp_path):
    bag, _ = _killed_bag(tmp_path, 'mcap')
    reindex(bag)
    again = reindex(bag)
    assert again.files[0].intact and again.messages == 3000
    assert again.kept_metadata == bag / 'metadata.yaml.orig'
    with pytest.raises(BagError, match='metadata.yaml.orig: exists already'):
        reindex(bag)


@pytest.mark.parametrize('make,expected', [
    (lambda p: p, 'no such bag directory'),
    (lambda p: (p.mkdir(), p)[1], 'no .mcap or .db3 file'),
    (lambda p: (p.mkdir(), (p / 'a.mcap').write_bytes(b'not mcap'), p)[2],
     'a.mcap: not an MCAP file'),
    (lambda p: (p.mkdir(), (p / 'a.mcap').touch(), (p / 'a.db3').touch(), p)[3],
     'holds both .mcap and .db3 files; choose one with -s'),
    (lambda p: (p.mkdir(), (p / 'a.db3').write_bytes(b'x' * 100), p)[2],
     'a.db3: cannot be read as a database'),
], ids=['missing', 'empty', 'not-mcap', 'both', 'not-sqlite'])
def test_bad_bags_are_one_line(tmp_path, make, expected):
    with pytest.raises(BagError, match=expected):
        reindex(make(tmp_path / 'bag'))


def test_bag_reindex_command_prints_what_it_recovered(tmp_path, capsys):
    bag, _ = _killed_bag(tmp_path, 'mcap')
    assert bag_main(['reindex', str(bag)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith(f'{bag / "live.mcap"}: unfinished (no summary, footer or end '
                             'magic); recovered 3000 messages on 3 topics')
    assert out[0].endswith('original kept as live.mcap.orig')
    assert out[1] == (f'{bag / "metadata.yaml"}: written (rosbag2 version 9, mcap): 3000 '
                      'messages on 3 topics in 1 file(s)')
    assert bag_main(['reindex', str(tmp_path / 'nothing')]) == 2
    assert capsys.readouterr().err == (f'bag reindex: error: {tmp_path / "nothing"}: no such '
                                       'bag directory\n')
