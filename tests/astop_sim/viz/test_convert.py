"""The scene as Foxglove messages: each converts and encodes; the channels' schemas."""

from astop_policy.core.graph import load_graph
from astop_sim.viz import channels as ch
from astop_sim.viz.convert import (frame_transforms, nanoseconds, poses_in_frame, scene_update,
                                   timestamp)
from astop_sim.viz.scene import PoseSample, Scene, Transform
import foxglove
from foxglove.channels import FrameTransformsChannel, PosesInFrameChannel, SceneUpdateChannel


def _scene():
    scene = Scene(load_graph('fig3'))
    scene.on_transforms([Transform('world', 'cf0', 1.5, (0.0, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0)),
                         Transform('world', 'cf0', 2.5, (1.0, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0))])
    scene.on_decision({'trial_id': 0, 'drone': 'cf0', 'location': 2, 'algorithm': 'SP',
                       'waypoints': [{'x': 0.0, 'y': 0.0, 'z': 0.5}, {'x': 1.0, 'y': 0.0,
                                                                      'z': 0.5}]})
    return scene


def test_timestamps_split_seconds_and_clamp_below_zero():
    ts = timestamp(12.25)
    assert (ts.sec, ts.nsec) == (12, 250_000_000)
    assert (timestamp(-1.0).sec, timestamp(-1.0).nsec) == (0, 0)
    assert timestamp(1.9999999999).nsec == 999_999_999
    assert nanoseconds(1.5) == 1_500_000_000 and nanoseconds(-2.0) == 0


def test_every_update_of_the_scene_encodes():
    scene = _scene()
    graph = scene_update(scene.graph_entities(), scene.now).encode()
    entities, deleted = scene.drone_entities()
    drones = scene_update(entities, scene.now, deleted).encode()
    tf = frame_transforms(scene.newest_transforms()).encode()
    poses = poses_in_frame(PoseSample(2.5, 'world', ('cf0',), ((1.0, 0.0, 0.5),),
                                      ((0.0, 0.0, 0.0, 1.0),))).encode()
    assert all(isinstance(b, bytes) and b for b in (graph, drones, tf, poses))
    assert b'graph/node/5' in graph and b'5: L=3' in graph
    assert b'goal/cf0' in drones and b'cf0 -> 2 (SP)' in drones and b'trail/cf0' in drones
    assert b'world' in tf and b'cf0' in tf


def test_the_channel_table_names_the_sdk_schemas():
    ctx = foxglove.Context()
    for spec, cls in ((ch.SCENE, SceneUpdateChannel), (ch.DRONES, SceneUpdateChannel),
                      (ch.TF, FrameTransformsChannel), (ch.POSES, PosesInFrameChannel)):
        channel = cls(spec.topic, context=ctx)
        assert (channel.schema_name(), channel.message_encoding) == (spec.schema, spec.encoding)
    assert len({spec.topic for spec in ch.CHANNELS}) == len(ch.CHANNELS)
