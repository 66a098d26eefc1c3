"""``ros2 bag record|play|info`` of the ros2 shim, against a live publisher."""

import pathlib
import signal
import sys
import time

from astop_sim.bag.info import bag_info
from astop_sim.trials.processes import wait_for
import pytest

pytestmark = pytest.mark.integration

ROOT = pathlib.Path(__file__).resolve().parents[2]
ROS2 = str(ROOT / 'tools' / 'ros2')
TALKER = str(ROOT / 'tests' / 'tools' / 'talker_node.py')


def test_ros2_bag_record_info_and_play(session, tmp_path):
    group = session.group
    group.start('talker', [sys.executable, TALKER, '/shimbag'])
    wait_for(lambda: 'ready' in group.log('talker'), 30, 'the talker')
    bag = tmp_path / 'talk'
    group.start('record', [ROS2, 'bag', 'record', '/shimbag/chatter', '/shimbag/latched',
                           '-o', str(bag), '-s', 'sqlite3'])
    for topic in ('/shimbag/chatter', '/shimbag/latched'):  # discovery takes up to seconds
        wait_for(lambda: f"Subscribed to topic '{topic}'" in group.log('record'), 30,
                 f'ros2 bag record to subscribe to {topic}')
    time.sleep(2.0)
    group.signal('record', signal.SIGTERM)
    assert group.wait('record', 20) == 0, group.log('record')
    info = bag_info(bag)
    counts = {t.name: t for t in info.topics}
    assert set(counts) == {'/shimbag/chatter', '/shimbag/latched'}  # only the topics named
    assert counts['/shimbag/chatter'].count >= 20  # 20 Hz for about 2 s
    assert counts['/shimbag/latched'].count == 1  # transient local: the late joiner got it
    assert counts['/shimbag/latched'].offered_qos[0]['durability'] == 'transient_local'
    assert info.storage == 'sqlite3'
    group.start('info', [ROS2, 'bag', 'info', str(bag)])
    assert group.wait('info', 30) == 0
    assert 'Topic: /shimbag/chatter | Type: std_msgs/msg/String' in group.log('info')
    group.stop('talker')
    echo = tmp_path / 'echo'
    group.start('record2', [ROS2, 'bag', 'record', '/shimbag/chatter', '-o', str(echo)])
    wait_for(lambda: 'recording ' in group.log('record2'), 30, 'the second recorder')
    group.start('play', [ROS2, 'bag', 'play', str(bag), '-r', '4', '--topics',
                         '/shimbag/chatter', '--wait-for-subscriber', '/shimbag/chatter'])
    assert group.wait('play', 30) == 0, group.log('play')
    group.signal('record2', signal.SIGINT)
    assert group.wait('record2', 20) == 0, group.log('record2')
    replayed = {t.name: t.count for t in bag_info(echo).topics}
    assert replayed == {'/shimbag/chatter': counts['/shimbag/chatter'].count}
