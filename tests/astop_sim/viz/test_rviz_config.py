"""The shipped RViz configuration (RViz itself is not on the PyPI wheels; it is parsed here)."""

import pathlib
import re

import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[3]
RVIZ = ROOT / 'src' / 'astop_sim' / 'config' / 'astop.rviz'


@pytest.fixture(scope='module')
def manager() -> dict:
    return yaml.safe_load(RVIZ.read_text())['Visualization Manager']


def _displays(manager: dict) -> dict[str, dict]:
    """Return the displays by topic (MarkerArray displays) or by class (the others)."""
    return {d['Topic']['Value'] if d['Class'].endswith('/MarkerArray') else d['Class']: d
            for d in manager['Displays']}


def test_fixed_frame_is_world(manager):
    assert manager['Global Options']['Fixed Frame'] == 'world'


def test_tf_and_the_scene_markers_are_displayed(manager):
    displays = _displays(manager)
    assert displays['rviz_default_plugins/TF']['Enabled']
    assert displays['rviz_default_plugins/TF']['Show Names']
    for topic in ('/markers', '/drone_markers'):
        assert displays[topic]['Enabled'], topic


def test_marker_displays_subscribe_transient_local_as_the_world_publishes(manager):
    for topic in ('/markers', '/drone_markers'):
        qos = _displays(manager)[topic]['Topic']
        assert qos['Durability Policy'] == 'Transient Local', topic
        assert qos['Reliability Policy'] == 'Reliable', topic


def test_every_displayed_topic_is_documented(manager):
    documented = set(re.findall(r'`(/[\w/<>]+)`', (ROOT / 'docs' / 'topics.md').read_text()))
    topics = [d['Topic']['Value'] for d in manager['Displays'] if 'Topic' in d]
    assert topics and all(t in documented for t in topics), topics
